"""Nav2 MPPI's critics as terms of the one registry (``mcdwa.dwa.registry``).

Each critic is a :class:`~mcdwa.dwa.registry.BaseTerm` whose :meth:`MPPICritic.term`
returns Nav2's per-sample value *before* the weight, so that the critic's cost is
``(weight * term) ** cost_power`` exactly as in ``nav2_mppi_controller/src/critics/*.cpp``
(a Nav2 critic adds ``(term * weight_).pow(power_)`` to ``data.costs``). The registry's
``score`` (higher is better) is ``-term``, so a DWA planner can use a critic too.

Keys are Nav2's class names in snake_case with an ``mppi_`` prefix (``GoalCritic`` ->
``mppi_goal``, ``PathAlignCritic`` -> ``mppi_path_align``): unique in the registry next
to the DWA terms (``path_align`` and ``goal_distance`` exist already), and one glance
says which family a term comes from. Options keep Nav2's parameter names; defaults are
Nav2's (the README's; the bringup file changes a few, in the ``mppi`` preset).

What a critic reads, from a rollout batch (K, T+1, 5) [x, y, yaw, v, yaw_rate]: the
trajectory points 1..T (Nav2's ``data.trajectories``), their velocities (Nav2's
``data.state.vx`` / ``wz``) and, from the cycle, the robot state, the final goal, the
global path (pruned to Nav2's local plan, :func:`local_plan`), the grid and the moving
obstacles. The per-cycle values several critics share (the local plan, the furthest
reached path point, the validity of path points, the centre clearance of the rollout
points) are computed once per cycle through :meth:`mcdwa.dwa.evaluate.Cycle.shared`.

Departures from Nav2, all forced by the inputs: the costmap is the grid's exact
clearance turned into Nav2's inflation cost (:func:`inflation_cost`, inflation radius and
cost scaling factor as options of the costmap critics, the inscribed radius the robot
radius), with the moving obstacles as discs of their current position (a costmap
snapshot); our paths carry no orientations, so a path point's yaw is the direction of
its segment.
"""

from __future__ import annotations

import numpy as np

from mcdwa import backend
from mcdwa.dwa.evaluate import Cycle
from mcdwa.dwa.registry import TERMS, BaseTerm, Option, Term, register_term
from mcdwa.geometry import wrap_angle
from mcdwa.world import World

# the local plan: Nav2's PathHandler prunes the global plan to a window ahead of the robot
PRUNE_DISTANCE = 2.0  # m, controller_server PathHandler.prune_distance (bringup)
PATH_RESOLUTION = 0.05  # m, the costmap resolution Nav2's global planners output paths at
XY_GOAL_TOLERANCE = 0.25  # m, the bringup goal checker's (TwirlingCritic reads it)


# ----------------------------------------------------------------- shared per-cycle values
def resample_path(path: np.ndarray, spacing: float) -> np.ndarray:
    """Points every ``spacing`` m along a polyline (its first and last points kept).

    Returns
    -------
    ndarray of shape (P, 2)
    """
    if len(path) < 2:
        return np.asarray(path, float).reshape(-1, 2)
    steps = np.hypot(*np.diff(path, axis=0).T)
    along = np.concatenate([[0.0], np.cumsum(steps)])
    if along[-1] <= 0:
        return path[:1].copy()
    samples = np.append(np.arange(0.0, along[-1], spacing), along[-1])
    keep = np.concatenate([[True], np.diff(along) > 0])  # np.interp wants increasing xp
    return np.column_stack([np.interp(samples, along[keep], path[keep, 0]),
                            np.interp(samples, along[keep], path[keep, 1])])


