"""One clearance and collision model: what the planner admits, the simulator never calls a
collision in its first period, at every resolution from 0.025 m to 2 m, on static maps
and with moving obstacles that keep to their reported speed."""

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from mcdwa import GridMap, make_planner
from mcdwa.experiments.sim import advance

NO_OBSTACLES = np.zeros((0, 2))
NO_RADII = np.zeros(0)


@st.composite
def scenes(draw):
    """A random map (boxes and single cells, in metres), a free robot state and a preset."""
    resolution = draw(st.sampled_from([0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 1.5, 2.0])
                      | st.floats(0.025, 2.0))
    size = draw(st.floats(3.0, 14.0))  # m
    cells = int(np.clip(round(size / resolution), 3, 160))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    blocked = rng.random((cells, cells)) < draw(st.sampled_from([0.0, 0.01, 0.05, 0.15]))
    extent = cells * resolution
    for _ in range(draw(st.integers(1, 6))):  # boxes, in metres, so every resolution gets some
        x0, y0 = rng.uniform(0.0, extent, 2)
        w, h = rng.uniform(0.05, 0.3 * extent, 2)
        c0, r0 = int(x0 / resolution), int(y0 / resolution)
        blocked[r0:r0 + max(1, int(h / resolution)), c0:c0 + max(1, int(w / resolution))] = True
    grid = GridMap.from_array(blocked, resolution)
    name = draw(st.sampled_from(["mc-dwa", "dwa", "mc-dwa-literal"]))
    planner = make_planner(name, v_samples=6, yaw_rate_samples=9)
    radius, dt = planner.params.robot_radius, planner.params.dt
    # continuous values from the seeded generator: hypothesis' own floats favour round
    # values (yaw 0, offsets at the interval ends), which make the hard case degenerate
    yaw, v = rng.uniform(-np.pi, np.pi), rng.uniform(0.0, planner.params.v_max)
    corners = np.argwhere(blocked)
    kind = draw(st.sampled_from(["anywhere", "near a corner", "past a corner"]))
    if len(corners) and kind != "anywhere":
        # driving past a blocked square's corner, the path radius + delta off it and the
        # foot of the perpendicular within this period's segment. "past a corner" is the
        # hard case: fast, the foot in the segment's first half (so point 1 is no nearer
        # than point 0 and V_safe lets it pass) and the disc grazing the corner there
        row, col = corners[rng.integers(len(corners))]
        corner = (np.array([col, row]) + rng.integers(0, 2, 2)) * resolution
        ahead = np.array([np.cos(yaw), np.sin(yaw)])
        side = rng.choice([-1.0, 1.0]) * np.array([-ahead[1], ahead[0]])
        if kind == "past a corner":
            v = rng.uniform(0.75, 1.0) * planner.params.v_max
            offset, foot = radius - rng.uniform(0.0, 0.02), rng.uniform(0.3, 0.5) * v * dt
        else:
            offset, foot = radius + rng.uniform(-0.05, 0.1), rng.uniform(0.0, 1.0) * v * dt
        x, y = corner - offset * side - foot * ahead
    else:
        x, y = rng.uniform(0.0, extent, 2)
    assume(grid.clearance_at(np.array([x, y])) > radius)  # a start simulate would accept
    yaw_rate = rng.uniform(planner.params.yaw_rate_min, planner.params.yaw_rate_max)
    state = np.array([x, y, yaw, v, yaw_rate])
    goal = rng.uniform(0.0, extent, 2)
    return grid, planner, state, goal


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                  HealthCheck.filter_too_much])
@given(scenes())
def test_admissible_candidates_never_collide_in_their_first_period(scene):
    grid, planner, state, goal = scene
    params = planner.params
    decision = planner.step(state, grid, None, goal)
    for index in np.flatnonzero(decision.admissible):
        command = decision.rollouts[index, 1, 3:5]
        new_state, collided, _ = advance(grid, state, command, params.dt, params.robot_radius,
                                         NO_OBSTACLES, NO_OBSTACLES, NO_RADII)
        assert not collided, (index, command)
        # the simulator executes the rollout's own first step
        assert new_state[:2] == pytest.approx(decision.rollouts[index, 1, :2], abs=1e-6)


