"""Benchmark: planners x maps x seeds, run in parallel, rows per episode, an aggregate table.

A run is a list of :class:`MapTask` (one per map file). A task loads its map
once, fixes the start/goal pairs, plans the global path once per pair and
per distinct (radius + margin, path_clearance) with :meth:`Planner.plan_path`
and simulates every planner x seed on it, so planners with the same
clearances follow the same global path. The path is exactly what
:func:`mcdwa.simulate` would plan itself, so sharing it changes no result. Tasks run on an executor:

- ``local``: :class:`concurrent.futures.ProcessPoolExecutor` with ``workers``
  processes (``workers=1`` runs in this process, no pool);
- ``ray``: one Ray task per map (``ray`` is imported only then), on a local
  Ray instance or on an existing cluster given by ``address``.

Both give identical rows (episodes are deterministic per seed); only
``planning_ms`` (wall time) differs.

Start / goal pairs (``start_goal``)
    ``map``: the map file's own start and goal (one pair). ``scen``: rows of a
    MovingAI ``.scen`` file (``--scen``, or ``foo.map.scen`` / ``foo.scen``
    next to ``foo.map``); ``pairs`` rows are taken evenly spaced over the
    file's rows sorted by bucket (stable), i.e. across the difficulty range;
    the start yaw faces along the A* path. ``sample``: ``pairs`` pairs drawn
    from free space with a seeded generator (``sample_seed`` and the map's
    name, so every map gets its own pairs and a rerun gets the same ones), see
    :func:`sample_start_goal`. ``auto`` (default): ``map`` if the map defines a
    start and goal, else ``scen`` if a scenario file is found, else ``sample``.

How failures enter the numbers
    Every episode is a row. ``reason`` is ``goal``, ``collision``, ``stuck``,
    ``max_steps`` (simulated), ``no_path`` (A* found no path for the robot's
    radius + margin, no episode) or ``error`` (the map or pair could not be
    used; ``message`` says why). Rates are over the simulated episodes;
    metric means are given (a) over each planner's successful episodes and
    (b) over the *common successes*: the cases (map, pair, seed) that every
    planner in the run solved, so every planner is averaged over the same
    episodes. See :func:`aggregate`.
"""

from __future__ import annotations

import csv
import json
import math
import os
import re
import time
import zlib
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
from scipy import ndimage

from mcdwa.astar import NoPathError, astar, inflate
from mcdwa.dwa.planners import PLANNER_NAMES, make_planner
from mcdwa.experiments.sim import simulate
from mcdwa.geometry import path_length
from mcdwa.maps.formats import load_map, load_scenario, scenario_to_world
from mcdwa.maps.grid import GridMap, MapError

START_GOAL_SOURCES = ("auto", "map", "scen", "sample")
SIMULATED_REASONS = ("goal", "collision", "stuck", "max_steps")
ROW_REASONS = (*SIMULATED_REASONS, "no_path", "error")
METRIC_KEYS = ("MSD", "PL", "PC", "TS", "jerk_linear", "jerk_angular", "planning_ms")
MAP_SUFFIXES = (".yaml", ".yml", ".map")
SAMPLE_ATTEMPTS = 200  # candidate pairs tried per requested sampled pair
YAW_LOOKAHEAD = 1.0  # m along the A* path: the start yaw of scen / sampled pairs faces it

# Column -> type of an episode row (CSV and JSON keep this order).
ROW_SCHEMA: MappingProxyType[str, str] = MappingProxyType({
    "map": "str", "category": "str", "map_path": "str", "pair": "int", "source": "str",
    "start_x": "float", "start_y": "float", "start_yaw": "float",
    "goal_x": "float", "goal_y": "float",
    "planner": "str", "seed": "int", "overrides": "json",
    "success": "bool", "reason": "str",
    "MSD": "float", "PL": "float", "PC": "float", "TS": "int",
    "jerk_linear": "float", "jerk_angular": "float", "planning_ms": "float",
    "final_goal_distance": "float", "no_admissible_steps": "int", "astar_length": "float",
    "message": "str",
})
ROW_COLUMNS = tuple(ROW_SCHEMA)

# The paper's Table II (its own 50 maps, MATLAB): planner -> (MSD m, PL m, PC 1/m, TS steps).
PAPER_TABLE_II: MappingProxyType[str, tuple[float, float, float, int]] = MappingProxyType({
    "dwa": (0.20, 35.67, 0.706, 357),
    "e-dwa": (0.19, 30.41, 0.513, 304),
    "fuzzy-dwa": (0.16, 35.15, 0.792, 352),
    "pred-dwa": (0.22, 33.04, 0.763, 330),
    "mc-dwa": (0.53, 37.97, 0.323, 380),
})