class LocalPlan:
    """Nav2's ``data.path`` and ``state.local_path_length`` of one cycle.

    Attributes
    ----------
    points : ndarray of shape (P, 2), the pruned plan from the point nearest the robot
    yaws : ndarray of shape (P,), each point's segment direction, rad
    length : float, its length, m
    """

    def __init__(self, points: np.ndarray) -> None:
        self.points = points
        if len(points) >= 2:
            delta = np.diff(points, axis=0)
            yaws = np.arctan2(delta[:, 1], delta[:, 0])
            self.yaws = np.append(yaws, yaws[-1])
            self.length = float(np.hypot(delta[:, 0], delta[:, 1]).sum())
        else:
            self.yaws = np.zeros(len(points))
            self.length = 0.0

    @property
    def end(self) -> np.ndarray:
        return self.points[-1]


def local_plan(dense_path: np.ndarray | None, position: np.ndarray, *,
               prune_distance: float = PRUNE_DISTANCE) -> LocalPlan | None:
    """The plan the critics see: ``dense_path`` (already at the path resolution) from its
    point nearest ``position`` to ``prune_distance`` of path length ahead.
    None without a path."""
    if dense_path is None or len(dense_path) == 0:
        return None
    offsets = dense_path - position[None, :2]
    nearest = int(np.argmin(np.einsum("md,md->m", offsets, offsets)))
    ahead = dense_path[nearest:]
    if len(ahead) >= 2:
        along = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(ahead, axis=0).T))])
        ahead = ahead[:int(np.searchsorted(along, prune_distance, side="right"))]
    return LocalPlan(ahead)


def cycle_plan(cycle: Cycle) -> LocalPlan | None:
    """The cycle's local plan (computed once: the MPPI controller sets it; for any other
    cycle it is derived from ``cycle.path`` with the default resolution and pruning)."""
    def compute() -> LocalPlan | None:
        if cycle.path is None:
            return None
        return local_plan(resample_path(cycle.path, PATH_RESOLUTION), cycle.state)
    return cycle.shared("mppi_plan", compute)


def furthest_reached(cycle: Cycle, rollouts: np.ndarray, plan: LocalPlan) -> int:
    """utils::findPathFurthestReachedPoint: the largest, over the samples, index of the
    plan point nearest a trajectory's last point."""
    def compute() -> int:
        end = rollouts[:, -1, :2]
        gap = (end[:, None, 0] - plan.points[None, :, 0]) ** 2
        gap += (end[:, None, 1] - plan.points[None, :, 1]) ** 2
        return int(np.argmin(gap, axis=1).max())
    return cycle.shared("mppi_furthest", compute)


def centre_clearance(cycle: Cycle, points: np.ndarray) -> np.ndarray:
    """Distance from each point (..., 2) to the nearest blocked cell, map edge or moving
    obstacle disc (where it is now), m: what the costmap's inflation encodes."""
    distance = cycle.grid.clearance_at(points)
    for x, y, _, _, radius in cycle.obstacles:  # J is small; K x T is not
        gap = np.hypot(points[..., 0] - x, points[..., 1] - y) - radius
        np.minimum(distance, np.maximum(gap, 0.0), out=distance)
    return distance


def rollout_clearance(cycle: Cycle, rollouts: np.ndarray, step: int = 1) -> np.ndarray:
    """:func:`centre_clearance` of every ``step``-th trajectory point of 1..T, (K, S), once
    per cycle (a strided request reads the full one if some critic asked for it)."""
    if step == 1 or "mppi_clearance" in cycle._shared:
        full = cycle.shared("mppi_clearance",
                            lambda: centre_clearance(cycle, rollouts[:, 1:, :2]))
        return full[:, ::step]
    return cycle.shared(f"mppi_clearance_{step}", lambda: centre_clearance(
        cycle, rollouts[:, 1::step, :2]))


def path_valid(cycle: Cycle, plan: LocalPlan) -> np.ndarray:
    """utils::findPathCosts: plan points 0..P-2 that are neither lethal nor inscribed
    (centre clearance above the robot radius), (P-1,) bool."""
    return cycle.shared("mppi_path_valid", lambda: centre_clearance(
        cycle, plan.points[:-1]) > cycle.footprint.inscribed)


