"""Score terms (critics): rollouts of the whole batch in, one (K,) array out.

Every term returns a *raw score where higher is better* (penalties are
negative, as in the paper). Weights live outside the terms and each term reads
its own options from ``ctx.options``; normalisation and weighting happen once,
in :mod:`mcdwa.dwa.planners`. Shared per-cycle work (edge clearance of every
rollout point, the local path segment, θ_final) is computed once per cycle, when
first read, by :class:`mcdwa.dwa.evaluate.Cycle`, and only read here. Most terms
are plain functions; :class:`Oscillation` keeps state across cycles with the
lifecycle of :class:`mcdwa.dwa.registry.BaseTerm`.

Rollout layout: ``rollouts[k, i] = [x, y, yaw, v, yaw_rate]`` for candidate k
at time ``i * dt``, i = 0..N (index 0 is the current state).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from mcdwa import backend
from mcdwa.dwa.evaluate import GOAL_SOURCES, PATH_HEADINGS
from mcdwa.dwa.params import Params
from mcdwa.dwa.registry import BaseTerm, Option, Term, register_term
from mcdwa.dwa.window import cumulative_sum
from mcdwa.geometry import project_onto_polyline, wrap_angle
from mcdwa.world import World

if TYPE_CHECKING:
    from mcdwa.dwa.evaluate import Cycle, Decision  # noqa: F401

CURVATURE_EPS = 1e-4  # ε of Eq. 12, m² (a 1 cm step)
MAX_EXPONENT = 700.0  # α·d_goal is capped here so -exp() stays finite
GRAVITY = 9.81  # m/s²
CURVATURE_SPAN = 1.0  # 1/m, smallest C_var spread normalised to the full [0, 1]
ENERGY_MIN_DISTANCE = 1e-3  # m, floor of the distance energy per metre divides by


def row_mean(values: np.ndarray) -> np.ndarray:
    """Mean over axis 1, (K, M) -> (K,), summed in the same order whatever the memory layout.

    The rollouts are stored time-major (:func:`mcdwa.dwa.window.rollout`), and numpy sums a
    strided axis sequentially but a contiguous one pairwise; copying to C order first keeps
    the pairwise order, so a score never depends on how its input happens to be laid out.
    """
    return backend.get().row_mean(values)


def _goal_direction_error(rollouts: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """|θ_pred - θ_goal| at each end point, rad in [0, π], shape (K,)."""
    end = rollouts[:, -1]
    theta_goal = np.arctan2(goal[1] - end[:, 1], goal[0] - end[:, 0])
    return backend.get().wrapped_abs(end[:, 2] - theta_goal)


# ----------------------------------------------------------------- classic DWA
def heading(rollouts: np.ndarray, ctx: Cycle) -> np.ndarray:
    """Fox 1997 heading: π - |angle between end yaw and end->goal direction|, rad."""
    return np.pi - _goal_direction_error(rollouts, ctx.goal)


def clearance(rollouts: np.ndarray, ctx: Cycle) -> np.ndarray:
    """Clearance, capped at ``cap``, m. Option ``measure``:

    - ``"min_edge"``: the smallest robot-edge clearance along points 1..N (the common
      implementation, e.g. PythonRobotics' obstacle cost);
    - ``"free_arc"``: Fox 1997's dist, the arc length driven before the robot's disc
      first touches an obstacle (edge clearance 0, interpolated between points); the
      cap when it touches none within the horizon.
    """
    if ctx.options["measure"] == "free_arc":
        value = free_arc_length(rollouts, ctx.edge_clearance, ctx.params.dt)
    else:
        value = ctx.edge_clearance[:, 1:].min(axis=1)
    return np.minimum(value, ctx.options["cap"])


def free_arc_length(rollouts: np.ndarray, edge_clearance: np.ndarray, dt: float) -> np.ndarray:
    """Arc length from point 0 to the first contact (edge clearance <= 0), (K,), m; inf
    where the rollout touches nothing, 0 where the robot is in contact already."""
    lengths = np.abs(rollouts[:, 1:, 3]) * dt  # (K, N), distance driven in each period
    arc = cumulative_sum(lengths)  # distance to points 1..N
    contact = edge_clearance[:, 1:] <= 0.0
    first = np.argmax(contact, axis=1)  # period index of the first contact (0 if none)
    rows = np.arange(len(edge_clearance))
    before, after = edge_clearance[rows, first], edge_clearance[rows, first + 1]
    fraction = np.clip(before / np.maximum(before - after, 1e-12), 0.0, 1.0)
    start = np.where(first > 0, arc[rows, first - 1], 0.0)
    return np.where(contact[rows, first], start + fraction * lengths[rows, first], np.inf)


def velocity(rollouts: np.ndarray, ctx: Cycle) -> np.ndarray:
    """Fox 1997 velocity: the candidate's forward speed, m/s."""
    return rollouts[:, -1, 3]


# ---------------------------------------------------------------------- MC-DWA
def dual_heading(rollouts: np.ndarray, ctx: Cycle) -> np.ndarray:
    """H (Eq. 5-6): λ1 (π - Δθ_goal)/π + λ2 (π - Δθ_final)/π, dimensionless in [0, λ1+λ2]."""
    goal_error = _goal_direction_error(rollouts, ctx.goal)
    if ctx.path_heading is None:
        path_error = goal_error
    else:
        path_error = backend.get().wrapped_abs(rollouts[:, -1, 2] - ctx.path_heading)
    lambda_goal, lambda_path = ctx.options["lambda_goal"], ctx.options["lambda_path"]
    return (lambda_goal * (np.pi - goal_error) + lambda_path * (np.pi - path_error)) / np.pi


def goal_attraction(rollouts: np.ndarray, ctx: Cycle) -> np.ndarray:
    """G_att (Eq. 7): -exp(α · d_goal) of the end point (exponent capped at 700).

    d_goal is the straight distance to ``ctx.goal``; with option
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


def path_adherence(rollouts: np.ndarray, ctx: Cycle) -> np.ndarray:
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
        return -distance.max(axis=1)
    return -backend.get().polyline_distance_max(points, vertices)


def curvature_variation(rollouts: np.ndarray, ctx: Cycle) -> np.ndarray:
    """C_var (Eq. 12) over points t_1..t_N, 1/m.

    Option ``mode="y_only"`` is the paper's formula (second difference of y
    only, not rotation invariant); ``"rotation_invariant"`` uses the part of the
    (x, y) second difference perpendicular to the motion, so a straight line
    scores 0 at any speed profile and an arc of radius R scores about 1/R.
    """
    x, y = rollouts[:, 1:, 0], rollouts[:, 1:, 1]  # (K, N)
    ratio = backend.get().curvature_ratio(x, y, ctx.options["mode"] == "y_only", CURVATURE_EPS)
    return -row_mean(ratio)


def _jerk(column: int, rollouts: np.ndarray, ctx: Cycle) -> np.ndarray:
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


def jerk_linear(rollouts: np.ndarray, ctx: Cycle) -> np.ndarray:
    """J_v (Eq. 13) with the previous velocity prepended, m/s³."""
    return _jerk(0, rollouts, ctx)


def jerk_angular(rollouts: np.ndarray, ctx: Cycle) -> np.ndarray:
    """J_ω (Eq. 13) with the previous yaw rate prepended, rad/s³."""
    return _jerk(1, rollouts, ctx)


# ------------------------------------ deployed controllers: Nav2 DWB, ROS base_local_planner
INSCRIBED_COST, MAX_INFLATED_COST = 253.0, 252.0  # costmap_2d's cost values


def inflated_cost(centre_distance: np.ndarray, robot_radius: float, options) -> np.ndarray:
    """costmap_2d inflation: 253 within the inscribed radius, 252·exp(-s·(d - r)) out to
    the inflation radius, 0 beyond; d is the distance from the robot centre, m."""
    cost = MAX_INFLATED_COST * np.exp(-options["cost_scaling_factor"]
                                      * (centre_distance - robot_radius))
    cost[centre_distance > options["inflation_radius"]] = 0.0
    cost[centre_distance <= robot_radius] = INSCRIBED_COST
    return cost


def obstacle_cost(rollouts: np.ndarray, ctx: Cycle) -> np.ndarray:
    """-costmap cost of the rollout's poses 1..N, aggregated by option ``aggregation``:
    ``"last"`` (Nav2 DWB BaseObstacle, sum_scores false), ``"max"`` (ROS
    base_local_planner's occupancy cost) or ``"sum"``; cost units 0-253.

    A polygon robot: the cost of the cell under its centre, with the footprint's inscribed
    radius (costmap_2d's INSCRIBED_INFLATED_OBSTACLE); the centre distance includes the
    moving discs as the disc robot's does. base_local_planner takes the larger of that and
    the costliest cell under the footprint's outline, which is not modelled here (see
    DECISIONS, "Polygon footprint")."""
    footprint = getattr(ctx, "footprint", None)
    if footprint is not None and not footprint.is_disc:
        def centre_distance() -> np.ndarray:
            p = ctx.params
            times = (np.arange(rollouts.shape[1]) * p.dt if p.predict_obstacles else None)
            return World(ctx.grid, ctx.obstacles).clearance(rollouts[:, :, :2], times=times)

        centre = ctx.shared("centre_clearance", centre_distance)[:, 1:]
        cost = inflated_cost(centre, footprint.inscribed, ctx.options)
        aggregation = ctx.options["aggregation"]
        if aggregation == "last":
            return -cost[:, -1]
        return -(cost.max(axis=1) if aggregation == "max"
                 else np.ascontiguousarray(cost).sum(axis=1))
    centre = ctx.edge_clearance[:, 1:] + ctx.params.robot_radius  # (K, N)
    cost = inflated_cost(centre, ctx.params.robot_radius, ctx.options)
    aggregation = ctx.options["aggregation"]
    if aggregation == "last":
        return -cost[:, -1]
    return -(cost.max(axis=1) if aggregation == "max" else np.ascontiguousarray(cost).sum(axis=1))


def _distance_to_path(points: np.ndarray, ctx: Cycle) -> np.ndarray:
    vertices = ctx.local_polyline
    if len(vertices) == 0:
        return np.zeros(len(points))
    if len(vertices) == 1:
        return np.hypot(points[:, 0] - vertices[0, 0], points[:, 1] - vertices[0, 1])
    return project_onto_polyline(points, vertices)[0]


def _forward_point(rollouts: np.ndarray, distance: float) -> np.ndarray:
    end = rollouts[:, -1]
    return end[:, :2] + distance * np.column_stack([np.cos(end[:, 2]), np.sin(end[:, 2])])


def _near_goal(ctx: Cycle) -> bool:
    return bool(np.hypot(*(ctx.state[:2] - ctx.goal)) <= ctx.options["forward_point_distance"])


def path_distance(rollouts: np.ndarray, ctx: Cycle) -> np.ndarray:
    """-distance from the end pose to the local path, in ``cell_size`` units (DWB
    PathDist counts costmap cells; ROS base_local_planner with meter_scoring, metres)."""
    return -_distance_to_path(rollouts[:, -1, :2], ctx) / ctx.options["cell_size"]


def goal_distance(rollouts: np.ndarray, ctx: Cycle) -> np.ndarray:
    """-distance from the end pose to the local goal (the carrot, ``ctx.goal``), in
    ``cell_size`` units (DWB GoalDist, ROS goal_distance)."""
    end = rollouts[:, -1]
    return -np.hypot(end[:, 0] - ctx.goal[0], end[:, 1] - ctx.goal[1]) / ctx.options["cell_size"]


def path_align(rollouts: np.ndarray, ctx: Cycle) -> np.ndarray:
    """DWB PathAlign: :func:`path_distance` at a point ``forward_point_distance`` ahead of
    the end pose along its heading; 0 once the robot is that close to the goal."""
    if _near_goal(ctx):
        return np.zeros(rollouts.shape[0])
    ahead = _forward_point(rollouts, ctx.options["forward_point_distance"])
    return -_distance_to_path(ahead, ctx) / ctx.options["cell_size"]


def goal_align(rollouts: np.ndarray, ctx: Cycle) -> np.ndarray:
    """DWB GoalAlign: :func:`goal_distance` at the point ahead of the end pose."""
    if _near_goal(ctx):
        return np.zeros(rollouts.shape[0])
    ahead = _forward_point(rollouts, ctx.options["forward_point_distance"])
    return (-np.hypot(ahead[:, 0] - ctx.goal[0], ahead[:, 1] - ctx.goal[1])
            / ctx.options["cell_size"])


class _Trend:
    """DWB's CommandTrend for one velocity axis: the last non-zero sign and which sign is
    the only one allowed since it flipped."""

    def __init__(self) -> None:
        self.sign, self.positive_only, self.negative_only = 0, False, False

    def update(self, velocity: float) -> bool:
        """Record a command; True when this one flipped the sign (a flag was set)."""
        flipped = False
        if velocity < 0.0:
            if self.sign > 0:
                self.negative_only = flipped = True
            self.sign = -1
        elif velocity > 0.0:
            if self.sign < 0:
                self.positive_only = flipped = True
            self.sign = 1
        return flipped

    @property
    def flipped(self) -> bool:
        return self.positive_only or self.negative_only

    def to_list(self) -> list:
        return [self.sign, self.positive_only, self.negative_only]

    @classmethod
    def from_list(cls, values: list) -> _Trend:
        trend = cls()
        trend.sign, trend.positive_only, trend.negative_only = int(values[0]), \
            bool(values[1]), bool(values[2])
        return trend

    def margin(self, velocity: np.ndarray) -> np.ndarray:
        """>= 0 where ``velocity`` (K,) keeps the allowed sign (0 is always allowed)."""
        if self.positive_only:
            return velocity
        if self.negative_only:
            return -velocity
        return np.full(velocity.shape, np.inf)


class Oscillation(BaseTerm):
    """Nav2 DWB Oscillation: rejects a command that flips v or ω back after a sign flip.

    dwb_critics/src/oscillation.cpp: after each executed command (``debrief``) the sign
    of v, and of ω while |v| <= ``x_only_threshold``, is tracked; once a sign has flipped,
    only that new sign is allowed (a candidate of the other sign is illegal), until the
    robot has moved ``oscillation_reset_dist`` or turned ``oscillation_reset_angle`` from
    where the flip happened (or ``oscillation_reset_time`` passed, if >= 0). The score is
    0 for every candidate, as DWB's; the rejection is a margin (m/s or rad/s: the
    candidate's velocity along the allowed sign).
    """

    margin_unit = "m/s or rad/s"

    def __init__(self) -> None:
        self.reset()
        self._pose = np.zeros(3)
        self._anchor = np.zeros(3)  # DWB's prev_stationary_pose_
        self._since_anchor = 0.0  # s since the last flag was set
        self._dt = 0.0  # s, the control period of the cycle being planned

    def reset(self) -> None:
        self._v, self._yaw_rate = _Trend(), _Trend()

    def state(self) -> dict:
        return {"v": self._v.to_list(), "yaw_rate": self._yaw_rate.to_list(),
                "anchor": self._anchor.tolist(), "since_anchor": self._since_anchor}

    def restore(self, state) -> None:
        if state:
            self._v, self._yaw_rate = (_Trend.from_list(state["v"]),
                                       _Trend.from_list(state["yaw_rate"]))
            self._anchor = np.asarray(state["anchor"], dtype=float)
            self._since_anchor = float(state["since_anchor"])

    def prepare(self, cycle: Cycle) -> None:
        self._pose, self._dt = np.array(cycle.state[:3], dtype=float), cycle.params.dt

    def score(self, rollouts: np.ndarray, cycle: Cycle) -> np.ndarray:
        return np.zeros(rollouts.shape[0])

    def margin(self, rollouts: np.ndarray, cycle: Cycle) -> np.ndarray:
        command = rollouts[:, 1, 3:5]  # what each candidate executes this period
        return np.minimum(self._v.margin(command[:, 0]), self._yaw_rate.margin(command[:, 1]))

    def debrief(self, decision: Decision) -> None:
        v, yaw_rate = (float(x) for x in decision.command)
        flag_set = self._v.update(v)
        threshold = self.options["x_only_threshold"]
        if threshold < 0.0 or abs(v) <= threshold:
            flag_set |= self._yaw_rate.update(yaw_rate)
        self._since_anchor += self._dt
        if flag_set:
            self._anchor, self._since_anchor = self._pose.copy(), 0.0
        if (self._v.flipped or self._yaw_rate.flipped) and self._reset_available():
            self.reset()

    def _reset_available(self) -> bool:
        distance, angle, elapsed = (self.options["oscillation_reset_dist"],
                                    self.options["oscillation_reset_angle"],
                                    self.options["oscillation_reset_time"])
        moved = self._pose[:2] - self._anchor[:2]
        if distance >= 0.0 and float(moved @ moved) > distance * distance:
            return True
        if angle >= 0.0 and abs(float(wrap_angle(self._pose[2] - self._anchor[2]))) > angle:
            return True
        return elapsed >= 0.0 and self._since_anchor > elapsed


# ---------------------------------------------------------------------- E-DWA
def energy(rollouts: np.ndarray, ctx: Cycle) -> np.ndarray:
    """-E over the horizon with P = m g c_rr |v| + m |a v| + c_turn ω² per period: in J
    (option ``per="horizon"``), or per metre driven, J/m (``per="metre"``, the
    distance floored at 1 mm: standing still costs the most per metre)."""
    mass, dt = ctx.options["mass"], ctx.params.dt
    v = rollouts[:, :, 3]
    accel = np.diff(v, axis=1) / dt  # (K, N)
    v_next, yaw_rate = v[:, 1:], rollouts[:, 1:, 4]
    power = (mass * GRAVITY * ctx.options["rolling_coeff"] * np.abs(v_next)
             + mass * np.abs(accel * v_next) + ctx.options["turn_coeff"] * yaw_rate**2)
    joules = np.ascontiguousarray(power).sum(axis=1) * dt  # pairwise order, see row_mean
    if ctx.options["per"] == "metre":
        driven = np.ascontiguousarray(np.abs(v_next)).sum(axis=1) * dt
        return -joules / np.maximum(driven, ENERGY_MIN_DISTANCE)
    return -joules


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

_GOAL_SOURCE = Option("goal_source", "final", "choice", choices=GOAL_SOURCES,
                      help="what the term aims at: the final goal (literal), the last point "
                      "of P_local (a carrot on the global path), or with path_progress the "
                      "carrot, and for G_att the distance left along the path")
_PATH_HEADING = Option("path_heading", "global_final", "choice", choices=PATH_HEADINGS,
                       help="θ_final: last segment of the global path (literal), of the local "
                       "path segment, or the path's direction at the robot")

_CELL_SIZE = Option("cell_size", 0.05, min=1e-3, max=10.0, unit="m",
                    help="distance unit: the costmap cell the controller counts (Nav2's "
                    "local costmap: 0.05 m), or 1 for metres")
_FORWARD_POINT = Option("forward_point_distance", 0.1, min=0.0, max=5.0, unit="m",
                        help="the point ahead of the end pose that is scored")

BUILTIN_TERMS = (
    Term("heading", heading, "rad", source="Fox 1997", default_weight=2.0,
         options=(_GOAL_SOURCE,)),
    Term("clearance", clearance, "m", source="Fox 1997 dist (free arc) or min edge clearance",
         default_weight=0.2,
         options=(Option("cap", 2.0, min=0.1, max=50.0, unit="m", tunable=True,
                         help="clearance term saturates at this distance"),
                  Option("measure", "min_edge", "choice", choices=("min_edge", "free_arc"),
                         help="smallest edge clearance along the rollout, or Fox's free arc "
                         "length to the first contact"))),
    Term("velocity", velocity, "m/s", source="Fox 1997", default_weight=0.2),
    Term("dual_heading", dual_heading, "", source="Eq. 5-6",
         options=(Option("lambda_goal", 0.5, min=0.0, max=1.0, tunable=True,
                         help="λ1, goal direction part of H (Eq. 6)"),
                  Option("lambda_path", 0.5, min=0.0, max=1.0, tunable=True,
                         help="λ2, path direction part of H (Eq. 6)"),
                  _GOAL_SOURCE, _PATH_HEADING)),
    Term("goal_attraction", goal_attraction, "", source="Eq. 7",
         options=(Option("alpha", 0.5, min=0.0, max=5.0, unit="1/m", tunable=True,
                         help="α of G_att = -exp(α·d_goal) (Eq. 7)"), _GOAL_SOURCE)),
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
    Term("obstacle_cost", obstacle_cost, "cost", source="Nav2 DWB BaseObstacle, ROS occdist",
         options=(Option("inflation_radius", 0.55, min=0.0, max=10.0, unit="m",
                         help="costmap inflation radius (cost 0 beyond)"),
                  Option("cost_scaling_factor", 3.0, min=0.0, max=100.0, unit="1/m",
                         help="costmap inflation decay, cost = 252 exp(-s (d - r))"),
                  Option("aggregation", "last", "choice", choices=("last", "max", "sum"),
                         help="cost of the last pose (DWB), the largest (ROS) or the sum"))),
    Term("path_distance", path_distance, "cells", source="Nav2 DWB PathDist, ROS pdist",
         options=(_CELL_SIZE,)),
    Term("goal_distance", goal_distance, "cells", source="Nav2 DWB GoalDist, ROS gdist",
         options=(_CELL_SIZE, _GOAL_SOURCE)),
    Term("path_align", path_align, "cells", source="Nav2 DWB PathAlign",
         options=(_CELL_SIZE, _FORWARD_POINT, _GOAL_SOURCE)),
    Term("goal_align", goal_align, "cells", source="Nav2 DWB GoalAlign",
         options=(_CELL_SIZE, _FORWARD_POINT, _GOAL_SOURCE)),
    Term("oscillation", Oscillation, "", source="Nav2 DWB Oscillation",
         options=(Option("oscillation_reset_dist", 0.05, min=-1.0, max=10.0, unit="m",
                         help="distance from the flip after which both signs are allowed "
                         "again (< 0: never by distance)"),
                  Option("oscillation_reset_angle", 0.2, min=-1.0, max=6.3, unit="rad",
                         help="turn from the flip after which both signs are allowed again "
                         "(< 0: never by angle)"),
                  Option("oscillation_reset_time", -1.0, min=-1.0, max=3600.0, unit="s",
                         help="time after the flip after which both signs are allowed again "
                         "(< 0: never by time)"),
                  Option("x_only_threshold", 0.05, min=-1.0, max=5.0, unit="m/s",
                         help="ω flips count only while |v| is at most this (< 0: always)"))),
    Term("energy", energy, "J", source="E-DWA power model", default_weight=0.3,
         options=(Option("mass", 20.0, min=0.1, max=1000.0, unit="kg",
                         help="mass in the E-DWA power model"),
                  Option("rolling_coeff", 0.03, min=0.0, max=1.0,
                         help="rolling resistance coefficient in the power model"),
                  Option("turn_coeff", 5.0, min=0.0, max=1000.0, unit="W·s²/rad²",
                         help="turning power coefficient, P_turn = c·ω²"),
                  Option("per", "horizon", "choice", choices=("horizon", "metre"),
                         help="energy over the horizon (J) or per metre driven (J/m)"))),
)
for _term in BUILTIN_TERMS:
    register_term(_term, replace=True)
