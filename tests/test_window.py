"""Dynamic window, sampling, rollouts, the hard constraints and the fallback command."""

import numpy as np
import pytest

from mcdwa.dwa.constraints import CONSTRAINTS, fallback_command
from mcdwa.dwa.evaluate import Cycle
from mcdwa.dwa.params import Params
from mcdwa.dwa.window import (
    Window,
    braking_slack,
    dynamic_window,
    rollout,
    sample_controls,
)

pytestmark = pytest.mark.usefixtures("each_backend")  # every installed compute backend

P = Params()  # Table I: dt 0.1, accel 0.4 -> dv = 0.04; yaw accel 0.78 -> dω = 0.078


def state(v=0.0, w=0.0):
    return np.array([0.0, 0.0, 0.0, v, w])


# ------------------------------------------------------------------ window
def test_window_from_rest():
    win = dynamic_window(state(0.0, 0.0), P)
    # v: [max(0, 0 - 0.04), min(2, 0 + 0.04)] = [0, 0.04]; ω: ±0.078
    assert win.v_lo == pytest.approx(0.0)
    assert win.v_hi == pytest.approx(0.04)
    assert win.yaw_rate_lo == pytest.approx(-0.078)
    assert win.yaw_rate_hi == pytest.approx(0.078)
    assert win.feasible is True


def test_window_clipped_near_limits():
    win = dynamic_window(state(1.98, 1.5), P)
    # v: [1.98 - 0.04, min(2.0, 2.02)] = [1.94, 2.0]; ω: [1.5 - 0.078, min(1.57, 1.578)]
    assert (win.v_lo, win.v_hi) == pytest.approx((1.94, 2.0))
    assert (win.yaw_rate_lo, win.yaw_rate_hi) == pytest.approx((1.422, 1.57))
    assert win.feasible


def test_window_infeasible_when_v0_above_v_max():
    p = P.replace(v_max=1.0)
    win = dynamic_window(state(1.5, 0.2), p)
    # V_kin ∩ V_dyn = [max(0, 1.46), min(1.0, 1.54)] is empty -> box is V_dyn alone
    assert win.feasible is False
    assert (win.v_lo, win.v_hi) == pytest.approx((1.46, 1.54))
    assert (win.yaw_rate_lo, win.yaw_rate_hi) == pytest.approx((0.2 - 0.078, 0.2 + 0.078))


def test_window_to_dict():
    assert Window(0.0, 0.04, -0.1, 0.1, True).to_dict() == {
        "v": [0.0, 0.04], "yaw_rate": [-0.1, 0.1], "feasible": True}


# ---------------------------------------------------------------- sampling
def test_sample_controls_grid():
    p = P.replace(v_samples=3, yaw_rate_samples=5)
    controls = sample_controls(Window(0.0, 0.04, -0.078, 0.078, True), p)
    assert controls.shape == (15, 2)  # K = 3 * 5
    # v varies slowest: rows 0..4 share v = 0; yaw rate steps by 0.156 / 4 = 0.039
    assert controls[0] == pytest.approx([0.0, -0.078])
    assert controls[1] == pytest.approx([0.0, -0.039])
    assert controls[4] == pytest.approx([0.0, 0.078])
    assert controls[5] == pytest.approx([0.02, -0.078])
    assert controls[-1] == pytest.approx([0.04, 0.078])
    assert sorted(set(np.round(controls[:, 0], 12))) == pytest.approx([0.0, 0.02, 0.04])


def test_sample_controls_default_count():
    controls = sample_controls(dynamic_window(state(), P), P)
    assert controls.shape == (800, 2)  # 20 * 40


def test_single_sample_takes_midpoint():
    p = P.replace(v_samples=1, yaw_rate_samples=1)
    controls = sample_controls(Window(0.2, 0.3, -0.1, 0.5, True), p)
    assert controls == pytest.approx(np.array([[0.25, 0.2]]))  # ((0.2+0.3)/2, (-0.1+0.5)/2)