def collisions(cycle: Cycle, rollouts: np.ndarray, step: int, cost: np.ndarray,
               inflation_radius: float, scaling: float) -> np.ndarray:
    """Which strided trajectory points collide, (K, S) bool (CostCritic::inCollision).

    A disc robot (Nav2's ``consider_footprint: false``): a centre cost >= 253 (LETHAL,
    INSCRIBED; off the map too). A polygon robot (``consider_footprint: true``): a point
    whose centre cost reaches the cost at the circumscribed radius
    (``findCircumscribedCost``) is checked with the footprint itself (its margin to the
    nearest blocked cell or moving disc where it is now < 0: Nav2's ``footprintCostAtPose``
    is LETHAL); a lower centre cost cannot collide.
    """
    footprint = cycle.footprint
    if footprint.is_disc:
        return cost >= 253.0
    possible = float(inflation_cost(np.array(footprint.radius), footprint.inscribed,
                                    inflation_radius, scaling))
    hit = cost >= 254.0
    check = (cost >= max(possible, 1.0)) & ~hit
    if check.any():
        poses = rollouts[:, 1::step, :3][check]  # (N, 3)
        world = World(cycle.grid, cycle.obstacles[:, :5] * np.array([1, 1, 0, 0, 1]))
        hit[check] = world.footprint_clearance(poses, footprint) < 0.0
    return hit


def within(position: np.ndarray, point: np.ndarray, tolerance: float) -> bool:
    """utils::withinPositionGoalTolerance: strictly closer than ``tolerance``."""
    return float(np.hypot(*(np.asarray(position[:2]) - point[:2]))) < tolerance


def inflation_cost(distance: np.ndarray, radius: float, inflation_radius: float,
                   scaling: float) -> np.ndarray:
    """Nav2 ``InflationLayer::computeCost`` of centre distances to the nearest obstacle, m.

    254 inside an obstacle (d <= 0), 253 within the inscribed radius (d <= ``radius``),
    floor(252 exp(−``scaling`` (d − radius))) up to ``inflation_radius``, 0 beyond; same
    shape as ``distance``. numpy's exp on either backend (no transcendental function in a
    kernel), so both give the same bytes.
    """
    distance = np.asarray(distance, float)
    with np.errstate(over="ignore"):
        decayed = np.floor(252.0 * np.exp(-scaling * (distance - radius)))
    cost = np.where(distance > inflation_radius, 0.0, decayed)
    cost = np.where(distance <= radius, 253.0, cost)
    return np.where(distance <= 0.0, 254.0, cost)


def velocity_excess(rollouts: np.ndarray, low: float, high: float, dt: float) -> np.ndarray:
    """Σ_t (max(v − high, 0) + max(low − v, 0)) · dt over points 1..T of each rollout, (K,)
    (ConstraintCritic; PreferForwardCritic with low 0, high +inf). numpy on either backend
    (the same bytes on both)."""
    v = rollouts[:, 1:, 3]
    excess = np.maximum(low - v, 0.0)
    if np.isfinite(high):
        excess += np.maximum(v - high, 0.0)
    return excess.sum(axis=1) * dt


# ----------------------------------------------------------------- the critics
POWER = Option("cost_power", 1, "int", 1, 10, help="power applied to weight * term (Nav2)")


class MPPICritic(BaseTerm):
    """A Nav2 MPPI critic: :meth:`term` is the value before the weight; ``score = -term``.

    After :meth:`term`, ``fail`` says whether the critic found every sample in collision
    (Nav2's ``data.fail_flag``, set by the Cost and Obstacles critics).
    """

    fail = False
    collides: np.ndarray | None = None  # (K,) bool after term(): the Cost/Obstacles critics

    def term(self, rollouts: np.ndarray, cycle: Cycle) -> np.ndarray:
        raise NotImplementedError(f"{type(self).__name__}.term")

    def score(self, rollouts: np.ndarray, cycle: Cycle) -> np.ndarray:
        return -self.term(rollouts, cycle)

    @property
    def power(self) -> int:
        return int(self.options.get("cost_power", 1))


