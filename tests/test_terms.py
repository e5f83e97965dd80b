"""Score terms on hand-built rollouts (K, N+1, 5) and hand-built CycleContexts."""

import math

import numpy as np
import pytest

from mcdwa.dwa.evaluate import CycleContext
from mcdwa.dwa.params import Params
from mcdwa.dwa.registry import TERMS
from mcdwa.dwa.terms import (
    CURVATURE_EPS,
    clearance,
    curvature_variation,
    dual_heading,
    energy,
    goal_attraction,
    heading,
    jerk_angular,
    jerk_linear,
    path_adherence,
    velocity,
)
from mcdwa.geometry import wrap_angle

P = Params()
PI = math.pi
# every built-in term's default options (their names do not collide)
# the DWA terms' options flattened (MPPI's critics left out: PathAngle's own "mode" would
# shadow curvature_variation's)
DEFAULT_OPTIONS = {name: value for term in TERMS.values() if not term.key.startswith("mppi_")
                   for name, value in term.default_options().items()}


def make_ctx(k, n, *, goal=(10.0, 0.0), params=P, state=None, edge_clearance=None,
             polyline=None, path_heading=None, history=None, **options):
    polyline = np.zeros((0, 2)) if polyline is None else np.asarray(polyline, dtype=float)
    return CycleContext(
        state=np.zeros(5) if state is None else np.asarray(state, dtype=float),
        goal=np.asarray(goal, dtype=float),
        params=params,
        edge_clearance=(np.zeros((k, n + 1)) if edge_clearance is None
                        else np.asarray(edge_clearance, dtype=float)),
        local_path=polyline,
        local_polyline=polyline,
        path_heading=path_heading,
        velocity_history=np.zeros((0, 2)) if history is None else np.asarray(history, float),
        options={**DEFAULT_OPTIONS, **options},
    )


def poses(*rows):
    """Rollouts from per-candidate lists of (x, y, yaw) or (x, y, yaw, v, yaw_rate)."""
    out = np.zeros((len(rows), len(rows[0]), 5))
    for k, row in enumerate(rows):
        for i, point in enumerate(row):
            out[k, i, :len(point)] = point
    return out


def end_pose(x, y, yaw):
    """A 3-point rollout that ends at (x, y, yaw); earlier points are far away on purpose."""
    return [(-50.0, -50.0, 1.0), (-40.0, 40.0, 2.0), (x, y, yaw)]


def test_registry_keys():
    assert set(TERMS) == {"heading", "clearance", "velocity", "dual_heading", "goal_attraction",
                          "path_adherence", "curvature_variation", "jerk_linear",
                          "jerk_angular", "energy", "obstacle_cost", "path_distance",
                          "goal_distance", "path_align", "goal_align", "oscillation",
                          # Nav2 MPPI's critics (mcdwa.mppi.critics)
                          "mppi_constraint", "mppi_cost", "mppi_obstacles", "mppi_goal",
                          "mppi_goal_angle", "mppi_path_align", "mppi_path_follow",
                          "mppi_path_angle", "mppi_prefer_forward", "mppi_twirling"}


def test_wrap_angle():
    assert wrap_angle(np.array([0.0, 3 * PI / 2, -3 * PI / 2, 2 * PI + 0.1])) == pytest.approx(
        [0.0, -PI / 2, PI / 2, 0.1])
    assert wrap_angle(PI) == pytest.approx(-PI)  # [-π, π)


# ------------------------------------------------------------------ heading
def test_heading_pi_minus_angle():
    rolls = poses(end_pose(0, 0, 0.0), end_pose(0, 0, PI / 2), end_pose(0, 0, PI),
                  end_pose(13, 4, 0.0), end_pose(0, 0, 2 * PI + 0.1))
    got = heading(rolls, make_ctx(5, 2, goal=(10, 0)))
    # goal direction from (0, 0) is 0: errors 0, π/2, π -> π, π/2, 0.
    # from (13, 4): atan2(-4, -3) = -(π - atan(4/3)); error π - atan(4/3) -> atan(4/3).
    # yaw 2π + 0.1 wraps to 0.1 -> π - 0.1.
    assert got == pytest.approx([PI, PI / 2, 0.0, math.atan(4 / 3), PI - 0.1])


