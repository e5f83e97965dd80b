"""Loading and saving maps: Nav2 map YAML + image, MovingAI ``.map`` / ``.scen``, arrays.

Nav2 map YAML
    Read exactly like ``nav2_map_server``'s ``map_io.cpp`` (``loadMapYaml`` /
    ``loadMapFromFile``, the GraphicsMagick per-pixel implementation used up to
    and including ROS 2 Jazzy). Required keys: ``image`` (relative to the YAML's
    directory unless absolute), ``resolution``, ``origin``, ``free_thresh``,
    ``occupied_thresh`` and ``negate`` (an int, or a boolean); ``mode`` is
    optional (``trinary``, the default, ``scale`` or ``raw``, case-insensitive).
    For every pixel (image quantities in GraphicsMagick's 16-bit quantum)::

        shade = mean(R, G, B [, A in trinary mode if the image has alpha]) / 65535
        occ   = shade if negate else 1 - shade
        trinary: 100 if occupied_thresh < occ, else 0 if occ < free_thresh, else -1
        scale:   -1 if alpha is not fully opaque, else as trinary but the cells in
                 between get rint((occ - free) / (occupied - free) * 100)
        raw:     v = round(shade * 255) (half away from zero); v if 0 <= v <= 100 else -1

    and image row ``y`` (0 = top) goes to map row ``H - 1 - y``. On top of what
    ``map_io.cpp`` checks we require ``resolution`` > 0, finite values and
    ``0 <= free_thresh < occupied_thresh <= 1`` (map_io.cpp enforces the latter
    only when saving), and we also accept a 2-element ``origin`` (yaw 0).

    Optional project keys: ``name``, ``description``, ``start: [x, y(, yaw)]``,
    ``goal: [x, y]`` and ``moving_obstacles: [{start: [x, y], end: [x, y],
    speed: s, radius: r, phase: p}, ...]``. Unknown keys are ignored, as Nav2 does.

MovingAI
    ``.map`` grids (``type octile``; ``.``, ``G``, ``S`` free, ``@``, ``O``,
    ``T``, ``W`` blocked) with a chosen cell size, origin (0, 0) and the file's
    top row at the highest y; ``.scen`` scenario lists.

YAML files are read with PyYAML's ``yaml.safe_load`` (YAML 1.1 core types:
``yes``/``no`` are booleans, as in the ``yaml-cpp`` that map_server uses);
images with Pillow, see :mod:`mcdwa.maps.images`.
"""

from __future__ import annotations

import json
import math
import os
import re
import reprlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from mcdwa.maps.grid import MAX_CELLS, GridMap, MapError
from mcdwa.maps.images import decode_image, read_image, write_pgm, write_png
from mcdwa.maps.obstacles import MovingObstacle

NAV2_MODES = ("trinary", "scale", "raw")
QUANTUM_MAX = 65535  # GraphicsMagick Q16 MaxRGB: Nav2 does its pixel arithmetic in these units

# What save_map_yaml writes: Nav2 map_saver's trinary pixel values and the classic
# map_saver thresholds (0.196 keeps the unknown gray 205, occ = 0.196078..., unknown).
SAVE_OCCUPIED_THRESH = 0.65
SAVE_FREE_THRESH = 0.196
PIXEL_OCCUPIED, PIXEL_FREE, PIXEL_UNKNOWN = 0, 254, 205

MOVINGAI_FREE = frozenset(".GS")
MOVINGAI_BLOCKED = frozenset("@OTW")

_OBSTACLE_KEYS = ("start", "end", "speed", "radius", "phase")


