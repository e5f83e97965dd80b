"""Score terms (critics): rollouts of the whole batch in, one (K,) array out.

Every term returns a *raw score where higher is better* (penalties are
negative, as in the paper). Weights live outside the terms and each term reads
its own options from ``ctx.options``; normalisation and weighting happen once,
in :mod:`mcdwa.dwa.evaluate`. Shared per-cycle work (edge
clearance of every rollout point, the local path segment, θ_final) is done
once in :func:`mcdwa.dwa.evaluate.build_context` and only read here.

Rollout layout: ``rollouts[k, i] = [x, y, yaw, v, yaw_rate]`` for candidate k
at time ``i * dt``, i = 0..N (index 0 is the current state).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from mcdwa import kernels
from mcdwa.dwa.params import Params
from mcdwa.dwa.registry import CycleContext, Option, Term, register_term
from mcdwa.geometry import polyline_distance, project_onto_polyline, wrap_angle

CURVATURE_EPS = 1e-4  # ε of Eq. 12, m² (a 1 cm step)
MAX_EXPONENT = 700.0  # α·d_goal is capped here so -exp() stays finite
GRAVITY = 9.81  # m/s²
CURVATURE_SPAN = 1.0  # 1/m, smallest C_var spread normalised to the full [0, 1]


def row_mean(values: np.ndarray) -> np.ndarray:
    """Mean over axis 1, (K, M) -> (K,), summed in the same order whatever the memory layout.

    The rollouts are stored time-major (:func:`mcdwa.dwa.window.rollout`), and numpy sums a
    strided axis sequentially but a contiguous one pairwise; copying to C order first keeps
    the pairwise order, so a score never depends on how its input happens to be laid out.
    """
    return np.ascontiguousarray(values).mean(axis=1)


def _goal_direction_error(rollouts: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """|θ_pred - θ_goal| at each end point, rad in [0, π], shape (K,)."""
    end = rollouts[:, -1]
    theta_goal = np.arctan2(goal[1] - end[:, 1], goal[0] - end[:, 0])
    return np.abs(wrap_angle(end[:, 2] - theta_goal))


# ----------------------------------------------------------------- classic DWA
def heading(rollouts: np.ndarray, ctx: CycleContext) -> np.ndarray:
    """Fox 1997 heading: π - |angle between end yaw and end->goal direction|, rad."""
    return np.pi - _goal_direction_error(rollouts, ctx.goal)


def clearance(rollouts: np.ndarray, ctx: CycleContext) -> np.ndarray:
    """Fox 1997 dist: smallest robot-edge clearance along points 1..N, capped, m."""
    return np.minimum(ctx.edge_clearance[:, 1:].min(axis=1), ctx.options["cap"])


def velocity(rollouts: np.ndarray, ctx: CycleContext) -> np.ndarray:
    """Fox 1997 velocity: the candidate's forward speed, m/s."""
    return rollouts[:, -1, 3]


# ---------------------------------------------------------------------- MC-DWA
def dual_heading(rollouts: np.ndarray, ctx: CycleContext) -> np.ndarray:
    """H (Eq. 5-6): λ1 (π - Δθ_goal)/π + λ2 (π - Δθ_final)/π, dimensionless in [0, λ1+λ2]."""
    goal_error = _goal_direction_error(rollouts, ctx.goal)
    if ctx.path_heading is None:
        path_error = goal_error
    else:
        path_error = np.abs(wrap_angle(rollouts[:, -1, 2] - ctx.path_heading))
    lambda_goal, lambda_path = ctx.options["lambda_goal"], ctx.options["lambda_path"]
    return (lambda_goal * (np.pi - goal_error) + lambda_path * (np.pi - path_error)) / np.pi


def goal_attraction(rollouts: np.ndarray, ctx: CycleContext) -> np.ndarray:
    """G_att (Eq. 7): -exp(α · d_goal) of the end point (exponent capped at 700).

    d_goal is the straight distance to ``ctx.goal``; with
    ``goal_source="path_progress"`` it is the distance still to go along the
    path: the end point's offset from P_local plus the path length from its
    projection onto P_local to the goal.
    """
    end = rollouts[:, -1, :2]
    if ctx.path_remaining is not None and len(ctx.local_polyline) >= 2:
        offset, along = project_onto_polyline(end, ctx.local_polyline)
        distance = offset + (ctx.path_remaining - along)
    else:
        distance = np.hypot(end[:, 0] - ctx.goal[0], end[:, 1] - ctx.goal[1])
    return -np.exp(np.minimum(ctx.options["alpha"] * distance, MAX_EXPONENT))


