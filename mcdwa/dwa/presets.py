"""Planner presets as data: an ordered list of (term, weight, options), parameters, a weight rule.

A :class:`Preset` is what a planner variant is (classic DWA, E-DWA, Fuzzy-DWA,
Pred-DWA, MC-DWA and any user's): a name, a description, the score terms with
their weights and options, the :class:`~mcdwa.dwa.params.Params` fields it
changes from Table I (window, rollout, sampling, how the global path is read)
and at most one named weight rule (the fuzzy rule). Presets load from and save
to a small YAML file; the shipped ones are ``mcdwa/presets/*.yaml``. A tuned
parameter set is just another preset file::

    name: my-dwa
    description: classic terms, more clearance
    robot: jackal-barn      # optional: a robot profile name or file (mcdwa/dwa/robots.py)
    params: {v_max: 1.2}
    terms:
      - {term: heading, weight: 2.0}
      - {term: clearance, weight: 0.6, options: {cap: 1.5}}
      - {term: velocity, weight: 0.2}
    weight_rule: null
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
import yaml

import mcdwa.dwa.terms  # noqa: F401  (registers the built-in terms the presets use)
from mcdwa.dwa.datafiles import (
    check_keys,
    parse_yaml,
    read_text,
    register_named,
    shipped_files,
)
from mcdwa.dwa.evaluate import Cycle
from mcdwa.dwa.params import ParameterError, Params, check_weight
from mcdwa.dwa.registry import get_term
from mcdwa.dwa.robots import ROBOTS, load_robot
from mcdwa.dwa.space import MOVED_TO_TERM_OPTIONS, PARAMETERS, spread_option
from mcdwa.frozen import reduce_frozen
from mcdwa.geometry import wrap_angle

PRESET_KEYS = ("name", "description", "params", "terms", "weight_rule", "robot")
TERM_ENTRY_KEYS = ("term", "weight", "options")
PRESET_SUFFIXES = (".yaml", ".yml")

WeightRule = Callable[[Cycle, dict[str, float]], dict[str, float]]


class PresetError(ParameterError):
    """A preset (file or mapping) is malformed; the message names the file, key and range."""


# ------------------------------------------------------------------ weight rules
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


def fuzzy_weight_rule(ctx: Cycle, weights: dict[str, float]) -> dict[str, float]:
    """Fuzzy-DWA: this cycle's heading / clearance / velocity weights.

    Inputs: obstacle distance from the robot's edge (near below 0.2 m, far
    above 1.5 m, linear between), goal distance (close below 1 m, far above
    4 m) and heading error to the goal (aligned below π/6, off above π/2).
    Each rule's firing strength (min for "and") weights its multipliers;
    the weighted mean multiplies the preset's weights.
    """
    state = ctx.state
    obstacle_distance = float(ctx.edge_clearance[0, 0])
    goal = ctx.goal_for("path_lookahead")
    goal_distance = float(np.hypot(*(goal - state[:2])))
    heading_error = abs(float(wrap_angle(
        state[2] - np.arctan2(goal[1] - state[1], goal[0] - state[0]))))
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


_WEIGHT_RULES: dict[str, WeightRule] = {"fuzzy": fuzzy_weight_rule}
#: Named weight rules a preset may refer to (a live read-only view).
WEIGHT_RULES: Mapping[str, WeightRule] = MappingProxyType(_WEIGHT_RULES)


def register_weight_rule(name: str, rule: WeightRule) -> None:
    """Make ``rule(ctx, weights) -> weights`` available to presets as ``weight_rule: name``."""
    if not callable(rule):
        raise TypeError(f"weight rule {name!r} must be callable")
    _WEIGHT_RULES[name] = rule


# ------------------------------------------------------------------ presets
@dataclass(frozen=True)
class TermUse:
    """One entry of a preset's term list: a registered term key, its weight, its options."""

    __reduce__ = reduce_frozen  # read-only mappings as dicts (mcdwa.frozen)

    term: str
    weight: float
    options: Mapping[str, Any] = field(default_factory=lambda: MappingProxyType({}))

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"term": self.term, "weight": self.weight}
        if self.options:
            out["options"] = dict(self.options)
        return out