# ================================================================== jobs
@dataclass(frozen=True)
class MapTask:
    """Everything one worker needs to run all episodes of one map.

    Attributes
    ----------
    index : int
        Position of the map in the run (rows are sorted by it).
    map_path : str
        ``.yaml`` / ``.yml`` (Nav2) or ``.map`` (MovingAI) file.
    planners : tuple of str
        Planner names, in table order.
    seeds : tuple of int
        Episode seeds (they shift the moving obstacles' phases).
    overrides : tuple of (str, str)
        ``--set`` parameter / weight overrides, applied to every planner.
    max_steps : int
        Step limit per episode.
    resolution : float or None
        Cell size of ``.map`` files, m (None: 1 m).
    start_goal : str
        One of :data:`START_GOAL_SOURCES`.
    scen_path : str or None
        Scenario file for ``.map`` maps (None: auto-detect).
    pairs : int
        Start/goal pairs per map for ``scen`` and ``sample`` (``map`` gives 1).
    sample_seed : int
        Seed of the sampled pairs.
    min_distance : float or None
        Shortest straight-line start-goal distance of a sampled pair, m
        (None: a quarter of the map's diagonal).
    keep_trajectories : bool
        Return each episode's executed positions (for the report).
    """

    index: int
    map_path: str
    planners: tuple[str, ...]
    seeds: tuple[int, ...]
    overrides: tuple[tuple[str, str], ...] = ()
    max_steps: int = 500
    resolution: float | None = None
    start_goal: str = "auto"
    scen_path: str | None = None
    pairs: int = 1
    sample_seed: int = 0
    min_distance: float | None = None
    keep_trajectories: bool = False


@dataclass
class Trajectory:
    """What the report draws of one episode (kept in memory, never in the CSV).

    Attributes
    ----------
    map, planner, seed, pair, reason : identify the episode (as in its row)
    map_path : str
    resolution : float or None
    positions : ndarray of shape (T+1, 2), executed robot positions, m
    path : ndarray of shape (M, 2), the A* global path, m
    start : ndarray of shape (3,), goal : ndarray of shape (2,)
    obstacle_positions : ndarray of shape (T+1, J, 2), moving obstacle centres, m
    obstacle_radii : ndarray of shape (J,), m
    """

    map: str
    planner: str
    seed: int
    pair: int
    reason: str
    map_path: str
    resolution: float | None
    positions: np.ndarray
    path: np.ndarray
    start: np.ndarray
    goal: np.ndarray
    obstacle_positions: np.ndarray
    obstacle_radii: np.ndarray


@dataclass
class MapResult:
    """Rows (and trajectories, if asked for) of one :class:`MapTask`."""

    index: int
    rows: list[dict[str, Any]]
    trajectories: list[Trajectory] = field(default_factory=list)


@dataclass
class BenchResult:
    """A finished run: rows sorted by (map, pair, seed, planner), trajectories, wall time (s)."""

    rows: list[dict[str, Any]]
    trajectories: list[Trajectory]
    wall_time: float


@dataclass(frozen=True)
class _Pair:
    """A start/goal pair of one map, or why it could not be made (``message``)."""

    source: str
    start: tuple[float, float, float] | None
    goal: tuple[float, float] | None
    message: str = ""


# ================================================================== inputs
def map_category(name: str) -> str:
    """The category of a map name: the name without a trailing ``_NN`` (``dense_03`` -> dense)."""
    return re.sub(r"[_-]?\d+$", "", name) or name


def find_maps(patterns: Sequence[str]) -> list[Path]:
    """Map files from folders, glob patterns or file paths, sorted, without duplicates.

    Parameters
    ----------
    patterns : sequence of str
        A folder (its ``*.yaml``, ``*.yml`` and ``*.map`` files), a glob
        pattern (``maps/dense_*.yaml``) or a file.

    Returns
    -------
    list of Path

    Raises
    ------
    ValueError
        A pattern that matches no map file (the message names it).
    """
    found: list[Path] = []
    for pattern in patterns:
        path = Path(pattern)
        if path.is_dir():
            matches = sorted(p for p in path.iterdir() if p.suffix.lower() in MAP_SUFFIXES)
        elif path.is_file():
            matches = [path]
        elif any(char in pattern for char in "*?["):
            root = Path(pattern).anchor or "."
            relative = str(Path(pattern).relative_to(root)) if Path(pattern).anchor else pattern
            matches = sorted(p for p in Path(root).glob(relative)
                             if p.is_file() and p.suffix.lower() in MAP_SUFFIXES)
        else:
            raise ValueError(f"--maps {pattern!r}: no such file or folder")
        if not matches:
            raise ValueError(f"--maps {pattern!r}: matched no map file "
                             f"({', '.join(MAP_SUFFIXES)})")
        found.extend(matches)
    unique = list(dict.fromkeys(p.resolve() for p in found))
    return sorted(unique, key=lambda p: (p.name, str(p)))