# ---------------------------------------------------------------- clearance
def test_clearance_min_over_points_one_to_n_capped():
    ec = [[5.0, 0.3, 0.2, 0.7],
          [5.0, 3.0, 4.0, 2.5],
          [0.1, 1.0, 1.5, 1.2]]
    rolls = np.zeros((3, 4, 5))
    got = clearance(rolls, make_ctx(3, 3, edge_clearance=ec))
    # min(0.3, 0.2, 0.7) = 0.2; min(3, 4, 2.5) = 2.5 capped at 2.0; point 0 (0.1) ignored -> 1.0
    assert got == pytest.approx([0.2, 2.0, 1.0])
    capped = clearance(rolls, make_ctx(3, 3, edge_clearance=ec, cap=0.5))
    assert capped == pytest.approx([0.2, 0.5, 0.5])


def test_velocity_is_candidate_speed():
    rolls = poses([(0, 0, 0, 0.3, 0), (0, 0, 0, 0.34, 0)], [(0, 0, 0, 0.3, 0), (0, 0, 0, 0.26, 0)])
    assert velocity(rolls, make_ctx(2, 1)) == pytest.approx([0.34, 0.26])


# ----------------------------------------------------------- dual heading
def test_dual_heading_eq6():
    rolls = poses(end_pose(0, 0, 0.0), end_pose(0, 0, PI / 2), end_pose(0, 0, -PI / 2))
    got = dual_heading(rolls, make_ctx(3, 2, goal=(10, 0), path_heading=PI / 2))
    # H = 0.5 (π - Δθ_goal)/π + 0.5 (π - Δθ_final)/π with θ_goal = 0, θ_final = π/2
    # yaw 0:    0.5*1 + 0.5*0.5 = 0.75
    # yaw π/2:  0.5*0.5 + 0.5*1 = 0.75
    # yaw -π/2: 0.5*0.5 + 0.5*0 = 0.25
    assert got == pytest.approx([0.75, 0.75, 0.25])


def test_dual_heading_lambdas_and_no_path():
    rolls = poses(end_pose(0, 0, 0.0), end_pose(0, 0, PI / 2))
    got = dual_heading(rolls, make_ctx(2, 2, lambda_goal=0.8, lambda_path=0.2,
                                       path_heading=PI / 2))
    # yaw 0: 0.8*1 + 0.2*0.5 = 0.9; yaw π/2: 0.8*0.5 + 0.2*1 = 0.6
    assert got == pytest.approx([0.9, 0.6])
    # without a path θ_final = θ_goal: yaw 0 -> 0.5 + 0.5 = 1; yaw π/2 -> 0.25 + 0.25 = 0.5
    assert dual_heading(rolls, make_ctx(2, 2)) == pytest.approx([1.0, 0.5])


# --------------------------------------------------------- goal attraction
def test_goal_attraction_eq7():
    rolls = poses(end_pose(0, 0, 0), end_pose(3, 4, 0), end_pose(3, 0, 0))
    got = goal_attraction(rolls, make_ctx(3, 2, goal=(3, 4)))
    # d = 5, 0, 4 -> -exp(2.5), -exp(0), -exp(2)
    assert got == pytest.approx([-12.182493960703473, -1.0, -7.38905609893065])


def test_goal_attraction_alpha_and_cap():
    rolls = poses(end_pose(0, 0, 0))
    zero = goal_attraction(rolls, make_ctx(1, 2, goal=(3, 4), alpha=0.0))
    assert zero == pytest.approx([-1.0])  # exp(0 * 5)
    far = goal_attraction(rolls, make_ctx(1, 2, goal=(2000, 0)))
    # 0.5 * 2000 = 1000 is capped at 700: -exp(700) ~ -1.0142e304, finite
    assert np.isfinite(far).all()
    assert far[0] == pytest.approx(-math.exp(700.0))


# ----------------------------------------------------------- path adherence
STRAIGHT = [(0.0, 0.0), (10.0, 0.0)]


def test_path_adherence_eq11_straight_path():
    rolls = poses([(0, 5, 0), (1, 0.1, 0), (2, -0.3, 0), (3, 0.2, 0)],   # point 0 is ignored
                  [(0, 0.5, 0), (1, 0.5, 0), (2, 0.5, 0), (3, 0.5, 0)],  # constant offset
                  [(8, 0, 0), (9, 0, 0), (11, 0, 0), (12, 0, 0)])      # runs past the end
    got = path_adherence(rolls, make_ctx(3, 3, polyline=STRAIGHT))
    # -max(0.1, 0.3, 0.2) = -0.3; -0.5; past (10, 0): (12, 0) is 2 m from the end -> -2
    assert got == pytest.approx([-0.3, -0.5, -2.0])


