"""The path-following options: ramped rollouts, G_att along the path, the path
tangent, the clearance-preferring global path and the ``mc-dwa`` preset."""

import math

import numpy as np
import pytest
from reference_astar import plan_path_astar

import mcdwa
from mcdwa.astar import plan_path
from mcdwa.dwa.evaluate import CycleContext, path_heading
from mcdwa.dwa.params import Params
from mcdwa.dwa.terms import goal_attraction
from mcdwa.dwa.window import braking_slack, dynamic_window, rollout
from mcdwa.geometry import project_onto_polyline
from mcdwa.maps.grid import GridMap

RAMP = Params().replace(rollout_model="ramp")


# ------------------------------------------------------------------ rollouts
def test_ramp_rollout_accelerates_at_the_limit():
    out = rollout(np.zeros(5), np.array([[1.0, 0.0], [0.0, 1.0]]), dt=0.1, steps=3,
                  accel_limits=(0.4, 0.78))
    # v ramps 0.04, 0.08, 0.12 m/s -> x = 0.004, 0.012, 0.024 m
    assert out[0, 1:, 3] == pytest.approx([0.04, 0.08, 0.12])
    assert out[0, 1:, 0] == pytest.approx([0.004, 0.012, 0.024])
    assert out[0, :, 1] == pytest.approx([0.0] * 4)
    # ω ramps 0.078, 0.156, 0.234 rad/s -> yaw 0.0078, 0.0234, 0.0468 rad, no translation
    assert out[1, 1:, 4] == pytest.approx([0.078, 0.156, 0.234])
    assert out[1, 1:, 2] == pytest.approx([0.0078, 0.0234, 0.0468])
    assert out[1, :, 0] == pytest.approx([0.0] * 4)


def test_ramp_rollout_stops_at_the_target():
    out = rollout(np.array([0.0, 0.0, 0.0, 0.5, 0.0]), np.array([[0.45, 0.0]]), dt=0.1,
                  steps=3, accel_limits=(0.4, 0.78))
    assert out[0, 1:, 3] == pytest.approx([0.46, 0.45, 0.45])


def test_constant_rollout_is_the_ramp_without_limits():
    controls = np.array([[0.3, 0.2], [0.04, -0.07]])
    state = np.array([1.0, 2.0, 0.3, 0.0, 0.0])
    held = rollout(state, controls, dt=0.1, steps=5)
    ramped = rollout(state, controls, dt=0.1, steps=5, accel_limits=(1e9, 1e9))
    assert ramped == pytest.approx(held)


def test_ramp_window_spans_the_horizon():
    rest = dynamic_window(np.zeros(5), RAMP)
    # T a = 2 * 0.4 = 0.8 m/s and 2 * 0.78 = 1.56 rad/s (inside ±1.57)
    assert (rest.v_lo, rest.v_hi) == pytest.approx((0.0, 0.8))
    assert (rest.yaw_rate_lo, rest.yaw_rate_hi) == pytest.approx((-1.56, 1.56))
    fast = dynamic_window(np.array([0, 0, 0, 1.5, 0]), RAMP)
    assert (fast.v_lo, fast.v_hi) == pytest.approx((0.7, 2.0))


def test_braking_slack_follows_the_ramped_distances():
    clearance = np.array([[1.0, 0.8, 0.5, 0.1]])  # below the 0.2 m margin at point 3
    lengths = np.array([[0.004, 0.008, 0.012]])
    # conflict 75 % of the way into the third period: 0.012 + 0.75 * 0.012 = 0.021 m free;
    # the first command (0.04 m/s) needs 0.04 * 0.1 + 0.04² / (2 * 0.4) = 0.006 m
    slack = braking_slack(np.array([0.04]), clearance, Params(), lengths=lengths)
    assert slack == pytest.approx([0.015])


def test_ramp_planner_commands_only_the_first_period():
    grid = GridMap.from_array(np.zeros((100, 100), dtype=bool), 0.1)
    decision = mcdwa.make_planner("mc-dwa").step([5, 5, 0, 0, 0], grid, None, (8, 5))
    best = decision.best
    assert decision.command == pytest.approx(decision.rollouts[best, 1, 3:5])
    v, yaw_rate = decision.command
    assert 0.0 <= v <= 0.04 + 1e-12 and abs(yaw_rate) <= 0.078 + 1e-12


# --------------------------------------------------------------------- terms
def test_project_onto_polyline():
    vertices = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0]])
    points = np.array([[1.0, 0.5], [3.0, 1.0], [-1.0, 0.0]])
    distance, along = project_onto_polyline(points, vertices)
    assert distance == pytest.approx([0.5, 1.0, 1.0])
    assert along == pytest.approx([1.0, 3.0, 0.0])