def parse_seeds(text: str) -> tuple[int, ...]:
    """``"3"`` -> (0, 1, 2); ``"0,5,7"`` -> (0, 5, 7); ``"5,"`` -> (5,).

    Raises
    ------
    ValueError
        Not integers, a count below 1, negative or repeated seeds (names ``--seeds``).
    """
    text = text.strip()
    try:
        if "," in text:
            seeds = tuple(int(part) for part in text.split(",") if part.strip())
        else:
            count = int(text)
            if count < 1:
                raise ValueError(f"--seeds {text!r}: a count must be >= 1")
            seeds = tuple(range(count))
    except ValueError as error:
        if "--seeds" in str(error):
            raise
        raise ValueError(f"--seeds {text!r}: expected a count N (seeds 0..N-1) or "
                         "comma-separated integers") from None
    if not seeds or any(seed < 0 for seed in seeds) or len(set(seeds)) != len(seeds):
        raise ValueError(f"--seeds {text!r}: seeds must be distinct integers >= 0")
    return seeds


def parse_planners(text: str | Sequence[str] | None) -> tuple[str, ...]:
    """Comma-separated planner names (None: all five), validated, order kept.

    Raises
    ------
    ValueError
        An unknown or repeated name (the message lists the known ones).
    """
    if text is None:
        return PLANNER_NAMES
    names = [n.strip() for n in (text.split(",") if isinstance(text, str) else text)]
    names = [n for n in names if n]
    unknown = [n for n in names if n not in PLANNER_NAMES]
    if unknown or not names:
        raise ValueError(f"--planners: unknown planner {', '.join(map(repr, unknown)) or '(none)'}"
                         f"; known: {', '.join(PLANNER_NAMES)}")
    if len(set(names)) != len(names):
        raise ValueError(f"--planners {text!r}: a planner is listed twice")
    return tuple(names)


def make_tasks(map_paths: Sequence[str | os.PathLike], planners: Sequence[str],
               seeds: Sequence[int], *, overrides: dict[str, Any] | None = None,
               **options: Any) -> list[MapTask]:
    """One :class:`MapTask` per map, after checking the planners and overrides once.

    Parameters
    ----------
    map_paths : sequence of path
    planners : sequence of str
    seeds : sequence of int
    overrides : dict, optional
        Parameter / term-weight overrides for every planner (validated here:
        a bad key or value raises :class:`mcdwa.ParameterError` naming it).
    **options
        Other :class:`MapTask` fields (``max_steps``, ``resolution``,
        ``start_goal``, ``scen_path``, ``pairs``, ``sample_seed``,
        ``min_distance``, ``keep_trajectories``).

    Returns
    -------
    list of MapTask
    """
    overrides = dict(overrides or {})
    for name in planners:
        make_planner(name, **overrides)  # raises ParameterError on a bad override
    if options.get("start_goal", "auto") not in START_GOAL_SOURCES:
        raise ValueError(f"start_goal must be one of {', '.join(START_GOAL_SOURCES)}, "
                         f"got {options['start_goal']!r}")
    if int(options.get("pairs", 1)) < 1:
        raise ValueError(f"--episodes-per-map must be >= 1, got {options['pairs']!r}")
    frozen = tuple((str(k), str(v)) for k, v in overrides.items())
    return [MapTask(index=i, map_path=str(path), planners=tuple(planners),
                    seeds=tuple(int(s) for s in seeds), overrides=frozen, **options)
            for i, path in enumerate(map_paths)]


# ================================================================ start / goal
def _path_yaw(path: np.ndarray) -> float:
    """Direction from the path's first point to the point ``YAW_LOOKAHEAD`` m along it."""
    step = np.hypot(*np.diff(path, axis=0).T)
    arc = np.concatenate([[0.0], np.cumsum(step)])
    ahead = path[min(int(np.searchsorted(arc, YAW_LOOKAHEAD)), len(path) - 1)]
    delta = ahead - path[0]
    return float(math.atan2(delta[1], delta[0])) if np.any(delta) else 0.0


def _map_seed(name: str) -> int:
    return zlib.crc32(name.encode("utf-8"))


