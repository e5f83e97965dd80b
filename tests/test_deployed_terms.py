"""The terms of the deployed controllers (Nav2 DWB, ROS base_local_planner), Fox's free-arc
clearance, E-DWA's energy per metre and the full collision horizon, on hand-built cases."""

import math

import numpy as np
import pytest
from test_terms import make_ctx, poses
from test_window import margins_of

from mcdwa.dwa.params import Params
from mcdwa.dwa.terms import (
    clearance,
    energy,
    goal_align,
    goal_distance,
    inflated_cost,
    obstacle_cost,
    path_align,
    path_distance,
)
from mcdwa.dwa.window import rollout

COSTMAP = {"inflation_radius": 0.55, "cost_scaling_factor": 3.0}


def straight(speed, steps=4):
    """One rollout along +x at ``speed`` m/s, dt = 0.1 s: points every speed/10 m."""
    return rollout(np.array([0.0, 0.0, 0.0, speed, 0.0]), np.array([[speed, 0.0]]), dt=0.1,
                   steps=steps)


# ------------------------------------------------------------------ clearance
def test_free_arc_is_the_distance_driven_to_the_first_contact():
    rolls = straight(1.0)  # points at x = 0, 0.1, 0.2, 0.3, 0.4 m
    # edge clearance 0.5, 0.3, 0.1, -0.1, -0.3: contact halfway between points 2 and 3
    edge = [[0.5, 0.3, 0.1, -0.1, -0.3]]
    ctx = make_ctx(1, 4, edge_clearance=edge, cap=2.0, measure="free_arc")
    assert clearance(rolls, ctx) == pytest.approx([0.25])  # 0.2 m + half of 0.1 m
    # the common reading instead: the smallest edge clearance along points 1..N
    ctx = make_ctx(1, 4, edge_clearance=edge, cap=2.0, measure="min_edge")
    assert clearance(rolls, ctx) == pytest.approx([-0.3])


def test_free_arc_without_contact_is_the_cap_and_in_contact_is_zero():
    rolls = np.concatenate([straight(1.0), straight(1.0)])
    edge = [[0.5, 0.4, 0.4, 0.4, 0.4], [0.5, -0.1, -0.2, -0.3, -0.4]]
    ctx = make_ctx(2, 4, edge_clearance=edge, cap=1.5, measure="free_arc")
    # row 1 touches at 5/6 of the first period's 0.1 m
    assert clearance(rolls, ctx) == pytest.approx([1.5, 0.1 * 0.5 / 0.6])


# -------------------------------------------------------------- costmap costs
def test_inflated_cost_follows_costmap_2d():
    distance = np.array([0.3, 0.4, 0.45, 0.55, 0.56])  # from the robot centre, radius 0.4
    cost = inflated_cost(distance, 0.4, COSTMAP)
    # 253 inside the inscribed radius (0.3, 0.4); 252 exp(-3 (d - 0.4)) out to 0.55; 0 beyond
    assert cost == pytest.approx([253.0, 253.0, 252 * math.exp(-0.15),
                                  252 * math.exp(-0.45), 0.0])


@pytest.mark.parametrize("aggregation, expected", [
    ("last", -0.0),
    ("max", -252 * math.exp(-3 * 0.05)),
    ("sum", -(252 * math.exp(-0.15) + 252 * math.exp(-0.3))),
])
def test_obstacle_cost_aggregations(aggregation, expected):
    # edge clearance at points 1..3: 0.05, 0.1, 0.2 m -> centre distance 0.45, 0.5, 0.6
    ctx = make_ctx(1, 3, edge_clearance=[[0.0, 0.05, 0.1, 0.2]], aggregation=aggregation,
                   **COSTMAP)
    assert obstacle_cost(np.zeros((1, 4, 5)), ctx) == pytest.approx([expected])


# ------------------------------------------------------- path and goal distances
PATH = [(0.0, 0.0), (10.0, 0.0)]  # the local path along the x axis


