"""The five presets, Planner.step on hand scenes, the fuzzy rule and property tests."""

import copy
import math
import pickle
from types import MappingProxyType

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mcdwa.dwa.constraints import CONSTRAINTS
from mcdwa.dwa.evaluate import CycleContext
from mcdwa.dwa.params import ParameterError, Params
from mcdwa.dwa.planners import (
    PLANNER_NAMES,
    as_path,
    as_point,
    as_state,
    make_planner,
)
from mcdwa.dwa.presets import BENCH_PLANNERS, PAPER_PLANNERS, PRESETS, fuzzy_weight_rule
from mcdwa.maps.grid import GridMap

FOX = {"heading": 2.0, "clearance": 0.2, "velocity": 0.2}
FOX_FAMILY = ("dwa", "dwa-fox", "e-dwa", "fuzzy-dwa", "pred-dwa")
MC = {"dual_heading": 1.0, "goal_attraction": 1.0, "path_adherence": 1.0,
      "curvature_variation": 1.0, "jerk_linear": 1.0, "jerk_angular": 1.0}
# mc-dwa: w_S = 1 shared by C_var, J_v, J_ω
MC_PATH = {**MC, "curvature_variation": 1 / 3, "jerk_linear": 1 / 3, "jerk_angular": 1 / 3}
CENTRE = [5.0, 5.0, 0.0, 0.0, 0.0]  # at rest in the middle of the 10 m open map


# ------------------------------------------------------------------ presets
def test_planner_names():
    assert PLANNER_NAMES == ("dwa", "e-dwa", "fuzzy-dwa", "pred-dwa", "mc-dwa", "mc-dwa-literal",
                             "dwb", "ros-dwa", "dwa-fox")
    assert tuple(PRESETS)[:9] == PLANNER_NAMES  # the shipped presets come first
    assert PAPER_PLANNERS == PLANNER_NAMES[:5]
    assert BENCH_PLANNERS == PLANNER_NAMES[:8]  # what `mcdwa bench` runs by default


@pytest.mark.parametrize("name, weights, lateral, predict, has_rule", [
    ("dwa", FOX, False, False, False),
    ("dwa-fox", FOX, False, False, False),
    ("e-dwa", {**FOX, "energy": 0.1}, False, False, False),
    ("fuzzy-dwa", FOX, False, False, True),
    ("pred-dwa", FOX, False, True, False),
    ("mc-dwa", MC_PATH, True, False, False),
    ("mc-dwa-literal", MC, True, False, False),
])
def test_make_planner_presets(name, weights, lateral, predict, has_rule):
    planner = make_planner(name)
    assert planner.name == name
    assert dict(planner.weights) == weights
    assert planner.params.use_lateral_limit is lateral  # only MC-DWA applies V_lat (Eq. 16)
    assert planner.params.predict_obstacles is predict
    assert (planner.weight_rule is not None) is has_rule
    assert planner.description == PRESETS[name].description
    # every other field keeps the Table I default
    assert planner.params.v_max == 2.0 and planner.params.dt == 0.1
    # the Table II baselines follow the global plan (a carrot on it); dwa-fox the final goal
    expected_goal = {"dwa-fox": "final", "mc-dwa-literal": "final", "mc-dwa": "path_progress"}
    aims = {use.options["goal_source"] for use in planner.terms if "goal_source" in use.options}
    assert aims == {expected_goal.get(name, "path_lookahead")}
    if name in FOX_FAMILY:
        assert planner.options("clearance") == {"cap": 2.0, "measure": "free_arc"}  # Fox's dist