def sample_start_goal(grid: GridMap, count: int, *, clearance: float, seed: int = 0,
                      min_distance: float | None = None,
                      attempts_per_pair: int = SAMPLE_ATTEMPTS
                      ) -> list[tuple[tuple[float, float, float], tuple[float, float], np.ndarray]]:
    """Draw start/goal pairs from free space, each with an A* path.

    The start is a cell centre drawn uniformly from the cells whose centre is
    at least ``clearance`` from every obstacle (the A* free space); the goal is
    drawn uniformly from the free cells of the same 8-connected region at
    least ``min_distance`` away (straight line). A start with no such goal,
    or a pair for which A* (no corner cutting) finds no path, is rejected.
    The start yaw faces the point ``YAW_LOOKAHEAD`` m along the path. The generator is seeded with
    ``(seed, crc32(grid.name))``: the same map and seed give the same pairs.

    Parameters
    ----------
    grid : GridMap
    count : int
        Pairs wanted, >= 1.
    clearance : float
        Robot radius + safety margin, m.
    seed : int
    min_distance : float, optional
        m; default a quarter of the map's diagonal.
    attempts_per_pair : int
        Candidate pairs tried per pair wanted before giving up.

    Returns
    -------
    list of (start (x, y, yaw), goal (x, y), path ndarray of shape (M, 2))

    Raises
    ------
    NoPathError
        Fewer than ``count`` pairs found within ``count * attempts_per_pair`` tries.
    """
    if min_distance is None:
        min_distance = 0.25 * math.hypot(grid.width, grid.height)
    free = ~inflate(grid, clearance)
    components, _ = ndimage.label(free, structure=np.ones((3, 3)))
    free_rows, free_cols = np.nonzero(free)
    centres = grid.cell_to_world(free_rows, free_cols)  # (F, 2)
    component = components[free_rows, free_cols]
    rng = np.random.default_rng([int(seed), _map_seed(grid.name)])
    pairs = []
    if len(free_rows) >= 2:
        for _ in range(count * attempts_per_pair):
            first = int(rng.integers(len(centres)))
            start = centres[first]
            reachable = np.flatnonzero((component == component[first])
                                       & (np.hypot(*(centres - start).T) >= min_distance))
            if len(reachable) == 0:
                continue
            goal = centres[reachable[rng.integers(len(reachable))]]
            try:
                path = astar(grid, start, goal, clearance=clearance)
            except NoPathError:
                continue
            pairs.append(((float(start[0]), float(start[1]), _path_yaw(path)),
                          (float(goal[0]), float(goal[1])), path))
            if len(pairs) == count:
                return pairs
    raise NoPathError(f"{grid.name or 'map'}: found {len(pairs)} of {count} start/goal pairs "
                      f"at least {min_distance:.2f} m apart with an A* path for clearance "
                      f"{clearance} m in {count * attempts_per_pair} tries")


def scenario_file(map_path: Path, scen_path: str | None) -> Path | None:
    """The scenario file of a ``.map``: the given one, else ``foo.map.scen`` or ``foo.scen``."""
    if scen_path is not None:
        return Path(scen_path)
    for candidate in (map_path.with_name(map_path.name + ".scen"), map_path.with_suffix(".scen")):
        if candidate.is_file():
            return candidate
    return None


def select_scenarios(scenarios: Sequence[Any], map_file: str, count: int) -> list[Any]:
    """``count`` scenarios of one map, evenly spaced over the rows sorted by bucket.

    Parameters
    ----------
    scenarios : sequence of mcdwa.maps.formats.Scenario
    map_file : str
        The ``.map`` file name; rows for other maps are skipped (compared by
        base name). A file whose rows all name one other map is used as is.
    count : int

    Raises
    ------
    MapError
        No rows for this map.
    """
    own = [s for s in scenarios if Path(s.map_name).name == map_file]
    if not own and len({s.map_name for s in scenarios}) == 1:
        own = list(scenarios)
    if not own:
        raise MapError(f"the scenario file has no rows for {map_file}")
    ordered = sorted(own, key=lambda s: s.bucket)  # stable: file order within a bucket
    if count >= len(ordered):
        return ordered
    picks = np.unique(np.round(np.linspace(0, len(ordered) - 1, count)).astype(int))
    return [ordered[i] for i in picks]


