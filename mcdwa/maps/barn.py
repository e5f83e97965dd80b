"""BARN worlds: a Gazebo SDF world of cylinders -> GridMap, and BARN's reference path.

The BARN challenge (Perille et al. 2020; Daffan/the-barn-challenge) ships 300
static Gazebo worlds ``world_N.world``: ``unit_cylinder`` models of radius
0.075 m on a 0.15 m lattice, 30 columns wide, with side and bottom walls of the
same cylinders, and a path file ``path_files/path_N.npy`` per world whose length
gives the metric's optimal time. The world file is read, not a picture of it.

Reading the SDF
    Every ``<model>`` directly under ``<sdf><world>`` is read. A model whose
    collision geometry is a ``<cylinder>`` is an obstacle: its centre is the
    model's ``<pose>`` composed (in the plane) with its link's and collision's
    poses, its radius the geometry's ``<radius>``. If the world's ``<state>``
    gives a pose for the model, that pose wins (Gazebo applies the saved state
    after loading the models); in BARN's worlds both are the same. Planes (the
    ground) are skipped. Any other collision geometry is an error: the loader
    never drops an obstacle silently.

Rasterisation rule
    Cell ``(row, col)`` covers the square ``[x0, x0 + res) x [y0, y0 + res)``. It
    is blocked when some cylinder overlaps it with positive area, i.e. when the
    distance from the cylinder's centre to the (closed) square is smaller than
    the radius: ``d < r - 1e-9`` (the tolerance keeps a cylinder that only
    touches a cell edge, which happens on BARN's 0.075 m lattice, from blocking
    it through rounding). The blocked cells therefore cover each disc, and reach
    at most ``res * sqrt(2)`` beyond it (0.035 m at the default 0.025 m).

Extent
    The grid covers the cylinders, the start and the goal with a free margin
    (default 1 m) on every side, the origin snapped to a multiple of the
    resolution. BARN's worlds have walls on the left, right and bottom and are
    open beyond the top row, where the goal lies; the grid's edge (an obstacle
    in :class:`mcdwa.GridMap`) is the margin's distance outside them.

Start, goal and reference path
    From BARN's ``run.py`` (the copy in ``../shared/fixtures/barn/run.py.txt``,
    commit bf5a226): for the static worlds 0-299 it sets ``INIT_POSITION =
    [-2.25, 3, 1.57]`` and ``GOAL_POSITION = [0, 10]`` relative to it, so the
    start is (-2.25, 3, 1.57) and the goal (-2.25, 13): the middle of the course
    (the walls' centres are at x = -0.075 and -4.425). The module-level
    ``INIT_POSITION = [-2, 3, 1.57]`` at the top of run.py is overridden there.
    The path length is run.py's: the path file's (x, y) cells converted by
    ``path_coord_to_gazebo_coord`` (x * 0.15 - 4.575, y * 0.15 + 5.075), the
    start inserted first and the goal appended, summed segment by segment.
"""

from __future__ import annotations

import math
import os
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mcdwa.maps.grid import MAX_CELLS, GridMap, MapError

BARN_CYLINDER_RADIUS = 0.075  # m, the unit_cylinder of BARN's worlds
BARN_START = (-2.25, 3.0, 1.57)  # run.py, static worlds: INIT_POSITION (x, y, yaw)
BARN_GOAL_OFFSET = (0.0, 10.0)  # run.py: GOAL_POSITION, relative to the start
BARN_GOAL = (BARN_START[0] + BARN_GOAL_OFFSET[0], BARN_START[1] + BARN_GOAL_OFFSET[1])
DEFAULT_RESOLUTION = 0.025  # m per cell
DEFAULT_MARGIN = 1.0  # m of free space around the course
TOUCH_TOLERANCE = 1e-9  # m: a cylinder must overlap a cell by more than this to block it

_WORLD_INDEX = re.compile(r"^world_(\d+)$")