def test_path_adherence_bent_polyline():
    bend = [(0.0, 0.0), (2.0, 0.0), (2.0, 2.0)]
    rolls = poses([(0, 0, 0), (1, 0.3, 0), (2.5, 1, 0), (2.1, 1.5, 0)],
                  [(0, 0, 0), (1, 0.3, 0), (3, 3, 0), (2, 1, 0)])
    got = path_adherence(rolls, make_ctx(2, 3, polyline=bend))
    # (1, 0.3): 0.3 to the first leg; (2.5, 1): 0.5 to the second leg; (2.1, 1.5): 0.1
    # (3, 3): nearest vertex (2, 2) at √2; (2, 1) lies on the path
    assert got == pytest.approx([-0.5, -math.sqrt(2)])


def test_path_adherence_single_vertex_and_no_path():
    rolls = poses([(0, 0, 0), (1, 2, 0), (4, 5, 0)])
    got = path_adherence(rolls, make_ctx(1, 2, polyline=[(1.0, 1.0)]))
    assert got == pytest.approx([-5.0])  # distances 1 and hypot(3, 4) = 5
    assert path_adherence(rolls, make_ctx(1, 2)).tolist() == [0.0]  # no path -> 0


# ------------------------------------------------------ curvature variation
def test_curvature_y_only_literal_eq12():
    # points t1..t4 = (0,0), (1,0), (2,1), (3,1); t0 is ignored
    rolls = poses([(9, 9, 0), (0, 0, 0), (1, 0, 0), (2, 1, 0), (3, 1, 0)])
    got = curvature_variation(rolls, make_ctx(1, 4))
    # i=1: |1 - 0 + 0| / (1 + 0 + ε); i=2: |1 - 2 + 0| / (1 + 1 + ε); mean over N-2 = 2
    expected = -(1 / (1 + CURVATURE_EPS) + 1 / (2 + CURVATURE_EPS)) / 2
    assert CURVATURE_EPS == 1e-4
    assert got == pytest.approx([expected], rel=1e-12)


def test_curvature_y_only_is_blind_to_x_bends_rotation_invariant_is_not():
    along_y = [(0, 0, 0), (0, 0, 0), (0, 1, 0), (1, 2, 0), (1, 3, 0)]
    # the same polyline rotated by -90 degrees, (x, y) -> (y, -x)
    along_x = [(0, 0, 0), (0, 0, 0), (1, 0, 0), (2, -1, 0), (3, -1, 0)]
    rolls = poses(along_y, along_x)
    # y_only on along_y: y second differences 2 - 2 + 0 = 0 and 3 - 4 + 1 = 0 -> 0
    # rotated copy: |-1| / (1 + ε) and |-1 + 2 + 0| / (1 + 1 + ε)
    bent = -(1 / (1 + CURVATURE_EPS) + 1 / (2 + CURVATURE_EPS)) / 2
    y_only = curvature_variation(rolls, make_ctx(2, 4))
    assert y_only == pytest.approx([0.0, bent], rel=1e-12, abs=1e-15)
    # rotation_invariant: |d_i x d_(i+1)| / |d_i| / (|d_i|² + ε) with steps (0,1), (1,1), (0,1):
    # |cross| = 1 at both inner points -> 1/sqrt(1+ε)/(1+ε) and 1/sqrt(2+ε)/(2+ε), for both
    turned = -(1 / math.sqrt(1 + CURVATURE_EPS) / (1 + CURVATURE_EPS)
               + 1 / math.sqrt(2 + CURVATURE_EPS) / (2 + CURVATURE_EPS)) / 2
    rot = curvature_variation(rolls, make_ctx(2, 4, mode="rotation_invariant"))
    assert rot == pytest.approx([turned, turned], rel=1e-12)