def _start_goal_pairs(task: MapTask, grid: GridMap, clearance: float) -> list[_Pair]:
    """The task's pairs (an unusable pair carries a message instead of a start)."""
    path = Path(task.map_path)
    source = task.start_goal
    scen = scenario_file(path, task.scen_path) if path.suffix.lower() == ".map" else None
    if source == "auto":
        if grid.start is not None and grid.goal is not None:
            source = "map"
        elif scen is not None:
            source = "scen"
        else:
            source = "sample"
    if source == "map":
        if grid.start is None or grid.goal is None:
            return [_Pair("map", None, None, message="the map defines no start/goal")]
        start = tuple(float(v) for v in grid.start)
        start = (*start, 0.0) if len(start) == 2 else start
        return [_Pair("map", start, tuple(float(v) for v in grid.goal[:2]))]
    if source == "scen":
        if scen is None:
            return [_Pair("scen", None, None, message="no .scen file (give --scen or put "
                                                      f"{path.name}.scen next to it)")] * task.pairs
        chosen = select_scenarios(load_scenario(scen), path.name, task.pairs)
        pairs = []
        for scenario in chosen:
            start, goal = scenario_to_world(scenario, grid)
            start_xy, goal_xy = (float(start[0]), float(start[1])), (float(goal[0]),
                                                                      float(goal[1]))
            try:
                route = astar(grid, start, goal, clearance=clearance)
            except NoPathError as error:
                pairs.append(_Pair("scen", (*start_xy, 0.0), goal_xy, f"no_path: {error}"))
                continue
            pairs.append(_Pair("scen", (*start_xy, _path_yaw(route)), goal_xy))
        return pairs
    sampled = sample_start_goal(grid, task.pairs, clearance=clearance, seed=task.sample_seed,
                                min_distance=task.min_distance)
    return [_Pair("sample", start, goal) for start, goal, _ in sampled]


# ================================================================== one map
def _row(task: MapTask, name: str, pair_index: int, pair: _Pair | None, planner: str, seed: int,
         reason: str, message: str = "", metrics: dict | None = None,
         astar_length: float | None = None) -> dict[str, Any]:
    start = pair.start if pair is not None and pair.start is not None else (None, None, None)
    goal = pair.goal if pair is not None and pair.goal is not None else (None, None)
    metrics = metrics or {}
    row: dict[str, Any] = {
        "map": name, "category": map_category(name), "map_path": task.map_path,
        "pair": pair_index, "source": pair.source if pair is not None else task.start_goal,
        "start_x": start[0], "start_y": start[1], "start_yaw": start[2],
        "goal_x": goal[0], "goal_y": goal[1],
        "planner": planner, "seed": seed, "overrides": dict(task.overrides),
        "success": reason == "goal", "reason": reason,
    }
    for key in ("MSD", "PL", "PC", "TS", "jerk_linear", "jerk_angular", "planning_ms",
                "final_goal_distance", "no_admissible_steps"):
        row[key] = metrics.get(key)
    row["astar_length"] = astar_length
    row["message"] = message
    return row


def run_map_task(task: MapTask) -> MapResult:
    """Run every planner x seed x pair of one map; never raises for a bad map or pair.

    Parameters
    ----------
    task : MapTask

    Returns
    -------
    MapResult
        Rows ordered by (pair, seed, planner); a map that fails to load gives
        ``error`` rows, a pair without a path ``no_path`` rows, each with a message.
    """
    path = Path(task.map_path)
    overrides = dict(task.overrides)
    planners = [make_planner(name, **overrides) for name in task.planners]
    result = MapResult(task.index, [])
    try:
        grid = load_map(path, **({"resolution": task.resolution}
                                 if task.resolution and path.suffix.lower() == ".map" else {}))
    except (MapError, OSError, ValueError) as error:
        for pair_index in range(1 if task.start_goal == "map" else task.pairs):
            for seed in task.seeds:
                result.rows.extend(_row(task, path.stem, pair_index, None, p, seed, "error",
                                        str(error)) for p in task.planners)
        return result
    name = grid.name or path.stem
    clearances = {p.name: p.params.robot_radius + p.params.safety_margin for p in planners}
    try:
        pairs = _start_goal_pairs(task, grid, clearances[planners[0].name])
    except NoPathError as error:
        pairs = [_Pair(task.start_goal, None, None, message=f"no_path: {error}")] * task.pairs
    except (MapError, ValueError) as error:
        pairs = [_Pair(task.start_goal, None, None, message=str(error))] * task.pairs

    for pair_index, pair in enumerate(pairs):
        routes: dict[tuple[float, float], np.ndarray | str] = {}  # the planners' own A* paths
        for seed in task.seeds:
            for planner in planners:
                if pair.start is None or pair.message:
                    reason = "no_path" if pair.message.startswith("no_path") else "error"
                    result.rows.append(_row(task, name, pair_index, pair, planner.name, seed,
                                            reason, pair.message.removeprefix("no_path: ")))
                    continue
                key = (clearances[planner.name], planner.params.path_clearance)
                if key not in routes:
                    try:
                        routes[key] = planner.plan_path(grid, pair.start[:2], pair.goal)
                    except NoPathError as error:
                        routes[key] = str(error)
                route = routes[key]
                if isinstance(route, str):
                    result.rows.append(_row(task, name, pair_index, pair, planner.name, seed,
                                            "no_path", route))
                    continue
                length = path_length(route)
                try:
                    episode = simulate(grid, pair.start, pair.goal, planner,
                                       max_steps=task.max_steps, seed=seed, path=route)
                except Exception as error:  # noqa: BLE001 - one bad episode must not end the run
                    # e.g. ValueError: the start disc overlaps an obstacle
                    result.rows.append(_row(task, name, pair_index, pair, planner.name, seed,
                                            "error", f"{type(error).__name__}: {error}",
                                            astar_length=length))
                    continue
                result.rows.append(_row(task, name, pair_index, pair, planner.name, seed,
                                        episode.reason, metrics=episode.metrics,
                                        astar_length=length))
                if task.keep_trajectories:
                    result.trajectories.append(Trajectory(
                        map=name, planner=planner.name, seed=seed, pair=pair_index,
                        reason=episode.reason, map_path=task.map_path,
                        resolution=task.resolution, positions=episode.states[:, :2].copy(),
                        path=route, start=np.asarray(pair.start, float),
                        goal=np.asarray(pair.goal, float),
                        obstacle_positions=episode.obstacle_positions,
                        obstacle_radii=episode.obstacle_radii))
    return result