@dataclass(frozen=True, eq=False)
class BarnWorld:
    """A BARN world as read from its files.

    Attributes
    ----------
    grid : GridMap
        The rasterised course, with BARN's start and goal.
    cylinders : ndarray of shape (C, 3)
        Centre x, y and radius of every cylinder, m, in file order.
    index : int or None
        N of ``world_N.world`` (None for another file name).
    path_file : Path or None
        The path file read (None if there is none).
    reference_path : ndarray of shape (M + 2, 2) or None
        The path file's points in Gazebo coordinates, the start first and the goal last.
    path_length : float or None
        Length of ``reference_path``, m (BARN's ``path_length``).
    """

    grid: GridMap
    cylinders: np.ndarray
    index: int | None
    path_file: Path | None
    reference_path: np.ndarray | None
    path_length: float | None


def is_barn_world(path: str | os.PathLike) -> bool:
    """Whether a file name is a Gazebo world (``.world``, or ``.sdf``)."""
    return Path(path).suffix.lower() in (".world", ".sdf")


def load_barn_world(path: str | os.PathLike, *, resolution: float | None = None,
                    margin: float = DEFAULT_MARGIN,
                    path_file: str | os.PathLike | None = None) -> BarnWorld:
    """Read a BARN Gazebo world and its reference path.

    Parameters
    ----------
    path : str or path-like
        The ``.world`` / ``.sdf`` file.
    resolution : float, optional
        Cell size, m (default 0.025); in [0.005, 0.5].
    margin : float
        Free space kept around the course, the start and the goal, m; in [0, 10].
    path_file : str or path-like, optional
        BARN's ``path_N.npy``. Default: ``path_files/path_N.npy`` next to the world
        (BARN's own layout, ``worlds/BARN/path_files``) or in the folder above it
        (the fixtures' ``worlds/`` and ``path_files/``); none found gives
        ``path_length`` None.

    Returns
    -------
    BarnWorld

    Raises
    ------
    MapError
        A missing or unreadable file, a file that is not an SDF world, a world
        without cylinders, an unsupported collision geometry, a bad resolution or
        margin, or a malformed path file; the message names the file.
    """
    path = Path(path)
    src = str(path)
    resolution = DEFAULT_RESOLUTION if resolution is None else resolution
    if isinstance(resolution, bool) or not isinstance(resolution, (int, float)) or not (
            math.isfinite(resolution) and 0.005 <= resolution <= 0.5):
        raise MapError(f"{src}: resolution = {resolution!r} m/cell is outside [0.005, 0.5]")
    if isinstance(margin, bool) or not isinstance(margin, (int, float)) or not (
            math.isfinite(margin) and 0.0 <= margin <= 10.0):
        raise MapError(f"{src}: margin = {margin!r} m is outside [0, 10]")
    cylinders = read_cylinders(path)
    match = _WORLD_INDEX.match(path.stem)
    index = int(match.group(1)) if match else None
    grid = rasterise(cylinders, float(resolution), float(margin), name=path.stem, src=src,
                     description=f"BARN world {index if index is not None else path.stem}: "
                                 f"{len(cylinders)} cylinders")
    if path_file is None and index is not None:
        for folder in (path.parent, path.parent.parent):
            candidate = folder / "path_files" / f"path_{index}.npy"
            if candidate.is_file():
                path_file = candidate
                break
    reference = length = None
    if path_file is not None:
        path_file = Path(path_file)
        reference = reference_path(read_path_file(path_file))
        length = float(np.hypot(*np.diff(reference, axis=0).T).sum())
    return BarnWorld(grid=grid, cylinders=cylinders, index=index, path_file=path_file,
                     reference_path=reference, path_length=length)


