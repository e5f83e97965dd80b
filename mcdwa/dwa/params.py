"""The one parameter model of the robot, the window, sampling and the use of the global path.

Every field carries its range, unit, group and a one-line help text in its
dataclass metadata; the CLI ``--set``, the REST schema and the viewer's
sliders are generated from :func:`mcdwa.dwa.registry.parameter_specs`, which
adds each registered term's own options. Defaults are the paper's Table I.
Score terms own their options and default weights (:mod:`mcdwa.dwa.registry`);
a planner's weights live in its term list, not here.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

MAX_CANDIDATES = 20_000  # K limit: v_samples * yaw_rate_samples
MAX_STEPS_PER_ROLLOUT = 200  # N limit: horizon / dt


class ParameterError(ValueError):
    """A parameter is unknown or out of range; the message names it and the allowed range."""


def _num(default, lo, hi, unit, group, help_text, *, integer=False):
    kind = "int" if integer else "float"
    return field(default=default, metadata=MappingProxyType(
        dict(kind=kind, min=lo, max=hi, unit=unit, group=group, help=help_text)))


def _choice(default, choices, group, help_text):
    return field(default=default, metadata=MappingProxyType(
        dict(kind="choice", choices=tuple(choices), unit="", group=group, help=help_text)))


def _flag(default, group, help_text):
    return field(default=default, metadata=MappingProxyType(
        dict(kind="bool", unit="", group=group, help=help_text)))


@dataclass(frozen=True)
class Params:
    """Planner parameters (SI units, radians). Build with :meth:`replace` to validate."""

    # --- Table I: time and robot limits
    dt: float = _num(0.1, 0.01, 1.0, "s", "time", "control period / rollout time step Δt")
    horizon: float = _num(2.0, 0.3, 10.0, "s", "time", "rollout horizon T")
    v_min: float = _num(0.0, -2.0, 5.0, "m/s", "limits", "minimum linear velocity")
    v_max: float = _num(2.0, 0.0, 5.0, "m/s", "limits", "maximum linear velocity")
    yaw_rate_min: float = _num(-1.57, -6.0, 0.0, "rad/s", "limits", "minimum angular velocity")
    yaw_rate_max: float = _num(1.57, 0.0, 6.0, "rad/s", "limits", "maximum angular velocity")
    accel_max: float = _num(0.4, 0.01, 10.0, "m/s²", "limits",
                            "maximum linear acceleration (and braking deceleration)")
    yaw_accel_max: float = _num(0.78, 0.01, 20.0, "rad/s²", "limits",
                                "maximum angular acceleration")
    lateral_accel_max: float = _num(1.0, 0.05, 20.0, "m/s²", "limits",
                                    "maximum lateral acceleration a_lat, |v·ω| ≤ a_lat (Eq. 15)")
    robot_radius: float = _num(0.4, 0.01, 5.0, "m", "limits", "robot disc radius")
    safety_margin: float = _num(0.2, 0.0, 5.0, "m", "limits",
                                "extra clearance kept from obstacles (A* inflation, braking)")
    path_clearance: float = _num(1.0, 0.0, 10.0, "m", "limits",
                                 "global path keeps this centre distance from obstacles where "
                                 "the map allows (A* cost; at least radius + margin)")
    # --- sampling of the dynamic window
    v_samples: int = _num(20, 1, 200, "", "sampling", "linear velocity samples", integer=True)
    yaw_rate_samples: int = _num(40, 1, 400, "", "sampling", "angular velocity samples",
                                 integer=True)
    rollout_model: str = _choice("constant", ("constant", "ramp"), "sampling",
                                 "candidates held constant from the first period over a window "
                                 "of one Δt (DWA, Eq. 2), or ramped at the acceleration limits "
                                 "toward targets reachable within the horizon")
    # --- window constraints
    use_lateral_limit: bool = _flag(False, "constraints", "apply V_lat, |v·ω| ≤ a_lat (Eq. 15-16)")
    braking_check: str = _choice("arc", ("arc", "min_clearance"), "constraints",
                                 "V_safe distance: arc length to the first conflict (Fox) or "
                                 "the literal minimum clearance along the rollout (Eq. 3)")
    collision_horizon: str = _choice("stopping", ("stopping", "full"), "constraints",
                                     "a contact on the rollout rejects the candidate if it "
                                     "comes before the robot could stop (Fox 1997), or anywhere "
                                     "on the horizon (Nav2 DWB, ROS base_local_planner)")
    predict_obstacles: bool = _flag(False, "constraints",
                                    "predict moving obstacles at matched time steps "
                                    "(constant velocity) instead of a snapshot")
    # --- evaluation and the local path segment (shared by several terms)
    normalization: str = _choice("minmax", ("minmax", "sum", "none"), "evaluation",
                                 "how raw terms are normalised across admissible candidates")
    path_points: int = _num(40, 2, 2000, "", "path",
                            "M, points in the local path segment P_local (Eq. 10)", integer=True)

    @property
    def steps(self) -> int:
        """N, rollout steps = horizon / dt."""
        return int(round(self.horizon / self.dt))

    @property
    def candidates(self) -> int:
        """K, candidate count = v_samples * yaw_rate_samples."""
        return self.v_samples * self.yaw_rate_samples

    def replace(self, **overrides: Any) -> Params:
        """A validated copy with some fields changed; ParameterError names an unknown field."""
        specs = {f.name: f for f in dataclasses.fields(self)}
        changes: dict[str, Any] = {}
        for key, value in overrides.items():
            if key not in specs:
                raise ParameterError(f"unknown parameter {key!r}; known: "
                                     f"{', '.join(sorted(specs))}")
            changes[key] = coerce(key, value, specs[key].metadata)
        params = dataclasses.replace(self, **changes)
        params.validate()
        return params

    def validate(self) -> None:
        """Check cross-field consistency; raise ParameterError naming the fields."""
        for f in dataclasses.fields(self):
            coerce(f.name, getattr(self, f.name), f.metadata)
        if self.v_min > self.v_max:
            raise ParameterError(f"v_min = {self.v_min} must be <= v_max = {self.v_max}")
        if self.yaw_rate_min > self.yaw_rate_max:
            raise ParameterError(f"yaw_rate_min = {self.yaw_rate_min} must be <= "
                                 f"yaw_rate_max = {self.yaw_rate_max}")
        if not 3 <= self.steps <= MAX_STEPS_PER_ROLLOUT:
            raise ParameterError(f"horizon / dt = {self.horizon} / {self.dt} gives "
                                 f"{self.steps} rollout steps; allowed 3..{MAX_STEPS_PER_ROLLOUT}")
        if self.candidates > MAX_CANDIDATES:
            raise ParameterError(f"v_samples * yaw_rate_samples = {self.candidates} candidates "
                                 f"exceeds the limit of {MAX_CANDIDATES}")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready copy of every field."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}


def field_specs() -> dict[str, dict[str, Any]]:
    """Field name -> {kind, default, min, max, choices, unit, group, help} of every field."""
    defaults = Params()
    return {f.name: {"default": getattr(defaults, f.name), **f.metadata}
            for f in dataclasses.fields(Params)}


WEIGHT_RANGE = (0.0, 100.0)
WEIGHT_SLIDER_MAX = 10.0  # the GUI slider's end; larger weights are set through the API or CLI


def check_weight(name: str, weight: Any) -> float:
    """A term weight as a float in :data:`WEIGHT_RANGE`; ParameterError naming ``name``."""
    if isinstance(weight, bool):
        raise ParameterError(f"weight {name} = {weight!r} must be a number in "
                             f"[{WEIGHT_RANGE[0]}, {WEIGHT_RANGE[1]}]")
    try:
        value = float(weight)
    except (TypeError, ValueError, OverflowError):
        raise ParameterError(f"weight {name} = {_short(weight)} is not a number in "
                             f"[{WEIGHT_RANGE[0]}, {WEIGHT_RANGE[1]}]") from None
    lo, hi = WEIGHT_RANGE
    if not (math.isfinite(value) and lo <= value <= hi):
        raise ParameterError(f"weight {name} = {_short(weight)} is outside [{lo}, {hi}]")
    return value


def _short(value: Any) -> str:
    """repr of a value, cut to 40 characters (a 400-digit integer stays readable)."""
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


_TRUE = {"1", "true", "yes", "on"}
_FALSE = {"0", "false", "no", "off"}


def coerce(name: str, value: Any, meta) -> Any:
    """``value`` checked against a spec ``meta`` (kind, min, max, choices, unit).

    Returns the value as the spec's type; ParameterError names ``name`` and the allowed range.
    """
    kind = meta["kind"]
    if kind == "bool":
        if isinstance(value, bool):
            return value
        if isinstance(value, str) and value.lower() in _TRUE | _FALSE:
            return value.lower() in _TRUE
        raise ParameterError(f"{name} = {value!r} must be true or false")
    if kind == "choice":
        if value not in meta["choices"]:
            raise ParameterError(f"{name} = {value!r} must be one of {', '.join(meta['choices'])}")
        return value
    if isinstance(value, bool):
        raise ParameterError(f"{name} = {value!r} must be a number")
    try:
        number = float(value)
    except (TypeError, ValueError, OverflowError):
        raise ParameterError(f"{name} = {_short(value)} is not a number in "
                             f"[{meta['min']}, {meta['max']}]") from None
    if kind == "int":
        if not math.isfinite(number) or number != int(number):
            raise ParameterError(f"{name} = {_short(value)} must be an integer "
                                 f"in [{meta['min']}, {meta['max']}]")
        number = int(number)
    if not (math.isfinite(number) and meta["min"] <= number <= meta["max"]):
        raise ParameterError(f"{name} = {_short(value)} {meta['unit']} is outside "
                             f"[{meta['min']}, {meta['max']}]".replace("  ", " "))
    return number