def test_goal_attraction_along_the_path():
    vertices = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0]])
    rollouts = np.zeros((2, 3, 5))
    rollouts[0, -1, :2] = (1.0, 0.5)  # 0.5 m off the path, 1 m along it
    rollouts[1, -1, :2] = (2.5, 1.0)  # 0.5 m off, 3 m along
    ctx = CycleContext(state=np.zeros(5), goal=np.array([2.0, 2.0]),
                       params=Params(),
                       edge_clearance=np.zeros((2, 3)), local_path=vertices,
                       local_polyline=vertices, path_heading=None,
                       velocity_history=np.zeros((0, 2)), path_remaining=10.0,
                       options={"alpha": 0.5})
    # d = offset + (10 - along): 9.5 and 7.5 m; α = 0.5
    assert goal_attraction(rollouts, ctx) == pytest.approx([-math.exp(4.75), -math.exp(3.75)])


def test_path_tangent_is_the_direction_where_the_robot_is():
    path = np.array([[0.1 * i, 0.0] for i in range(10)] + [[0.9, 0.1 * j] for j in range(1, 10)])
    local = path[:40]
    assert path_heading(path, local, "tangent") == pytest.approx(0.0)
    assert path_heading(path, local, "local") == pytest.approx(
        math.pi / 2)


# ---------------------------------------------------------------- global path
@pytest.fixture(scope="module")
def block_grid():
    """10 m x 10 m with a 2 m square block in the middle, (4..6, 4..6)."""
    occupied = np.zeros((100, 100), dtype=bool)
    occupied[40:60, 40:60] = True
    return GridMap.from_array(occupied, 0.1)


def path_clearance(grid, points):
    return float(grid.clearance_at(points).min())


def test_shortest_path_grazes_the_inflated_block(block_grid):
    points = plan_path(block_grid, (2, 5), (8, 5), clearance=0.6).points
    assert path_clearance(block_grid, points) == pytest.approx(0.6, abs=0.06)


@pytest.mark.parametrize("plan", [plan_path, plan_path_astar], ids=["dijkstra", "astar"])
def test_preferred_clearance_keeps_away_where_there_is_room(block_grid, plan):
    # 4 m of free space on either side of the block: 1.5 m of clearance is available
    points = plan(block_grid, (2, 5), (8, 5), clearance=0.6, preferred_clearance=1.5).points
    assert path_clearance(block_grid, points) >= 1.4


def test_preferred_clearance_still_passes_a_narrow_door():
    occupied = np.zeros((100, 100), dtype=bool)
    occupied[:, 48:52] = True
    occupied[45:59, 48:52] = False  # a 1.4 m door: at most 0.7 m of clearance in it
    grid = GridMap.from_array(occupied, 0.1)
    points = plan_path(grid, (2, 5), (8, 5), clearance=0.6, preferred_clearance=1.5).points
    assert 0.6 - 0.06 <= path_clearance(grid, points) <= 0.7 + 1e-9


def test_preferred_clearance_below_the_required_one_changes_nothing(block_grid):
    plain = plan_path(block_grid, (2, 5), (8, 5), clearance=0.6).points
    same = plan_path(block_grid, (2, 5), (8, 5), clearance=0.6, preferred_clearance=0.5).points
    assert same == pytest.approx(plain)
    with pytest.raises(ValueError, match="preferred_clearance"):
        plan_path(block_grid, (2, 5), (8, 5), clearance=0.6, preferred_clearance=float("nan"))


def test_planner_plans_with_its_own_clearances(block_grid):
    planner = mcdwa.make_planner("mc-dwa", path_clearance=1.5)
    expected = plan_path(block_grid, (2, 5), (8, 5), clearance=0.6,
                         preferred_clearance=1.5).points
    assert planner.plan_path(block_grid, (2, 5), (8, 5)) == pytest.approx(expected)


# ------------------------------------------------------------------ episodes
@pytest.mark.parametrize("map_name", ["trap_00", "blocking_00"])
def test_the_figure_2_cases_need_the_global_plan(map_name):
    """MC-DWA and classic DWA with a carrot on the plan solve them; DWA aiming at the
    final goal (dwa-fox, Fox 1997 as stated) does not."""
    from mcdwa.maps.bundled import bundled_maps

    grid = mcdwa.load_map(bundled_maps()[map_name])
    for name in ("mc-dwa", "dwa"):
        episode = mcdwa.simulate(grid, grid.start, grid.goal, mcdwa.make_planner(name))
        assert episode.metrics["reason"] == "goal", name
    fox = mcdwa.simulate(grid, grid.start, grid.goal, mcdwa.make_planner("dwa-fox"))
    assert fox.metrics["reason"] != "goal"