# ------------------------------------------------------------------------- SDF
def read_cylinders(path: str | os.PathLike) -> np.ndarray:
    """The cylinders of a Gazebo SDF world: ndarray of shape (C, 3), centre x, y and radius.

    Raises
    ------
    MapError
        Missing file, not XML, not ``<sdf><world>``, no cylinder, a collision
        geometry other than a cylinder or a plane, or a bad number (file and model named).
    """
    path = Path(path)
    src = str(path)
    if not path.is_file():
        raise MapError(f"{src}: world file not found" if not path.exists()
                       else f"{src}: is not a file")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise MapError(f"{src}: not an SDF world (XML parse error: {exc})") from None
    except OSError as exc:
        raise MapError(f"{src}: cannot read file ({exc.strerror or exc})") from None
    if root.tag != "sdf":
        raise MapError(f"{src}: not an SDF world (the root element is <{root.tag}>, "
                       "expected <sdf>)")
    world = root.find("world")
    if world is None:
        raise MapError(f"{src}: not an SDF world (no <world> element under <sdf>)")
    state_poses = {}
    for state in world.findall("state"):
        for model in state.findall("model"):
            pose = model.find("pose")
            if pose is not None and model.get("name"):
                state_poses[model.get("name")] = _pose(pose, src, model.get("name"))
    cylinders = []
    for model in world.findall("model"):
        name = model.get("name") or "(unnamed)"
        model_pose = state_poses.get(name) or _pose(model.find("pose"), src, name)
        for link in model.findall("link"):
            link_pose = _compose(model_pose, _pose(link.find("pose"), src, name))
            for collision in link.findall("collision"):
                geometry = collision.find("geometry")
                shapes = [] if geometry is None else list(geometry)
                if not shapes or shapes[0].tag == "plane":
                    continue
                shape = shapes[0]
                if shape.tag != "cylinder":
                    raise MapError(f"{src}: model {name!r} has a <{shape.tag}> collision "
                                   "geometry; only cylinders (and the ground plane) are read")
                radius = _float(shape.findtext("radius"), src, name, "radius")
                if not radius > 0:
                    raise MapError(f"{src}: model {name!r}: cylinder radius must be > 0 m, "
                                   f"got {radius!r}")
                x, y, _ = _compose(link_pose, _pose(collision.find("pose"), src, name))
                cylinders.append((x, y, radius))
    if not cylinders:
        raise MapError(f"{src}: the world has no cylinder models (a BARN world is made of "
                       "unit_cylinder models)")
    return np.array(cylinders, dtype=float)


def _float(text: str | None, src: str, model: str, field: str) -> float:
    try:
        value = float((text or "").strip())
    except ValueError:
        raise MapError(f"{src}: model {model!r}: <{field}> must be a number, "
                       f"got {text!r}") from None
    if not math.isfinite(value):
        raise MapError(f"{src}: model {model!r}: <{field}> must be finite, got {text!r}")
    return value


def _pose(element: ET.Element | None, src: str, model: str) -> tuple[float, float, float]:
    """(x, y, yaw) of an SDF ``<pose>`` (x y z roll pitch yaw); absent -> identity."""
    if element is None or not (element.text or "").strip():
        return (0.0, 0.0, 0.0)
    parts = element.text.split()
    if len(parts) != 6:
        raise MapError(f"{src}: model {model!r}: <pose> must hold 6 numbers "
                       f"(x y z roll pitch yaw), got {element.text.strip()!r}")
    x, y, _, _, _, yaw = (_float(p, src, model, "pose") for p in parts)
    return (x, y, yaw)