# ----------------------------------------------------------------- rollout
def test_rollout_straight_line():
    out = rollout(np.array([1.0, 2.0, 0.0, 0.3, 0.1]), np.array([[0.5, 0.0]]), dt=0.1, steps=4)
    assert out.shape == (1, 5, 5)
    # x = 1 + 0.5 * 0.1 * i, y = 2, yaw = 0
    assert out[0, :, 0] == pytest.approx([1.0, 1.05, 1.1, 1.15, 1.2], abs=1e-6)
    assert out[0, :, 1] == pytest.approx([2.0] * 5, abs=1e-6)
    assert out[0, :, 2] == pytest.approx([0.0] * 5)
    # index 0 keeps the current velocity, 1..N the candidate's
    assert out[0, :, 3] == pytest.approx([0.3, 0.5, 0.5, 0.5, 0.5])
    assert out[0, :, 4] == pytest.approx([0.1, 0.0, 0.0, 0.0, 0.0])


def test_rollout_pure_rotation():
    out = rollout(np.array([3.0, -1.0, 0.5, 0.0, 0.0]), np.array([[0.0, 1.0]]), dt=0.1, steps=3)
    assert out[0, :, 0] == pytest.approx([3.0] * 4)
    assert out[0, :, 1] == pytest.approx([-1.0] * 4)
    assert out[0, :, 2] == pytest.approx([0.5, 0.6, 0.7, 0.8])  # yaw += 1.0 * 0.1


def test_rollout_two_step_euler():
    out = rollout(np.array([1.0, 1.0, 0.0, 1.0, 1.0]), np.array([[1.0, 1.0]]), dt=0.1, steps=2)
    # step 1 uses yaw 0: x = 1.1, y = 1.0; step 2 uses yaw 0.1:
    # x = 1.1 + 0.1 cos 0.1 = 1.19950042, y = 1 + 0.1 sin 0.1 = 1.00998334
    assert out[0, 1, :3] == pytest.approx([1.1, 1.0, 0.1], abs=1e-6)
    assert out[0, 2, :3] == pytest.approx([1.19950042, 1.00998334, 0.2], abs=1e-6)


def test_rollout_batch_shape():
    out = rollout(state(), np.zeros((7, 2)), dt=0.1, steps=20)
    assert out.shape == (7, 21, 5)


# ------------------------------------------------------------- constraints
def masks(controls, v0, w0, clearance, params=P):
    """Constraint masks for explicit controls with the given (K, N+1) edge clearance."""
    controls = np.asarray(controls, dtype=float)
    clearance = np.asarray(clearance, dtype=float)
    st = state(v0, w0)
    rolls = rollout(st, controls, dt=params.dt, steps=clearance.shape[1] - 1)
    return margins_of(controls, rolls, clearance, st, params)


def margins_of(controls, rolls, clearance, st, params, *, masks_only=True):
    """Every constraint on a hand-built cycle; the first period's bound is the static
    (e0 + e1 - L) / 2 of the given clearance."""
    length = np.hypot(*(rolls[:, 1, :2] - rolls[:, 0, :2]).T)
    cycle = Cycle(state=st, goal=np.zeros(2), params=params, rollouts=rolls, controls=controls,
                  edge_clearance=clearance,
                  first_period_clearance=0.5 * (clearance[:, 0] + clearance[:, 1] - length))
    margins = {key: c.evaluate(cycle) for key, c in CONSTRAINTS.items()}
    return {key: m >= 0 for key, m in margins.items()} if masks_only else (cycle, margins)


FREE = [[10.0] * 4]  # plenty of room: every braking and collision check passes


def failing(result):
    return [name for name in CONSTRAINTS if not result[name][0]]


def test_constraint_names():
    # the velocity-space constraints come first; collision and braking need the rollout
    assert list(CONSTRAINTS) == ["kinematic", "dynamic", "lateral", "collision", "braking"]


def test_all_pass_in_free_space():
    assert failing(masks([[0.5, 0.1]], 0.5, 0.1, FREE)) == []


def test_kinematic_only():
    # v = 2.1 > v_max 2.0, but |2.1 - 2.08| = 0.02 <= 0.04 (dynamic ok)
    assert failing(masks([[2.1, 0.0]], 2.08, 0.0, FREE)) == ["kinematic"]
    # ω = -1.6 < -1.57 with ω0 = -1.55: |Δω| = 0.05 <= 0.078
    assert failing(masks([[0.5, -1.6]], 0.5, -1.55, FREE)) == ["kinematic"]


