"""MPPI (mcdwa.mppi): each Nav2 critic by hand on a 3-sample, 4-step batch, the optimizer's
pieces by hand, reproducibility, the planner interface and bad input.

Hand values follow the formulas of nav2_mppi_controller (src/critics/*.cpp,
tools/utils.hpp, src/optimizer.cpp); every expected number is written out below.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from mcdwa import GridMap, ParameterError, backend, make_planner, simulate
from mcdwa.dwa.evaluate import Cycle
from mcdwa.dwa.params import Params
from mcdwa.dwa.registry import get_term
from mcdwa.motion import UNICYCLE
from mcdwa.mppi.critics import LocalPlan, centre_clearance, inflation_cost
from mcdwa.mppi.optimizer import (
    apply_constraints,
    control_cost,
    savitzky_golay,
    shift,
    softmax_weights,
)
from mcdwa.mppi.planner import MPPIDecision, MPPIPlanner, score_critics

HALF_PI, QUARTER_PI = math.pi / 2, math.pi / 4
PARAMS = Params().replace(dt=0.05, horizon=2.8, v_min=-0.35, v_max=0.5, robot_radius=0.22,
                          yaw_rate_min=-1.9, yaw_rate_max=1.9)


def batch() -> np.ndarray:
    """3 samples x (4 steps + the start): [x, y, yaw, v, yaw_rate]; written by hand."""
    r = np.zeros((3, 5, 5))
    r[0, :, 0] = [0, 1, 2, 3, 4]
    r[0, 1:, 3] = [0.6, 0.5, 0.4, 0.7]
    r[0, 1:, 4] = [0.1, 0.2, 0.3, 0.4]
    r[1, :, 1] = [0, 1, 2, 3, 4]
    r[1, 1:, 2] = HALF_PI
    r[1, 1:, 3] = [-0.4, -0.35, 0.0, 0.0]
    r[1, 1:, 4] = [-1.0, 0.0, 1.0, 0.0]
    r[2, :, 0] = [0, 1, 1, 2, 2]
    r[2, :, 1] = [0, 0, 1, 1, 2]
    r[2, 1:, 2] = [0, QUARTER_PI, 0, QUARTER_PI]
    r[2, 1:, 3] = 0.2
    r[2, 1:, 4] = [0.5, -0.5, 0.5, -0.5]
    return r


OPEN = GridMap.from_array(np.zeros((400, 400), bool), 0.05, origin=(-10.0, -10.0, 0.0))
LINE = np.column_stack([np.arange(13) * 0.5, np.zeros(13)])  # (0,0)..(6,0), 0.5 m apart


def cycle(*, state=(0.0, 0.0, 0.0, 0.0, 0.0), goal=(6.0, 0.0), plan=LINE, clearance=None,
          valid=None, rollouts=None) -> tuple[np.ndarray, Cycle]:
    rollouts = batch() if rollouts is None else rollouts
    c = Cycle(state=np.array(state, float), goal=np.array(goal, float), params=PARAMS,
              rollouts=rollouts, grid=OPEN, path=plan)
    c.shared("mppi_plan", lambda: LocalPlan(np.asarray(plan, float)))
    if clearance is not None:
        c.shared("mppi_clearance", lambda: np.asarray(clearance, float))
    if valid is not None:
        c.shared("mppi_path_valid", lambda: np.asarray(valid, bool))
    return rollouts, c


def term(key: str, rollouts, c, **options) -> np.ndarray:
    critic = get_term(key).create(options)
    critic.prepare(c)
    return critic.term(rollouts, c)


# ------------------------------------------------------------------ critics, by hand
def test_constraint_critic():
    # Σ_t (max(v - 0.5, 0) + max(-0.35 - v, 0)) * 0.05
    expected = [(0.1 + 0 + 0 + 0.2) * 0.05, (0.05 + 0 + 0 + 0) * 0.05, 0.0]
    np.testing.assert_allclose(term("mppi_constraint", *cycle()), expected, atol=1e-12)


def test_prefer_forward_critic():
    np.testing.assert_allclose(term("mppi_prefer_forward", *cycle()),
                               [0.0, (0.4 + 0.35) * 0.05, 0.0], atol=1e-12)
    # a local plan shorter than threshold_to_consider (0.5 m): off
    short = [[5.8, 0.0], [6.0, 0.0]]
    np.testing.assert_array_equal(term("mppi_prefer_forward", *cycle(plan=short)), 0.0)


def test_twirling_critic():
    np.testing.assert_allclose(term("mppi_twirling", *cycle()),
                               [(0.1 + 0.2 + 0.3 + 0.4) / 4, (1 + 0 + 1 + 0) / 4, 2.0 / 4])
    # within the goal checker's 0.25 m of the goal: off
    near = cycle(state=(5.9, 0.0, 0.0, 0.0, 0.0))
    np.testing.assert_array_equal(term("mppi_twirling", *near), 0.0)


def test_goal_critic():
    plan = [[3.0, 0.0], [4.0, 0.0]]  # 1 m left <= 1.4 m: on; goal = the plan's end (4, 0)
    expected = [np.mean([3, 2, 1, 0]),
                np.mean([math.sqrt(17), math.sqrt(20), 5.0, math.sqrt(32)]),
                np.mean([3.0, math.sqrt(10), math.sqrt(5), math.sqrt(8)])]
    np.testing.assert_allclose(term("mppi_goal", *cycle(plan=plan, goal=(4, 0))), expected)
    np.testing.assert_array_equal(term("mppi_goal", *cycle()), 0.0)  # 6 m left: off


def test_goal_angle_critic():
    # robot 0.2 m from the plan's end (< 0.5): mean |yaw - goal yaw|, goal yaw 0
    plan = [[3.0, 0.0], [4.0, 0.0]]
    values = term("mppi_goal_angle", *cycle(plan=plan, state=(3.8, 0, 0, 0, 0), goal=(4, 0)))
    np.testing.assert_allclose(values, [0.0, HALF_PI, (0 + QUARTER_PI + 0 + QUARTER_PI) / 4])
    np.testing.assert_array_equal(term("mppi_goal_angle", *cycle(plan=plan, goal=(4, 0))), 0.0)


def test_path_follow_critic():
    # furthest reached plan point: the max over samples of the index nearest each last
    # point: (4,0) -> 8, (0,4) -> 0, (2,2) -> 4; 8 + offset 2 = 10 -> target (5, 0)
    values = term("mppi_path_follow", *cycle(), offset_from_furthest=2)
    np.testing.assert_allclose(values, [1.0, math.sqrt(25 + 16), math.sqrt(9 + 4)])
    # the target skips a blocked plan point: 10 invalid -> 11, (5.5, 0)
    valid = np.ones(12, bool)
    valid[10] = False
    values = term("mppi_path_follow", *cycle(valid=valid), offset_from_furthest=2)
    np.testing.assert_allclose(values, [1.5, math.sqrt(5.5 ** 2 + 16), math.sqrt(3.5 ** 2 + 4)])
    near = cycle(state=(5.0, 0, 0, 0, 0))  # within 1.4 m of the goal: off
    np.testing.assert_array_equal(term("mppi_path_follow", *near), 0.0)


def test_path_angle_critic_modes():
    # target: furthest 8 + offset 4 = 12 -> (6, 0); the robot (yaw π/2) points π/2 away
    # from it (> 0.785): on. Mode 0: |bearing from the last point to (6,0) - last yaw|
    state = (0.0, 0.0, HALF_PI, 0.0, 0.0)
    b1, b2 = math.atan2(-4, 6), math.atan2(-2, 4)
    mode0 = [0.0, abs(b1 - HALF_PI), abs(b2 - QUARTER_PI)]
    np.testing.assert_allclose(term("mppi_path_angle", *cycle(state=state)), mode0)
    # mode 1: a bearing more than π/2 from the yaw is turned by π
    mode1 = [0.0, abs(b1 + math.pi - HALF_PI), abs(b2 - QUARTER_PI)]
    np.testing.assert_allclose(term("mppi_path_angle", *cycle(state=state), mode=1), mode1)
    # mode 2: turned toward the path's own direction (0 here): bearings stay
    np.testing.assert_allclose(term("mppi_path_angle", *cycle(state=state), mode=2), mode0)
    # the robot already points at the target: off
    np.testing.assert_array_equal(term("mppi_path_angle", *cycle()), 0.0)


def test_path_align_critic():
    # step 1: the strided points are trajectory points 1..4; each point p >= 1 (of the
    # strided set) is compared with the plan point at the same integrated distance
    # (travelled 1, 2, 3 m -> plan points (1,0), (2,0), (3,0))
    values = term("mppi_path_align", *cycle(), trajectory_point_step=1, offset_from_furthest=2)
    expected = [np.mean([1.0, 1.0, 1.0]),
                np.mean([math.sqrt(1 + 4), math.sqrt(4 + 9), math.sqrt(9 + 16)]),
                np.mean([1.0, 1.0, math.sqrt(1 + 4)])]
    np.testing.assert_allclose(values, expected)
    # an invalid plan point is skipped: (2,0) (index 4) blocked
    valid = np.ones(12, bool)
    valid[4] = False
    values = term("mppi_path_align", *cycle(valid=valid), trajectory_point_step=1,
                  offset_from_furthest=2)
    np.testing.assert_allclose(values, [1.0, np.mean([math.sqrt(5), 5.0]),
                                        np.mean([1.0, math.sqrt(5)])])
    # the trajectories reach plan point 8 < offset_from_furthest 20 (the default): off
    np.testing.assert_array_equal(term("mppi_path_align", *cycle(), trajectory_point_step=1),
                                  0.0)
    # occupancy: the check reaches index 8 (first beyond 2 m and >= furthest 8); 3 of 8
    # blocked > 7 % and > 2: off
    valid = np.ones(12, bool)
    valid[:3] = False
    values = term("mppi_path_align", *cycle(valid=valid), trajectory_point_step=1,
                  offset_from_furthest=2)
    np.testing.assert_array_equal(values, 0.0)


CLEARANCE = [[1.0, 0.5, 0.3, 0.8], [0.2, 0.5, 0.1, 0.5], [2.0, 0.0, 0.25, 0.0]]


def nav2_cost(distance: float) -> float:
    """InflationLayer::computeCost, r = 0.22, inflation 0.70, scaling 3.0."""
    if distance <= 0:
        return 254.0
    if distance <= 0.22:
        return 253.0
    if distance > 0.70:
        return 0.0
    return float(math.floor(252 * math.exp(-3.0 * (distance - 0.22))))


def test_inflation_cost():
    assert [nav2_cost(d) for d in (0.5, 0.3, 0.25)] == [108.0, 198.0, 230.0]
    np.testing.assert_array_equal(
        inflation_cost(np.array([0.0, 0.1, 0.22, 0.25, 0.3, 0.5, 0.7, 0.71]), 0.22, 0.7, 3.0),
        [254, 253, 253, 230, 198, 108, math.floor(252 * math.exp(-3 * 0.48)), 0])


def test_cost_critic():
    rollouts, c = cycle(clearance=CLEARANCE)
    critic = get_term("mppi_cost").create({})
    # trajectory_point_step 2: points 0 and 2 of the 4 (floor(3/2) + 1 = 2 points)
    expected = [(0 + 198) / (254 * 2), 1e6 / (254 * 2), (0 + 230) / (254 * 2)]
    np.testing.assert_allclose(critic.term(rollouts, c), expected)
    assert not critic.fail
    # near_collision_cost 200: the 230 point costs critical_cost 300 instead
    values = term("mppi_cost", rollouts, c, near_collision_cost=200)
    np.testing.assert_allclose(values, [198 / 508, 1e6 / 508, 300 / 508])
    # near the goal (within near_goal_distance 0.5): only collisions count
    rollouts, c = cycle(clearance=CLEARANCE, state=(5.7, 0, 0, 0, 0))
    np.testing.assert_allclose(term("mppi_cost", rollouts, c), [0.0, 1e6 / 508, 0.0])
    # every sample collides: Nav2's fail_flag
    rollouts, c = cycle(clearance=np.zeros((3, 4)))
    critic = get_term("mppi_cost").create({})
    critic.term(rollouts, c)
    assert critic.fail


def test_obstacles_critic():
    rollouts, c = cycle(clearance=CLEARANCE)
    gap_108 = (math.log(253) - math.log(108)) / 3.0  # the distance Nav2 reads from a cost
    gap_198 = (math.log(253) - math.log(198)) / 3.0
    critical0 = 0.10 - gap_198  # only the 198 point is within the 0.10 m margin
    repulsion0 = (0.70 - gap_108) + (0.70 - gap_198)
    # samples 1 and 2 collide (0.2 m <= radius; 0.0 m): collision_cost 1e5, no repulsion
    normalised = np.array([repulsion0, 0.0, 0.0]) / 4  # minus the minimum (0), / T
    expected = 20.0 * np.array([critical0, 1e5, 1e5]) + 1.5 * normalised
    np.testing.assert_allclose(term("mppi_obstacles", rollouts, c), expected)


def test_centre_clearance_reads_the_grid_and_the_obstacles():
    blocked = np.zeros((200, 200), bool)
    blocked[100:102, 140:142] = True  # the square x in [2.0, 2.1], y in [0.0, 0.1]
    grid = GridMap.from_array(blocked, 0.05, origin=(-5.0, -5.0, 0.0))
    c = Cycle(state=np.zeros(5), goal=np.zeros(2), params=PARAMS, grid=grid,
              obstacles=np.array([[0.0, 3.0, 0.0, 0.0, 0.5]]))
    points = np.array([[1.5, 0.05], [2.05, 1.0], [0.0, 1.0]])
    np.testing.assert_allclose(centre_clearance(c, points), [0.5, 0.9, 1.5])


def test_critic_cost_is_weight_times_term_to_the_power():
    rollouts, c = cycle()
    uses = make_planner("mppi", **{"mppi_twirling.cost_power": 2, "mppi_twirling": 10.0}).terms
    uses = tuple(u for u in uses if u.term in ("mppi_twirling", "mppi_constraint"))
    instances = {u.term: get_term(u.term).create(u.options) for u in uses}
    raw, weighted, fail = score_critics(uses, instances, rollouts, c)
    np.testing.assert_allclose(weighted["mppi_twirling"], (10.0 * np.array([0.25, 0.5, 0.5])) ** 2)
    np.testing.assert_allclose(weighted["mppi_constraint"], 4.0 * raw["mppi_constraint"])
    assert not fail


def test_a_critic_scores_a_dwa_cycle_too():
    """score = -term (higher is better), so a DWA planner may use a critic."""
    planner = make_planner("dwa", mppi_twirling=1.0)
    decision = planner.step([0, 0, 0, 0.5, 0.0], OPEN, LINE, [4.0, 0.0])
    rollouts = decision.rollouts
    np.testing.assert_allclose(decision.raw["mppi_twirling"],
                               -np.abs(rollouts[:, 1:, 4]).mean(axis=1))


# ------------------------------------------------------------------ optimizer, by hand
def test_softmax_weights():
    costs = np.array([1.0, 2.0, 4.0])
    expected = np.exp(-np.array([0.0, 1.0, 3.0]) / 0.5)
    np.testing.assert_allclose(softmax_weights(costs, 0.5), expected / expected.sum())


def test_control_cost():
    # γ/σ_v² Σ (cv - u)_v u_v + γ/σ_ω² Σ (cv - u)_ω u_ω, γ 0.015, σ 0.2 / 0.4
    candidates = np.array([[[0.3, 0.1], [0.5, -0.2]]])
    sequence = np.array([[0.2, 0.0], [0.4, 0.1]])
    settings = make_planner("mppi").settings
    expected = 0.015 / 0.04 * (0.1 * 0.2 + 0.1 * 0.4) + 0.015 / 0.16 * (0.1 * 0.0 - 0.3 * 0.1)
    np.testing.assert_allclose(control_cost(candidates, sequence, settings), [expected])


def test_savitzky_golay_keeps_a_ramp_but_its_right_end():
    sequence = np.arange(21.0)
    savitzky_golay(sequence, np.array([-4.0, -3.0, -2.0, -1.0]))
    np.testing.assert_allclose(sequence[:16], np.arange(16.0), atol=1e-12)
    # index 16's window reaches index 20 = T-1, which Nav2 pads with index 19
    assert sequence[16] == pytest.approx(16 + 21 / 231)
    assert sequence[20] == 20.0  # the last control is never filtered
    short = np.arange(20.0)  # T - 1 < 20: left alone
    np.testing.assert_array_equal(savitzky_golay(short.copy(), np.zeros(4)), short)


def test_constraints_and_shift():
    sequence = np.array([[0.7, 2.5], [0.5, 0.0], [0.5, 0.0]])
    apply_constraints(sequence, np.zeros(2), (-0.35, 0.5, -1.9, 1.9), 0.05,
                      (-3.0, 3.0, -3.5, 3.5))
    np.testing.assert_allclose(sequence, [[0.15, 0.175], [0.3, 0.0], [0.45, 0.0]])
    np.testing.assert_allclose(shift(sequence), [[0.3, 0.0], [0.45, 0.0], [0.45, 0.0]])


def test_propagate_by_hand(each_backend):
    """The one motion model (mcdwa.motion), with Nav2's predict clamp for MPPI."""
    controls = np.array([[[1.0, 1.0], [1.0, 0.0]]])
    r = UNICYCLE.propagate(np.zeros(5), controls, 0.5, 2)
    np.testing.assert_allclose(r[0, 1], [0.5, 0.0, 0.5, 1.0, 1.0])
    # later periods' cos / sin are float32 (mcdwa.motion): ~1e-8 m here
    np.testing.assert_allclose(r[0, 2], [0.5 + 0.5 * math.cos(0.5), 0.5 * math.sin(0.5),
                                         0.5, 1.0, 0.0], atol=1e-7)
    # acceleration 1 m/s², 2 rad/s²: one period changes v by 0.5, ω by 1
    r = UNICYCLE.propagate(np.zeros(5), controls, 0.5, 2, accel_limits=(-1.0, 1.0, -2.0, 2.0))
    np.testing.assert_allclose(r[0, 1:, 3:5], [[0.5, 1.0], [1.0, 0.0]])
    # from v = 1, ω = -1 toward [0, 1] and [0, 1] at (-1, 1, -2, 2): 1 -> 0.5 -> 0, -1 -> 0 -> 1
    r = UNICYCLE.propagate(np.array([0, 0, 0, 1.0, -1.0]), np.array([[[0.0, 1.0]] * 2]), 0.5,
                           2, accel_limits=(-1.0, 1.0, -2.0, 2.0))
    np.testing.assert_allclose(r[0, 1:, 3:5], [[0.5, 0.0], [0.0, 1.0]])


