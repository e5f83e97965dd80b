"""The five planners of the paper's Table II, each a preset of one loop.

A planner = parameter defaults + term weights (+ at most a small hook). The
loop is :meth:`Planner.step`: window -> sample -> rollout -> constraints ->
terms -> normalise/weight -> choose.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import numpy as np

from mcdwa.astar import astar
from mcdwa.dwa.evaluate import (
    Decision,
    as_obstacle_array,
    build_context,
    choose,
    normalise,
    rejection_reasons,
)
from mcdwa.dwa.params import ParameterError, Params
from mcdwa.dwa.terms import TERMS, CycleContext, term_values
from mcdwa.dwa.window import (
    braking_slack,
    constraint_masks,
    dynamic_window,
    fallback_command,
    rollout,
    sample_controls,
    step_lengths,
)
from mcdwa.geometry import wrap_angle
from mcdwa.maps.grid import GridMap

WeightRule = Callable[[CycleContext, dict[str, float]], dict[str, float]]


def _ramp(value: float, zero_at: float, one_at: float) -> float:
    """Linear membership: 0 at ``zero_at``, 1 at ``one_at``, clipped."""
    return float(np.clip((value - zero_at) / (one_at - zero_at), 0.0, 1.0))


# Fuzzy-DWA rule base: (firing strength from memberships) -> multipliers of the
# preset weights (heading, clearance, velocity). Zero-order Sugeno inference.
FUZZY_RULES = (
    ("obstacle near", (0.5, 3.0, 0.5)),
    ("obstacle far and aligned", (1.0, 0.5, 2.0)),
    ("obstacle far and heading off", (2.0, 0.5, 0.5)),
    ("goal close", (2.0, 1.0, 0.5)),
)


def fuzzy_weight_rule(ctx: CycleContext, weights: dict[str, float]) -> dict[str, float]:
    """Fuzzy-DWA: this cycle's heading / clearance / velocity weights.

    Inputs: obstacle distance from the robot's edge (near below 0.2 m, far
    above 1.5 m, linear between), goal distance (close below 1 m, far above
    4 m) and heading error to the goal (aligned below π/6, off above π/2).
    Each rule's firing strength (min for "and") weights its multipliers;
    the weighted mean multiplies the preset's weights.
    """
    state = ctx.state
    obstacle_distance = float(ctx.edge_clearance[0, 0])
    goal_distance = float(np.hypot(*(ctx.goal - state[:2])))
    heading_error = abs(float(wrap_angle(
        state[2] - np.arctan2(ctx.goal[1] - state[1], ctx.goal[0] - state[0]))))
    near = _ramp(obstacle_distance, 1.5, 0.2)
    off = _ramp(heading_error, np.pi / 6, np.pi / 2)
    close = _ramp(goal_distance, 4.0, 1.0)
    firing = np.array([near, min(1 - near, 1 - off), min(1 - near, off), close])
    multipliers = np.array([m for _, m in FUZZY_RULES])
    if firing.sum() <= 0:
        return dict(weights)
    blend = firing @ multipliers / firing.sum()
    out = dict(weights)
    for key, factor in zip(("heading", "clearance", "velocity"), blend, strict=True):
        if key in out:
            out[key] = out[key] * float(factor)
    return out


def span_floor(key: str, params: Params) -> float:
    floor = TERMS[key].span_floor
    return floor(params) if floor is not None else 0.0


@dataclass(frozen=True)
class Preset:
    description: str
    weights: MappingProxyType
    overrides: MappingProxyType
    weight_rule: WeightRule | None = None


_FOX = {"heading": 2.0, "clearance": 0.2, "velocity": 0.2}

PRESETS: MappingProxyType[str, Preset] = MappingProxyType({
    "dwa": Preset("Classic DWA (Fox et al. 1997): heading, clearance, velocity",
                  MappingProxyType(_FOX), MappingProxyType({})),
    "e-dwa": Preset("Energy-efficient DWA: classic terms plus an energy term from a power model",
                    MappingProxyType({**_FOX, "energy": 0.3}), MappingProxyType({})),
    "fuzzy-dwa": Preset("Fuzzy adaptive DWA: classic terms, weights set each cycle by fuzzy "
                        "rules on obstacle distance, goal distance and heading error",
                        MappingProxyType(_FOX), MappingProxyType({}), fuzzy_weight_rule),
    "pred-dwa": Preset("Predictive DWA: classic terms, moving obstacles predicted at constant "
                       "velocity and checked at matched time steps",
                       MappingProxyType(_FOX), MappingProxyType({"predict_obstacles": True})),
    "mc-dwa": Preset("MC-DWA: the paper's terms, window and weights, its open points read as "
                     "a path follower (ramped rollouts, G_att measured along the global path, "
                     "heading toward the path, rotation-invariant curvature, w_S shared by "
                     "its three smoothness sub-terms)",
                     MappingProxyType({"dual_heading": 1.0, "goal_attraction": 1.0,
                                       "path_adherence": 1.0, "curvature_variation": 1.0 / 3.0,
                                       "jerk_linear": 1.0 / 3.0, "jerk_angular": 1.0 / 3.0}),
                     MappingProxyType({"use_lateral_limit": True, "rollout_model": "ramp",
                                       "goal_source": "path_progress", "path_heading": "tangent",
                                       "curvature_mode": "rotation_invariant"})),
    "mc-dwa-literal": Preset("MC-DWA with every formula read literally: dual heading, goal "
                             "attraction, path adherence, curvature variation and jerk terms "
                             "(weight 1 each), constant-velocity rollouts, lateral limit",
                             MappingProxyType({"dual_heading": 1.0, "goal_attraction": 1.0,
                                               "path_adherence": 1.0,
                                               "curvature_variation": 1.0,
                                               "jerk_linear": 1.0, "jerk_angular": 1.0}),
                             MappingProxyType({"use_lateral_limit": True})),
})
# The paper's Table II compares these five; "mc-dwa-literal" is MC-DWA read literally.
PAPER_PLANNERS = ("dwa", "e-dwa", "fuzzy-dwa", "pred-dwa", "mc-dwa")


def as_state(state: Any) -> np.ndarray:
    """Validate a robot state [x, y, yaw, v, yaw_rate] (a 3-vector means v = ω = 0)."""
    array = np.asarray(state, dtype=float).ravel()
    if array.size == 3:
        array = np.concatenate([array, [0.0, 0.0]])
    if array.size != 5 or not np.all(np.isfinite(array)):
        raise ValueError(f"state must be 5 finite numbers [x, y, yaw, v, yaw_rate], got {state!r}")
    return array


def as_point(point: Any, name: str) -> np.ndarray:
    array = np.asarray(point, dtype=float).ravel()
    if array.size < 2 or array.size > 3 or not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite (x, y), got {point!r}")
    return array[:2]


def as_path(path: Any) -> np.ndarray | None:
    if path is None:
        return None
    array = np.asarray(path, dtype=float)
    if array.size == 0:
        return None
    if array.ndim != 2 or array.shape[1] != 2 or not np.all(np.isfinite(array)):
        raise ValueError(f"path must be finite points of shape (M, 2), got shape {array.shape}")
    return array


@dataclass(frozen=True)
class Planner:
    """A DWA variant: a name, validated parameters (weights included) and an optional hook."""

    name: str
    params: Params
    weight_rule: WeightRule | None = None

    @property
    def description(self) -> str:
        return PRESETS[self.name].description if self.name in PRESETS else self.name

    def with_params(self, **overrides: Any) -> Planner:
        """A copy with parameters (or term weights, by term key) changed and validated."""
        return Planner(self.name, self.params.replace(**overrides), self.weight_rule)

    def plan_path(self, grid: GridMap, start: Any, goal: Any) -> np.ndarray:
        """The global path this planner follows: A* inflated by radius + margin, kept
        ``path_clearance`` from obstacles where the map allows, smoothed.

        Returns
        -------
        path : ndarray of shape (M, 2), m
        """
        p = self.params
        return astar(grid, start, goal, clearance=p.robot_radius + p.safety_margin,
                     preferred_clearance=p.path_clearance)

    def step(self, state: Any, grid: GridMap, path: Any, goal: Any, *, obstacles: Any = None,
             history: Any = None) -> Decision:
        """Run one planning cycle.

        Parameters
        ----------
        state : array-like of shape (5,)
            [x, y, yaw, v, yaw_rate] (m, m, rad, m/s, rad/s).
        grid : GridMap
        path : ndarray of shape (M, 2) or None
            Global path; None disables path adherence and uses θ_goal for θ_final.
        goal : array-like of shape (2,)
        obstacles : ndarray of shape (J, 5), optional
            Moving obstacles [x, y, vx, vy, radius].
        history : ndarray of shape (H, 2), optional
            Previous [v, yaw_rate] of the robot, oldest first (for the jerk terms).

        Returns
        -------
        Decision
        """
        params = self.params
        state = as_state(state)
        goal = as_point(goal, "goal")
        path = as_path(path)
        obstacles = as_obstacle_array(obstacles)
        history = np.zeros((0, 2)) if history is None else np.asarray(history, float).reshape(-1, 2)

        window = dynamic_window(state, params)
        controls = sample_controls(window, params)
        ramp = ((params.accel_max, params.yaw_accel_max)
                if params.rollout_model == "ramp" else None)
        rollouts = rollout(state, controls, dt=params.dt, steps=params.steps, accel_limits=ramp)
        first_step = rollouts[:, 1, 3:5]  # what each candidate commands in this period
        ctx = build_context(state, rollouts, grid, path, goal, obstacles, history, params)
        constraints = constraint_masks(controls, rollouts, ctx.edge_clearance, state, params)
        admissible, rejected_by = rejection_reasons(constraints)

        weights = dict(params.weights)
        if self.weight_rule is not None:
            weights = self.weight_rule(ctx, weights)
        raw = term_values(rollouts, ctx, weights)
        normalised = {key: normalise(values, admissible, params.normalization,
                                     span_floor=span_floor(key, params))
                      for key, values in raw.items()}
        weighted = {k: weights[k] * normalised[k] for k in raw}
        total = np.sum(list(weighted.values()), axis=0) if weighted else np.zeros(len(controls))
        best, runner_up = choose(total, admissible)
        if best >= 0:
            command, status = first_step[best].copy(), "ok"
        else:
            slack = braking_slack(first_step[:, 0], ctx.edge_clearance, params,
                                  lengths=step_lengths(rollouts, params.dt))
            command = fallback_command(first_step, constraints, slack, state, params)
            status = "no_admissible"
        return Decision(
            planner=self.name, controls=controls, rollouts=rollouts, raw=raw,
            normalised=normalised, weighted=weighted, weights=weights, total=total,
            constraints=constraints, admissible=admissible, rejected_by=rejected_by,
            best=best, runner_up=runner_up, command=command, status=status, window=window,
            local_path=ctx.local_path, path_heading=ctx.path_heading)


PLANNER_NAMES = tuple(PRESETS)


def make_planner(name: str, **overrides: Any) -> Planner:
    """Build one of ``dwa``, ``e-dwa``, ``fuzzy-dwa``, ``pred-dwa``, ``mc-dwa``.

    ``overrides`` are parameter field names (``v_max=1.0``) or term keys
    (``path_adherence=2.0`` sets that weight); unknown names and out-of-range
    values raise :class:`ParameterError`.
    """
    if name not in PRESETS:
        raise ParameterError(f"unknown planner {name!r}; known: {', '.join(PLANNER_NAMES)}")
    preset = PRESETS[name]
    params = Params().replace(**preset.overrides, weights=preset.weights)
    if overrides:
        params = params.replace(**overrides)
    return Planner(name, params, preset.weight_rule)
