"""Hard constraints as a registry: each one is a margin, and admissible means margin >= 0.

A :class:`Constraint` owns one function ``margin(cycle) -> (K,)`` in its own unit
(m, s, m/s², ...): positive is room to spare, negative the amount by which the
candidate breaks it. Everything else derives from that one array per constraint:
the masks of the :class:`~mcdwa.dwa.evaluate.Decision` (``margin >= 0``),
``rejected_by`` (the first constraint, in registration order, with a negative
margin), the single-candidate margins of the playground's Inspect tab
(:func:`mcdwa.dwa.margins.constraint_margins`), the fallback command when nothing is
admissible (:func:`fallback_command`) and the viewer's colours.

Built in, in the order a rejection is attributed: ``kinematic`` (V_kin, Eq. 1),
``dynamic`` (V_dyn, Eq. 2), ``lateral`` (V_lat, Eq. 15), ``collision`` and
``braking`` (V_safe, Eq. 3). :func:`register_constraint` adds one from outside
(attributed after these). A score term may also impose a constraint of its own
(DWB's Oscillation critic rejects trajectories): its ``margin`` method is evaluated
for the planners that use the term, after the registered constraints.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import TYPE_CHECKING

import numpy as np

from mcdwa import backend
from mcdwa.dwa.params import ParameterError
from mcdwa.dwa.registry import KEY_PATTERN, TERMS, checked_batch
from mcdwa.dwa.window import braking_slack, cumulative_sum, reach_time, step_lengths

if TYPE_CHECKING:
    from mcdwa.dwa.evaluate import Cycle

TOLERANCE = 1e-9  # limits are kept to within this (m/s, rad/s, m/s², m), as before


def strictly_positive(value: np.ndarray) -> np.ndarray:
    """A margin for "``value`` > 0": >= 0 exactly where ``value`` > 0 (the next float
    below ``value``, which is 0 for the smallest positive float and < 0 at 0)."""
    return np.nextafter(value, -np.inf)


@dataclass(frozen=True)
class Constraint:
    """A hard constraint: its key, margin function, unit and one-line description.

    Parameters
    ----------
    key : str
        snake_case; the name in ``Decision.constraints``, ``rejected_by``, the REST
        ``rejected_counts`` and the viewer's colour key.
    margin : callable(cycle) -> ndarray of shape (K,)
        In ``unit``; a candidate satisfies the constraint where it is >= 0. May be +inf
        (nothing to keep), never NaN.
    unit : str
    description : str
        What the margin measures, for the Inspect tab.
    fallback_may_break : bool
        When no candidate is admissible, the fallback command may break this constraint
        (the least): V_safe only, among the built-in ones.
    color : tuple of 3 ints, optional
        RGB for the viewer's "rejected by" colouring; a palette colour if None.
    """

    key: str
    margin: Callable[[Cycle], np.ndarray]
    unit: str = ""
    description: str = ""
    fallback_may_break: bool = False
    color: tuple[int, int, int] | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.key, str) or not KEY_PATTERN.match(self.key):
            raise ParameterError(f"constraint key {self.key!r} must be snake_case")
        if not callable(self.margin):
            raise ParameterError(f"constraint {self.key}: margin must be callable")

    def evaluate(self, cycle: Cycle) -> np.ndarray:
        """The margins, checked: shape (K,), no NaN; ConstraintError naming it otherwise."""
        return checked_margin(self.key, self.margin(cycle), len(cycle.controls))

    def to_dict(self) -> dict:
        return {"key": self.key, "unit": self.unit, "description": self.description,
                "fallback_may_break": self.fallback_may_break}


class ConstraintError(ValueError):
    """A constraint's margin has the wrong shape or NaN; the message names it."""


def checked_margin(key: str, values: object, count: int) -> np.ndarray:
    """``values`` as a float array of shape (count,) without NaN (inf allowed), else
    ConstraintError naming the constraint."""
    return checked_batch(values, count, what=f"constraint {key}", error=ConstraintError,
                         allow_inf=True)