# ------------------------------------------------------------------ the planner
def small(name="mppi", **overrides):
    return make_planner(name, batch_size=200, **overrides)


def test_presets_are_nav2_bringup():
    planner = make_planner("mppi")
    s = planner.settings
    assert isinstance(planner, MPPIPlanner)
    assert (s.batch_size, s.time_steps, s.model_dt, s.temperature, s.gamma, s.vx_std,
            s.wz_std, s.iteration_count) == (2000, 56, 0.05, 0.3, 0.015, 0.2, 0.4, 1)
    assert list(planner.weights) == ["mppi_constraint", "mppi_cost", "mppi_goal",
                                     "mppi_goal_angle", "mppi_path_align", "mppi_path_follow",
                                     "mppi_path_angle", "mppi_prefer_forward"]
    assert planner.weights["mppi_path_align"] == 14.0
    assert planner.params.v_max == 0.5 and planner.params.robot_radius == 0.22
    table_i = make_planner("mppi-table-i")
    # temperature and sigma chosen on the train split (DECISIONS, RESULTS)
    assert table_i.settings == s.replace(
        prune_distance=6.0, temperature=0.24179177243329464, gamma=0.014454941407515439,
        vx_std=0.4131253343800803, wz_std=0.4163479843482004)
    assert table_i.terms == planner.terms
    assert (table_i.params.v_max, table_i.params.robot_radius, table_i.params.accel_max) == (
        Params().v_max, Params().robot_radius, Params().accel_max)