def test_dynamic_only():
    # |0.6 - 0.5| = 0.1 > 0.04
    assert failing(masks([[0.6, 0.0]], 0.5, 0.0, FREE)) == ["dynamic"]
    # |0.2 - 0.0| = 0.2 > 0.078
    assert failing(masks([[0.5, 0.2]], 0.5, 0.0, FREE)) == ["dynamic"]


def test_lateral_only_with_flag():
    lat = P.replace(use_lateral_limit=True)
    # |1.5 * 1.0| = 1.5 > a_lat 1.0; kinematic and dynamic hold (v0 = 1.5, ω0 = 1.0)
    assert failing(masks([[1.5, 1.0]], 1.5, 1.0, FREE, lat)) == ["lateral"]
    # |1.0 * 1.0| = 1.0 = a_lat is on the boundary and allowed (Eq. 15 as |v·ω| <= a_lat)
    assert failing(masks([[1.0, 1.0]], 1.0, 1.0, FREE, lat)) == []
    # sign does not matter: |1.5 * -1.0| = 1.5
    assert failing(masks([[1.5, -1.0]], 1.5, -1.0, FREE, lat)) == ["lateral"]


def test_lateral_all_true_without_flag():
    result = masks([[1.5, 1.0], [2.0, 1.57]], 1.5, 1.0, [[10.0] * 4] * 2)
    assert result["lateral"].tolist() == [True, True]  # 1.5 and 3.14 > 1.0, flag off


def test_braking_only():
    # v = 0.4 kept (v0 = 0.4): needed = 0.4*0.1 + 0.16/0.8 = 0.24 m; the clearance drops
    # below the 0.2 m margin between points 1 and 2: d_obs = (1 + (1.0-0.2)/(1.0-0.1)) * 0.04
    # = 0.0756 m < 0.24, but stays > 0 (no collision)
    assert failing(masks([[0.4, 0.0]], 0.4, 0.0, [[1.0, 1.0, 0.1, 0.05]])) == ["braking"]


def test_collision_only():
    # a standing robot (v = 0) needs no braking distance, but something reaches it within
    # the first period (edge clearance -0.1 at point 1): only the collision constraint fails
    assert failing(masks([[0.0, 0.0]], 0.0, 0.0, [[0.5, -0.1, 0.1, 0.3]])) == ["collision"]


def test_collision_boundary_and_point_zero():
    result = masks([[0.0, 0.0]] * 3, 0.0, 0.0,
                   [[0.5, 0.0, 0.3, 0.3],     # touching (0.0) counts as collision
                    [0.5, 1e-6, 0.3, 0.3],    # 1 µm gap is free
                    [0.5, 0.3, 0.3, 0.3]])
    assert result["collision"].tolist() == [False, True, True]
    # a robot already in contact at point 0 cannot clear its first segment: the
    # simulator's first sub-sample of the period is the current pose
    result = masks([[0.0, 0.0]], 0.0, 0.0, [[-0.5, 0.3, 0.3, 0.3]])
    assert result["collision"].tolist() == [False]


def test_collision_first_segment_lipschitz_bound():
    # v = 0.4 -> the first segment is L = 0.04 m long; its edge clearance is at least
    # (e0 + e1 - L) / 2: (0.03 + 0.02 - 0.04) / 2 = 0.005 > 0 is provably free,
    # (0.02 + 0.015 - 0.04) / 2 = -0.0025 is not (the segment may clip a corner) although
    # both end points are clear
    result = masks([[0.4, 0.0], [0.4, 0.0]], 0.4, 0.0,
                   [[0.03, 0.02, 1.0, 1.0], [0.02, 0.015, 1.0, 1.0]])
    assert result["collision"].tolist() == [True, False]
    # standing still, the segment is the point itself: e0 + e1 - 0 = 0.04 > 0
    result = masks([[0.0, 0.0]], 0.0, 0.0, [[0.02, 0.02, 1.0, 1.0]])
    assert result["collision"].tolist() == [True]