# ----------------------------------------------------------------- built-in margins
def kinematic_margin(cycle: Cycle) -> np.ndarray:
    """V_kin (Eq. 1): distance to the nearest velocity limit, as a fraction of that
    axis' range (0 at a limit, 0.5 in the middle; a zero range counts as 1e-9)."""
    p, v, yaw_rate = cycle.params, cycle.controls[:, 0], cycle.controls[:, 1]
    v_span = max(p.v_max - p.v_min, TOLERANCE)
    w_span = max(p.yaw_rate_max - p.yaw_rate_min, TOLERANCE)
    return backend.get().limit_margin(v, yaw_rate, (p.v_min, p.v_max, v_span, p.yaw_rate_min,
                                                    p.yaw_rate_max, w_span), TOLERANCE)


def dynamic_margin(cycle: Cycle) -> np.ndarray:
    """V_dyn (Eq. 2): the window time minus the time the larger velocity change takes at
    the acceleration limits, s."""
    p, state = cycle.params, cycle.state
    reach = reach_time(p)
    return backend.get().change_margin(
        cycle.controls[:, 0], cycle.controls[:, 1], (float(state[3]), float(state[4])),
        (p.accel_max * reach + TOLERANCE, p.yaw_accel_max * reach + TOLERANCE),
        (p.accel_max, p.yaw_accel_max))


def lateral_margin(cycle: Cycle) -> np.ndarray:
    """V_lat (Eq. 15): a_lat minus the largest |v·ω| along the rollout, m/s² (+inf while
    ``use_lateral_limit`` is off)."""
    p, rollouts = cycle.params, cycle.rollouts
    if not p.use_lateral_limit:
        return np.full(len(rollouts), np.inf)
    centripetal = backend.get().peak_abs_product(rollouts[:, 1:, 3], rollouts[:, 1:, 4])
    return p.lateral_accel_max + TOLERANCE - centripetal


def collision_margin(cycle: Cycle) -> np.ndarray:
    """The smallest robot-edge clearance where a contact counts, m (>= 0 only if > 0).

    A contact at rollout point i >= 1 counts when i = 1 (the first period is executed
    whatever follows) or when the robot would still be moving as it sets out for point i:
    the distance to point i-1 is less than the stopping distance ``v·dt + v²/(2 a_max)``
    (Fox 1997: a rollout that hits something later is admissible, the robot brakes
    first); with ``collision_horizon="full"`` (Nav2 DWB, ROS base_local_planner)
    anywhere on the rollout. The first period must also be clear along its whole segment:
    the lower bound ``cycle.first_period_clearance`` (static cells and moving obstacles
    at their reported speed) must be positive (rollout point 1 is the simulator's step bit
    for bit, :mod:`mcdwa.motion`, so no slack is needed).
    """
    p = cycle.params
    nearest = backend.get().collision_nearest(
        cycle.edge_clearance, cycle.step_lengths, cycle.arc_lengths, cycle.rollouts[:, 1, 3],
        p.accel_max, p.collision_horizon == "full", cycle.first_period_clearance)
    return strictly_positive(nearest)


def braking_margin(cycle: Cycle) -> np.ndarray:
    """V_safe (Eq. 3): free distance minus the distance needed to stop, m
    (:func:`mcdwa.dwa.window.braking_slack`)."""
    slack = braking_slack(cycle.rollouts[:, 1, 3], cycle.edge_clearance, cycle.params,
                          lengths=cycle.step_lengths, arc=cycle.arc_lengths)
    return slack + TOLERANCE


BUILTIN_CONSTRAINTS = (
    Constraint("kinematic", kinematic_margin, "of range",
               "distance to the nearest velocity limit (fraction of that axis' range)",
               color=(140, 86, 75)),
    Constraint("dynamic", dynamic_margin, "s",
               "time to spare reaching the velocity within the window time",
               color=(60, 60, 60)),
    Constraint("lateral", lateral_margin, "m/s²",
               "lateral_accel_max minus the largest |v·ω| along the rollout",
               color=(247, 129, 191)),
    Constraint("collision", collision_margin, "m",
               "smallest edge clearance where a contact counts (before the robot could stop, "
               "and along the first period's segment)", color=(214, 39, 40)),
    Constraint("braking", braking_margin, "m",
               "free distance minus the distance needed to stop", fallback_may_break=True,
               color=(255, 127, 14)),
)