# ================================================================ executors
Progress = Callable[[int, int, int], None]  # (maps done, maps total, episodes done)


def run_tasks(tasks: Sequence[MapTask], *, executor: str = "local", workers: int | None = None,
              address: str | None = None, progress: Progress | None = None) -> BenchResult:
    """Run tasks on an executor and collect the rows in a fixed order.

    Parameters
    ----------
    tasks : sequence of MapTask
    executor : {"local", "ray"}
    workers : int, optional
        Local processes (default ``os.cpu_count()``; 1 = in this process).
        With Ray and no address: the CPUs of the local Ray instance.
    address : str, optional
        Ray cluster address (``ray.init(address=...)``); None starts or reuses
        a local instance.
    progress : callable(maps_done, maps_total, episodes_done), optional
        Called after each finished map.

    Returns
    -------
    BenchResult
        Rows sorted by map index, then (pair, seed, planner) within a map.
    """
    if executor not in ("local", "ray"):
        raise ValueError(f"--executor must be 'local' or 'ray', got {executor!r}")
    if workers is not None and int(workers) < 1:
        raise ValueError(f"--workers must be >= 1, got {workers!r}")
    began = time.perf_counter()
    results: list[MapResult] = []

    def collect(result: MapResult) -> None:
        results.append(result)
        if progress is not None:
            progress(len(results), len(tasks), sum(len(r.rows) for r in results))

    if executor == "ray":
        _run_ray(tasks, workers, address, collect)
    elif (workers or os.cpu_count() or 1) == 1 or len(tasks) <= 1:
        for task in tasks:
            collect(run_map_task(task))
    else:
        with ProcessPoolExecutor(max_workers=min(workers or os.cpu_count() or 1,
                                                 len(tasks))) as pool:
            for future in as_completed([pool.submit(run_map_task, t) for t in tasks]):
                collect(future.result())
    results.sort(key=lambda r: r.index)
    return BenchResult(rows=[row for r in results for row in r.rows],
                       trajectories=[t for r in results for t in r.trajectories],
                       wall_time=time.perf_counter() - began)


def _run_ray(tasks: Sequence[MapTask], workers: int | None, address: str | None,
             collect: Callable[[MapResult], None]) -> None:
    try:
        import ray
    except ImportError:
        raise ValueError("--executor ray needs Ray: pip install 'mcdwa[ray]'") from None
    if not ray.is_initialized():
        kwargs: dict[str, Any] = {"address": address} if address else {"num_cpus": workers}
        ray.init(include_dashboard=False, log_to_driver=False, logging_level="WARNING", **kwargs)
    remote = ray.remote(num_cpus=1)(run_map_task)
    pending = [remote.remote(task) for task in tasks]
    while pending:
        done, pending = ray.wait(pending, num_returns=1)
        for ref in done:
            collect(ray.get(ref))


# ================================================================ aggregation
def _mean(rows: Iterable[dict], key: str) -> float | None:
    values = [float(r[key]) for r in rows if r.get(key) is not None]
    return float(np.mean(values)) if values else None


def _means(rows: list[dict]) -> dict[str, Any]:
    return {"n": len(rows), **{key: _mean(rows, key) for key in METRIC_KEYS}}


def case_key(row: dict) -> tuple:
    """What makes episodes of different planners comparable: map, pair, seed, overrides."""
    return (row["map_path"], row["pair"], row["seed"],
            json.dumps(row.get("overrides") or {}, sort_keys=True))