def test_interface_with_params_to_dict_to_preset():
    planner = small(temperature=0.5, mppi_goal=2.0, **{"mppi_cost.critical_cost": 100.0})
    assert planner.settings.temperature == 0.5 and planner.weights["mppi_goal"] == 2.0
    assert planner.options("mppi_cost")["critical_cost"] == 100.0
    assert planner.value("temperature") == 0.5
    json.dumps(planner.to_dict())
    rebuilt = make_planner(planner.to_preset().to_dict())
    assert rebuilt.to_dict() == planner.to_dict()
    with pytest.raises(ParameterError, match="not an MPPI critic"):
        planner.with_params(heading=1.0)


def test_decision_maps_the_cycle():
    planner = small()
    path = planner.plan_path(OPEN, [-4.0, 0.0], [4.0, 0.0])
    decision = planner.step([-4.0, 0.0, 0.0, 0.2, 0.0], OPEN, path, [4.0, 0.0])
    assert isinstance(decision, MPPIDecision) and decision.status == "ok"
    k, t = 200, 56
    assert decision.rollouts.shape == (k, t + 1, 5) and decision.sequences.shape == (k, t, 2)
    assert decision.softmax.sum() == pytest.approx(1.0)
    assert decision.best == int(np.argmax(decision.softmax))
    total = np.sum(list(decision.weighted.values()), axis=0) + decision.control_costs
    np.testing.assert_allclose(decision.total, total)
    assert decision.admissible.all() and (decision.rejected_by == "").all()
    assert decision.margins == {} and decision.constraints == {}
    np.testing.assert_array_equal(decision.command, decision.sequence[0])
    np.testing.assert_array_equal(decision.next_warm_start[:-1], decision.sequence[1:])
    json.dumps(decision.to_dict(include_candidates=True, include_rollouts=False))