_CONSTRAINTS: dict[str, Constraint] = {c.key: c for c in BUILTIN_CONSTRAINTS}
#: Every registered constraint, key -> Constraint, in attribution order (a live view).
CONSTRAINTS: Mapping[str, Constraint] = MappingProxyType(_CONSTRAINTS)


def register_constraint(constraint: Constraint, *, replace: bool = False) -> Constraint:
    """Add a constraint to every planner (attributed after those registered before it)."""
    if not isinstance(constraint, Constraint):
        raise TypeError(f"register_constraint expects a mcdwa.Constraint, got "
                        f"{type(constraint).__name__}")
    if constraint.key in TERMS:
        raise ParameterError(f"constraint key {constraint.key!r} is already a score term")
    if constraint.key in _CONSTRAINTS and not replace:
        raise ParameterError(f"a constraint {constraint.key!r} is already registered; "
                             "pass replace=True")
    _CONSTRAINTS[constraint.key] = constraint
    return constraint


def unregister_constraint(key: str) -> None:
    """Remove a constraint (for tests and interactive use); built-in ones stay."""
    if key not in {c.key for c in BUILTIN_CONSTRAINTS}:
        _CONSTRAINTS.pop(key, None)


# ----------------------------------------------------------------- from margins
def admissibility(margins: Mapping[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """(admissible (K,) bool, rejected_by (K,) str) from the margins, in their order.

    ``rejected_by`` names the first constraint with a negative margin ("" if none).
    """
    keys = list(margins)
    if keys:  # 1 + index of the first broken one, 0 if none
        stacked = np.empty((len(keys), len(margins[keys[0]])))  # np.stack, without its checks
        for row, key in zip(stacked, keys, strict=True):
            row[...] = margins[key]
        first = backend.get().first_negative(stacked)
    else:
        first = np.zeros(0, dtype=np.intp)
    width = max((len(key) for key in keys), default=1)
    return first == 0, np.array(["", *keys], dtype=f"<U{width}")[first]


def fallback_command(cycle: Cycle, margins: Mapping[str, np.ndarray],
                     constraints: Mapping[str, Constraint]) -> np.ndarray:
    """The command when no candidate is admissible, ndarray of shape (2,).

    Among the candidates that break only constraints the fallback may break (V_safe),
    the one whose worst such margin is largest (the smallest braking deficit); if there
    is none, brake both velocities toward 0 as fast as the limits allow.
    """
    first_step = cycle.rollouts[:, 1, 3:5]
    usable = np.ones(len(first_step), dtype=bool)
    breakable = np.full(len(first_step), np.inf)
    for key, margin in margins.items():
        constraint = constraints.get(key)
        if constraint is not None and constraint.fallback_may_break:
            np.minimum(breakable, margin, out=breakable)
        else:
            usable &= margin >= 0
    if usable.any():
        return first_step[int(np.argmax(np.where(usable, breakable, -np.inf)))].copy()
    # Head for standstill, or for the nearest allowed velocity when 0 is outside the limits.
    p, state = cycle.params, cycle.state
    v0, yaw_rate0 = float(state[3]), float(state[4])
    v_target = float(np.clip(0.0, p.v_min, p.v_max))
    w_target = float(np.clip(0.0, p.yaw_rate_min, p.yaw_rate_max))
    dv, dw = p.accel_max * p.dt, p.yaw_accel_max * p.dt
    return np.array([v0 + np.clip(v_target - v0, -dv, dv),
                     yaw_rate0 + np.clip(w_target - yaw_rate0, -dw, dw)])


def constraint_specs() -> dict[str, dict]:
    """Key -> {unit, description, fallback_may_break} of every registered constraint."""
    return {key: c.to_dict() for key, c in _CONSTRAINTS.items()}


def step_arc(rollouts: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """(lengths (K, N), arc (K, N)): distance driven in each period and to points 1..N, m."""
    lengths = step_lengths(rollouts, dt)
    return lengths, cumulative_sum(lengths)