def test_a_segment_that_clips_a_corner_is_a_collision_for_both():
    # 1.5 m cells, one blocked square with a corner at (3, 12). The robot (radius 0.4) drives at
    # ~2 m/s along direction (1, -1)/sqrt(2), its path passing 0.39 m from the corner
    # (3, 12), the foot of the perpendicular 0.1 m ahead. Every candidate's first segment
    # (0.196 .. 0.2 m, the heading is the current yaw) passes the foot, where the disc
    # overlaps the square, while both its ends stay clear: hypot(0.39, 0.1) = 0.40262 m
    # at the start, >= hypot(0.39, 0.096) = 0.40164 m at the end.
    occ = np.zeros((12, 12), dtype=bool)
    occ[8, 2] = True  # the square [3, 4.5] x [12, 13.5]; the rest of the rollouts is clear
    grid = GridMap.from_array(occ, 1.5)
    normal, direction = np.array([1.0, 1.0]) / np.sqrt(2), np.array([1.0, -1.0]) / np.sqrt(2)
    start = np.array([3.0, 12.0]) - 0.39 * normal - 0.1 * direction
    state = np.array([*start, -np.pi / 4, 2.0, 0.0])
    planner = make_planner("dwa", v_samples=3, yaw_rate_samples=5)
    params = planner.params
    decision = planner.step(state, grid, None, np.array([8.0, 7.0]))
    ends = grid.clearance_at(decision.rollouts[:, :2, :2])  # (K, 2)
    assert ends.min() > params.robot_radius + 0.0015  # a point check would call them free
    assert not decision.constraints["collision"].any()
    for command in decision.rollouts[:, 1, 3:5]:
        _, collided, _ = advance(grid, state, command, params.dt, params.robot_radius,
                                 NO_OBSTACLES, NO_OBSTACLES, NO_RADII)
        assert collided


@st.composite
def scenes_with_moving_obstacles(draw):
    """A scene plus 1-3 discs near the robot. Each reports a velocity; in the simulator it
    moves anywhere within that speed (not necessarily as reported or predicted)."""
    grid, planner, state, goal = draw(scenes())
    planner = planner.with_params(predict_obstacles=draw(st.booleans()))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    radius, dt = planner.params.robot_radius, planner.params.dt
    count = draw(st.integers(1, 3))
    radii = rng.uniform(0.1, 0.6, count)
    bearing = rng.uniform(-np.pi, np.pi, count)
    distance = radius + radii + rng.uniform(0.0, 0.6, count)
    centres = state[:2] + distance[:, None] * np.column_stack([np.cos(bearing), np.sin(bearing)])
    speed = rng.uniform(0.0, 3.0, count)
    reported = rng.uniform(-np.pi, np.pi, count)
    velocity = speed[:, None] * np.column_stack([np.cos(reported), np.sin(reported)])
    # where it really goes, at most that fast: anywhere, or (the hard case) at full speed
    # toward the robot whatever it reported
    toward = rng.random(count) < 0.5
    moved = np.where(toward, bearing + np.pi, rng.uniform(-np.pi, np.pi, count))
    travel = speed * dt * np.where(toward, 1.0, rng.uniform(0.0, 1.0, count))
    ends = centres + travel[:, None] * np.column_stack([np.cos(moved), np.sin(moved)])
    gap = np.hypot(*(state[:2] - centres).T) - radii - radius
    assume(gap.min() > 1e-3)  # the robot does not start in contact
    reports = np.column_stack([centres, velocity, radii])
    return grid, planner, state, goal, reports, ends


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                  HealthCheck.filter_too_much])
@given(scenes_with_moving_obstacles())
def test_admissible_candidates_never_collide_with_moving_obstacles_in_their_first_period(scene):
    grid, planner, state, goal, reports, ends = scene
    params = planner.params
    decision = planner.step(state, grid, None, goal, obstacles=reports)
    for index in np.flatnonzero(decision.admissible):
        command = decision.rollouts[index, 1, 3:5]
        _, collided, _ = advance(grid, state, command, params.dt, params.robot_radius,
                                 reports[:, :2], ends, reports[:, 4])
        assert not collided, (index, command)