def test_a_seeded_cycle_is_reproducible():
    planner = small()
    path = planner.plan_path(OPEN, [-4.0, 0.0], [4.0, 0.0])
    state = [-4.0, 0.0, 0.0, 0.2, 0.0]

    def run(controller, cycles=3):
        out = []
        for _ in range(cycles):
            decision = controller.plan(state, OPEN, path, [4.0, 0.0])
            again = controller.plan(state, OPEN, path, [4.0, 0.0])  # plan changes nothing
            np.testing.assert_array_equal(decision.softmax, again.softmax)
            controller.debrief(decision)
            out.append(decision)
        return out

    first, second = run(planner.controller()), run(planner.controller())
    for a, b in zip(first, second, strict=True):
        np.testing.assert_array_equal(a.command, b.command)
        np.testing.assert_array_equal(a.softmax, b.softmax)
        np.testing.assert_array_equal(a.rollouts, b.rollouts)
    assert not np.array_equal(first[0].softmax, first[1].softmax)  # new noise each cycle
    other = run(small(seed=7).controller(), cycles=1)[0]
    assert not np.array_equal(other.softmax, first[0].softmax)


def test_backends_agree():
    """Seeded cycles are identical, byte for byte, on numba and numpy (the one backend
    switch: every MPPI loop is a backend primitive; exp, log, cos, sin stay numpy)."""
    if "numba" not in backend.available():
        pytest.skip("numba is not installed")
    planner = small(**{"mppi_twirling": 1.0, "mppi_obstacles": 1.0})  # every critic
    blocked = np.zeros((400, 400), bool)
    blocked[205:215, 140:145] = True  # a block beside the path: Cost and Obstacles score it
    grid = GridMap.from_array(blocked, 0.05, origin=(-10.0, -10.0, 0.0))
    path = planner.plan_path(grid, [-4.0, 0.0], [4.0, 0.0])
    state = [-3.3, 0.0, 0.0, 0.2, 0.0]  # 0.25-0.5 m from the block

    def cycles(name):
        with backend.use(name):
            controller, out = planner.controller(), []
            for _ in range(3):
                decision = controller.plan(state, grid, path, [4.0, 0.0],
                                           obstacles=[[-2.0, 0.6, 0.0, 0.0, 0.3]])
                controller.debrief(decision)
                out.append(decision)
            return out

    for compiled, plain in zip(cycles("numba"), cycles("numpy"), strict=True):
        assert compiled.best == plain.best
        for name in ("command", "total", "softmax", "rollouts", "sequence", "control_costs"):
            assert getattr(compiled, name).tobytes() == getattr(plain, name).tobytes(), name
        for key in compiled.raw:
            assert compiled.raw[key].tobytes() == plain.raw[key].tobytes(), key
    assert any(np.any(compiled.raw["mppi_cost"] > 0) for compiled in cycles("numpy"))