# =================================================================== load_map
def load_map(source: str | os.PathLike | np.ndarray, *,
             resolution: float | None = None) -> GridMap:
    """Load a map from a file or an array.

    Parameters
    ----------
    source : str, path-like or ndarray
        * ``.yaml`` / ``.yml``: Nav2 map YAML plus its image (see the module
          docstring); ``resolution`` must not be given, the YAML holds it.
        * ``.map``: MovingAI grid; ``resolution`` is the cell size in metres
          (default 1.0), the origin is (0, 0) and the file's top row is the
          highest y.
        * ``.pgm`` / ``.png``: a bare map image. It has no resolution or origin, so
          ``resolution`` is required; the image is read like a Nav2 trinary map
          with ``negate: 0``, ``occupied_thresh: 0.65``, ``free_thresh: 0.196``
          and origin (0, 0, 0).
        * ``.world`` / ``.sdf``: a BARN Gazebo world, its cylinders rasterised
          (:func:`mcdwa.maps.barn.load_barn_world`); ``resolution`` defaults to
          0.025 m; start and goal are BARN's.
        * ndarray of shape (H, W): :meth:`GridMap.from_array` (row 0 = lowest y;
          booleans mean blocked, numbers are occupancy percent, -1 unknown);
          ``resolution`` is required.
    resolution : float, optional
        Cell size in metres, for the sources above that need it.

    Returns
    -------
    GridMap

    Raises
    ------
    MapError
        Missing file, unsupported extension, or anything malformed; the message
        names the file (and the line or field).
    """
    if isinstance(source, np.ndarray):
        if resolution is None:
            raise MapError("array map: resolution= (metres per cell) is required")
        return GridMap.from_array(source, resolution)
    if not isinstance(source, (str, os.PathLike)):
        raise TypeError(f"load_map expects a path or a numpy array, got {type(source).__name__}")
    path = Path(source)
    suffix = path.suffix.lower()
    if suffix in (".world", ".sdf"):
        from mcdwa.maps.barn import load_barn_world  # BARN Gazebo worlds

        return load_barn_world(path, resolution=resolution).grid
    if suffix not in (".yaml", ".yml", ".map", ".pgm", ".png"):
        raise MapError(f"{path}: unsupported map file type {path.suffix!r}; expected a Nav2 "
                       "map .yaml/.yml, a MovingAI .map, a BARN Gazebo .world, or a .pgm/.png "
                       "image with resolution=")
    if not path.is_file():
        raise MapError(f"{path}: map file not found" if not path.exists()
                       else f"{path}: is not a file")
    if suffix in (".yaml", ".yml"):
        if resolution is not None:
            raise MapError(f"{path}: a Nav2 map YAML defines its own resolution; "
                           "do not pass resolution=")
        return _load_nav2_yaml(path)
    if suffix == ".map":
        return _load_movingai_map(path, 1.0 if resolution is None else resolution)
    if resolution is None:
        raise MapError(f"{path}: a bare image has no resolution or origin; load the Nav2 map "
                       "YAML that references it, or pass resolution=")
    occupancy = nav2_occupancy(read_image(path), mode="trinary", negate=False,
                               free_thresh=SAVE_FREE_THRESH,
                               occupied_thresh=SAVE_OCCUPIED_THRESH)
    return _build_grid(path, occupancy[::-1], resolution=resolution, name=path.stem)


# ======================================================================= Nav2
def nav2_occupancy(image: np.ndarray, *, mode: str = "trinary", negate: bool = False,
                   free_thresh: float = SAVE_FREE_THRESH,
                   occupied_thresh: float = SAVE_OCCUPIED_THRESH) -> np.ndarray:
    """Occupancy of each pixel by nav2_map_server's rules (no row flip).

    Parameters
    ----------
    image : ndarray of shape (H, W) or (H, W, C), float in [0, 1]
        As returned by :func:`mcdwa.maps.images.read_image`; C = 1 gray, 2 gray +
        alpha, 3 RGB, 4 RGBA. Values are snapped to GraphicsMagick's 16-bit
        quantum (exact for 8- and 16-bit images).
    mode : {"trinary", "scale", "raw"}
    negate : bool
        If true, dark pixels are free (ignored in raw mode, as in Nav2).
    free_thresh, occupied_thresh : float
        Thresholds on ``occ`` (see the module docstring).

    Returns
    -------
    occupancy : ndarray of shape (H, W), int8
        0..100 or -1 (unknown), in the image's row order (row 0 = top).
    """
    image = np.asarray(image, dtype=np.float64)
    if image.ndim == 2:
        image = image[:, :, None]
    if image.ndim != 3 or image.shape[2] not in (1, 2, 3, 4):
        raise ValueError(f"image must have shape (H, W) or (H, W, 1..4), got {image.shape}")
    if mode not in NAV2_MODES:
        raise ValueError(f"mode must be one of {NAV2_MODES}, got {_shown(mode)}")
    quantum = np.rint(np.clip(image, 0.0, 1.0) * QUANTUM_MAX)
    n_channels = image.shape[2]
    has_alpha = n_channels in (2, 4)
    color = quantum[:, :, :1].repeat(3, axis=2) if n_channels <= 2 else quantum[:, :, :3]
    alpha = quantum[:, :, -1] if has_alpha else np.full(image.shape[:2], float(QUANTUM_MAX))
    # map_io.cpp: channels = {R, G, B} (+ MaxRGB - opacity, i.e. alpha, in trinary mode
    # when img.matte()); shade = scaleQuantumToDouble(sum / channels.size())
    if mode == "trinary" and has_alpha:
        shade = ((color.sum(axis=2) + alpha) / 4.0) / QUANTUM_MAX
    else:
        shade = (color.sum(axis=2) / 3.0) / QUANTUM_MAX
    if mode == "raw":
        scaled = shade * 255.0
        value = np.floor(scaled)
        value += (scaled - value) >= 0.5  # std::round: halves away from zero (shade >= 0)
        return np.where((value >= 0) & (value <= 100), value, -1).astype(np.int8)
    occ = shade if negate else 1.0 - shade
    occupied = occupied_thresh < occ
    free = ~occupied & (occ < free_thresh)
    out = np.full(occ.shape, -1, dtype=np.int8)
    out[free] = 0
    out[occupied] = 100
    if mode == "scale":
        between = ~occupied & ~free
        scaled = np.rint((occ - free_thresh) / (occupied_thresh - free_thresh) * 100.0)
        out[between] = scaled[between].astype(np.int8)
        out[alpha != QUANTUM_MAX] = -1  # pixel.alphaQuantum() != OpaqueOpacity
    return out