def test_curvature_rotation_invariant_diagonal_step():
    # t1..t4 = (0,0), (1,0), (1,1), (1,2): steps (1,0), (0,1), (0,1); a 90° turn then straight
    rolls = poses([(0, 0, 0), (0, 0, 0), (1, 0, 0), (1, 1, 0), (1, 2, 0)])
    got = curvature_variation(rolls, make_ctx(1, 4, mode="rotation_invariant"))
    first = 1 / math.sqrt(1 + CURVATURE_EPS) / (1 + CURVATURE_EPS)  # |(1,0) x (0,1)| = 1
    assert got == pytest.approx([-first / 2], rel=1e-12)
    # literal y only: |1| / (1 + ε) and 0
    assert curvature_variation(rolls, make_ctx(1, 4)) == pytest.approx(
        [-(1 / (1 + CURVATURE_EPS)) / 2], rel=1e-12)


def test_curvature_rotation_invariant_ignores_speed_changes_on_a_line():
    # accelerating along a 30° line: y-only sees the growing steps as bending, the
    # rotation-invariant form sees a straight line
    arc = np.cumsum([0.0, 0.01, 0.03, 0.06, 0.10])
    line = [(0, 0, 0)] + [(s * math.cos(0.5), s * math.sin(0.5), 0) for s in arc]
    rolls = poses(line)
    rotation_invariant = make_ctx(1, 5, mode="rotation_invariant")
    assert curvature_variation(rolls, rotation_invariant) == pytest.approx([0.0], abs=1e-9)
    assert curvature_variation(rolls, make_ctx(1, 5))[0] < -0.1


def test_curvature_straight_and_standing_are_zero():
    line = [(0, 0, 0)] + [(0.1 * i, 0.05 * i, 0) for i in range(1, 6)]
    standing = [(2, 3, 0)] * 6  # denominators are ε only, numerators 0
    got = curvature_variation(poses(line, standing), make_ctx(2, 5))
    assert got == pytest.approx([0.0, 0.0], abs=1e-12)


# --------------------------------------------------------------------- jerk
def speed_rollout(v0, candidate, n=20, column=3):
    out = np.zeros((1, n + 1, 5))
    out[0, 0, column] = v0
    out[0, 1:, column] = candidate
    return out


ROLLOUT_JERK = {"series": "rollout"}


def test_command_jerk_with_history():
    rolls = speed_rollout(0.54, 0.58)
    ctx = make_ctx(1, 20, state=[0, 0, 0, 0.54, 0], history=[[9.0, 9.0], [0.5, 0.0]])
    # series [0.5, 0.54, 0.58] -> accel [0.4, 0.4] -> jerk 0: going on accelerating is smooth
    assert jerk_linear(rolls, ctx) == pytest.approx([0.0], abs=1e-9)
    # without history [0.54, 0.54, 0.58] -> accel [0, 0.4] -> jerk 4 m/s³
    ctx = make_ctx(1, 20, state=[0, 0, 0, 0.54, 0])
    assert jerk_linear(rolls, ctx) == pytest.approx([-4.0])


def test_command_jerk_angular():
    rolls = speed_rollout(0.2, 0.5, column=4)
    ctx = make_ctx(1, 20, state=[0, 0, 0, 0, 0.2], history=[[0.0, 0.1]])
    # series [0.1, 0.2, 0.5] -> accel [1, 3] -> jerk 20 rad/s³
    assert jerk_angular(rolls, ctx) == pytest.approx([-20.0])
    assert jerk_linear(rolls, ctx) == pytest.approx([0.0], abs=1e-12)


def test_rollout_jerk_with_history():
    rolls = speed_rollout(0.54, 0.58)
    ctx = make_ctx(1, 20, state=[0, 0, 0, 0.54, 0], history=[[9.0, 9.0], [0.5, 0.0]],
                   **ROLLOUT_JERK)
    # series [0.5, 0.54, 0.58 x 20] -> accel [0.4, 0.4, 0 x 19] -> jerk [0, -4, 0 x 18]
    # J = -4 / 20 = -0.2 (only the newest history row counts)
    assert jerk_linear(rolls, ctx) == pytest.approx([-0.2])


def test_rollout_jerk_without_history_uses_current_velocity():
    rolls = speed_rollout(0.54, 0.58)
    ctx = make_ctx(1, 20, state=[0, 0, 0, 0.54, 0], **ROLLOUT_JERK)
    # series [0.54, 0.54, 0.58 x 20] -> accel [0, 0.4, 0 ...] -> jerk [4, -4, 0 ...] -> -8/20
    assert jerk_linear(rolls, ctx) == pytest.approx([-0.4])