@dataclass(frozen=True)
class Preset:
    """A planner variant as data (see the module docstring).

    Attributes
    ----------
    name, description : str
    terms : tuple of TermUse
        In evaluation order; every option is checked and filled with its default.
    params : mapping
        Params field -> value changed from the defaults (validated).
    weight_rule : str or None
        A key of :data:`WEIGHT_RULES`.
    source : str
        The file it was read from ("" for presets built in code).
    robot : str or None
        The robot profile it is written for (a registered name or a profile file path);
        None: the Table I defaults. Its ``params`` apply on top of the profile's.
    """

    __reduce__ = reduce_frozen  # read-only mappings as dicts (mcdwa.frozen)

    name: str
    description: str
    terms: tuple[TermUse, ...]
    params: Mapping[str, Any] = field(default_factory=lambda: MappingProxyType({}))
    weight_rule: str | None = None
    source: str = ""
    robot: str | None = None

    @property
    def weights(self) -> dict[str, float]:
        """Term key -> weight, in the preset's order."""
        return {use.term: use.weight for use in self.terms}

    def to_dict(self) -> dict[str, Any]:
        """The YAML/JSON form: name, description, params, terms, weight_rule (and robot,
        when the preset names one)."""
        out = {"name": self.name, "description": self.description,
               "params": dict(self.params), "terms": [use.to_dict() for use in self.terms],
               "weight_rule": self.weight_rule}
        if self.robot is not None:
            out["robot"] = self.robot
        return out

    @classmethod
    def from_dict(cls, data: Any, *, source: str = "", robot_files: bool = True) -> Preset:
        """Validate a preset mapping; PresetError names ``source``, the key and the range.

        ``robot_files=False`` refuses a ``robot`` that is not a registered profile name (a
        preset uploaded to a server must not make it read a file of the server's)."""
        where = check_keys(data, PRESET_KEYS, source, "preset", PresetError)
        name = data.get("name") or (Path(source).stem if source else "")
        description = data.get("description") or ""
        for key, value in (("name", name), ("description", description)):
            if not isinstance(value, str):
                raise PresetError(f"{where}{key} must be a string, got {value!r}")
        if not name:
            raise PresetError(f"{where}name is required")
        params = data.get("params") or {}
        if not isinstance(params, Mapping):
            raise PresetError(f"{where}params must be a mapping of parameter -> value, "
                              f"got {params!r}")
        moved = {key: params[key] for key in MOVED_TO_TERM_OPTIONS if key in params}
        params = {key: value for key, value in params.items() if key not in moved}
        robot = data.get("robot")
        base = Params()
        if robot is not None:
            if not isinstance(robot, str) or not robot:
                raise PresetError(f"{where}robot must be a robot profile name or file, got "
                                  f"{robot!r}")
            if not robot_files and robot not in ROBOTS:
                raise PresetError(f"{where}robot {robot!r} is not a registered robot profile; "
                                  f"known: {', '.join(ROBOTS)} (no files here)")
            folder = Path(source).parent if source and Path(source).is_file() else None
            try:
                profile = load_robot(robot, relative_to=folder)
            except ParameterError as exc:
                raise PresetError(f"{where}robot: {exc}") from None
            robot = robot if robot in ROBOTS else profile.source  # a file: its resolved path
            base = profile.base_params()
        try:
            checked = PARAMETERS.apply_params(base, {str(k): v for k, v in params.items()})
        except ParameterError as exc:
            raise PresetError(f"{where}params: {exc}") from None
        params = {str(k): getattr(checked, str(k)) for k in params}
        entries = data.get("terms")
        if not isinstance(entries, list) or not entries:
            raise PresetError(f"{where}terms must be a non-empty list of "
                              "{term: KEY, weight: W, options: {...}} entries")
        terms, seen = [], set()
        for index, entry in enumerate(entries):
            terms.append(_term_use(entry, f"{where}terms[{index}]"))
            if terms[-1].term in seen:
                raise PresetError(f"{where}terms[{index}]: term {terms[-1].term!r} is listed "
                                  "twice")
            seen.add(terms[-1].term)
        explicit = {(use.term, name) for use, entry in zip(terms, entries, strict=True)
                    for name in (entry.get("options") or {})}
        for name, value in moved.items():  # a core-v2 file: the option of every term with it
            try:
                terms = spread_option(terms, name, value, skip=explicit)
            except ParameterError as exc:
                raise PresetError(f"{where}params: {exc}") from None
        rule = data.get("weight_rule")
        if rule is not None and rule not in _WEIGHT_RULES:
            raise PresetError(f"{where}weight_rule {rule!r} is not registered; known: "
                              f"{', '.join(_WEIGHT_RULES)} (or null)")
        return cls(name=name, description=description.strip(), terms=tuple(terms),
                   params=MappingProxyType(params), weight_rule=rule, source=source,
                   robot=robot)