def test_simulator_drives_it_to_the_goal():
    planner = small()
    episode = simulate(OPEN, [-3.0, 0.0, 0.0], [2.0, 0.0], planner, max_steps=400)
    assert episode.reason == "goal"


@pytest.mark.parametrize(("field", "value", "allowed"), [
    ("batch_size", 0, "[1, 100000]"), ("batch_size", 100001, "[1, 100000]"),
    ("time_steps", 1, "[2, 2000]"), ("temperature", 0.0, "(0.0, 1000000.0]"),
    ("temperature", -1.0, "(0.0, 1000000.0]"), ("vx_std", 0.0, "(0.0, 10.0]"),
    ("wz_std", 0.0, "(0.0, 20.0]"), ("temperature", float("nan"), "(0.0, 1000000.0]"),
    ("gamma", float("inf"), "[0.0, 1000000.0]"), ("batch_size", 2.5, "[1, 100000]"),
])
def test_bad_input_names_the_field_and_range(field, value, allowed):
    with pytest.raises(ParameterError) as error:
        make_planner("mppi", **{field: value})
    assert field in str(error.value) and allowed in str(error.value)


def test_bad_warm_start_and_state():
    planner = small()
    with pytest.raises(ValueError, match=r"warm_start must be 56 finite"):
        planner.step([0, 0, 0], OPEN, LINE, [4, 0], warm_start=np.zeros((10, 2)))
    with pytest.raises(ValueError, match="warm_start"):
        planner.step([0, 0, 0], OPEN, LINE, [4, 0], warm_start=np.full((56, 2), np.nan))
    with pytest.raises(ValueError, match="state"):
        planner.step([0, np.inf, 0], OPEN, LINE, [4, 0])
    with pytest.raises(ParameterError, match="model_dt"):
        make_planner("mppi", dt=0.1)