def _load_nav2_yaml(path: Path) -> GridMap:
    """Nav2 map YAML + image -> GridMap (see the module docstring for the rules)."""
    src = str(path)
    doc = _load_yaml(_read_text(path), src)

    image = _required(doc, "image", src)
    if not isinstance(image, str) or not image:
        raise MapError(f"{src}: field 'image' must be a non-empty file name, got {_shown(image)}")
    image_path = Path(image) if Path(image).is_absolute() else path.parent / image
    settings = _nav2_settings(doc, src)
    try:
        pixels = read_image(image_path)
    except MapError as exc:
        raise MapError(f"{src}: cannot load field 'image' = {_shown(image)}: {exc}") from None
    return _nav2_grid(doc, pixels, settings, path)


def load_nav2_upload(yaml_text: str, image: bytes, *, name: str = "upload",
                     max_obstacles: int | None = None) -> GridMap:
    """A Nav2 map from its YAML text and image bytes (an upload), by map_server's rules.

    The image is ``image`` (PGM, PNG or BMP, recognised from its bytes); the YAML's
    ``image`` field is not read and no file is opened.

    Parameters
    ----------
    yaml_text : str
        The map YAML (resolution, origin, negate, occupied_thresh, free_thresh, mode,
        and our optional name, description, start, goal, moving_obstacles).
    image : bytes
        The map image file's contents.
    name : str
        Names the map in error messages and is its default name.
    max_obstacles : int, optional
        Most ``moving_obstacles`` accepted (checked before any is built or the image is
        decoded); None: no limit.

    Returns
    -------
    GridMap

    Raises
    ------
    MapError
        Invalid YAML, a missing or bad field, or an unreadable image (the message
        names ``name`` and the field).
    """
    doc = _load_yaml(yaml_text, name)
    obstacles = doc.get("moving_obstacles")
    if max_obstacles is not None and isinstance(obstacles, list) and len(obstacles) > max_obstacles:
        raise MapError(f"{name}: field 'moving_obstacles' has {len(obstacles)} obstacles, more "
                       f"than the limit of {max_obstacles}")
    settings = _nav2_settings(doc, name)
    try:
        pixels = decode_image(image, source=f"{name}: image")
    except MapError as exc:
        raise MapError(f"{name}: cannot load the image: {exc}") from None
    return _nav2_grid(doc, pixels, settings, Path(name))


