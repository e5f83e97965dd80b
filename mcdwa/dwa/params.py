"""The one parameter model: robot limits, sampling, term options and weights.

Every field carries its range, unit, group and a one-line help text in its
dataclass metadata; the CLI ``--set``, the REST schema and the viewer's
sliders are all generated from :func:`parameter_specs`. Defaults are the
paper's Table I.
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
    predict_obstacles: bool = _flag(False, "constraints",
                                    "predict moving obstacles at matched time steps "
                                    "(constant velocity) instead of a snapshot")
    # --- term options
    normalization: str = _choice("minmax", ("minmax", "sum", "none"), "terms",
                                 "how raw terms are normalised across admissible candidates")
    goal_alpha: float = _num(0.5, 0.0, 5.0, "1/m", "terms", "α of G_att = -exp(α·d_goal) (Eq. 7)")
    lambda_goal: float = _num(0.5, 0.0, 1.0, "", "terms", "λ1, goal direction part of H (Eq. 6)")
    lambda_path: float = _num(0.5, 0.0, 1.0, "", "terms", "λ2, path direction part of H (Eq. 6)")
    path_heading: str = _choice("global_final", ("global_final", "local", "tangent"), "terms",
                                "θ_final: last segment of the global path (literal), of the "
                                "local path segment, or the path's direction at the robot")
    goal_source: str = _choice("final", ("final", "path_lookahead", "path_progress"), "terms",
                               "goal the heading and goal terms aim at: the final goal (literal), "
                               "the last point of P_local (a carrot on the global path), or the "
                               "carrot for heading and the distance left along the path for G_att")
    path_points: int = _num(40, 2, 2000, "", "terms",
                            "M, points in the local path segment P_local (Eq. 10)", integer=True)
    curvature_mode: str = _choice("y_only", ("y_only", "rotation_invariant"), "terms",
                                  "Eq. 12 second difference of y only (literal) or of (x, y)")
    jerk_series: str = _choice("command", ("command", "rollout"), "terms",
                               "Eq. 13 jerk of the command after the recent history, or "
                               "the mean over the whole constant-velocity rollout")
    clearance_cap: float = _num(2.0, 0.1, 50.0, "m", "terms",
                                "clearance term saturates at this edge distance")
    robot_mass: float = _num(20.0, 0.1, 1000.0, "kg", "terms", "mass in the E-DWA power model")
    rolling_coeff: float = _num(0.03, 0.0, 1.0, "", "terms",
                                "rolling resistance coefficient in the power model")
    turn_coeff: float = _num(5.0, 0.0, 1000.0, "W·s²/rad²", "terms",
                             "turning power coefficient, P_turn = c·ω²")
    # --- weights, one per score term key (validated against the term registry)
    weights: MappingProxyType = field(default_factory=lambda: MappingProxyType({}))

    @property
    def steps(self) -> int:
        """N, rollout steps = horizon / dt."""
        return int(round(self.horizon / self.dt))

    @property
    def candidates(self) -> int:
        """K, candidate count = v_samples * yaw_rate_samples."""
        return self.v_samples * self.yaw_rate_samples

    def replace(self, **overrides: Any) -> Params:
        """A validated copy with some fields (or term weights, by term key) changed."""
        from mcdwa.dwa.terms import TERMS

        changes: dict[str, Any] = {}
        weights = dict(self.weights)
        specs = {f.name: f for f in dataclasses.fields(self)}
        for key, value in overrides.items():
            if key == "weights":
                if not hasattr(value, "items"):
                    raise ParameterError(f"weights must be a mapping of term key -> weight, "
                                         f"got {value!r}")
                for term, weight in value.items():
                    weights[_check_term(term, TERMS)] = _check_weight(term, weight)
            elif key in specs and key != "weights":
                changes[key] = _coerce(key, value, specs[key].metadata)
            elif key in TERMS:
                weights[key] = _check_weight(key, value)
            else:
                raise ParameterError(
                    f"unknown parameter {key!r}; known: {', '.join(sorted(specs_names()))} "
                    f"or a term weight ({', '.join(sorted(TERMS))})")
        changes["weights"] = MappingProxyType(weights)
        params = dataclasses.replace(self, **changes)
        params.validate()
        return params

    def validate(self) -> None:
        """Check cross-field consistency; raise ParameterError naming the fields."""
        for f in dataclasses.fields(self):
            if f.name != "weights":
                _coerce(f.name, getattr(self, f.name), f.metadata)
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
        """JSON-ready copy: every field, weights as a plain dict."""
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        out["weights"] = dict(self.weights)
        return out


def specs_names() -> list[str]:
    return [f.name for f in dataclasses.fields(Params) if f.name != "weights"]


def parameter_specs() -> dict[str, dict[str, Any]]:
    """Field name -> {kind, default, min, max, choices, unit, group, help} for every parameter."""
    defaults = Params()
    return {f.name: {"default": getattr(defaults, f.name), **f.metadata}
            for f in dataclasses.fields(Params) if f.name != "weights"}


WEIGHT_RANGE = (0.0, 100.0)
WEIGHT_SLIDER_MAX = 10.0  # the GUI slider's end; larger weights are set through the API or CLI


def _check_term(term: str, terms) -> str:
    if term not in terms:
        raise ParameterError(f"unknown score term {term!r}; known: {', '.join(sorted(terms))}")
    return term


def _check_weight(term: str, weight: Any) -> float:
    try:
        value = float(weight)
    except (TypeError, ValueError):
        raise ParameterError(f"weight {term} = {weight!r} is not a number") from None
    lo, hi = WEIGHT_RANGE
    if not (math.isfinite(value) and lo <= value <= hi):
        raise ParameterError(f"weight {term} = {weight!r} is outside [{lo}, {hi}]")
    return value


_TRUE = {"1", "true", "yes", "on"}
_FALSE = {"0", "false", "no", "off"}


def _coerce(name: str, value: Any, meta) -> Any:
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
    except (TypeError, ValueError):
        raise ParameterError(f"{name} = {value!r} is not a number") from None
    if kind == "int":
        if not math.isfinite(number) or number != int(number):
            raise ParameterError(f"{name} = {value!r} must be an integer "
                                 f"in [{meta['min']}, {meta['max']}]")
        number = int(number)
    if not (math.isfinite(number) and meta["min"] <= number <= meta["max"]):
        raise ParameterError(f"{name} = {value!r} {meta['unit']} is outside "
                             f"[{meta['min']}, {meta['max']}]".replace("  ", " "))
    return number