def path_adherence(rollouts: np.ndarray, ctx: CycleContext) -> np.ndarray:
    """D (Eq. 11): -max over points 1..N of the distance to the local path, m.

    The distance is to the polyline through P_local, i.e. Eq. 11's
    min over p in P_local in the limit of dense path points (within half the
    path spacing of it). 0 for every candidate when there is no global path.
    """
    vertices = ctx.local_polyline
    if len(vertices) == 0:
        return np.zeros(rollouts.shape[0])
    points = rollouts[:, 1:, :2]
    if len(vertices) == 1:
        distance = np.hypot(points[..., 0] - vertices[0, 0], points[..., 1] - vertices[0, 1])
    else:
        distance = polyline_distance(points, vertices)
    return -distance.max(axis=1)


def curvature_variation(rollouts: np.ndarray, ctx: CycleContext) -> np.ndarray:
    """C_var (Eq. 12) over points t_1..t_N, 1/m.

    Option ``mode="y_only"`` is the paper's formula (second difference of y
    only, not rotation invariant); ``"rotation_invariant"`` uses the part of the
    (x, y) second difference perpendicular to the motion, so a straight line
    scores 0 at any speed profile and an arc of radius R scores about 1/R.
    """
    x, y = rollouts[:, 1:, 0], rollouts[:, 1:, 1]  # (K, N)
    if kernels.AVAILABLE:
        ratio = np.empty((x.shape[0], x.shape[1] - 2))
        kernels.curvature_ratio(x, y, ctx.options["mode"] == "y_only", CURVATURE_EPS, ratio)
        return -row_mean(ratio)
    step_x, step_y = x[:, 1:] - x[:, :-1], y[:, 1:] - y[:, :-1]  # (K, N-1)
    before_x, before_y = step_x[:, :-1], step_y[:, :-1]  # d_i, (K, N-2)
    denominator = before_x * before_x + before_y * before_y + CURVATURE_EPS
    if ctx.options["mode"] == "y_only":
        bend = np.abs(step_y[:, 1:] - before_y)
    else:  # |d_i × d_{i+1}| / |d_i|
        cross = before_x * step_y[:, 1:] - before_y * step_x[:, 1:]
        bend = np.abs(cross) / np.sqrt(denominator)
    return -row_mean(bend / denominator)


def _jerk(column: int, rollouts: np.ndarray, ctx: CycleContext) -> np.ndarray:
    """Jerk penalty of velocity column 0 (v) or 1 (ω), shape (K,).

    The series is [previous velocity, current, candidate, ...]. With option
    ``series="command"`` only the command's own jerk counts,
    -|a_candidate - a_previous| / Δt; with ``"rollout"`` it is -mean |Δa/Δt| over
    the whole constant-velocity rollout, whose end-of-ramp sample also
    penalises the acceleration itself.
    """
    history = ctx.velocity_history
    previous = history[-1, column] if len(history) else ctx.state[3 + column]
    dt = ctx.params.dt
    if ctx.options["series"] == "command":  # one jerk sample per candidate, as below
        current = rollouts[0, 0, 3 + column]
        accel_before = (current - previous) / dt
        return -np.abs(((rollouts[:, 1, 3 + column] - current) / dt - accel_before) / dt)
    length = rollouts.shape[1]
    series = np.concatenate(
        [np.full((rollouts.shape[0], 1), previous), rollouts[:, :length, 3 + column]], axis=1)
    accel = np.diff(series, axis=1) / dt  # (K, length)
    return -row_mean(np.abs(np.diff(accel, axis=1) / dt))


def jerk_linear(rollouts: np.ndarray, ctx: CycleContext) -> np.ndarray:
    """J_v (Eq. 13) with the previous velocity prepended, m/s³."""
    return _jerk(0, rollouts, ctx)


def jerk_angular(rollouts: np.ndarray, ctx: CycleContext) -> np.ndarray:
    """J_ω (Eq. 13) with the previous yaw rate prepended, rad/s³."""
    return _jerk(1, rollouts, ctx)


