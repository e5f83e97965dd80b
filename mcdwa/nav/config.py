"""Navigator presets as data: re-planning, goal and progress checking, recoveries.

A :class:`NavigatorConfig` is what a navigation stack around the local planner is
(move_base, Nav2's default behaviour tree, or nothing): when the global path is
re-planned, when the goal counts as reached, when the robot counts as not making
progress, what it does then (a list of recovery behaviours) and how often it may.
The shipped presets are ``mcdwa/nav/presets/*.yaml`` (``none``, ``move-base``,
``nav2``); a user's is another YAML file of the same keys::

    name: my-nav
    planner_frequency: 2.0
    progress: {required_movement_radius: 0.3, movement_time_allowance: 5.0}
    recoveries:
      - {kind: backup, distance: 0.2, speed: 0.1}
      - {kind: spin, angle: 3.14}
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from types import MappingProxyType
from typing import Any

import yaml

from mcdwa.dwa.params import ParameterError

NAVIGATOR_KEYS = ("name", "description", "planner_frequency", "replan_on_blocked",
                  "controller_patience", "planner_patience", "context_clear", "goal",
                  "progress", "escape", "recovery_mode", "max_recoveries", "recoveries")
RECOVERY_MODES = ("sequence", "round_robin")
SHIPPED_NAVIGATORS = ("none", "move-base", "nav2")
# planner preset -> its navigator when a run names none (the BARN anchor is a whole stack)
PLANNER_NAVIGATORS: Mapping[str, str] = MappingProxyType({"move-base-dwa": "move-base"})

# recovery kind -> option -> (default, min, max, unit); None default = required
RECOVERY_OPTIONS: Mapping[str, Mapping[str, tuple]] = MappingProxyType({
    # Nav2 Spin (spin.cpp): v = clip(sqrt(2 a remaining), min, max)
    "spin": MappingProxyType({
        "angle": (1.57, -50.0, 50.0, "rad"), "max_speed": (1.0, 0.01, 20.0, "rad/s"),
        "min_speed": (0.4, 0.0, 20.0, "rad/s"), "acceleration": (3.2, 0.01, 100.0, "rad/s^2"),
        "tolerance": (0.0, 0.0, 1.0, "rad"), "time_allowance": (10.0, 0.0, 1000.0, "s"),
        "simulate_ahead_time": (2.0, 0.0, 10.0, "s")}),
    # move_base rotate_recovery: a full turn, same speed law, stops within tolerance
    "rotate": MappingProxyType({
        "angle": (2 * math.pi, -50.0, 50.0, "rad"), "max_speed": (1.0, 0.01, 20.0, "rad/s"),
        "min_speed": (0.4, 0.0, 20.0, "rad/s"), "acceleration": (3.2, 0.01, 100.0, "rad/s^2"),
        "tolerance": (0.10, 0.0, 1.0, "rad"), "time_allowance": (0.0, 0.0, 1000.0, "s"),
        "simulate_ahead_time": (0.0, 0.0, 10.0, "s")}),
    # Nav2 BackUp (DriveOnHeading with a negative speed)
    "backup": MappingProxyType({
        "distance": (0.30, 0.001, 10.0, "m"), "speed": (0.05, 0.001, 5.0, "m/s"),
        "time_allowance": (10.0, 0.0, 1000.0, "s"),
        "simulate_ahead_time": (2.0, 0.0, 10.0, "s")}),
    "wait": MappingProxyType({"duration": (5.0, 0.0, 1000.0, "s")}),
    # without sensing the costmap is the map: clearing it takes no time (see recoveries.py)
    "clear_costmap": MappingProxyType({"reset_distance": (0.0, 0.0, 1000.0, "m")}),
})


class NavigatorError(ParameterError):
    """A navigator preset is malformed; the message names the source, key and range."""


def _number(where: str, key: str, value: Any, lo: float, hi: float, unit: str = "") -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or not math.isfinite(value) or not lo <= value <= hi:
        raise NavigatorError(f"{where}{key} = {value!r} is outside [{lo}, {hi}]"
                             + (f" {unit}" if unit else ""))
    return float(value)


@dataclass(frozen=True)
class RecoverySpec:
    """One recovery behaviour of a navigator: its kind, a label and checked options."""

    kind: str
    name: str
    options: Mapping[str, float]

    @classmethod
    def from_dict(cls, data: Any, where: str) -> RecoverySpec:
        if not isinstance(data, Mapping) or "kind" not in data:
            raise NavigatorError(f"{where}a recovery must be a mapping with a kind "
                                 f"({', '.join(RECOVERY_OPTIONS)}), got {data!r}")
        kind = data["kind"]
        if kind not in RECOVERY_OPTIONS:
            raise NavigatorError(f"{where}kind {kind!r} is not a recovery; known: "
                                 f"{', '.join(RECOVERY_OPTIONS)}")
        name = data.get("name", kind)
        if not isinstance(name, str) or not name:
            raise NavigatorError(f"{where}name must be a non-empty string, got {name!r}")
        table = RECOVERY_OPTIONS[kind]
        unknown = [k for k in data if k not in ("kind", "name", *table)]
        if unknown:
            raise NavigatorError(f"{where}unknown option {unknown[0]!r} of {kind}; allowed: "
                                 f"{', '.join(table)}")
        options = {key: _number(where, key, data.get(key, default), lo, hi, unit)
                   for key, (default, lo, hi, unit) in table.items()}
        if "min_speed" in options and options["min_speed"] > options["max_speed"]:
            raise NavigatorError(f"{where}min_speed {options['min_speed']} > max_speed "
                                 f"{options['max_speed']}")
        return cls(kind, name, MappingProxyType(options))

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "name": self.name, **dict(self.options)}


@dataclass(frozen=True)
class NavigatorConfig:
    """A navigation stack around a local planner.

    Attributes
    ----------
    name, description : str
    planner_frequency : float
        Global re-planning rate, Hz; 0: only when needed (a blocked path, after a
        recovery, after a failed control cycle) — move_base's meaning.
    replan_on_blocked : bool
        Re-plan when the path ahead is blocked (by a moving obstacle or a changed map).
    controller_patience : float
        s of control cycles without an admissible command before a recovery runs.
    planner_patience : float
        s without a global path (A* fails) before a recovery runs.
    context_clear : bool
        Nav2's FollowPath / ComputePathToPose RecoveryNodes: the first failure clears the
        costmap and retries before the recovery tree runs.
    goal_xy_tolerance, goal_yaw_tolerance : float or None
        m, rad; None: the episode's own goal tolerance, and no yaw check.
    goal_latch : bool
        move_base's latch_xy_goal_tolerance / Nav2's stateful goal checker.
    required_movement_radius, movement_time_allowance : float
        Progress checking (Nav2 SimpleProgressChecker; move_base's oscillation_distance /
        oscillation_timeout): fail when the robot has not moved the radius, m, in the
        allowance, s. An allowance of 0 turns it off.
    escape_speed, escape_reset_distance, escape_reset_angle : float or None
        base_local_planner's escape: with no admissible command, back up at this speed
        until moved the distance or turned the angle. None: off.
    recovery_mode : "sequence" or "round_robin"
    max_recoveries : int or None
        How many recoveries may run before the navigation fails ("stuck"); None: the
        list's length, each trigger starting over where move_base does.
    recoveries : tuple of RecoverySpec
    """

    name: str
    description: str = ""
    planner_frequency: float = 0.0
    replan_on_blocked: bool = False
    controller_patience: float = 0.0
    planner_patience: float = 0.0
    context_clear: bool = False
    goal_xy_tolerance: float | None = None
    goal_yaw_tolerance: float | None = None
    goal_latch: bool = False
    required_movement_radius: float = 0.5
    movement_time_allowance: float = 0.0
    escape_speed: float | None = None
    escape_reset_distance: float = 0.1
    escape_reset_angle: float = 0.1
    recovery_mode: str = "sequence"
    max_recoveries: int | None = None
    recoveries: tuple[RecoverySpec, ...] = field(default=())

    @property
    def is_none(self) -> bool:
        """True for a navigator that changes nothing: the episode runs as without one."""
        return (self.planner_frequency == 0 and not self.replan_on_blocked
                and not self.recoveries and self.escape_speed is None
                and self.movement_time_allowance == 0 and self.goal_xy_tolerance is None
                and self.goal_yaw_tolerance is None)

    def replace(self, **changes: Any) -> NavigatorConfig:
        """A copy with fields changed (checked as :meth:`from_dict` checks them)."""
        data = {**self.to_dict(), **changes}
        return NavigatorConfig.from_dict(data, source=f"navigator {self.name}")

    @classmethod
    def from_dict(cls, data: Any, *, source: str = "") -> NavigatorConfig:
        """Validate a navigator mapping (the YAML keys, or :meth:`to_dict`'s flat ones)."""
        where = f"{source}: " if source else "navigator: "
        if not isinstance(data, Mapping):
            raise NavigatorError(f"{where}a navigator must be a mapping, got "
                                 f"{type(data).__name__}")
        flat = dict(data)
        for group, prefix in (("goal", "goal_"), ("progress", ""), ("escape", "escape_")):
            sub = flat.pop(group, None) or {}
            if not isinstance(sub, Mapping):
                raise NavigatorError(f"{where}{group} must be a mapping, got {sub!r}")
            for key, value in sub.items():
                flat["goal_latch" if (group, key) == ("goal", "latch") else prefix + key] = value
        fields = cls.__dataclass_fields__
        unknown = [k for k in flat if k not in fields]
        if unknown:
            raise NavigatorError(f"{where}unknown key {unknown[0]!r}; allowed: "
                                 f"{', '.join(NAVIGATOR_KEYS)}")
        name = flat.get("name") or (Path(source).stem if source else "")
        if not isinstance(name, str) or not name:
            raise NavigatorError(f"{where}name is required")
        out: dict[str, Any] = {"name": name, "description": str(flat.get("description") or "")}
        for key, (lo, hi, unit) in {
                "planner_frequency": (0.0, 1000.0, "Hz"),
                "controller_patience": (0.0, 1e4, "s"), "planner_patience": (0.0, 1e4, "s"),
                "required_movement_radius": (0.0, 100.0, "m"),
                "movement_time_allowance": (0.0, 1e4, "s"),
                "escape_reset_distance": (0.0, 100.0, "m"),
                "escape_reset_angle": (0.0, 2 * math.pi, "rad")}.items():
            if key in flat:
                out[key] = _number(where, key, flat[key], lo, hi, unit)
        for key, (lo, hi, unit) in {"goal_xy_tolerance": (1e-3, 100.0, "m"),
                                    "goal_yaw_tolerance": (1e-3, math.pi, "rad"),
                                    "escape_speed": (1e-3, 10.0, "m/s")}.items():
            if flat.get(key) is not None:
                out[key] = _number(where, key, flat[key], lo, hi, unit)
        for key in ("replan_on_blocked", "context_clear", "goal_latch"):
            if key in flat:
                if not isinstance(flat[key], bool):
                    raise NavigatorError(f"{where}{key} must be true or false, got "
                                         f"{flat[key]!r}")
                out[key] = flat[key]
        mode = flat.get("recovery_mode", "sequence")
        if mode not in RECOVERY_MODES:
            raise NavigatorError(f"{where}recovery_mode {mode!r}: expected one of "
                                 f"{', '.join(RECOVERY_MODES)}")
        out["recovery_mode"] = mode
        limit = flat.get("max_recoveries")
        if limit is not None:
            if isinstance(limit, bool) or not isinstance(limit, int) or not 0 <= limit <= 1000:
                raise NavigatorError(f"{where}max_recoveries = {limit!r} is outside [0, 1000] "
                                     "(or null: the list's length)")
            out["max_recoveries"] = limit
        entries = flat.get("recoveries") or []
        if not isinstance(entries, (list, tuple)):
            raise NavigatorError(f"{where}recoveries must be a list, got {entries!r}")
        out["recoveries"] = tuple(
            entry if isinstance(entry, RecoverySpec)
            else RecoverySpec.from_dict(entry, f"{where}recoveries[{i}]: ")
            for i, entry in enumerate(entries))
        return cls(**out)

    def to_dict(self) -> dict[str, Any]:
        """Flat JSON-ready fields (what :meth:`from_dict` reads back)."""
        out = {key: getattr(self, key) for key in self.__dataclass_fields__}
        out["recoveries"] = [spec.to_dict() for spec in self.recoveries]
        return out


def load_navigator_file(path: str | os.PathLike) -> NavigatorConfig:
    """A navigator from a YAML file; NavigatorError names the file on bad content."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError) as error:
        raise NavigatorError(f"{path}: cannot read the navigator file: {error}") from None
    return NavigatorConfig.from_dict(data, source=str(path))


def _load_shipped() -> dict[str, NavigatorConfig]:
    folder = resources.files("mcdwa") / "nav" / "presets"
    return {name: NavigatorConfig.from_dict(
        yaml.safe_load((folder / f"{name}.yaml").read_text(encoding="utf-8")),
        source=f"mcdwa/nav/presets/{name}.yaml") for name in SHIPPED_NAVIGATORS}


NAVIGATORS: Mapping[str, NavigatorConfig] = MappingProxyType(_load_shipped())


def get_navigator(navigator: str | os.PathLike | NavigatorConfig | Mapping | None = None, *,
                  planner: str | None = None) -> NavigatorConfig:
    """A navigator from a preset name, a YAML file, a mapping or a config.

    None: the planner preset's own navigator (:data:`PLANNER_NAVIGATORS`), else ``none``.

    Raises
    ------
    NavigatorError
        An unknown name, or a bad file or mapping.
    """
    if navigator is None:
        navigator = PLANNER_NAVIGATORS.get(planner or "", "none")
    if isinstance(navigator, NavigatorConfig):
        return navigator
    if isinstance(navigator, Mapping):
        return NavigatorConfig.from_dict(navigator, source="inline navigator")
    if isinstance(navigator, str) and navigator in NAVIGATORS:
        return NAVIGATORS[navigator]
    if isinstance(navigator, os.PathLike) or (isinstance(navigator, str)
                                                and navigator.endswith((".yaml", ".yml"))):
        return load_navigator_file(navigator)
    raise NavigatorError(f"unknown navigator {navigator!r}; known: {', '.join(NAVIGATORS)}, "
                         "or a navigator file path ending in .yaml")


__all__ = ["NAVIGATORS", "PLANNER_NAVIGATORS", "RECOVERY_OPTIONS", "NavigatorConfig",
           "NavigatorError", "RecoverySpec", "get_navigator", "load_navigator_file"]