@pytest.mark.parametrize("name, weights, options, sampling", [
    ("dwb", {"oscillation": 1.0, "obstacle_cost": 0.02, "goal_align": 24.0, "path_align": 32.0,
             "path_distance": 32.0, "goal_distance": 24.0},
     {"obstacle_cost": {"inflation_radius": 0.55, "cost_scaling_factor": 3.0,
                        "aggregation": "last"},
      "path_align": {"cell_size": 0.05, "forward_point_distance": 0.1,
                     "goal_source": "path_lookahead"},
      "oscillation": {"oscillation_reset_dist": 0.05, "oscillation_reset_angle": 0.2,
                      "oscillation_reset_time": -1.0, "x_only_threshold": 0.05}},
     (20, 20, 1.7)),
    ("ros-dwa", {"path_distance": 0.75, "goal_distance": 1.0, "obstacle_cost": 0.1},
     {"obstacle_cost": {"inflation_radius": 0.55, "cost_scaling_factor": 10.0,
                        "aggregation": "max"},
      "path_distance": {"cell_size": 1.0},
      "goal_distance": {"cell_size": 1.0, "goal_source": "path_lookahead"}},
     (6, 20, 2.0)),
])
def test_deployed_controller_presets(name, weights, options, sampling):
    """Nav2 DWB and ROS base_local_planner as ../shared/reference/practical-anchors.md gives
    them: their scales, raw costs (no normalisation), any contact on the horizon illegal."""
    planner = make_planner(name)
    assert dict(planner.weights) == weights
    for term, values in options.items():
        assert dict(planner.options(term)) == values
    p = planner.params
    assert (p.v_samples, p.yaw_rate_samples, p.horizon) == sampling
    assert p.normalization == "none" and p.collision_horizon == "full"
    assert p.rollout_model == "constant"
    assert {use.options["goal_source"] for use in planner.terms
            if "goal_source" in use.options} == {"path_lookahead"}


def test_make_planner_unknown_name():
    with pytest.raises(ParameterError, match="unknown planner 'rrt'"):
        make_planner("rrt")


def test_make_planner_overrides_by_field_and_term_key():
    planner = make_planner("mc-dwa-literal", v_max=1.0, path_adherence=2.0, energy=0.5)
    assert planner.params.v_max == 1.0
    assert planner.params.use_lateral_limit is True  # the preset's override survives
    assert dict(planner.weights) == {**MC, "path_adherence": 2.0, "energy": 0.5}


def test_make_planner_out_of_range_override():
    with pytest.raises(ParameterError, match=r"v_max .*\[0.0, 5.0\]"):
        make_planner("dwa", v_max=9.0)
    with pytest.raises(ParameterError, match="unknown parameter 'turbo'"):
        make_planner("dwa", turbo=1)


def test_with_params_keeps_name_and_rule():
    planner = make_planner("fuzzy-dwa").with_params(v_samples=5, heading=1.0)
    assert planner.name == "fuzzy-dwa"
    assert planner.weight_rule == "fuzzy"
    assert planner.params.v_samples == 5
    assert planner.weights["heading"] == 1.0


# -------------------------------------------------------------- input checks
def test_as_state_point_path():
    assert as_state([1, 2, 0.5]).tolist() == [1.0, 2.0, 0.5, 0.0, 0.0]  # v = ω = 0
    with pytest.raises(ValueError, match="state"):
        as_state([1, 2, 3, 4])
    with pytest.raises(ValueError, match="state"):
        as_state([1, 2, 3, np.nan, 0])
    assert as_point((3, 4, 9), "goal").tolist() == [3.0, 4.0]  # a pose's yaw is dropped
    with pytest.raises(ValueError, match="goal"):
        as_point([1.0], "goal")
    assert as_path(None) is None and as_path([]) is None
    with pytest.raises(ValueError, match="path"):
        as_path([[1.0, 2.0, 3.0]])