class ConstraintCritic(MPPICritic):
    """Σ_t (max(v - v_max, 0) + max(v_min - v, 0)) · model_dt (constraint_critic.cpp)."""

    def term(self, rollouts, cycle):
        p = cycle.params
        return velocity_excess(rollouts, p.v_min, p.v_max, p.dt)


class CostCritic(MPPICritic):
    """Σ over every ``trajectory_point_step``-th point of the inflation cost (critical_cost
    at near-collision points; collision_cost once a point collides), / (254 · points)
    (cost_critic.cpp: the weight is divided by 254 and by the strided point count)."""

    def term(self, rollouts, cycle):
        o = self.options
        clearance = rollout_clearance(cycle, rollouts, o["trajectory_point_step"])
        near_goal = within(cycle.state, cycle.goal, o["near_goal_distance"])
        cost = inflation_cost(clearance, cycle.footprint.inscribed, o["inflation_radius"],
                              o["cost_scaling_factor"])
        # a point collides as `collisions` says (a disc: >= 253, off-map too; a polygon:
        # its footprint); near-collision points cost critical_cost; near the goal only
        # collisions count
        point = np.where(cost >= o["near_collision_cost"], o["critical_cost"],
                         0.0 if near_goal else cost)
        out = np.empty(len(rollouts))
        stop = collisions(cycle, rollouts, o["trajectory_point_step"], cost,
                          o["inflation_radius"], o["cost_scaling_factor"])
        collides = backend.get().sum_before_first(np.ascontiguousarray(point),
                                                  np.ascontiguousarray(stop), out)
        self.fail, self.collides = bool(collides.all()), collides
        out[collides] = o["collision_cost"]
        return out / (254.0 * clearance.shape[1])


class ObstaclesCritic(MPPICritic):
    """critical_weight · (collision_cost, or Σ (margin - gap) where gap < margin) +
    repulsion_weight · (Σ (inflation_radius - gap) - its minimum over samples) / T
    (obstacles_critic.cpp; Nav2 has no cost_weight here: the term weight multiplies it all)."""

    def term(self, rollouts, cycle):
        o = self.options
        clearance = rollout_clearance(cycle, rollouts)
        near_goal = within(cycle.state, cycle.goal, o["near_goal_distance"])
        cost = inflation_cost(clearance, cycle.footprint.inscribed, o["inflation_radius"],
                              o["cost_scaling_factor"])
        counted = cost >= 1.0
        with np.errstate(divide="ignore"):  # the distance Nav2 reads back from the cost
            gap = (np.log(253.0) - np.log(np.maximum(cost, 1.0))) / o["cost_scaling_factor"]
        margin = o["collision_margin_distance"]
        critical_point = np.where(counted & (gap < margin), margin - gap, 0.0)
        repulsion_point = np.where(counted & (not near_goal), o["inflation_radius"] - gap, 0.0)
        stop = np.ascontiguousarray(collisions(cycle, rollouts, 1, cost, o["inflation_radius"],
                                               o["cost_scaling_factor"]))
        raw, repulsive = np.empty(len(rollouts)), np.empty(len(rollouts))
        sums = backend.get().sum_before_first
        collides = sums(np.ascontiguousarray(critical_point), stop, raw)
        sums(np.ascontiguousarray(repulsion_point), stop, repulsive)
        self.fail, self.collides = bool(collides.all()), collides
        raw[collides] = o["collision_cost"]
        normalised = (repulsive - repulsive.min()) / clearance.shape[1]
        return o["critical_weight"] * raw + o["repulsion_weight"] * normalised


class GoalCritic(MPPICritic):
    """Mean distance of the trajectory points to the plan's last point, once the local plan
    is at most ``threshold_to_consider`` long (goal_critic.cpp)."""

    def term(self, rollouts, cycle):
        plan = cycle_plan(cycle)
        length = plan.length if plan is not None else 0.0
        if length > self.options["threshold_to_consider"]:
            return np.zeros(len(rollouts))
        goal = plan.end if plan is not None else cycle.goal
        return np.hypot(rollouts[:, 1:, 0] - goal[0], rollouts[:, 1:, 1] - goal[1]).mean(axis=1)