def _compose(a: tuple[float, float, float],
             b: tuple[float, float, float]) -> tuple[float, float, float]:
    """Planar pose composition a ∘ b (b expressed in a's frame)."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return (a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], a[2] + b[2])


# ------------------------------------------------------------------ raster
def rasterise(cylinders: np.ndarray, resolution: float, margin: float, *, name: str = "",
              src: str = "world", description: str = "",
              start: tuple[float, float, float] = BARN_START,
              goal: tuple[float, float] = BARN_GOAL) -> GridMap:
    """Cylinders -> GridMap by the module's rule (blocked iff a disc overlaps the cell).

    Parameters
    ----------
    cylinders : ndarray of shape (C, 3)
        Centre x, y and radius, m.
    resolution, margin : float
        Cell size and free margin around the cylinders, start and goal, m.
    start : (x, y, yaw), goal : (x, y)
        Stored on the grid; they widen its extent too.

    Returns
    -------
    GridMap
        Occupancy 100 in blocked cells, 0 elsewhere.
    """
    xs = np.r_[cylinders[:, 0] - cylinders[:, 2], cylinders[:, 0] + cylinders[:, 2],
               start[0], goal[0]]
    ys = np.r_[cylinders[:, 1] - cylinders[:, 2], cylinders[:, 1] + cylinders[:, 2],
               start[1], goal[1]]
    # snapped outward to the resolution lattice (rounded first so 0.15 / 0.025 stays 6)
    x0 = math.floor(round((xs.min() - margin) / resolution, 6)) * resolution
    y0 = math.floor(round((ys.min() - margin) / resolution, 6)) * resolution
    cols = math.ceil(round((xs.max() + margin - x0) / resolution, 6))
    rows = math.ceil(round((ys.max() + margin - y0) / resolution, 6))
    if rows * cols > MAX_CELLS:
        raise MapError(f"{src}: {rows} x {cols} cells at {resolution} m exceeds the limit of "
                       f"{MAX_CELLS}; use a coarser resolution")
    blocked = np.zeros((rows, cols), dtype=bool)
    for cx, cy, r in cylinders:
        # the cells whose squares can lie within r of the centre
        c_lo = max(int(math.floor((cx - r - x0) / resolution)) - 1, 0)
        c_hi = min(int(math.floor((cx + r - x0) / resolution)) + 2, cols)
        r_lo = max(int(math.floor((cy - r - y0) / resolution)) - 1, 0)
        r_hi = min(int(math.floor((cy + r - y0) / resolution)) + 2, rows)
        left = x0 + np.arange(c_lo, c_hi) * resolution  # (w,) lower x of each cell
        bottom = y0 + np.arange(r_lo, r_hi) * resolution  # (h,)
        gap_x = np.maximum(np.maximum(left - cx, cx - (left + resolution)), 0.0)
        gap_y = np.maximum(np.maximum(bottom - cy, cy - (bottom + resolution)), 0.0)
        inside = gap_y[:, None] ** 2 + gap_x[None, :] ** 2 < (r - TOUCH_TOLERANCE) ** 2
        blocked[r_lo:r_hi, c_lo:c_hi] |= inside
    try:
        return GridMap(occupancy=np.where(blocked, 100, 0).astype(np.int8),
                       resolution=resolution, origin=(x0, y0, 0.0), name=name,
                       description=description, start=tuple(float(v) for v in start),
                       goal=tuple(float(v) for v in goal))
    except MapError as exc:
        raise MapError(f"{src}: {exc}") from None


# -------------------------------------------------------------------- paths
def read_path_file(path: str | os.PathLike) -> np.ndarray:
    """BARN's ``path_N.npy``: ndarray of shape (M, 2) of grid (x, y) coordinates.

    Raises
    ------
    MapError
        Missing, not a ``.npy`` array, or not of shape (M, 2) with M >= 1 and finite numbers.
    """
    path = Path(path)
    if not path.is_file():
        raise MapError(f"{path}: path file not found")
    try:
        points = np.load(path, allow_pickle=False)
    except (ValueError, OSError) as exc:
        raise MapError(f"{path}: not a numpy .npy path file ({exc})") from None
    if (points.ndim != 2 or points.shape[1] != 2 or len(points) < 1
            or not np.issubdtype(points.dtype, np.number)
            or not np.isfinite(points.astype(float)).all()):
        raise MapError(f"{path}: a BARN path file holds an (M, 2) array of finite numbers, "
                       f"got shape {points.shape} of {points.dtype}")
    return points.astype(float)


def path_coord_to_gazebo_coord(points: np.ndarray) -> np.ndarray:
    """BARN run.py's conversion of path-file cells to Gazebo metres, ndarray of shape (M, 2).

    ``x_gazebo = x * 0.15 - 0.075 - 30 * 0.15`` and ``y_gazebo = y * 0.15 + 0.075 + 5``.
    """
    points = np.asarray(points, dtype=float)
    diameter = 2 * BARN_CYLINDER_RADIUS
    r_shift = -BARN_CYLINDER_RADIUS - 30 * diameter
    c_shift = BARN_CYLINDER_RADIUS + 5.0
    return np.stack([points[:, 0] * diameter + r_shift, points[:, 1] * diameter + c_shift],
                    axis=1)


def reference_path(points: np.ndarray, *, start: tuple[float, ...] = BARN_START,
                   goal: tuple[float, float] = BARN_GOAL) -> np.ndarray:
    """run.py's path: the converted path-file points between the start and the goal.

    Parameters
    ----------
    points : ndarray of shape (M, 2), path-file cells

    Returns
    -------
    ndarray of shape (M + 2, 2), m
    """
    return np.vstack([np.asarray(start[:2], float), path_coord_to_gazebo_coord(points),
                      np.asarray(goal, float)])