def common_successes(rows: Sequence[dict], planners: Sequence[str] | None = None) -> set[tuple]:
    """The cases (see :func:`case_key`) that every planner solved (reason ``goal``)."""
    planners = list(planners) if planners is not None else list(dict.fromkeys(
        r["planner"] for r in rows))
    solved: dict[tuple, set[str]] = {}
    for row in rows:
        if row["reason"] == "goal":
            solved.setdefault(case_key(row), set()).add(row["planner"])
    return {case for case, who in solved.items() if set(planners) <= who}


def aggregate(rows: Sequence[dict], planners: Sequence[str] | None = None) -> dict[str, dict]:
    """Per-planner table: outcome rates and metric means.

    Parameters
    ----------
    rows : sequence of dict
        Episode rows (see :data:`ROW_SCHEMA`).
    planners : sequence of str, optional
        Table order (default: order of first appearance in ``rows``).

    Returns
    -------
    dict
        planner -> {``n_episodes`` (rows), ``n_simulated`` (reason goal /
        collision / stuck / max_steps), ``n_no_path``, ``n_error``,
        ``success_rate``, ``collision_rate``, ``stuck_rate``, ``timeout_rate``
        (fractions of the simulated episodes; None without any),
        ``planning_ms`` (mean over simulated episodes),
        ``successful`` (means of :data:`METRIC_KEYS` over this planner's
        successful episodes, with their count ``n``) and
        ``common_successes`` (the same over the cases every planner solved)}.
        A mean over no episode is None.
    """
    planners = list(planners) if planners is not None else list(dict.fromkeys(
        r["planner"] for r in rows))
    common = common_successes(rows, planners)
    table: dict[str, dict] = {}
    for name in planners:
        own = [r for r in rows if r["planner"] == name]
        simulated = [r for r in own if r["reason"] in SIMULATED_REASONS]

        def rate(reason: str, simulated: list[dict] = simulated) -> float | None:
            if not simulated:
                return None
            return sum(r["reason"] == reason for r in simulated) / len(simulated)

        table[name] = {
            "n_episodes": len(own), "n_simulated": len(simulated),
            "n_no_path": sum(r["reason"] == "no_path" for r in own),
            "n_error": sum(r["reason"] == "error" for r in own),
            "success_rate": rate("goal"), "collision_rate": rate("collision"),
            "stuck_rate": rate("stuck"), "timeout_rate": rate("max_steps"),
            "planning_ms": _mean(simulated, "planning_ms"),
            "successful": _means([r for r in own if r["reason"] == "goal"]),
            "common_successes": _means([r for r in own if r["reason"] == "goal"
                                        and case_key(r) in common]),
        }
    return table


# ================================================================ writers
def _csv_value(value: Any, kind: str) -> str:
    if value is None:
        return ""
    if kind == "json":
        return json.dumps(value, sort_keys=True)
    if kind == "bool":
        return "true" if value else "false"
    if kind == "float":
        return repr(float(value))
    return str(value)


def _parse_value(text: str, kind: str) -> Any:
    if kind == "str":
        return text
    if text == "":
        return None
    if kind == "int":
        return int(text)
    if kind == "float":
        return float(text)
    if kind == "bool":
        if text not in ("true", "false"):
            raise ValueError(f"expected true/false, got {text!r}")
        return text == "true"
    return json.loads(text)


def write_rows_csv(rows: Sequence[dict], path: str | os.PathLike) -> Path:
    """Episode rows as CSV, columns :data:`ROW_COLUMNS` (floats in full precision, '' = None)."""
    path = Path(path)
    with path.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(ROW_COLUMNS)
        for row in rows:
            writer.writerow([_csv_value(row.get(c), ROW_SCHEMA[c]) for c in ROW_COLUMNS])
    return path


def read_rows_csv(path: str | os.PathLike) -> list[dict[str, Any]]:
    """Read :func:`write_rows_csv` output back into rows with their types.

    Raises
    ------
    ValueError
        The header is not :data:`ROW_COLUMNS`, or a value has the wrong type.
    """
    with Path(path).open(newline="", encoding="utf-8") as handle:
        reader = csv.reader(handle)
        header = next(reader, None)
        if header is None or tuple(header) != ROW_COLUMNS:
            raise ValueError(f"{path}: expected the columns {', '.join(ROW_COLUMNS)}")
        return [{c: _parse_value(v, ROW_SCHEMA[c]) for c, v in zip(ROW_COLUMNS, values,
                                                                    strict=True)}
                for values in reader]


