"""What the Nav2 and move_base bridges share: reading a ROS parameter tree with errors that
name the YAML path, and the result of an import (a preset, a robot profile, and what could
not be mapped)."""

from __future__ import annotations

import math
import os
from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from mcdwa.dwa.params import ParameterError

MAX_FILE_BYTES = 4 * 1024 * 1024


class BridgeError(ParameterError):
    """A parameter file cannot be read or mapped; the message names the file and the YAML
    path (``controller_server.ros__parameters.FollowPath.BaseObstacle.scale``)."""


@dataclass
class ImportResult:
    """What an import gives.

    Attributes
    ----------
    preset : dict
        A preset mapping (``mcdwa.Preset.from_dict`` reads it; ``robot`` names the profile).
    robot : dict
        A robot profile mapping (``mcdwa.load_robot`` reads it).
    unmapped : list of str
        "yaml.path: why" for every value that changes what the robot does but has no
        counterpart here (a critic we do not implement, a holonomic limit, ...). ``--strict``
        refuses the file when this is not empty.
    ignored : list of str
        "yaml.path: why" for values that are not part of the local planner's decision
        (topics, frames, tolerances of other servers, visualisation).
    """

    preset: dict[str, Any]
    robot: dict[str, Any]
    unmapped: list[str] = field(default_factory=list)
    ignored: list[str] = field(default_factory=list)

    def check_strict(self, source: str) -> None:
        if self.unmapped:
            raise BridgeError(f"{source}: --strict: {len(self.unmapped)} value(s) cannot be "
                              "mapped: " + "; ".join(self.unmapped))


def read_tree(source: str | os.PathLike) -> tuple[Any, str]:
    """The YAML document of ``source`` (a file path), and its name for messages."""
    path = Path(source)
    name = str(path)
    try:
        if path.stat().st_size > MAX_FILE_BYTES:
            raise BridgeError(f"{name}: larger than {MAX_FILE_BYTES // (1024 * 1024)} MiB")
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise BridgeError(f"{name}: cannot read the parameter file: {exc}") from None
    return parse_tree(text, name), name


def parse_tree(text: str, name: str) -> Any:
    """YAML text -> a tree; BridgeError "not YAML" naming ``name`` otherwise."""
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise BridgeError(f"{name}: not YAML: {str(exc).splitlines()[0]}") from None


class Tree:
    """A node of a ROS parameter tree with its YAML path, for reads that name the path."""

    def __init__(self, data: Any, path: str, source: str) -> None:
        self.data, self.path, self.source = data, path, source

    def where(self, key: str) -> str:
        return f"{self.path}.{key}" if self.path else key

    def error(self, key: str, message: str) -> BridgeError:
        return BridgeError(f"{self.source}: {self.where(key)}: {message}")

    def child(self, key: str, *, required: bool = True) -> Tree | None:
        value = self.data.get(key) if isinstance(self.data, Mapping) else None
        if value is None:
            if required:
                raise BridgeError(f"{self.source}: no {self.where(key)} (a mapping)")
            return None
        if not isinstance(value, Mapping):
            raise self.error(key, f"must be a mapping, got {type(value).__name__}")
        return Tree(value, self.where(key), self.source)

    def has(self, key: str) -> bool:
        return isinstance(self.data, Mapping) and key in self.data

    def number(self, key: str, default: float | None = None, *, lo: float = -math.inf,
               hi: float = math.inf) -> float:
        """A finite number in [lo, hi] (ints and floats; not bools)."""
        if not self.has(key):
            if default is None:
                raise BridgeError(f"{self.source}: no {self.where(key)} (a number)")
            return default
        value = self.data[key]
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.error(key, f"must be a number, got {type(value).__name__} {value!r}")
        if not math.isfinite(value) or not lo <= value <= hi:
            raise self.error(key, f"{value!r} is outside [{lo}, {hi}]")
        return float(value)

    def flag(self, key: str, default: bool) -> bool:
        if not self.has(key):
            return default
        value = self.data[key]
        if not isinstance(value, bool):
            raise self.error(key, f"must be true or false, got {value!r}")
        return value

    def text(self, key: str, default: str | None = None) -> str:
        if not self.has(key):
            if default is None:
                raise BridgeError(f"{self.source}: no {self.where(key)} (a string)")
            return default
        value = self.data[key]
        if not isinstance(value, str):
            raise self.error(key, f"must be a string, got {value!r}")
        return value

    def strings(self, key: str) -> list[str]:
        value = self.data.get(key) if isinstance(self.data, Mapping) else None
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            raise self.error(key, f"must be a list of names, got {value!r}")
        return value

    def footprint(self, key: str) -> list[list[float]]:
        """A footprint: a list of [x, y] (or its string form "[[x, y], ...]", as Nav2
        writes it)."""
        value = self.data[key]
        if isinstance(value, str):
            try:
                value = yaml.safe_load(value)
            except yaml.YAMLError:
                value = None
        if (not isinstance(value, list) or len(value) < 3
                or not all(isinstance(p, list) and len(p) == 2
                           and all(isinstance(c, int | float) and not isinstance(c, bool)
                                   for c in p) for p in value)):
            raise self.error(key, f"must be a list of at least 3 [x, y] points, got {value!r}")
        return [[float(x), float(y)] for x, y in value]


def check_listed_critics(flat: Tree, known: Collection[str], listed: Collection[str], *,
                         terms: Sequence[Any], result: ImportResult,
                         any_critic: bool = False) -> set[str]:
    """What the Nav2 importers (DWB, MPPI) do once the listed critics are read: the dotted
    keys of a critic that is not in the ``critics`` list are named as ignored (Nav2 loads
    only the listed critics), and a list of which no critic became a term is refused.

    Parameters
    ----------
    flat : Tree
        The controller block, with options as dotted keys (``CostCritic.cost_weight``).
    known : collection of str
        The critic names this bridge maps (named in the error).
    listed : collection of str
        The ``critics`` list, as the importer matches names.
    terms : sequence
        The terms the importer made of the listed critics.
    result : ImportResult
        Gets the "not in the critics list" lines in ``ignored``.
    any_critic : bool
        Every ``Name.option`` key is a critic's (DWB's block has no other dotted keys);
        False: only the keys of a ``known`` critic (MPPI's block has other groups: the
        motion model, the trajectory validator, ...).

    Returns
    -------
    set of str
        The keys named (read).

    Raises
    ------
    BridgeError
        ``terms`` is empty, naming the ``critics`` key and the mapped critics.
    """
    read = set()
    for key in flat.data:
        head = key.split(".", 1)[0]
        if "." in key and (any_critic or head in known) and head not in listed:
            read.add(key)
            result.ignored.append(f"{flat.where(key)}: {head} is not in the critics list")
    if not terms:
        raise BridgeError(f"{flat.source}: {flat.where('critics')}: none of the critics maps "
                          f"to a term; mapped: {', '.join(known)}")
    return read