def test_collision_counts_only_contacts_within_the_stopping_reach():
    # v = 0.4: stopping = v dt + v²/(2 a) = 0.04 + 0.2 = 0.24 m, checked up to one more
    # step, 0.28 m; point i lies at arc 0.04 i. Contact at i = 6 (0.24 m) counts,
    # contact at i = 9 (0.36 m) is beyond the stop (the braking constraint handles it).
    near = [1.0] * 11
    near[6] = -0.05
    far = [1.0] * 11
    far[9] = -0.05
    result = masks([[0.4, 0.0], [0.4, 0.0]], 0.4, 0.0, [near, far])
    assert result["collision"].tolist() == [False, True]
    # braking: d_obs = (i* - 1 + (1.0-0.2)/(1.0+0.05)) * 0.04 against 0.24 needed:
    # near i* = 6 -> 0.2305 < 0.24 (fails); far i* = 9 -> 0.3505 >= 0.24 (holds)
    assert result["braking"].tolist() == [False, True]


# ----------------------------------------------------------- braking slack
def test_braking_slack_arc_hand_cases():
    # N = 4, margin 0.2, threshold = min(0.2, 0.5 * 1.0) = 0.2; needed = v dt + v²/(2·0.4)
    v = np.array([0.2, 0.2, 0.4, 0.2, 0.0])
    ec = np.array([[1.0, 0.6, 0.5, 0.1, 0.05],
                   [1.0, 0.9, 0.8, 0.7, 0.6],
                   [1.0, 0.9, 0.8, 0.7, 0.6],
                   [1.0, 0.1, 0.1, 0.1, 0.1],
                   [1.0, 0.1, 0.1, 0.1, 0.1]])
    slack = braking_slack(v, ec, P)
    # row 0: first point < 0.2 is i = 3; fraction (0.5-0.2)/(0.5-0.1) = 0.75;
    #   d_obs = (3-1+0.75)*0.02 = 0.055; needed 0.02 + 0.05 = 0.07 -> -0.015
    # row 1: no conflict; d_obs = 4*0.02 + (0.6-0.2) = 0.48 -> 0.48 - 0.07 = 0.41
    # row 2: v = 0.4: d_obs = 4*0.04 + 0.4 = 0.56; needed 0.04 + 0.2 = 0.24 -> 0.32
    # row 3: conflict at i = 1; fraction (1.0-0.2)/(1.0-0.1) = 8/9; d_obs = 8/9*0.02
    #   = 0.017778 -> 0.017778 - 0.07 = -0.052222
    # row 4: v = 0 needs nothing and travels nothing -> 0
    assert slack == pytest.approx([-0.015, 0.41, 0.32, 0.02 * 8 / 9 - 0.07, 0.0], abs=1e-12)


def test_braking_slack_robot_inside_margin():
    # edge clearance now 0.1 < margin 0.2: threshold = min(0.2, 0.1) = 0.1
    v = np.array([0.2, 0.2])
    ec = np.array([[0.1, 0.2, 0.3, 0.4],
                   [0.1, 0.08, 0.02, 0.02]])
    slack = braking_slack(v, ec, P)
    # row 0 (moving away): no point < 0.1; d_obs = 3*0.02 + (0.4 - 0.1) = 0.36 -> 0.29
    # row 1 (moving closer): first i = 1; fraction (0.1-0.1)/(0.1-0.08) = 0 -> d_obs 0
    #   -> 0 - 0.07 = -0.07
    assert slack == pytest.approx([0.29, -0.07], abs=1e-12)


def test_braking_threshold_is_margin_when_outside_margin():
    # robot edge clearance 0.3 m > margin 0.2 m: threshold = 0.2.
    # first point < 0.2 is i = 2; fraction (0.25-0.2)/(0.25-0.18) = 5/7;
    # d_obs = (1 + 5/7) * 0.02 = 0.0342857; needed 0.07 -> slack -0.0357143
    ec = np.array([[0.3, 0.25, 0.18, 0.18, 0.18]])
    slack = braking_slack(np.array([0.2]), ec, P)
    assert slack == pytest.approx([(1 + 5 / 7) * 0.02 - 0.07], abs=1e-12)