def _nav2_settings(doc: dict, src: str) -> dict:
    """The map_server fields of a map YAML, checked (MapError naming ``src``)."""
    resolution = _number(_required(doc, "resolution", src), "resolution", src)
    if not resolution > 0:
        raise MapError(f"{src}: field 'resolution' must be > 0 m/cell, got {_shown(resolution)}")
    origin = _vector(_required(doc, "origin", src), (2, 3), "origin", src,
                     "[x, y, yaw] (or [x, y])")
    free_thresh = _number(_required(doc, "free_thresh", src), "free_thresh", src)
    occupied_thresh = _number(_required(doc, "occupied_thresh", src), "occupied_thresh", src)
    if not 0.0 <= free_thresh < occupied_thresh <= 1.0:
        raise MapError(f"{src}: fields 'free_thresh' = {_shown(free_thresh)} and 'occupied_thresh' "
                       f"= {_shown(occupied_thresh)} must satisfy 0 <= free_thresh < "
                       "occupied_thresh <= 1")
    mode = doc.get("mode", "trinary")  # map_io.cpp: absent -> MapMode::Trinary
    if not isinstance(mode, str) or mode.lower() not in NAV2_MODES:
        raise MapError(f"{src}: field 'mode' must be one of trinary, scale, raw; "
                       f"got {_shown(mode)}")
    negate = _required(doc, "negate", src)
    if not isinstance(negate, int):  # bool is an int: both accepted, like map_io.cpp
        raise MapError(f"{src}: field 'negate' must be 0/1 or true/false, got {_shown(negate)}")
    return dict(resolution=resolution, origin=origin, free_thresh=free_thresh,
                occupied_thresh=occupied_thresh, mode=mode.lower(), negate=bool(negate))


def _nav2_grid(doc: dict, pixels: np.ndarray, settings: dict, path: Path) -> GridMap:
    occupancy = nav2_occupancy(pixels, mode=settings["mode"], negate=settings["negate"],
                               free_thresh=settings["free_thresh"],
                               occupied_thresh=settings["occupied_thresh"])
    return _build_grid(path, occupancy[::-1], resolution=settings["resolution"],
                       origin=settings["origin"], **_project_metadata(doc, path))


def _project_metadata(doc: dict, path: Path) -> dict:
    """Our optional keys: name, description, start, goal, moving_obstacles."""
    src = str(path)
    name = doc.get("name", path.stem)
    description = doc.get("description", "")
    for field, value in (("name", name), ("description", description)):
        if not isinstance(value, str):
            raise MapError(f"{src}: field '{field}' must be a string (quote it), "
                           f"got {_shown(value)}")
    start = doc.get("start")
    if start is not None:
        start = _vector(start, (2, 3), "start", src, "[x, y] or [x, y, yaw]")
    goal = doc.get("goal")
    if goal is not None:
        goal = _vector(goal, (2,), "goal", src, "[x, y]")
    return dict(name=name, description=description, start=start, goal=goal,
                moving_obstacles=_moving_obstacles(doc.get("moving_obstacles"), src))


def _moving_obstacles(value, src: str) -> tuple[MovingObstacle, ...]:
    if value is None:
        return ()
    if not isinstance(value, list):
        raise MapError(f"{src}: field 'moving_obstacles' must be a list of "
                       f"{{start: [x, y], end: [x, y], ...}} mappings, got {_shown(value)}")
    obstacles = []
    for index, item in enumerate(value):
        field = f"moving_obstacles[{index}]"
        if not isinstance(item, dict):
            raise MapError(f"{src}: field '{field}' must be a mapping, got {_shown(item)}")
        unknown = [key for key in item if key not in _OBSTACLE_KEYS]
        if unknown:
            raise MapError(f"{src}: field '{field}' has unknown keys {_shown(unknown)}; "
                           f"allowed: {', '.join(_OBSTACLE_KEYS)}")
        kwargs = {}
        for key in ("start", "end"):
            if key not in item:
                raise MapError(f"{src}: field '{field}' is missing '{key}'")
            kwargs[key] = _vector(item[key], (2,), f"{field}.{key}", src, "[x, y]")
        for key in ("speed", "radius", "phase"):
            if key in item:
                kwargs[key] = _number(item[key], f"{field}.{key}", src)
        try:
            obstacles.append(MovingObstacle(**kwargs))
        except ValueError as exc:
            raise MapError(f"{src}: field '{field}': {exc}") from None
    return tuple(obstacles)