class GoalAngleCritic(MPPICritic):
    """Mean |yaw - goal yaw| once the robot is within ``threshold_to_consider`` of the plan's
    end (goal_angle_critic.cpp); the goal yaw is the plan's last segment direction."""

    def term(self, rollouts, cycle):
        plan = cycle_plan(cycle)
        if plan is None or len(plan.points) < 2 or not within(
                cycle.state, plan.end, self.options["threshold_to_consider"]):
            return np.zeros(len(rollouts))
        return np.abs(wrap_angle(rollouts[:, 1:, 2] - plan.yaws[-1])).mean(axis=1)


class PathAlignCritic(MPPICritic):
    """Mean distance from every ``trajectory_point_step``-th trajectory point to the plan
    point at the same integrated distance (path_align_critic.cpp), once the local plan is
    ``threshold_to_consider`` long, the trajectories reach ``offset_from_furthest`` plan
    points and at most ``max_path_occupancy_ratio`` of the plan is blocked."""

    def term(self, rollouts, cycle):
        o = self.options
        zeros = np.zeros(len(rollouts))
        plan = cycle_plan(cycle)
        if plan is None or len(plan.points) < 3 or plan.length < o["threshold_to_consider"]:
            return zeros
        if furthest_reached(cycle, rollouts, plan) < o["offset_from_furthest"]:
            return zeros
        segments = len(plan.points) - 1
        distances = np.zeros(segments)  # integrated distance of plan points 0..P-2
        distances[1:] = np.cumsum(np.hypot(*np.diff(plan.points[:segments], axis=0).T))
        furthest = furthest_reached(cycle, rollouts, plan)
        beyond = np.flatnonzero((distances > o["occupancy_check_min_distance"])
                                & (np.arange(segments) >= furthest))
        beyond = beyond[beyond >= 1]
        check = int(beyond[0]) if len(beyond) else segments
        valid = path_valid(cycle, plan)
        invalid = np.cumsum(~valid[:check])
        if np.any((invalid / check > o["max_path_occupancy_ratio"]) & (invalid > 2)):
            return zeros
        strided = np.ascontiguousarray(rollouts[:, 1::o["trajectory_point_step"], :2])
        return backend.get().path_align(np.ascontiguousarray(strided[:, :, 0]),
                                        np.ascontiguousarray(strided[:, :, 1]),
                                        np.ascontiguousarray(plan.points[:segments, 0]),
                                        np.ascontiguousarray(plan.points[:segments, 1]),
                                        distances, np.ascontiguousarray(valid[:segments]))


class PathFollowCritic(MPPICritic):
    """Distance of each trajectory's last point to the first valid plan point
    ``offset_from_furthest`` beyond the furthest reached one, unless the robot is within
    ``threshold_to_consider`` of the goal (path_follow_critic.cpp)."""

    def term(self, rollouts, cycle):
        plan = cycle_plan(cycle)
        if plan is None or len(plan.points) < 2 or within(
                cycle.state, cycle.goal, self.options["threshold_to_consider"]):
            return np.zeros(len(rollouts))
        last = len(plan.points) - 1
        index = min(furthest_reached(cycle, rollouts, plan)
                    + self.options["offset_from_furthest"], last)
        valid = path_valid(cycle, plan)
        while index < last - 1 and not valid[index]:
            index += 1
        target = plan.points[index]
        return np.hypot(rollouts[:, -1, 0] - target[0], rollouts[:, -1, 1] - target[1])


def _reflect_toward(reference: np.ndarray, yaws: np.ndarray) -> np.ndarray:
    """utils::normalize_yaws_between_points: ``yaws``, turned by π where they point more
    than π/2 away from ``reference``."""
    return np.where(np.abs(wrap_angle(yaws - reference)) < np.pi / 2, yaws,
                    wrap_angle(yaws + np.pi))