def test_braking_slack_negative_velocity_uses_speed():
    # reversing at v = -0.2 travels |v| dt per step: same as row 1 of the arc hand case
    ec = np.array([[1.0, 0.9, 0.8, 0.7, 0.6]])
    assert braking_slack(np.array([-0.2]), ec, P) == pytest.approx([0.41], abs=1e-12)


def test_braking_min_clearance_variant():
    p = P.replace(braking_check="min_clearance")
    ec = np.array([[1.0, 0.6, 0.5, 0.1, 0.05]] * 2)
    slack = braking_slack(np.array([0.2, 0.4]), ec, p)
    # d_obs = min over points 1..N = 0.05; needed v²/(2·0.4) without the v dt term:
    # 0.05 - 0.05 = 0; 0.05 - 0.2 = -0.15
    assert slack == pytest.approx([0.0, -0.15], abs=1e-12)
    result = masks([[0.2, 0.0], [0.4, 0.0]], 0.2, 0.0, ec, p)
    assert result["braking"].tolist() == [True, False]
    # the arc rule on the same rows: both fail (slack -0.015 and 0.11 - 0.24)
    assert masks([[0.2, 0.0], [0.4, 0.0]], 0.2, 0.0, ec)["braking"].tolist() == [False, False]


# --------------------------------------------------------------- fallback
def fallback(controls, v0, w0, masks_broken, braking):
    """fallback_command on a cycle of ``controls`` whose margins are +1 except where
    ``masks_broken`` (key -> (K,) bool) says -1, and the braking margins ``braking``."""
    controls = np.asarray(controls, dtype=float)
    st = state(v0, w0)
    rolls = rollout(st, controls, dt=P.dt, steps=3)
    cycle = Cycle(state=st, goal=np.zeros(2), params=P, rollouts=rolls, controls=controls)
    margins = {key: np.where(masks_broken.get(key, np.zeros(len(controls), bool)), -1.0, 1.0)
               for key in CONSTRAINTS}
    margins["braking"] = np.asarray(braking, dtype=float)
    return fallback_command(cycle, margins, CONSTRAINTS), rolls


def test_fallback_picks_smallest_braking_deficit_among_braking_only():
    # candidate 2 has the best slack but breaks another constraint
    command, _ = fallback([[0.1, 0.0], [0.2, 0.0], [0.3, 0.0]], 0.2, 0.0,
                          {"dynamic": np.array([False, False, True])}, [-0.3, -0.1, 0.5])
    assert command == pytest.approx([0.2, 0.0])  # index 1: largest slack among 0, 1


def test_fallback_brakes_when_nothing_usable():
    broken = {"kinematic": np.ones(2, bool)}
    controls = [[0.1, 0.0], [0.2, 0.0]]
    # v: 1.0 - 0.04 = 0.96; ω: -(0.5 - 0.078) = -0.422
    assert fallback(controls, 1.0, -0.5, broken, [0, 0])[0] == pytest.approx([0.96, -0.422])
    # slow values stop exactly at 0 rather than overshoot: 0.03 - 0.04 < 0, 0.05 - 0.078 < 0
    assert fallback(controls, 0.03, 0.05, broken, [0, 0])[0] == pytest.approx([0.0, 0.0])
    # reversing brakes toward 0 too: -0.5 + 0.04 = -0.46
    assert fallback(controls, -0.5, 0.0, broken, [0, 0])[0] == pytest.approx([-0.46, 0.0])


def test_fallback_returns_copy():
    command, rolls = fallback([[0.1, 0.0]], 0.1, 0.0, {}, [-1.0])
    assert command == pytest.approx([0.1, 0.0])
    command[0] = 99.0
    assert rolls[0, 1, 3] == 0.1


def test_collision_verdict_continuous_at_standstill():
    # a moving obstacle (predicted) reaches the robot from point 15 on, for both candidates;
    # v = 0.01: reach 2*0.001 + 0.000125 m -> points 1, 2 only -> no collision counted.
    # A standing robot is already stopped, so by the same rule nothing counts either.
    row = [1.0] * 15 + [-0.1] * 6
    result = masks([[0.0, 0.0], [0.01, 0.0]], 0.0, 0.0, [row, row])
    assert result["collision"].tolist() == [True, True]