# ---------------------------------------------------------------------- E-DWA
def energy(rollouts: np.ndarray, ctx: CycleContext) -> np.ndarray:
    """-E over the horizon, J, with P = m g c_rr |v| + m |a v| + c_turn ω² per period."""
    mass, dt = ctx.options["mass"], ctx.params.dt
    v = rollouts[:, :, 3]
    accel = np.diff(v, axis=1) / dt  # (K, N)
    v_next, yaw_rate = v[:, 1:], rollouts[:, 1:, 4]
    power = (mass * GRAVITY * ctx.options["rolling_coeff"] * np.abs(v_next)
             + mass * np.abs(accel * v_next) + ctx.options["turn_coeff"] * yaw_rate**2)
    return -np.ascontiguousarray(power).sum(axis=1) * dt  # pairwise order, see row_mean


def jerk_span(column: int, params: Params, series: str) -> float:
    """Largest |jerk penalty| the limits allow.

    ``"command"``: a from -a_max to +a_max in one period, 2 a_max / Δt.
    ``"rollout"``: the series [v_prev, v0, c, ..., c] has jerk samples
    (a_c - a_prev)/Δt and -a_c/Δt, so at most 3 a_max / Δt over N samples.
    """
    accel = params.accel_max if column == 0 else params.yaw_accel_max
    if series == "command":
        return 2.0 * accel / params.dt
    return 3.0 * accel / params.dt / params.steps


def _jerk_floor(column: int):
    def floor(params: Params, options: Mapping[str, Any]) -> float:
        return jerk_span(column, params, options["series"])
    return floor


_JERK_SERIES = Option("series", "command", "choice", choices=("command", "rollout"),
                      help="Eq. 13 jerk of the command after the recent history, or the mean "
                      "over the whole constant-velocity rollout")

BUILTIN_TERMS = (
    Term("heading", heading, "rad", source="Fox 1997", default_weight=2.0),
    Term("clearance", clearance, "m", source="Fox 1997 (min edge clearance, capped)",
         default_weight=0.2,
         options=(Option("cap", 2.0, min=0.1, max=50.0, unit="m", tunable=True,
                         help="clearance term saturates at this edge distance"),)),
    Term("velocity", velocity, "m/s", source="Fox 1997", default_weight=0.2),
    Term("dual_heading", dual_heading, "", source="Eq. 5-6",
         options=(Option("lambda_goal", 0.5, min=0.0, max=1.0, tunable=True,
                         help="λ1, goal direction part of H (Eq. 6)"),
                  Option("lambda_path", 0.5, min=0.0, max=1.0, tunable=True,
                         help="λ2, path direction part of H (Eq. 6)"))),
    Term("goal_attraction", goal_attraction, "", source="Eq. 7",
         options=(Option("alpha", 0.5, min=0.0, max=5.0, unit="1/m", tunable=True,
                         help="α of G_att = -exp(α·d_goal) (Eq. 7)"),)),
    Term("path_adherence", path_adherence, "m", source="Eq. 9-11",
         span_floor=lambda params, options: params.robot_radius),
    Term("curvature_variation", curvature_variation, "1/m", source="Eq. 12",
         options=(Option("mode", "y_only", "choice", choices=("y_only", "rotation_invariant"),
                         help="Eq. 12 second difference of y only (literal) or the part of "
                         "the (x, y) second difference across the motion"),),
         span_floor=lambda params, options: CURVATURE_SPAN),
    Term("jerk_linear", jerk_linear, "m/s³", source="Eq. 13", options=(_JERK_SERIES,),
         span_floor=_jerk_floor(0)),
    Term("jerk_angular", jerk_angular, "rad/s³", source="Eq. 13", options=(_JERK_SERIES,),
         span_floor=_jerk_floor(1)),
    Term("energy", energy, "J", source="E-DWA power model", default_weight=0.3,
         options=(Option("mass", 20.0, min=0.1, max=1000.0, unit="kg",
                         help="mass in the E-DWA power model"),
                  Option("rolling_coeff", 0.03, min=0.0, max=1.0,
                         help="rolling resistance coefficient in the power model"),
                  Option("turn_coeff", 5.0, min=0.0, max=1000.0, unit="W·s²/rad²",
                         help="turning power coefficient, P_turn = c·ω²"))),
)
for _term in BUILTIN_TERMS:
    register_term(_term, replace=True)