class PathAngleCritic(MPPICritic):
    """|angle between each trajectory's last yaw and the direction from its last point to
    the plan point ``offset_from_furthest`` beyond the furthest reached|, when the robot
    points more than ``max_angle_to_furthest`` away from that point and is farther than
    ``threshold_to_consider`` from the goal (path_angle_critic.cpp; ``mode`` 0 forward,
    1 either direction, 2 the path's own direction)."""

    def term(self, rollouts, cycle):
        o = self.options
        zeros = np.zeros(len(rollouts))
        plan = cycle_plan(cycle)
        if plan is None or len(plan.points) < 2 or within(
                cycle.state, cycle.goal, o["threshold_to_consider"]):
            return zeros
        index = min(furthest_reached(cycle, rollouts, plan) + o["offset_from_furthest"],
                    len(plan.points) - 1)
        target, target_yaw = plan.points[index], plan.yaws[index]
        x, y, yaw = cycle.state[:3]
        bearing = np.arctan2(target[1] - y, target[0] - x)
        mode = int(o["mode"])
        if mode == 0:
            robot_angle = abs(wrap_angle(bearing - yaw))
        elif mode == 1:
            robot_angle = min(abs(wrap_angle(bearing - yaw)),
                              abs(wrap_angle(bearing - (yaw + np.pi))))
        else:
            robot_angle = abs(wrap_angle(_reflect_toward(target_yaw, bearing) - yaw))
        if robot_angle < o["max_angle_to_furthest"]:
            return zeros
        last = rollouts[:, -1]
        bearings = np.arctan2(target[1] - last[:, 1], target[0] - last[:, 0])
        if mode == 1:
            bearings = _reflect_toward(last[:, 2], bearings)
        elif mode == 2:
            bearings = _reflect_toward(target_yaw, bearings)
        return np.abs(wrap_angle(bearings - last[:, 2]))


class PreferForwardCritic(MPPICritic):
    """Σ_t max(-v, 0) · model_dt once the local plan is ``threshold_to_consider`` long
    (prefer_forward_critic.cpp)."""

    def term(self, rollouts, cycle):
        plan = cycle_plan(cycle)
        if plan is None or plan.length < self.options["threshold_to_consider"]:
            return np.zeros(len(rollouts))
        return velocity_excess(rollouts, 0.0, np.inf, cycle.params.dt)  # Σ_t max(-v, 0) dt


class TwirlingCritic(MPPICritic):
    """Mean |yaw_rate|, unless the robot is within the goal checker's xy tolerance of the
    goal (twirling_critic.cpp)."""

    def term(self, rollouts, cycle):
        if within(cycle.state, cycle.goal, self.options["xy_goal_tolerance"]):
            return np.zeros(len(rollouts))
        return np.abs(rollouts[:, 1:, 4]).mean(axis=1)


def _threshold(default: float, text: str) -> Option:
    return Option("threshold_to_consider", default, "float", 0.0, 100.0, unit="m", help=text)


_COSTMAP = (Option("inflation_radius", 0.70, "float", 0.0, 20.0, unit="m",
                   help="costmap inflation radius (bringup inflation_layer)"),
            Option("cost_scaling_factor", 3.0, "float", 0.01, 100.0, unit="1/m",
                   help="costmap inflation decay (bringup inflation_layer)"))