def test_bench_runs_mppi_beside_mc_dwa_with_the_same_simulated_time():
    from pathlib import Path

    from mcdwa.experiments.bench import make_tasks, run_map_task

    map_path = Path(__file__).resolve().parents[1] / "maps" / "train" / "dense_00.yaml"
    tasks = make_tasks([map_path], ["mppi-table-i", "mc-dwa"], [0], max_steps=4)
    rows = {row["planner"]: row for row in run_map_task(tasks[0]).rows}
    assert rows["mppi-table-i"]["reason"] == "max_steps" and rows["mc-dwa"]["reason"] == "max_steps"
    assert rows["mppi-table-i"]["TS"] == 8 and rows["mc-dwa"]["TS"] == 4  # 0.05 s vs 0.1 s
    assert rows["mppi-table-i"]["w_mppi_path_align"] == 14.0


# ------------------------------------------------------------------ robot profiles (issue 20)
JACKAL_HALF = (0.21 + 0.1, 0.165 + 0.1)  # BARN's footprint + footprint_padding 0.1, m


def test_a_robot_profile_replaces_the_presets_robot():
    planner = make_planner("mppi", robot="jackal-barn")
    p = planner.params
    # jackal-barn.yaml: BARN's TrajectoryPlannerROS limits, v_min 0, safety margin 0
    assert (p.v_min, p.v_max, p.yaw_rate_min, p.yaw_rate_max, p.accel_max,
            p.yaw_accel_max, p.safety_margin) == (0.0, 0.5, -1.57, 1.57, 10.0, 20.0, 0.0)
    assert p.robot_radius == pytest.approx(math.hypot(*JACKAL_HALF))
    # the controller's own: the period stays model_dt, the horizon and settings the preset's
    assert (p.dt, p.horizon) == (0.05, 2.8)
    assert planner.settings == make_planner("mppi").settings
    assert planner.robot.name == "jackal-barn"
    footprint = planner.footprint
    assert not footprint.is_disc
    np.testing.assert_allclose(np.abs(footprint.vertices), [JACKAL_HALF] * 4)
    assert footprint.inscribed == pytest.approx(JACKAL_HALF[1])
    # A* keeps the inscribed radius + margin, as for the DWA presets
    assert planner.path_clearance_radius() == pytest.approx(JACKAL_HALF[1])
    # overrides still win, and keep the profile
    tuned = planner.with_params(v_max=0.4, temperature=0.5)
    assert tuned.params.v_max == 0.4 and tuned.robot == planner.robot
    assert make_planner("mppi", robot="jackal-barn", v_max=0.4).params == tuned.params
    # to_preset names the profile and keeps only what differs from it
    preset = tuned.to_preset()
    assert preset.robot == "jackal-barn" and preset.params["v_max"] == 0.4
    assert "accel_max" not in preset.params
    rebuilt = make_planner(preset.to_dict())
    assert rebuilt.params == tuned.params and rebuilt.footprint.vertices is not None
    # a disc profile: the preset's period, the profile's limits and radius
    turtle = make_planner("mppi-table-i", robot="turtlebot3")
    assert (turtle.params.v_max, turtle.params.robot_radius, turtle.params.dt) == (
        0.26, 0.22, 0.05)
    assert turtle.footprint.is_disc
    assert make_planner("mppi").robot is None