# --------------------------------------------------------------------- step
@pytest.mark.parametrize("name", PLANNER_NAMES)
def test_step_open_map(open_grid, name):
    planner = make_planner(name)
    decision = planner.step(CENTRE, open_grid, None, (8.0, 5.0))
    assert decision.planner == name
    assert decision.status == "ok"
    p = planner.params
    count = p.v_samples * p.yaw_rate_samples  # K = 20 x 40 = 800 but for dwb, ros-dwa
    assert decision.controls.shape == (count, 2)
    assert decision.rollouts.shape == (count, p.steps + 1, 5)  # N = 2.0 / 0.1 = 20 (dwb: 17)
    assert set(decision.raw) == set(PRESETS[name].weights)
    for key in decision.raw:
        assert decision.raw[key].shape == decision.normalised[key].shape == (count,)
    # from rest the window is v in [0, 0.04], ω in [-0.078, 0.078]
    v, w = decision.command
    assert 0.0 <= v <= 0.04 + 1e-12
    assert -0.078 - 1e-12 <= w <= 0.078 + 1e-12
    if PRESETS[name].params.get("rollout_model") == "ramp":
        # targets reachable within T = 2 s: v in [0, 0.8], ω in [-1.56, 1.56]; only the
        # targets whose ramp ends above |v·ω| = a_lat = 1 m/s² are rejected
        assert decision.controls[:, 0].max() == pytest.approx(0.8)
        assert decision.controls[:, 1].max() == pytest.approx(1.56)
        bad = np.abs(decision.controls[:, 0] * decision.controls[:, 1]) > 1.0 + 1e-9
        assert bad.any() and set(decision.rejected_by[bad]) == {"lateral"}
        assert decision.admissible[~bad].all()
    else:
        assert decision.admissible.all()  # nothing within 4.6 m: every candidate is admissible
    assert decision.runner_up >= 0 and decision.runner_up != decision.best


def test_dwa_from_rest_goes_full_speed_nearly_straight(open_grid):
    decision = make_planner("dwa").step(CENTRE, open_grid, None, (8.0, 5.0))
    # clearance is capped (2.0) for everyone -> constant -> 0; velocity favours v = 0.04;
    # the yaw-rate samples are -0.078 + 0.004 k, the smallest |ω| is 0.002 (k = 19, 20)
    assert decision.command[0] == pytest.approx(0.04)
    assert abs(decision.command[1]) == pytest.approx(0.002)
    assert decision.normalised["clearance"].tolist() == [0.0] * 800


def test_step_is_deterministic(open_grid):
    planner = make_planner("mc-dwa")
    path = np.array([[5.0, 5.0], [6.0, 5.0], [7.0, 6.0], [8.0, 6.0]])
    args = ([5.0, 5.0, 0.2, 0.5, 0.1], open_grid, path, (8.0, 6.0))
    kwargs = dict(obstacles=[[7.0, 4.0, 0.0, 0.5, 0.3]], history=[[0.48, 0.05]])
    first, second = planner.step(*args, **kwargs), planner.step(*args, **kwargs)
    assert np.array_equal(first.total, second.total)
    assert np.array_equal(first.rollouts, second.rollouts)
    assert np.array_equal(first.rejected_by, second.rejected_by)
    assert (first.best, first.runner_up) == (second.best, second.runner_up)
    assert np.array_equal(first.command, second.command)


@pytest.mark.parametrize("name, robot", [("mc-dwa", None), ("dwb", None),
                                         ("move-base-dwa", "jackal-barn"), ("mppi", None)])
def test_a_planner_pickles_and_deep_copies_and_decides_alike(open_grid, name, robot):
    # Presets, robot profiles and planners keep their options as read-only mappings, which
    # pickle refused ("cannot pickle 'mappingproxy' object"): a worker process or a
    # deepcopy of a planner failed.
    planner = make_planner(name, robot=robot)
    path = np.array([[5.0, 5.0], [6.0, 5.0], [7.0, 6.0], [8.0, 6.0]])
    args = ([5.0, 5.0, 0.2, 0.3, 0.1], open_grid, path, (8.0, 6.0))
    expected = planner.step(*args)
    for copied in (pickle.loads(pickle.dumps(planner)), copy.deepcopy(planner)):
        assert copied == planner and copied is not planner
        assert all(isinstance(use.options, MappingProxyType) for use in copied.terms)
        with pytest.raises(TypeError):
            copied.terms[0].options["x"] = 1  # read-only again after the round trip
        decision = copied.step(*args)
        assert np.array_equal(decision.command, expected.command)
        assert np.array_equal(decision.total, expected.total)