CRITICS: tuple[Term, ...] = (
    Term("mppi_constraint", ConstraintCritic, "m", source="Nav2 MPPI ConstraintCritic",
         default_weight=4.0, options=(POWER,)),
    Term("mppi_cost", CostCritic, "", source="Nav2 MPPI CostCritic", default_weight=3.81,
         options=(POWER, *_COSTMAP,
                  Option("critical_cost", 300.0, "float", 0.0, 1e7,
                         help="cost of a near-collision point"),
                  Option("near_collision_cost", 253.0, "float", 1.0, 255.0,
                         help="costmap cost from which a point is near collision"),
                  Option("collision_cost", 1e6, "float", 0.0, 1e9,
                         help="cost of a colliding trajectory"),
                  Option("near_goal_distance", 0.5, "float", 0.0, 100.0, unit="m",
                         help="within this of the goal the repulsive cost is off"),
                  Option("trajectory_point_step", 2, "int", 1, 1000,
                         help="every n-th trajectory point is scored"))),
    Term("mppi_obstacles", ObstaclesCritic, "", source="Nav2 MPPI ObstaclesCritic",
         default_weight=1.0,
         options=(POWER, *_COSTMAP,
                  Option("critical_weight", 20.0, "float", 0.0, 1e6, tunable=True,
                         help="weight of the near-collision term"),
                  Option("repulsion_weight", 1.5, "float", 0.0, 1e6, tunable=True,
                         help="weight of the repulsion within the inflation radius"),
                  Option("collision_cost", 1e5, "float", 0.0, 1e9,
                         help="cost of a colliding trajectory"),
                  Option("collision_margin_distance", 0.10, "float", 0.0, 10.0, unit="m",
                         help="margin from collision with a severe penalty"),
                  Option("near_goal_distance", 0.5, "float", 0.0, 100.0, unit="m",
                         help="within this of the goal the repulsion is off"))),
    Term("mppi_goal", GoalCritic, "m", source="Nav2 MPPI GoalCritic", default_weight=5.0,
         options=(POWER, _threshold(1.4, "local plan length below which it applies"))),
    Term("mppi_goal_angle", GoalAngleCritic, "rad", source="Nav2 MPPI GoalAngleCritic",
         default_weight=3.0,
         options=(POWER, _threshold(0.5, "robot-goal distance below which it applies"))),
    Term("mppi_path_align", PathAlignCritic, "m", source="Nav2 MPPI PathAlignCritic",
         default_weight=10.0,
         options=(POWER, _threshold(0.5, "local plan length from which it applies"),
                  Option("offset_from_furthest", 20, "int", 0, 10000,
                         help="plan points the trajectories must reach"),
                  Option("max_path_occupancy_ratio", 0.07, "float", 0.0, 1.0,
                         help="largest blocked share of the plan it tolerates"),
                  Option("occupancy_check_min_distance", 2.0, "float", 0.0, 100.0, unit="m",
                         help="plan length checked for blocked points"),
                  Option("trajectory_point_step", 4, "int", 1, 1000,
                         help="every n-th trajectory point is scored"))),
    Term("mppi_path_follow", PathFollowCritic, "m", source="Nav2 MPPI PathFollowCritic",
         default_weight=5.0,
         options=(POWER, _threshold(1.4, "robot-goal distance from which it applies"),
                  Option("offset_from_furthest", 6, "int", 0, 10000,
                         help="plan points beyond the furthest reached"))),
    Term("mppi_path_angle", PathAngleCritic, "rad", source="Nav2 MPPI PathAngleCritic",
         default_weight=2.2,
         options=(POWER, _threshold(0.5, "robot-goal distance from which it applies"),
                  Option("offset_from_furthest", 4, "int", 0, 10000,
                         help="plan points beyond the furthest reached"),
                  Option("max_angle_to_furthest", 0.785398, "float", 0.0, 3.1416, unit="rad",
                         help="robot-to-point angle from which it applies"),
                  Option("mode", 0, "int", 0, 2,
                         help="0 forward preference, 1 no preference, 2 path orientations"))),
    Term("mppi_prefer_forward", PreferForwardCritic, "m", source="Nav2 MPPI PreferForwardCritic",
         default_weight=5.0,
         options=(POWER, _threshold(0.5, "local plan length from which it applies"))),
    Term("mppi_twirling", TwirlingCritic, "rad/s", source="Nav2 MPPI TwirlingCritic",
         default_weight=10.0,
         options=(POWER, Option("xy_goal_tolerance", XY_GOAL_TOLERANCE, "float", 0.0, 100.0,
                                unit="m", help="goal checker tolerance; off within it"))),
)


def register_critics() -> None:
    """Register every critic (idempotent)."""
    for term in CRITICS:
        if TERMS.get(term.key) is not term:
            register_term(term, replace=True)


register_critics()
