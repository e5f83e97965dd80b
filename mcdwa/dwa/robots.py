"""Robot profiles as data: limits, accelerations, control period, radius or footprint.

A profile is a small YAML file whose keys are :class:`~mcdwa.dwa.params.Params` field
names (checked by :data:`mcdwa.dwa.space.PARAMETERS`, so ranges and messages are the
parameters' own), plus a name, a description and a source::

    name: jackal-barn
    dt: 0.05                # control period, s (controller_frequency 20 Hz)
    v_min: 0.1
    v_max: 0.5
    yaw_rate_min: -1.57
    yaw_rate_max: 1.57
    accel_max: 10.0
    yaw_accel_max: 20.0
    lateral_accel_max: 1.0
    footprint: [[-0.21, -0.165], [-0.21, 0.165], [0.21, 0.165], [0.21, -0.165]]
    footprint_padding: 0.1  # or, for a disc: robot_radius: 0.22

The shipped ones are ``mcdwa/robots/*.yaml`` (``table-i``: the paper's Table I, the
defaults; ``jackal-barn``; ``turtlebot3``). A profile is the base a preset is applied to:
``Params()`` defaults, then the profile's fields, then the preset's ``params``, then
explicit overrides (``--set``); see :func:`mcdwa.dwa.planners.make_planner`.

A footprint is a convex polygon in the robot frame (x forward, m), padded as costmap_2d
does (each vertex moved outward by the padding along x and along y). The planner and the
simulator check the padded polygon itself (:class:`mcdwa.world.Footprint`,
:attr:`mcdwa.dwa.planners.Planner.footprint`); ``robot_radius`` is set to its
circumscribed radius, which the score terms and the disc-only parts (MPPI) read.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
import yaml

from mcdwa.dwa.datafiles import (
    check_keys,
    parse_yaml,
    read_text,
    register_named,
    shipped_files,
)
from mcdwa.dwa.params import ParameterError, Params, coerce
from mcdwa.dwa.space import PARAMETERS
from mcdwa.frozen import reduce_frozen

#: The Params fields a profile must give (plus robot_radius or footprint).
ROBOT_FIELDS = ("dt", "v_min", "v_max", "yaw_rate_min", "yaw_rate_max", "accel_max",
                "yaw_accel_max", "lateral_accel_max")
#: Params fields a profile may give (absent: the preset's value, else Table I's).
OPTIONAL_FIELDS = ("safety_margin",)
ROBOT_KEYS = ("name", "description", "reference", *ROBOT_FIELDS, *OPTIONAL_FIELDS,
              "robot_radius", "footprint", "footprint_padding")
ROBOT_SUFFIXES = (".yaml", ".yml")
MAX_FOOTPRINT_VERTICES = 64
MAX_PADDING = 1.0  # m
PADDING_SPEC = {"kind": "float", "min": 0.0, "max": MAX_PADDING, "unit": "m"}
SHIPPED_ROBOTS = ("table-i", "jackal-barn", "turtlebot3")
DEFAULT_ROBOT = "table-i"


class RobotError(ParameterError):
    """A robot profile is malformed; the message names the file, the key and the range."""


@dataclass(frozen=True)
class RobotProfile:
    """A robot as data (see the module docstring).

    Attributes
    ----------
    name, description : str
    reference : str
        Where the values come from (files and keys).
    params : mapping
        Params field -> value: every field of :data:`ROBOT_FIELDS`, those of
        :data:`OPTIONAL_FIELDS` the file gives, and ``robot_radius``
        (for a footprint: the padded footprint's circumscribed radius).
    footprint : tuple of (x, y) or None
        The polygon as written (unpadded), robot frame, m; None for a disc.
    footprint_padding : float
        m, added outward to every vertex along x and y (costmap_2d's padFootprint).
    source : str
        The file it was read from ("" for profiles built in code).
    """

    __reduce__ = reduce_frozen  # read-only mappings as dicts (mcdwa.frozen)

    name: str
    description: str
    params: Mapping[str, Any]
    reference: str = ""
    footprint: tuple[tuple[float, float], ...] | None = None
    footprint_padding: float = 0.0
    source: str = ""

    @property
    def padded_footprint(self) -> np.ndarray | None:
        """The footprint padded as costmap_2d pads it, shape (P, 2), m; None for a disc."""
        if self.footprint is None:
            return None
        polygon = np.asarray(self.footprint, dtype=float)
        return polygon + np.sign(polygon) * self.footprint_padding

    @property
    def circumscribed_radius(self) -> float:
        """Largest centre-to-vertex distance of the padded footprint (the radius for a disc), m."""
        padded = self.padded_footprint
        if padded is None:
            return float(self.params["robot_radius"])
        return float(np.hypot(padded[:, 0], padded[:, 1]).max())

    @property
    def inscribed_radius(self) -> float:
        """Smallest centre-to-edge distance of the padded footprint (the radius for a disc), m."""
        padded = self.padded_footprint
        if padded is None:
            return float(self.params["robot_radius"])
        return _inscribed(padded)

    def base_params(self) -> Params:
        """Params defaults with this profile's fields."""
        return Params().replace(**self.params)

    @classmethod
    def from_dict(cls, data: Any, *, source: str = "") -> RobotProfile:
        """Validate a profile mapping; RobotError names ``source``, the key and the range."""
        where = check_keys(data, ROBOT_KEYS, source, "robot profile", RobotError)
        texts = {}
        for key in ("name", "description", "reference"):
            value = data.get(key) or ""
            if not isinstance(value, str):
                raise RobotError(f"{where}{key} must be a string, got {value!r}")
            texts[key] = " ".join(value.split())
        name = texts["name"] or (Path(source).stem if source else "")
        if not name:
            raise RobotError(f"{where}name is required")
        missing = [key for key in ROBOT_FIELDS if key not in data]
        if missing:
            raise RobotError(f"{where}missing key {missing[0]!r}; a profile gives "
                             f"{', '.join(ROBOT_FIELDS)} and robot_radius or footprint")
        values = {}
        for key in (*ROBOT_FIELDS, *(k for k in OPTIONAL_FIELDS if k in data)):
            try:
                values[key] = PARAMETERS.validate(key, data[key])
            except ParameterError as exc:
                raise RobotError(f"{where}{exc}") from None
        footprint, padding = None, 0.0
        if "footprint" in data:
            if "robot_radius" in data:
                raise RobotError(f"{where}give robot_radius or footprint, not both (a "
                                 "footprint's radius is its padded circumscribed radius)")
            footprint = _footprint(data["footprint"], where)
            padding = _padding(data.get("footprint_padding", 0.0), where)
            padded = footprint + np.sign(footprint) * padding
            radius = float(np.hypot(padded[:, 0], padded[:, 1]).max())
            try:
                values["robot_radius"] = PARAMETERS.validate("robot_radius", radius)
            except ParameterError as exc:
                raise RobotError(f"{where}footprint: the padded footprint's circumscribed "
                                 f"radius: {exc}") from None
        elif "robot_radius" in data:
            if "footprint_padding" in data:
                raise RobotError(f"{where}footprint_padding needs a footprint")
            try:
                values["robot_radius"] = PARAMETERS.validate("robot_radius",
                                                             data["robot_radius"])
            except ParameterError as exc:
                raise RobotError(f"{where}{exc}") from None
        else:
            raise RobotError(f"{where}missing key 'robot_radius' (or 'footprint')")
        try:
            Params().replace(**values)
        except ParameterError as exc:
            raise RobotError(f"{where}{exc}") from None
        return cls(name=name, description=texts["description"],
                   params=MappingProxyType(values), reference=texts["reference"],
                   footprint=None if footprint is None
                   else tuple((float(x), float(y)) for x, y in footprint),
                   footprint_padding=padding, source=source)

    def to_dict(self) -> dict[str, Any]:
        """The YAML/JSON form (the keys of a profile file)."""
        out: dict[str, Any] = {"name": self.name, "description": self.description,
                               "reference": self.reference}
        out.update({key: self.params[key] for key in (*ROBOT_FIELDS, *OPTIONAL_FIELDS)
                    if key in self.params})
        if self.footprint is None:
            out["robot_radius"] = self.params["robot_radius"]
        else:
            out["footprint"] = [list(point) for point in self.footprint]
            out["footprint_padding"] = self.footprint_padding
        return out


def _footprint(value: Any, where: str) -> np.ndarray:
    allowed = (f"a list of 3..{MAX_FOOTPRINT_VERTICES} [x, y] vertices in metres, a convex "
               "polygon around the robot's centre (0, 0)")
    try:
        points = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise RobotError(f"{where}footprint must be {allowed}; got {value!r}") from None
    if (points.ndim != 2 or points.shape[1] != 2
            or not 3 <= len(points) <= MAX_FOOTPRINT_VERTICES
            or not np.all(np.isfinite(points)) or np.abs(points).max() > 5.0):
        raise RobotError(f"{where}footprint must be {allowed}, |x|, |y| <= 5 m; "
                         f"got {value!r}")
    edges = np.roll(points, -1, axis=0) - points
    cross = edges[:, 0] * np.roll(edges, -1, axis=0)[:, 1] - \
        edges[:, 1] * np.roll(edges, -1, axis=0)[:, 0]
    if not (np.all(cross > 0) or np.all(cross < 0)):
        raise RobotError(f"{where}footprint must be {allowed} (vertices in order, no three "
                         f"on a line); got {value!r}")
    # the centre must be strictly inside: on the inner side of every edge
    side = edges[:, 0] * (0.0 - points[:, 1]) - edges[:, 1] * (0.0 - points[:, 0])
    if not (np.all(side * np.sign(cross[0]) > 0)):
        raise RobotError(f"{where}footprint must be {allowed}: (0, 0) is not inside it")
    return points


def _padding(value: Any, where: str) -> float:
    try:
        return float(coerce("footprint_padding", value, PADDING_SPEC))
    except ParameterError as exc:
        raise RobotError(f"{where}{exc}") from None


def _inscribed(polygon: np.ndarray) -> float:
    """Distance from (0, 0) to the nearest edge of a convex polygon (0 inside it), m."""
    a, b = polygon, np.roll(polygon, -1, axis=0)
    edge = b - a
    t = np.clip(-(a * edge).sum(axis=1) / (edge * edge).sum(axis=1), 0.0, 1.0)
    nearest = a + t[:, None] * edge
    return float(np.hypot(nearest[:, 0], nearest[:, 1]).min())


# ------------------------------------------------------------------ files and registry
def robot_from_yaml(text: str, *, source: str = "<string>") -> RobotProfile:
    """Parse a profile from YAML text (``yaml.safe_load``)."""
    return RobotProfile.from_dict(parse_yaml(text, source, RobotError), source=source)


def load_robot_file(path: str | os.PathLike) -> RobotProfile:
    """Read a profile YAML file; RobotError names the file and what is wrong."""
    return robot_from_yaml(read_text(path, "robot profile", RobotError), source=str(path))


def robot_to_yaml(profile: RobotProfile) -> str:
    """The profile as YAML text that :func:`robot_from_yaml` reads back equal."""
    return yaml.safe_dump(profile.to_dict(), sort_keys=False, allow_unicode=True)


_ROBOTS: dict[str, RobotProfile] = {}
#: Registered profiles, name -> RobotProfile, the shipped ones first (a live read-only view).
ROBOTS: Mapping[str, RobotProfile] = MappingProxyType(_ROBOTS)


def register_robot(profile: RobotProfile) -> RobotProfile:
    """Make a profile available by name wherever a robot name is taken."""
    return register_named(_ROBOTS, profile, RobotProfile, "register_robot")


def robot_names() -> tuple[str, ...]:
    """Every registered profile name (the shipped ones first)."""
    return tuple(_ROBOTS)


def is_robot_file(name: str) -> bool:
    """Whether a robot argument names a profile file rather than a registered profile."""
    return name.lower().endswith(ROBOT_SUFFIXES)


def load_robot(robot: str | os.PathLike | RobotProfile | Mapping[str, Any],
               *, relative_to: str | os.PathLike | None = None) -> RobotProfile:
    """A profile from a registered name, a profile YAML path, a profile or a mapping.

    ``relative_to`` is the folder a relative file path is read from (a preset's folder).

    Raises
    ------
    RobotError
        An unknown name (listing the known ones) or a bad file (naming it, the key and
        the range).
    """
    if isinstance(robot, RobotProfile):
        return robot
    if isinstance(robot, Mapping):
        return RobotProfile.from_dict(robot, source="inline robot")
    if isinstance(robot, str) and robot in _ROBOTS:
        return _ROBOTS[robot]
    if isinstance(robot, os.PathLike) or (isinstance(robot, str) and is_robot_file(robot)):
        path = Path(robot)
        if relative_to is not None and not path.is_absolute():
            path = Path(relative_to) / path
        return load_robot_file(path)
    raise RobotError(f"unknown robot {robot!r}; known: {', '.join(_ROBOTS)}, or a robot "
                     "profile file path ending in .yaml")


def registered_name(robot: str | os.PathLike | RobotProfile) -> str:
    """The registered name of a robot profile; a profile from a file (or built in code) is
    registered first, with ``-loaded`` appended when a different profile has its name.

    For surfaces that pass a robot on by name (the viewer's scene, the API's default)."""
    if isinstance(robot, str) and robot in _ROBOTS:
        return robot
    profile = load_robot(robot)
    if _ROBOTS.get(profile.name) not in (None, profile):
        profile = replace(profile, name=f"{profile.name}-loaded")
    register_robot(profile)
    return profile.name


def _load_shipped() -> None:
    for text, source in shipped_files("robots", SHIPPED_ROBOTS):
        register_robot(robot_from_yaml(text, source=source))


_load_shipped()