def test_path_and_goal_distance_in_cells_or_metres():
    rolls = poses([(0, 0, 0), (1.0, 0.3, 0.0)], [(0, 0, 0), (2.0, -0.5, 0.0)])
    ctx = make_ctx(2, 1, goal=(4.0, 0.0), polyline=PATH, cell_size=0.05)
    assert path_distance(rolls, ctx) == pytest.approx([-0.3 / 0.05, -0.5 / 0.05])  # 6, 10 cells
    ctx = make_ctx(2, 1, goal=(4.0, 0.0), polyline=PATH, cell_size=1.0)
    assert goal_distance(rolls, ctx) == pytest.approx([-math.hypot(3.0, 0.3),
                                                       -math.hypot(2.0, 0.5)])


def test_align_terms_score_a_point_ahead_of_the_end_pose():
    # ends at (1, 0.3): facing +x the point 0.1 ahead stays 0.3 off the path; facing the path
    # (-90°) it is 0.2 off
    rolls = poses([(0, 0, 0), (1.0, 0.3, 0.0)], [(0, 0, 0), (1.0, 0.3, -math.pi / 2)])
    ctx = make_ctx(2, 1, goal=(4.0, 0.0), polyline=PATH, cell_size=1.0,
                   forward_point_distance=0.1)
    assert path_align(rolls, ctx) == pytest.approx([-0.3, -0.2])
    assert goal_align(rolls, ctx) == pytest.approx([-math.hypot(2.9, 0.3),
                                                    -math.hypot(3.0, 0.2)])
    # within forward_point_distance of the goal both switch off
    near = make_ctx(2, 1, goal=(0.05, 0.0), polyline=PATH, cell_size=1.0,
                    forward_point_distance=0.1)
    assert path_align(rolls, near).tolist() == [0.0, 0.0]
    assert goal_align(rolls, near).tolist() == [0.0, 0.0]


# ----------------------------------------------------------------- E-DWA
def test_energy_per_metre_divides_by_the_distance_driven():
    rolls = np.zeros((2, 4, 5))
    rolls[0, :, 3] = 0.5  # cruising at 0.5 m/s: 0.15 m in 3 periods, no acceleration
    options = {"mass": 20.0, "rolling_coeff": 0.03, "turn_coeff": 5.0}
    # rolling 20 * 9.81 * 0.03 * 0.5 = 2.943 W for 0.3 s = 0.8829 J over 0.15 m
    per_metre = energy(rolls, make_ctx(2, 3, per="metre", **options))
    assert per_metre[0] == pytest.approx(-0.8829 / 0.15)
    assert per_metre[1] == 0.0  # standing still, no turning: no energy at all
    rolls[1, 1:, 4] = 1.0  # turning on the spot: 5 W for 0.3 s over the 1 mm floor
    per_metre = energy(rolls, make_ctx(2, 3, per="metre", **options))
    assert per_metre[1] == pytest.approx(-1.5 / 1e-3)
    assert energy(rolls, make_ctx(2, 3, per="horizon", **options)) == pytest.approx(
        [-0.8829, -1.5])


# --------------------------------------------------------- collision horizon
def test_full_collision_horizon_rejects_a_late_contact_fox_admits():
    st = np.array([0.0, 0.0, 0.0, 0.5, 0.0])
    controls = np.array([[0.5, 0.0]])
    rolls = rollout(st, controls, dt=0.1, steps=20)
    edge = np.full((1, 21), 1.0)
    edge[0, 15:] = -0.1  # 0.7 m ahead, far beyond the 0.36 m the robot needs to stop
    fox = margins_of(controls, rolls, edge, st, Params())
    deployed = margins_of(controls, rolls, edge, st, Params(collision_horizon="full"))
    assert fox["collision"].tolist() == [True]
    assert deployed["collision"].tolist() == [False]