def test_v0_above_lowered_v_max_is_no_admissible(open_grid):
    planner = make_planner("dwa", v_max=1.0)
    decision = planner.step([5.0, 5.0, 0.0, 1.5, 0.0], open_grid, None, (9.0, 5.0))
    assert decision.status == "no_admissible"
    assert decision.window.feasible is False
    assert decision.best == -1 and decision.runner_up == -1
    assert set(decision.rejected_by.tolist()) == {"kinematic"}
    # nothing usable: brake at a_max: 1.5 - 0.4 * 0.1 = 1.46, ω stays 0
    assert decision.command == pytest.approx([1.46, 0.0])


def test_mc_dwa_lateral_limit_rejects_fast_turns(open_grid):
    # v0 = 1.5, ω0 = 1.0: window v in [1.46, 1.54], ω in [0.922, 1.078];
    # |v ω| >= 1.46 * 0.922 = 1.346 > a_lat = 1.0 for every sample
    state = [5.0, 5.0, 0.0, 1.5, 1.0]
    mc = make_planner("mc-dwa-literal", v_samples=3, yaw_rate_samples=3)
    decision = mc.step(state, open_grid, None, (9.0, 5.0))
    assert set(decision.rejected_by.tolist()) == {"lateral"}
    # the classic preset has no V_lat: the lateral mask is all True
    dwa = make_planner("dwa", v_samples=3, yaw_rate_samples=3)
    assert dwa.step(state, open_grid, None, (9.0, 5.0)).constraints["lateral"].all()


def test_pred_dwa_predicts_moving_obstacles(open_grid):
    # robot at (5, 5) driving +x at ~1 m/s, obstacle at (8, 5) driving -x at 1.5 m/s.
    # snapshot: the robot gets at most 20 * 0.104 = 2.08 m ahead, edge gap >= 3 - 2.08 - 0.7
    # = 0.22 > 0 -> no collision anywhere. predicted: at step 10 the gap is about
    # 3 - 10 * (0.104 + 0.15) = 0.46 < 0.7 (radii 0.4 + 0.3), within the ~1.3 m stopping reach
    state = [5.0, 5.0, 0.0, 1.0, 0.0]
    obstacles = [[8.0, 5.0, -1.5, 0.0, 0.3]]
    small = dict(v_samples=3, yaw_rate_samples=5)
    snap = make_planner("dwa", **small).step(state, open_grid, None, (9.0, 5.0),
                                              obstacles=obstacles)
    pred = make_planner("pred-dwa", **small).step(state, open_grid, None, (9.0, 5.0),
                                                   obstacles=obstacles)
    assert snap.constraints["collision"].all()
    assert not pred.constraints["collision"].any()


# --------------------------------------------------------------- fuzzy rule
def fuzzy_ctx(obstacle_edge, yaw, goal):
    return CycleContext(
        state=np.array([0.0, 0.0, yaw, 0.0, 0.0]), goal=np.asarray(goal, float),
        params=Params(), edge_clearance=np.full((1, 3), obstacle_edge),
        local_path=np.zeros((0, 2)), local_polyline=np.zeros((0, 2)), path_heading=None,
        velocity_history=np.zeros((0, 2)))


def test_fuzzy_far_aligned_goal_far():
    # near = 0 (3 m > 1.5), off = 0 (aligned), close = 0 (10 m > 4):
    # firing (0, 1, 0, 0) -> multipliers (1.0, 0.5, 2.0)
    out = fuzzy_weight_rule(fuzzy_ctx(3.0, 0.0, (10.0, 0.0)), dict(FOX))
    assert out == pytest.approx({"heading": 2.0, "clearance": 0.1, "velocity": 0.4})