def to_jsonable(value: Any) -> Any:
    """``value`` with numpy scalars as Python numbers and non-finite floats as None."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def write_json(data: Any, path: str | os.PathLike) -> Path:
    """``data`` as indented JSON (non-finite floats as null)."""
    path = Path(path)
    path.write_text(json.dumps(to_jsonable(data), indent=1) + "\n", encoding="utf-8")
    return path


def _fmt(value: float | None, digits: int) -> str:
    return "—" if value is None else f"{value:.{digits}f}"


def _pct(value: float | None) -> str:
    return "—" if value is None else f"{100 * value:.0f} %"


_METRIC_DIGITS = (("MSD", 3), ("PL", 2), ("PC", 3), ("TS", 0))


def summary_markdown(table: dict[str, dict], *, command: str | None = None,
                     paper: bool = True) -> str:
    """The aggregate as Markdown: outcomes, Table II over common and own successes, extras.

    Parameters
    ----------
    table : dict
        :func:`aggregate` output.
    command : str, optional
        The command line, shown at the top.
    paper : bool
        Add the paper's Table II next to the common-success means.
    """
    lines = []
    if command:
        lines += ["Command:", "", "```sh", command, "```", ""]
    lines += ["### Outcomes (rates over simulated episodes)", "",
              "| planner | episodes | simulated | success | collision | stuck | timeout "
              "| no path | error |",
              "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for name, entry in table.items():
        lines.append(f"| {name} | {entry['n_episodes']} | {entry['n_simulated']} | "
                     f"{_pct(entry['success_rate'])} | {_pct(entry['collision_rate'])} | "
                     f"{_pct(entry['stuck_rate'])} | {_pct(entry['timeout_rate'])} | "
                     f"{entry['n_no_path']} | {entry['n_error']} |")
    n_common = next(iter(table.values()))["common_successes"]["n"] if table else 0
    for key, title in (("common_successes",
                        f"### Table II over the common successes (the {n_common} episodes every "
                        "planner solved)"),
                       ("successful", "### Table II over each planner's own successes")):
        header = "| planner | n | MSD (m) | PL (m) | PC (1/m) | TS (steps) |"
        rule = "| --- | ---: | ---: | ---: | ---: | ---: |"
        if key == "common_successes" and paper:
            header += " paper MSD | paper PL | paper PC | paper TS |"
            rule += " ---: | ---: | ---: | ---: |"
        lines += ["", title, "", header, rule]
        for name, entry in table.items():
            means = entry[key]
            cells = [_fmt(means[m], d) for m, d in _METRIC_DIGITS]
            line = f"| {name} | {means['n']} | " + " | ".join(cells) + " |"
            if key == "common_successes" and paper:
                ref = PAPER_TABLE_II.get(name)
                line += (" " + " | ".join(_fmt(v, d) for v, (_, d) in zip(
                    ref, _METRIC_DIGITS, strict=True)) + " |") if ref else " — | — | — | — |"
            lines.append(line)
    lines += ["", "### Smoothness and planning time (over each planner's own successes; "
              "planning time over all simulated episodes)", "",
              "| planner | jerk linear (m/s³) | jerk angular (rad/s³) | planning (ms/cycle) |",
              "| --- | ---: | ---: | ---: |"]
    for name, entry in table.items():
        own = entry["successful"]
        lines.append(f"| {name} | {_fmt(own['jerk_linear'], 2)} | "
                     f"{_fmt(own['jerk_angular'], 2)} | {_fmt(entry['planning_ms'], 2)} |")
    if paper:
        lines += ["", "Paper columns: the paper's Table II (its own 50 maps, MATLAB; "
                  "how failures enter its means is not stated)."]
    return "\n".join(lines) + "\n"


def write_outputs(result: BenchResult, out_dir: str | os.PathLike,
                  planners: Sequence[str] | None = None, *,
                  settings: dict[str, Any] | None = None) -> dict[str, Path]:
    """Write ``episodes.csv``, ``episodes.json``, ``summary.json`` and ``summary.md``.

    Parameters
    ----------
    result : BenchResult
    out_dir : path
        Created if missing.
    planners : sequence of str, optional
        Table order.
    settings : dict, optional
        Stored in ``summary.json`` (the command line under ``"command"``).

    Returns
    -------
    dict
        File kind -> path.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    table = aggregate(result.rows, planners)
    settings = dict(settings or {})
    summary = {"planners": table, "n_common_successes": len(common_successes(
        result.rows, list(table))), "wall_time_s": result.wall_time, "settings": settings}
    return {
        "episodes_csv": write_rows_csv(result.rows, out / "episodes.csv"),
        "episodes_json": write_json(result.rows, out / "episodes.json"),
        "summary_json": write_json(summary, out / "summary.json"),
        "summary_md": _write_text(out / "summary.md", summary_markdown(
            table, command=settings.get("command"))),
    }


def _write_text(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path