def test_rollout_jerk_angular_with_history():
    rolls = speed_rollout(0.2, 0.3, column=4)
    ctx = make_ctx(1, 20, state=[0, 0, 0, 0, 0.2], history=[[0.5, 0.1]], **ROLLOUT_JERK)
    # series [0.1, 0.2, 0.3 x 20] -> accel [1, 1, 0 ...] -> jerk [0, -10, 0 ...] -> -10/20
    assert jerk_angular(rolls, ctx) == pytest.approx([-0.5])
    # the linear column is constant (0) here
    assert jerk_linear(rolls, ctx) == pytest.approx([-abs(0.0 - 0.5) / 0.1 / 0.1 / 20])


@pytest.mark.parametrize("series", ["command", "rollout"])
def test_jerk_constant_motion_is_zero(series):
    rolls = speed_rollout(0.5, 0.5)
    ctx = make_ctx(1, 20, state=[0, 0, 0, 0.5, 0], history=[[0.5, 0.0]], series=series)
    assert jerk_linear(rolls, ctx) == pytest.approx([0.0])


def test_jerk_span_is_the_worst_case_jerk():
    from mcdwa.dwa.terms import jerk_span

    # decelerate at a_max, then accelerate at a_max: series [0.54, 0.5, 0.54 x 20]
    rolls = speed_rollout(0.5, 0.54)
    history = [[0.54, 0.0]]
    # command: 2 a_max / dt = 8 and 2 * 0.78 / 0.1 = 15.6; accel [-0.4, 0.4] -> jerk 8
    assert jerk_span(0, P, "command") == pytest.approx(8.0)
    assert jerk_span(1, P, "command") == pytest.approx(15.6)
    ctx = make_ctx(1, 20, state=[0, 0, 0, 0.5, 0], history=history)
    assert jerk_linear(rolls, ctx) == pytest.approx([-8.0])
    # rollout: 3 a_max / dt / N = 3 * 0.4 / 0.1 / 20 = 0.6 and 3 * 0.78 / 0.1 / 20 = 1.17
    assert jerk_span(0, P, "rollout") == pytest.approx(0.6)
    assert jerk_span(1, P, "rollout") == pytest.approx(1.17)
    # accel [-0.4, 0.4, 0 ...] -> jerk [8, -4, 0 ...] -> -12 / 20 = -0.6
    ctx = make_ctx(1, 20, state=[0, 0, 0, 0.5, 0], history=history, **ROLLOUT_JERK)
    assert jerk_linear(rolls, ctx) == pytest.approx([-0.6])


# ------------------------------------------------------------------- energy
def test_energy_power_sum():
    rolls = np.zeros((3, 4, 5))
    rolls[0, 0, 3:5] = (0.5, 2.0)   # ω0 of point 0 is not a period's power
    rolls[0, 1:, 3:5] = (0.54, 0.5)
    rolls[1, 0, 3] = 0.5            # braking 0.5 -> 0.46, straight
    rolls[1, 1:, 3] = 0.46
    got = energy(rolls, make_ctx(3, 3))
    # m = 20, g = 9.81, c_rr = 0.03, c_turn = 5, dt = 0.1, N = 3
    # row 0: rolling 20*9.81*0.03*0.54 = 3.17844 per period x 3; acceleration
    #   20*|0.4*0.54| = 4.32 in period 1; turning 5*0.25 = 1.25 x 3
    #   E = (3*3.17844 + 4.32 + 3*1.25) * 0.1 = 1.760532
    # row 1: rolling 20*9.81*0.03*0.46 = 2.70756 x 3; braking 20*|-0.4*0.46| = 3.68
    #   E = (8.12268 + 3.68) * 0.1 = 1.180268
    # row 2: standing still -> 0
    assert got == pytest.approx([-1.760532, -1.180268, 0.0])


# -------------------------------------------------------------- term values
def test_registered_terms_evaluate_checked_values():
    rolls = poses(end_pose(0, 0, 0.0))
    ctx = make_ctx(1, 2, goal=(10, 0))
    assert TERMS["heading"].evaluate(rolls, ctx) == pytest.approx([PI])
    ctx.options = TERMS["goal_attraction"].default_options()
    assert TERMS["goal_attraction"].evaluate(rolls, ctx) == pytest.approx([-math.exp(5.0)])