def save_map_yaml(grid: GridMap, yaml_path: str | os.PathLike, *,
                  image_name: str | None = None) -> Path:
    """Save a map as a Nav2 map YAML plus a trinary image, with deterministic bytes.

    The image uses Nav2 map_saver's trinary rule with ``free_thresh`` 0.196 and
    ``occupied_thresh`` 0.65: unknown (-1) -> 205, 0..20 -> 254 (free),
    65..100 -> 0 (occupied), 21..64 -> 205 (unknown). Occupancy values 0, 100
    and -1 therefore survive :func:`load_map` exactly; values in between do not.
    The YAML also holds our keys (name, description, start, goal,
    moving_obstacles) in JSON-compatible flow style.

    Parameters
    ----------
    grid : GridMap
    yaml_path : str or path-like
        ``.yaml`` / ``.yml`` file to write (overwritten).
    image_name : str, optional
        Image file name relative to the YAML's directory; ``.png`` (default
        ``<yaml stem>.png``) or ``.pgm``.

    Returns
    -------
    yaml_path : Path
    """
    yaml_path = Path(yaml_path)
    if yaml_path.suffix.lower() not in (".yaml", ".yml"):
        raise ValueError(f"{yaml_path}: the map file must end in .yaml or .yml")
    image_name = image_name if image_name is not None else yaml_path.stem + ".png"
    image_suffix = Path(image_name).suffix.lower()
    if Path(image_name).is_absolute() or image_suffix not in (".png", ".pgm"):
        raise ValueError(f"image_name must be a relative .png or .pgm path, got {image_name!r}")

    occupancy = grid.occupancy
    free_max = round(SAVE_FREE_THRESH * 100)  # map_io.cpp: std::rint(free_thresh * 100)
    occupied_min = round(SAVE_OCCUPIED_THRESH * 100)
    pixels = np.full(occupancy.shape, PIXEL_UNKNOWN, dtype=np.uint8)
    pixels[(occupancy >= 0) & (occupancy <= free_max)] = PIXEL_FREE
    pixels[occupancy >= occupied_min] = PIXEL_OCCUPIED
    writer = write_png if image_suffix == ".png" else write_pgm
    writer(yaml_path.parent / image_name, np.ascontiguousarray(pixels[::-1]))  # top row first

    def dump(value) -> str:
        return json.dumps(value, ensure_ascii=False)

    lines = [
        "# Nav2 map_server map; extra keys (name ... moving_obstacles) are mcdwa's.",
        f"image: {dump(image_name)}",
        "mode: trinary",
        f"resolution: {dump(grid.resolution)}",
        f"origin: {dump(list(grid.origin))}",
        "negate: 0",
        f"occupied_thresh: {dump(SAVE_OCCUPIED_THRESH)}",
        f"free_thresh: {dump(SAVE_FREE_THRESH)}",
        f"name: {dump(grid.name)}",
        f"description: {dump(grid.description)}",
    ]
    if grid.start is not None:
        lines.append(f"start: {dump([float(v) for v in grid.start])}")
    if grid.goal is not None:
        lines.append(f"goal: {dump([float(v) for v in grid.goal])}")
    if grid.moving_obstacles:
        lines.append("moving_obstacles:")
        lines.extend(f"  - {dump(obstacle.to_dict())}" for obstacle in grid.moving_obstacles)
    else:
        lines.append("moving_obstacles: []")
    yaml_path.write_text("\n".join(lines) + "\n", encoding="utf-8", newline="\n")
    return yaml_path