def test_fuzzy_half_memberships():
    # obstacle 0.85 m: near = (0.85 - 1.5) / (0.2 - 1.5) = 0.5
    # heading error π/3: off = (π/3 - π/6) / (π/2 - π/6) = 0.5
    # goal 2.5 m: close = (2.5 - 4) / (1 - 4) = 0.5
    # firing (0.5, min(0.5, 0.5), min(0.5, 0.5), 0.5) -> plain mean of the four rules:
    # heading (0.5 + 1 + 2 + 2) / 4 = 1.375, clearance (3 + .5 + .5 + 1) / 4 = 1.25,
    # velocity (.5 + 2 + .5 + .5) / 4 = 0.875
    goal = (2.5 * math.cos(-math.pi / 3), 2.5 * math.sin(-math.pi / 3))  # 60° right of yaw 0
    out = fuzzy_weight_rule(fuzzy_ctx(0.85, 0.0, goal), {**FOX, "energy": 0.3})
    assert out == pytest.approx({"heading": 2.75, "clearance": 0.25, "velocity": 0.175,
                                 "energy": 0.3})  # terms outside the rule are untouched


def test_fuzzy_obstacle_near_goal_close():
    # obstacle 0.1 m (near = 1), heading off by π (off = 1), goal 0.5 m (close = 1):
    # firing (1, 0, 0, 1) -> mean of "obstacle near" and "goal close":
    # heading (0.5 + 2) / 2 = 1.25, clearance (3 + 1) / 2 = 2, velocity (0.5 + 0.5) / 2 = 0.5
    out = fuzzy_weight_rule(fuzzy_ctx(0.1, math.pi, (0.5, 0.0)), dict(FOX))
    assert out == pytest.approx({"heading": 2.5, "clearance": 0.4, "velocity": 0.1})


def test_fuzzy_planner_uses_rule_weights(open_grid):
    # edge clearance now 5 - 0.4 = 4.6 (far), aligned with the goal 4 m ahead (close = 0)
    decision = make_planner("fuzzy-dwa").step(CENTRE, open_grid, None, (9.0, 5.0))
    assert decision.weights == pytest.approx({"heading": 2.0, "clearance": 0.1, "velocity": 0.4})
    for key, weight in decision.weights.items():
        assert np.allclose(decision.weighted[key], weight * decision.normalised[key])


# ---------------------------------------------------------- property tests
SMALL = dict(v_samples=4, yaw_rate_samples=5, horizon=1.0)  # K = 20, N = 10


def random_grid(seed: int) -> GridMap:
    rng = np.random.default_rng(seed)
    return GridMap.from_array(rng.random((40, 40)) < 0.04, 0.25)  # 10 m x 10 m


scene = dict(
    seed=st.integers(0, 2**16),
    x=st.floats(1.0, 9.0), y=st.floats(1.0, 9.0), yaw=st.floats(-math.pi, math.pi),
    v_frac=st.floats(0.0, 1.0), w0=st.floats(-1.5, 1.5),
    v_max=st.floats(0.3, 2.0), accel=st.floats(0.1, 2.0), a_lat=st.floats(0.1, 2.0),
    obstacles=st.lists(st.tuples(st.floats(0.0, 10.0), st.floats(0.0, 10.0),
                                 st.floats(-1.0, 1.0), st.floats(-1.0, 1.0),
                                 st.floats(0.1, 0.5)), max_size=3),
)


@settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(name=st.sampled_from(PLANNER_NAMES), **scene)
def test_property_command_in_window(name, seed, x, y, yaw, v_frac, w0, v_max, accel, a_lat,
                                    obstacles):
    planner = make_planner(name, v_max=v_max, accel_max=accel, lateral_accel_max=a_lat,
                           **SMALL)
    v0 = v_frac * v_max
    decision = planner.step([x, y, yaw, v0, w0], random_grid(seed), None, (5.0, 5.0),
                            obstacles=obstacles or None)
    if decision.status != "ok":
        assert decision.best == -1
        return
    v, w = decision.command
    tol = 1e-9
    # V_kin ∩ V_dyn (Eq. 1-2)
    assert max(0.0, v0 - accel * 0.1) - tol <= v <= min(v_max, v0 + accel * 0.1) + tol
    assert max(-1.57, w0 - 0.078) - tol <= w <= min(1.57, w0 + 0.078) + tol
    if name.startswith("mc-dwa"):
        assert abs(v * w) <= a_lat + tol  # V_lat (Eq. 15)
    assert decision.admissible[decision.best]
    assert decision.total[decision.best] == decision.total[decision.admissible].max()


@settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(name=st.sampled_from(PLANNER_NAMES), **scene)
def test_property_decision_shapes(name, seed, x, y, yaw, v_frac, w0, v_max, accel, a_lat,
                                  obstacles):
    planner = make_planner(name, v_max=v_max, accel_max=accel, lateral_accel_max=a_lat,
                           **SMALL)
    path = np.array([[x, y], [5.0, y], [5.0, 5.0]])
    decision = planner.step([x, y, yaw, v_frac * v_max, w0], random_grid(seed), path,
                            (5.0, 5.0), obstacles=obstacles or None, history=[[0.1, 0.0]])
    k, n = 20, 10
    assert decision.controls.shape == (k, 2)
    assert decision.rollouts.shape == (k, n + 1, 5)
    assert decision.total.shape == decision.admissible.shape == decision.rejected_by.shape == (k,)
    assert set(decision.raw) == set(decision.normalised) == set(decision.weighted)
    assert set(decision.raw) == set(planner.weights)
    for key in decision.raw:
        assert decision.raw[key].shape == decision.weighted[key].shape == (k,)
    # the registered constraints, then those of terms that impose one (dwb's oscillation)
    own = [use.term for use in planner.terms if use.term == "oscillation"]
    assert list(decision.constraints) == [*CONSTRAINTS, *own]
    every = np.logical_and.reduce([decision.constraints[c] for c in decision.constraints])
    assert np.array_equal(decision.admissible, every)
    assert np.array_equal(decision.admissible, decision.rejected_by == "")
    assert np.allclose(decision.total, np.sum([decision.weighted[key] for key in decision.raw],
                                              axis=0))
    assert decision.command.shape == (2,) and np.all(np.isfinite(decision.command))
    assert (decision.best >= 0) == (decision.status == "ok") == decision.admissible.any()


@settings(max_examples=50, deadline=None)
@given(x=st.floats(3.0, 7.0), y=st.floats(3.0, 7.0), yaw=st.floats(-math.pi, math.pi),
       v_frac=st.floats(0.0, 1.0), w0=st.floats(-1.5, 1.5), a_lat=st.floats(0.1, 1.0),
       goal_angle=st.floats(-math.pi, math.pi))
def test_property_mc_dwa_lateral_limit_in_open_space(open_grid, x, y, yaw, v_frac, w0, a_lat,
                                                     goal_angle):
    # V_lat is exactly |v ω| <= a_lat on every sampled candidate (all along a ramped
    # rollout), and the chosen command obeys it and Eq. 2
    v0 = v_frac * 2.0
    goal = (5.0 + 2.0 * math.cos(goal_angle), 5.0 + 2.0 * math.sin(goal_angle))
    for name in ("mc-dwa-literal", "mc-dwa"):
        planner = make_planner(name, lateral_accel_max=a_lat, **SMALL)
        decision = planner.step([x, y, yaw, v0, w0], open_grid, None, goal)
        speeds = decision.rollouts[:, 1:, 3] * decision.rollouts[:, 1:, 4]
        lateral_ok = np.abs(speeds).max(axis=1) <= a_lat + 1e-9
        if name == "mc-dwa-literal":  # constant rollouts: the sampled pair itself
            pair = np.abs(decision.controls[:, 0] * decision.controls[:, 1])
            assert np.array_equal(lateral_ok, pair <= a_lat + 1e-9)
        assert np.array_equal(decision.constraints["lateral"], lateral_ok)
        if decision.status == "ok":
            v, w = decision.command
            assert abs(v * w) <= a_lat + 1e-9
            assert abs(v - v0) <= 0.04 + 1e-9 and abs(w - w0) <= 0.078 + 1e-9


def test_positive_v_min_from_rest_accelerates_toward_v_kin(open_grid):
    # V_kin starts at 0.2 m/s; from rest the best reachable speed is 0 + 0.4 * 0.1 = 0.04
    planner = make_planner("dwa", v_min=0.2)
    decision = planner.step(CENTRE, open_grid, None, (9.0, 5.0))
    assert decision.command[0] == pytest.approx(0.04)
