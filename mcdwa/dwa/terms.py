"""Score terms (critics): rollouts of the whole batch in, one (K,) array out.

Every term returns a *raw score where higher is better* (penalties are
negative, as in the paper). Weights live outside the terms; normalisation and
weighting happen once, in :mod:`mcdwa.dwa.evaluate`. Shared per-cycle work (edge
clearance of every rollout point, the local path segment, θ_final) is done
once in :func:`mcdwa.dwa.evaluate.build_context` and only read here.

Rollout layout: ``rollouts[k, i] = [x, y, yaw, v, yaw_rate]`` for candidate k
at time ``i * dt``, i = 0..N (index 0 is the current state).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from mcdwa.dwa.params import Params
from mcdwa.geometry import polyline_distance, project_onto_polyline, wrap_angle

CURVATURE_EPS = 1e-4  # ε of Eq. 12, m² (a 1 cm step)
MAX_EXPONENT = 700.0  # α·d_goal is capped here so -exp() stays finite
GRAVITY = 9.81  # m/s²
CURVATURE_SPAN = 1.0  # 1/m, smallest C_var spread normalised to the full [0, 1]


@dataclass(frozen=True)
class CycleContext:
    """Everything a term may read besides the rollouts; computed once per cycle.

    Attributes
    ----------
    state : ndarray of shape (5,)
    goal : ndarray of shape (2,)
        What the heading and goal terms aim at: the goal, or with
        ``goal_source="path_lookahead"`` the last point of P_local.
    params : Params
    edge_clearance : ndarray of shape (K, N+1)
        Robot-edge distance to the nearest static or moving obstacle, m.
    local_path : ndarray of shape (M, 2)
        P_local (Eq. 10); empty when no global path was given.
    local_polyline : ndarray of shape (S+1, 2)
        P_local with collinear interior points dropped (same polyline, fewer vertices).
    path_heading : float or None
        θ_final (Eq. 5), rad; None without a path.
    velocity_history : ndarray of shape (H, 2)
        The robot's previous [v, yaw_rate], oldest first (may be empty).
    path_remaining : float or None
        Path length from P_local's first point to the goal, m; set only with
        ``goal_source="path_progress"`` (G_att then measures d_goal along the path).
    """

    state: np.ndarray
    goal: np.ndarray
    params: Params
    edge_clearance: np.ndarray
    local_path: np.ndarray
    local_polyline: np.ndarray
    path_heading: float | None
    velocity_history: np.ndarray
    path_remaining: float | None = None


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
    return np.minimum(ctx.edge_clearance[:, 1:].min(axis=1), ctx.params.clearance_cap)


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
    p = ctx.params
    return (p.lambda_goal * (np.pi - goal_error) + p.lambda_path * (np.pi - path_error)) / np.pi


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
    return -np.exp(np.minimum(ctx.params.goal_alpha * distance, MAX_EXPONENT))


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

    ``curvature_mode="y_only"`` is the paper's formula (second difference of y
    only, not rotation invariant); ``"rotation_invariant"`` uses the part of the
    (x, y) second difference perpendicular to the motion, so a straight line
    scores 0 at any speed profile and an arc of radius R scores about 1/R.
    """
    x, y = rollouts[:, 1:, 0], rollouts[:, 1:, 1]  # (K, N)
    step_x, step_y = x[:, 1:] - x[:, :-1], y[:, 1:] - y[:, :-1]  # (K, N-1)
    before_x, before_y = step_x[:, :-1], step_y[:, :-1]  # d_i, (K, N-2)
    denominator = before_x * before_x + before_y * before_y + CURVATURE_EPS
    if ctx.params.curvature_mode == "y_only":
        bend = np.abs(step_y[:, 1:] - before_y)
    else:  # |d_i × d_{i+1}| / |d_i|
        cross = before_x * step_y[:, 1:] - before_y * step_x[:, 1:]
        bend = np.abs(cross) / np.sqrt(denominator)
    return -row_mean(bend / denominator)