# ==================================================================== MovingAI
def _load_movingai_map(path: Path, resolution: float) -> GridMap:
    """MovingAI ``.map`` -> GridMap; file row 0 (top) becomes map row H-1."""
    src = str(path)
    lines = _read_bytes(path).replace(b"\r\n", b"\n").replace(b"\r", b"\n").split(b"\n")
    if lines[-1] == b"":  # the newline ending the last line does not start another one
        lines.pop()
    index = 0

    def header_line(expected: str) -> tuple[int, list[str]]:
        nonlocal index
        while index < len(lines) and not lines[index].strip():
            index += 1
        if index >= len(lines):
            raise MapError(f"{src}: truncated header: the file ends before '{expected}'")
        index += 1
        try:
            return index, lines[index - 1].decode("ascii").split()
        except UnicodeDecodeError:
            raise MapError(f"{src}:{index}: header line is not ASCII text") from None

    lineno, tokens = header_line("type octile")
    if tokens[:1] != ["type"] or len(tokens) != 2:
        raise MapError(f"{src}:{lineno}: expected 'type octile', found {' '.join(tokens)!r}")
    if tokens[1] != "octile":
        raise MapError(f"{src}:{lineno}: unsupported map type {tokens[1]!r} (only 'octile')")
    size: dict[str, int] = {}
    while True:
        lineno, tokens = header_line("map")
        if tokens == ["map"]:
            break
        if len(tokens) != 2 or tokens[0] not in ("height", "width") or tokens[0] in size:
            raise MapError(f"{src}:{lineno}: expected 'height H', 'width W' or 'map', found "
                           f"{' '.join(tokens)!r}")
        if not tokens[1].isdigit() or int(tokens[1]) < 1:
            raise MapError(f"{src}:{lineno}: {tokens[0]} must be a positive integer, got "
                           f"{tokens[1]!r}")
        size[tokens[0]] = int(tokens[1])
    for key in ("height", "width"):
        if key not in size:
            raise MapError(f"{src}: header has no '{key}' line before 'map'")
    height, width = size["height"], size["width"]
    if height * width > MAX_CELLS:
        raise MapError(f"{src}: {height} x {width} cells exceeds the limit of {MAX_CELLS}")

    first = index  # 0-based index of the first grid row; its line number is first + 1
    rows = [line.rstrip() for line in lines[first:first + height]]
    if len(rows) < height:
        raise MapError(f"{src}: expected {height} map rows after 'map' (line {first}), "
                       f"found only {len(rows)}")
    for r, row in enumerate(rows):
        if len(row) != width:
            raise MapError(f"{src}:{first + r + 1}: map row {r + 1} has {len(row)} characters, "
                           f"expected width {width}")
    codes = np.frombuffer(b"".join(rows), dtype=np.uint8).reshape(height, width)
    table = np.full(256, -2, dtype=np.int8)  # -2: not a terrain character
    table[[ord(c) for c in MOVINGAI_FREE]] = 0
    table[[ord(c) for c in MOVINGAI_BLOCKED]] = 100
    occupancy = table[codes]
    if (occupancy == -2).any():
        r, c = (int(v) for v in np.argwhere(occupancy == -2)[0])
        char = chr(codes[r, c]) if codes[r, c] < 128 else f"byte 0x{codes[r, c]:02x}"
        raise MapError(f"{src}:{first + r + 1}: unknown terrain character {char!r} in column "
                       f"{c + 1}; expected one of . G S (free) or @ O T W (blocked)")
    return _build_grid(path, occupancy[::-1], resolution=resolution, name=path.stem)


@dataclass(frozen=True)
class Scenario:
    """One line of a MovingAI ``.scen`` file.

    Parameters
    ----------
    bucket : int
        Difficulty bucket.
    map_name : str
        The ``.map`` file the scenario belongs to.
    map_width, map_height : int
        Size of that map, cells.
    start, goal : (x, y) of int
        Cells as in the file: x = column, y = row counted from the file's TOP row.
    optimal_length : float
        Optimal octile path length in cells (sqrt(2) diagonals, no corner cutting).
    """

    bucket: int
    map_name: str
    map_width: int
    map_height: int
    start: tuple[int, int]
    goal: tuple[int, int]
    optimal_length: float