def _term_use(entry: Any, where: str) -> TermUse:
    if not isinstance(entry, Mapping):
        raise PresetError(f"{where} must be a mapping {{term, weight, options}}, got {entry!r}")
    unknown = [str(key) for key in entry if key not in TERM_ENTRY_KEYS]
    if unknown:
        raise PresetError(f"{where}: unknown key {unknown[0]!r}; allowed: "
                          f"{', '.join(TERM_ENTRY_KEYS)}")
    try:
        term = get_term(entry.get("term"))
        weight = check_weight(term.key, entry.get("weight", term.default_weight))
        options = term.check_options(entry.get("options"))
    except ParameterError as exc:
        raise PresetError(f"{where}: {exc}") from None
    return TermUse(term.key, weight, MappingProxyType(options))


def load_preset(path: str | os.PathLike) -> Preset:
    """Read a preset YAML file; PresetError names the file and what is wrong."""
    return preset_from_yaml(read_text(path, "preset file", PresetError), source=str(path))


def preset_from_yaml(text: str, *, source: str = "<string>", robot_files: bool = True) -> Preset:
    """Parse a preset from YAML text (``yaml.safe_load``); ``robot_files`` as for
    :meth:`Preset.from_dict`."""
    return Preset.from_dict(parse_yaml(text, source, PresetError), source=source,
                            robot_files=robot_files)


def preset_to_yaml(preset: Preset) -> str:
    """The preset as YAML text (keys in the documented order, floats round-trip exactly)."""
    return yaml.safe_dump(preset.to_dict(), sort_keys=False, allow_unicode=True)


def save_preset(preset: Preset, path: str | os.PathLike) -> Path:
    """Write ``preset`` as a YAML file that :func:`load_preset` reads back equal."""
    path = Path(path)
    path.write_text(preset_to_yaml(preset), encoding="utf-8")
    return path


def is_preset_file(name: str) -> bool:
    """Whether a planner argument names a preset file rather than a registered preset."""
    return name.lower().endswith(PRESET_SUFFIXES)


_PRESETS: dict[str, Preset] = {}
#: Registered presets, name -> Preset, the shipped ones first (a live read-only view).
PRESETS: Mapping[str, Preset] = MappingProxyType(_PRESETS)


def register_preset(preset: Preset) -> Preset:
    """Make a preset available by name wherever a planner name is taken."""
    return register_named(_PRESETS, preset, Preset, "register_preset")


def _load_shipped() -> None:
    for text, source in shipped_files("presets", (*SHIPPED_PRESETS, *ANCHOR_PRESETS)):
        register_preset(preset_from_yaml(text, source=source))


# The paper's Table II compares the first five; "mc-dwa-literal" is MC-DWA read literally;
# "dwb" and "ros-dwa" are the deployed controllers users would pick instead; "dwa-fox" is
# classic DWA aiming at the final goal (the lessons' failure cases).
SHIPPED_PRESETS = ("dwa", "e-dwa", "fuzzy-dwa", "pred-dwa", "mc-dwa", "mc-dwa-literal", "dwb",
                   "ros-dwa", "dwa-fox")
# Shipped too, on another robot than Table I's: "move-base-dwa" is the BARN anchor (ros-dwa
# on BARN's Jackal; its navigator is mcdwa.nav's move-base).
ANCHOR_PRESETS = ("move-base-dwa",)
PAPER_PLANNERS = SHIPPED_PRESETS[:5]
BENCH_PLANNERS = SHIPPED_PRESETS[:8]  # what `mcdwa bench` runs by default
_load_shipped()