def jackal_cycle(rollouts, footprint):
    """An open map with one blocked cell x in [1.0, 1.05], y in [0.30, 0.35]."""
    blocked = np.zeros((400, 400), bool)
    blocked[206, 220] = True  # row 206: y in [0.30, 0.35]; column 220: x in [1.0, 1.05]
    grid = GridMap.from_array(blocked, 0.05, origin=(-10.0, -10.0, 0.0))
    params = make_planner("mppi", robot="jackal-barn").params
    c = Cycle(state=np.zeros(5), goal=np.array([9.0, 0.0]), params=params, rollouts=rollouts,
              grid=grid, path=None, footprint=footprint)
    return c


def test_the_cost_critic_checks_a_polygon_robots_footprint():
    # two straight samples along +x, 20 points 0.1 m apart: y = 0 and y = 0.1
    rollouts = np.zeros((2, 21, 5))
    rollouts[:, :, 0] = np.arange(21) * 0.1
    rollouts[1, :, 1] = 0.1
    planner = make_planner("mppi", robot="jackal-barn")
    options = {"trajectory_point_step": 1, "near_goal_distance": 0.5}
    # the polygon (half-width 0.265 m): 0.035 m from the cell on y = 0, overlapping it at
    # y = 0.1 (its side at 0.365 m > 0.30 m); the circumscribed disc (0.408 m) hits both
    c = jackal_cycle(rollouts, planner.footprint)
    critic = get_term("mppi_cost").create(options)
    values = critic.term(rollouts, c)
    # sample 0 by hand: centre distance to the cell d = 0.30 m for x in [1.0, 1.05], else
    # hypot(dx, 0.30); cost floor(252 exp(-3 (d - 0.265))) for d <= 0.70 (the inscribed
    # radius is the polygon's), none reaching 253; sum / (254 * 20)
    xs = np.arange(1, 21) * 0.1
    dx = np.maximum(np.maximum(1.0 - xs, xs - 1.05), 0.0)
    d = np.hypot(dx, 0.30)
    cost = np.where(d > 0.70, 0.0, np.floor(252 * np.exp(-3.0 * (d - 0.265))))
    assert values[0] == pytest.approx(cost.sum() / (254 * 20))
    assert values[1] == pytest.approx(1e6 / (254 * 20))
    assert not critic.fail
    # the same planner's disc of the circumscribed radius: both collide (Nav2's
    # consider_footprint: false, a centre cost >= 253)
    disc = jackal_cycle(rollouts, None)
    critic = get_term("mppi_cost").create(options)
    np.testing.assert_allclose(critic.term(rollouts, disc), [1e6 / (254 * 20)] * 2)
    assert critic.fail
    # Obstacles: the same collision test
    obstacles = get_term("mppi_obstacles").create({"collision_cost": 1e5})
    values = obstacles.term(rollouts, jackal_cycle(rollouts, planner.footprint))
    assert values[0] < 20.0 * 1e5 <= values[1]


def test_an_mppi_cycle_on_jackal_samples_within_its_limits():
    planner = make_planner("mppi", robot="jackal-barn", batch_size=300)
    decision = planner.step([0.0, 0.0, 0.0, 0.0, 0.0], OPEN, LINE, [6.0, 0.0])
    v, w = decision.sequences[..., 0], decision.sequences[..., 1]
    # the bringup robot would reverse to -0.35 m/s and turn at 1.9 rad/s; Jackal's v_min is 0
    assert v.min() >= 0.0 and v.max() <= 0.5 and np.abs(w).max() <= 1.57
    assert v.min() == 0.0 and v.max() == 0.5  # sigma 0.2 reaches both bounds in 300 x 56