def load_scenario(path: str | os.PathLike) -> list[Scenario]:
    """Read a MovingAI ``.scen`` file (``version 1``, tab-separated lines).

    Parameters
    ----------
    path : str or path-like

    Returns
    -------
    list of Scenario
        In file order.

    Raises
    ------
    MapError
        Missing file, wrong header, or a malformed line (file and line named).
    """
    path = Path(path)
    src = str(path)
    if not path.is_file():
        raise MapError(f"{src}: scenario file not found" if not path.exists()
                       else f"{src}: is not a file")
    lines = _read_text(path).replace("\r\n", "\n").replace("\r", "\n").split("\n")
    body = [(n, line) for n, line in enumerate(lines, start=1) if line.strip()]
    if not body:
        raise MapError(f"{src}: empty scenario file (expected a 'version 1' header)")
    lineno, header = body[0]
    tokens = header.split()
    if len(tokens) != 2 or tokens[0] != "version":
        raise MapError(f"{src}:{lineno}: expected 'version 1', found {header.strip()!r}")
    if tokens[1] not in ("1", "1.0"):
        raise MapError(f"{src}:{lineno}: unsupported scenario version {tokens[1]!r} "
                       "(only version 1)")
    scenarios = []
    for lineno, line in body[1:]:
        fields = line.strip().split("\t") if "\t" in line else line.split()
        if len(fields) != 9:
            raise MapError(f"{src}:{lineno}: expected 9 tab-separated fields (bucket, map, "
                           "width, height, start x, start y, goal x, goal y, optimal length), "
                           f"found {len(fields)}")
        bucket, map_name, *numbers, length = fields
        try:
            bucket_value = int(bucket)
            width, height, sx, sy, gx, gy = (int(v) for v in numbers)
            optimal = float(length)
        except ValueError:
            raise MapError(f"{src}:{lineno}: bucket, sizes and coordinates must be integers "
                           "and the optimal length a number") from None
        if width < 1 or height < 1:
            raise MapError(f"{src}:{lineno}: map size {width} x {height} is empty")
        for label, (x, y) in (("start", (sx, sy)), ("goal", (gx, gy))):
            if not (0 <= x < width and 0 <= y < height):
                raise MapError(f"{src}:{lineno}: {label} ({x}, {y}) is outside the "
                               f"{width} x {height} map")
        if not (math.isfinite(optimal) and optimal >= 0):
            raise MapError(f"{src}:{lineno}: optimal length {length!r} must be finite and >= 0")
        scenarios.append(Scenario(bucket_value, map_name.strip(), width, height, (sx, sy),
                                  (gx, gy), optimal))
    return scenarios


def scenario_to_world(scenario: Scenario, grid: GridMap) -> tuple[np.ndarray, np.ndarray]:
    """World coordinates of a scenario's start and goal cells (cell centres).

    The file's y counts rows from the top, so cell (x, y) is map cell
    ``(row H - 1 - y, col x)`` of a grid loaded with :func:`load_map`.

    Parameters
    ----------
    scenario : Scenario
    grid : GridMap
        The scenario's map, shape (map_height, map_width).

    Returns
    -------
    start, goal : ndarray of shape (2,)
        World (x, y) in metres.
    """
    height, width = grid.shape
    if (scenario.map_height, scenario.map_width) != (height, width):
        raise MapError(f"scenario for {scenario.map_name!r} expects a {scenario.map_width} x "
                       f"{scenario.map_height} map, the grid {grid.name!r} is "
                       f"{width} x {height}")
    points = [grid.cell_to_world(height - 1 - y, x) for x, y in (scenario.start, scenario.goal)]
    return points[0], points[1]


# ==================================================================== helpers
def _read_bytes(path: Path) -> bytes:
    try:
        return path.read_bytes()
    except OSError as exc:
        raise MapError(f"{path}: cannot read file ({exc.strerror or exc})") from None


def _read_text(path: Path) -> str:
    try:
        return _read_bytes(path).decode("utf-8")
    except UnicodeDecodeError as exc:
        raise MapError(f"{path}: not UTF-8 text (byte {exc.start})") from None


class _MapYamlLoader(getattr(yaml, "CSafeLoader", yaml.SafeLoader)):  # libyaml: ~5x faster
    """``yaml.SafeLoader`` that refuses duplicate keys and aliased lists and mappings, and
    reads ``1e-3`` / ``-.5`` as floats.

    PyYAML keeps the last of duplicated keys where map_server's yaml-cpp uses
    the first, so duplicates are an error. PyYAML's YAML 1.1 float pattern
    leaves ``1e-3`` (no dot), ``1.5e3`` (unsigned exponent) and ``-.5`` as
    strings where yaml-cpp reads numbers, so those are resolved as floats too.
    An alias (``*name``) of a list or mapping and a merge key (``<<``) are refused: a map
    file has no use for them, and nine of them a level expand a 600-byte file into
    gigabytes. (An alias is the anchored node itself, so it is the second construction of
    one node; scalars are immutable and bounded by the file's size, so they may repeat.)
    """

    def construct_object(self, node, deep=False):
        if node in self.constructed_objects and not isinstance(node, yaml.ScalarNode):
            raise yaml.constructor.ConstructorError(
                None, None, "an alias repeats a list or mapping: a map YAML may not use "
                            "anchors and aliases of them", node.start_mark)
        return super().construct_object(node, deep=deep)

    def flatten_mapping(self, node):
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":  # copies pairs: 9^levels of them
                raise yaml.constructor.ConstructorError(
                    None, None, "a merge key (<<) is not allowed in a map YAML",
                    key_node.start_mark)
        super().flatten_mapping(node)

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            self.flatten_mapping(node)
            seen = set()
            for key_node, _ in node.value:
                if not isinstance(key_node, yaml.ScalarNode):
                    continue  # SafeLoader's own check refuses unhashable keys
                key = self.construct_object(key_node, deep=deep)
                if key in seen:
                    raise yaml.constructor.ConstructorError(
                        "while constructing a mapping", node.start_mark,
                        f"found duplicate key {_shown(key)}", key_node.start_mark)
                seen.add(key)
        return super().construct_mapping(node, deep=deep)


_MapYamlLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:(?:[0-9]+\.[0-9]*|\.[0-9]+)(?:[eE][-+]?[0-9]+)?|[0-9]+[eE][-+]?[0-9]+)$"),
    list("-+.0123456789"))


def _load_yaml(text: str, src: str) -> dict:
    """Parse a map file's YAML; syntax errors and non-mappings -> MapError naming the file."""
    if "\x00" in text:  # libyaml reads a string up to its first NUL
        raise MapError(f"{src}: invalid YAML: the text contains a NUL character")
    try:
        doc = yaml.load(text, Loader=_MapYamlLoader)  # noqa: S506 (a SafeLoader subclass)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"{src}:{mark.line + 1}" if mark is not None else src
        problem = getattr(exc, "problem", None) or str(exc)
        context = getattr(exc, "context", None)
        detail = f"{problem} ({context})" if context else problem
        raise MapError(f"{where}: invalid YAML: {detail}") from None
    except RecursionError:
        raise MapError(f"{src}: invalid YAML: nested too deeply") from None
    except ValueError as exc:  # int() of a scalar past sys.get_int_max_str_digits()
        raise MapError(f"{src}: invalid YAML: {_shown(str(exc))}") from None
    if not isinstance(doc, dict):
        got = "an empty document" if doc is None else f"a {type(doc).__name__}"
        raise MapError(f"{src}: the YAML document must be a mapping of keys to values, "
                       f"got {got}")
    return doc


def _required(doc: dict, key: str, src: str):
    if key not in doc:
        raise MapError(f"{src}: missing required field '{key}'")
    return doc[key]


def _number(value, field: str, src: str) -> float:
    """A finite int or float (not a bool)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise MapError(f"{src}: field '{field}' must be a number, got {_shown(value)}")
    try:
        number = float(value)
    except OverflowError:  # an int past the float range (about 1.8e308)
        raise MapError(f"{src}: field '{field}' = {_shown(value)} is out of range") from None
    if not math.isfinite(number):
        raise MapError(f"{src}: field '{field}' must be finite, got {_shown(value)}")
    return number


_SHOWN = reprlib.Repr()  # (keyword arguments only from Python 3.12)
_SHOWN.maxlevel, _SHOWN.maxdict, _SHOWN.maxlist, _SHOWN.maxtuple, _SHOWN.maxset = 2, 4, 6, 6, 4
_SHOWN.maxstring, _SHOWN.maxlong, _SHOWN.maxother = 60, 40, 60


def _shown(value) -> str:
    """``repr(value)`` cut short (nesting, items, digits, characters), for messages: a
    value from a file is never echoed in full."""
    return _SHOWN.repr(value)


def _vector(value, lengths: tuple[int, ...], field: str, src: str,
            shape: str) -> tuple[float, ...]:
    """A list of finite numbers; a missing third element (yaw) becomes 0."""
    if not isinstance(value, list) or len(value) not in lengths:
        raise MapError(f"{src}: field '{field}' must be a list {shape}, got {_shown(value)}")
    numbers = tuple(_number(v, field, src) for v in value)
    return numbers + (0.0,) if len(numbers) == 2 and 3 in lengths else numbers


def _build_grid(path: Path, occupancy: np.ndarray, **kwargs) -> GridMap:
    """GridMap(...) with GridMap's own validation errors prefixed by the file name."""
    try:
        return GridMap(occupancy=np.ascontiguousarray(occupancy), **kwargs)
    except MapError as exc:
        raise MapError(f"{path}: {exc}") from None