def _jerk(column: int, rollouts: np.ndarray, ctx: CycleContext) -> np.ndarray:
    """Jerk penalty of velocity column 0 (v) or 1 (ω), shape (K,).

    The series is [previous velocity, current, candidate, ...]. With
    ``jerk_series="command"`` only the command's own jerk counts,
    -|a_candidate - a_previous| / Δt; with ``"rollout"`` it is -mean |Δa/Δt| over
    the whole constant-velocity rollout, whose end-of-ramp sample also
    penalises the acceleration itself.
    """
    history = ctx.velocity_history
    previous = history[-1, column] if len(history) else ctx.state[3 + column]
    length = 2 if ctx.params.jerk_series == "command" else rollouts.shape[1]
    series = np.concatenate(
        [np.full((rollouts.shape[0], 1), previous), rollouts[:, :length, 3 + column]], axis=1)
    dt = ctx.params.dt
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
    p = ctx.params
    v = rollouts[:, :, 3]
    accel = np.diff(v, axis=1) / p.dt  # (K, N)
    v_next, yaw_rate = v[:, 1:], rollouts[:, 1:, 4]
    power = (p.robot_mass * GRAVITY * p.rolling_coeff * np.abs(v_next)
             + p.robot_mass * np.abs(accel * v_next) + p.turn_coeff * yaw_rate**2)
    return -np.ascontiguousarray(power).sum(axis=1) * p.dt  # pairwise order, see row_mean


def jerk_span(column: int, params: Params) -> float:
    """Largest |jerk penalty| the limits allow.

    ``"command"``: a from -a_max to +a_max in one period, 2 a_max / Δt.
    ``"rollout"``: the series [v_prev, v0, c, ..., c] has jerk samples
    (a_c - a_prev)/Δt and -a_c/Δt, so at most 3 a_max / Δt over N samples.
    """
    accel = params.accel_max if column == 0 else params.yaw_accel_max
    if params.jerk_series == "command":
        return 2.0 * accel / params.dt
    return 3.0 * accel / params.dt / params.steps


@dataclass(frozen=True)
class TermSpec:
    """A registered term: its function, unit, source equation and, optionally, the
    smallest span its min-max normalisation may use (so that a negligible spread,
    such as the jerk of starting from rest, is not blown up to the full [0, 1])."""

    function: Callable[[np.ndarray, CycleContext], np.ndarray]
    unit: str
    equation: str
    span_floor: Callable[[Params], float] | None = None

    @property
    def description(self) -> str:
        return (self.function.__doc__ or "").strip().splitlines()[0]


TERMS: MappingProxyType[str, TermSpec] = MappingProxyType({
    "heading": TermSpec(heading, "rad", "Fox 1997"),
    "clearance": TermSpec(clearance, "m", "Fox 1997"),
    "velocity": TermSpec(velocity, "m/s", "Fox 1997"),
    "dual_heading": TermSpec(dual_heading, "", "Eq. 5-6"),
    "goal_attraction": TermSpec(goal_attraction, "", "Eq. 7"),
    "path_adherence": TermSpec(path_adherence, "m", "Eq. 9-11", lambda p: p.robot_radius),
    "curvature_variation": TermSpec(curvature_variation, "1/m", "Eq. 12",
                                    lambda p: CURVATURE_SPAN),
    "jerk_linear": TermSpec(jerk_linear, "m/s³", "Eq. 13", lambda p: jerk_span(0, p)),
    "jerk_angular": TermSpec(jerk_angular, "rad/s³", "Eq. 13", lambda p: jerk_span(1, p)),
    "energy": TermSpec(energy, "J", "E-DWA power model"),
})


def term_values(rollouts: np.ndarray, ctx: CycleContext, keys) -> dict[str, np.ndarray]:
    """Raw value of each named term, {key: (K,)}."""
    return {key: np.asarray(TERMS[key].function(rollouts, ctx), dtype=float) for key in keys}


__all__ = ["CycleContext", "TERMS", "TermSpec", "term_values", "wrap_angle", "Params"]
