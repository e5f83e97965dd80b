"""Benchmark: planners x maps x seeds, run in parallel, rows per episode, an aggregate table.

A run is a list of :class:`MapTask` (one per map file). A task loads its map
once, fixes the start/goal pairs (:mod:`mcdwa.experiments.pairs`), plans the
global path once per pair and per distinct (radius + margin, path_clearance)
with :meth:`Planner.plan_path` and simulates every planner x seed on it, so
planners with the same clearances follow the same global path. The path is
exactly what :func:`mcdwa.simulate` would plan itself, so sharing it changes
no result. Seed 0 starts at the pair's start; every other seed moves the
start a little (:func:`mcdwa.experiments.pairs.perturbed_start`) and plans
the path from there, as :func:`mcdwa.simulate` would. Tasks run on an
executor (:mod:`mcdwa.experiments.executors`: ``local`` process pool or
``ray``); both give identical rows (episodes are
deterministic per seed); only ``planning_ms`` (wall time) differs. The rows
are aggregated by :mod:`mcdwa.experiments.aggregate` and written by
:mod:`mcdwa.experiments.output`.

How failures enter the numbers
    Every episode is a row. ``reason`` is ``goal``, ``collision``, ``stuck``,
    ``max_steps`` (simulated), ``no_path`` (A* found no path for the robot's
    radius + margin, no episode) or ``error`` (the map or pair could not be
    used; ``message`` says why). Rates are over the simulated episodes;
    metric means are given (a) over each planner's successful episodes and
    (b) over the *common successes*: the cases (map, pair, seed) that every
    planner in the run solved, so every planner is averaged over the same
    episodes. See :func:`mcdwa.experiments.aggregate.aggregate`.
"""

from __future__ import annotations

import os
import re
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from mcdwa.astar import NoPathError
from mcdwa.dwa.planners import Planner, make_planner
from mcdwa.experiments.aggregate import METRIC_KEYS
from mcdwa.experiments.executors import run_on
from mcdwa.experiments.output import rejection_columns, weight_columns
from mcdwa.experiments.pairs import START_GOAL_SOURCES, Pair, perturbed_start, start_goal_pairs
from mcdwa.experiments.sim import STUCK_STEPS, simulate
from mcdwa.geometry import path_length
from mcdwa.maps.formats import load_map
from mcdwa.maps.grid import MapError
from mcdwa.nav.config import NavigatorConfig, get_navigator
from mcdwa.sensing import SensingConfig, get_sensing


@dataclass(frozen=True)
class PlannerVariant:
    """A planner made from another by changing some settings (an ablation row).

    Attributes
    ----------
    label : str
        The row label (``planner`` column).
    base : str
        Preset name or preset file it is made from.
    changes : tuple of (str, value)
        Overrides as :meth:`mcdwa.dwa.planners.Planner.with_params` takes them, applied
        after the run's ``--set`` overrides; written to the ``changes`` column.
    description : str
        What the change means, e.g. "dual heading -> heading".
    """

    label: str
    base: str
    changes: tuple[tuple[str, Any], ...]
    description: str = ""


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
        Episode seeds (they shift the moving obstacles' phases and, except seed 0,
        perturb the start).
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
    variants : tuple of PlannerVariant
        How the labels in ``planners`` that are not presets are built.
    robot : str or None
        Robot profile name or file every planner runs on (None: each preset's, else
        Table I).
    navigator : str or None
        Navigator preset name or YAML file run around every planner (:mod:`mcdwa.nav`);
        None: each planner's own (``move-base`` for ``move-base-dwa``), else ``none``.
    sensing : str or None
        ``on`` / ``off`` for every planner (:mod:`mcdwa.sensing`); None: each planner's own
        (on for ``move-base-dwa``), else off.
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
    variants: tuple[PlannerVariant, ...] = ()
    robot: str | None = None
    navigator: str | None = None
    sensing: str | None = None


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


def map_category(name: str) -> str:
    """The category of a map name: the name without a trailing ``_NN`` (``dense_03`` -> dense)."""
    return re.sub(r"[_-]?\d+$", "", name) or name


def build_planner(label: str, overrides: dict[str, Any],
                  variants: Sequence[PlannerVariant] = (), *,
                  robot: str | None = None) -> Planner:
    """The planner of a row label: a variant's base with its changes, else the preset itself,
    on ``robot`` with the run's ``overrides``, named ``label``."""
    variant = next((v for v in variants if v.label == label), None)
    if variant is None:
        return replace(make_planner(label, robot=robot, **overrides), name=label)
    return replace(make_planner(variant.base, robot=robot,
                                **{**overrides, **dict(variant.changes)}), name=label)


def planner_navigator(navigator: str | None, label: str,
                      variants: Sequence[PlannerVariant] = ()) -> NavigatorConfig:
    """The navigator a row runs: the run's, else the planner preset's own, else ``none``."""
    base = next((v.base for v in variants if v.label == label), label)
    return get_navigator(navigator, planner=base)


def planner_sensing(sensing: str | None, label: str,
                    variants: Sequence[PlannerVariant] = ()) -> SensingConfig:
    """The sensing a row runs: the run's, else the planner preset's own, else off."""
    base = next((v.base for v in variants if v.label == label), label)
    return get_sensing(sensing, planner=base)


def sensing_columns(sensing: SensingConfig, record: dict | None) -> dict[str, Any]:
    """The row's sensing columns: on / off, cells seen and cells marked at the end."""
    record = record or {}
    return {"sensing": sensing.name, "cells_seen": record.get("cells_seen"),
            "cells_marked": record.get("cells_marked")}


NO_NAVIGATION = {"recoveries": 0, "recovery_time": 0.0, "replans": 0, "recovery_kinds": {}}


def navigation_columns(navigator: NavigatorConfig, navigation: dict | None) -> dict[str, Any]:
    """The row's navigator columns: its name, recoveries, s in recoveries, re-plans, kinds."""
    summary = NO_NAVIGATION if navigation is None else {
        key: navigation[key] for key in NO_NAVIGATION}
    return {"navigator": navigator.name, **summary}


def make_tasks(map_paths: Sequence[str | os.PathLike], planners: Sequence[str],
               seeds: Sequence[int], *, overrides: dict[str, Any] | None = None,
               variants: Sequence[PlannerVariant] = (), **options: Any) -> list[MapTask]:
    """One :class:`MapTask` per map, after checking the planners and overrides once.

    Parameters
    ----------
    map_paths : sequence of path
    planners : sequence of str
    seeds : sequence of int
    overrides : dict, optional
        Parameter / term-weight overrides for every planner (validated here:
        a bad key or value raises :class:`mcdwa.ParameterError` naming it).
    variants : sequence of PlannerVariant, optional
        How the labels in ``planners`` that name a variant are built.
    **options
        Other :class:`MapTask` fields (``max_steps``, ``resolution``,
        ``start_goal``, ``scen_path``, ``pairs``, ``sample_seed``,
        ``min_distance``, ``keep_trajectories``, ``robot``).

    Returns
    -------
    list of MapTask
    """
    overrides = dict(overrides or {})
    for name in planners:
        # raises ParameterError on a bad override or robot, NavigatorError on a navigator
        build_planner(name, overrides, variants, robot=options.get("robot"))
        planner_navigator(options.get("navigator"), name, variants)
        planner_sensing(options.get("sensing"), name, variants)  # ParameterError: bad word
    if options.get("start_goal", "auto") not in START_GOAL_SOURCES:
        raise ValueError(f"start_goal must be one of {', '.join(START_GOAL_SOURCES)}, "
                         f"got {options['start_goal']!r}")
    if int(options.get("pairs", 1)) < 1:
        raise ValueError(f"--episodes-per-map must be >= 1, got {options['pairs']!r}")
    frozen = tuple((str(k), str(v)) for k, v in overrides.items())
    return [MapTask(index=i, map_path=str(path), planners=tuple(planners),
                    seeds=tuple(int(s) for s in seeds), overrides=frozen,
                    variants=tuple(variants), **options)
            for i, path in enumerate(map_paths)]


def _row(task: MapTask, name: str, pair_index: int, pair: Pair | None, planner: Planner | str,
         seed: int, reason: str, message: str = "", metrics: dict | None = None,
         astar_length: float | None = None,
         start: tuple[float, float, float] | None = None,
         navigation: dict | None = None, sensing: dict | None = None,
         navigator: NavigatorConfig | None = None) -> dict[str, Any]:
    """One episode row (``start``: the episode's, default the pair's); a built planner also
    fills the ``w_<term>`` weight columns. ``navigator``: the one the episode ran (None: the
    run's, else the preset's own, :func:`planner_navigator`)."""
    start = start or (pair.start if pair is not None and pair.start is not None
                      else (None, None, None))
    goal = pair.goal if pair is not None and pair.goal is not None else (None, None)
    metrics = metrics or {}
    label = planner if isinstance(planner, str) else planner.name
    changes = next((dict(v.changes) for v in task.variants if v.label == label), {})
    row: dict[str, Any] = {
        "map": name, "category": map_category(name), "map_path": task.map_path,
        "pair": pair_index, "source": pair.source if pair is not None else task.start_goal,
        "start_x": start[0], "start_y": start[1], "start_yaw": start[2],
        "goal_x": goal[0], "goal_y": goal[1],
        "planner": label, "seed": seed,
        "overrides": dict(task.overrides), "changes": changes,
        "success": reason == "goal", "reason": reason,
    }
    for key in (*METRIC_KEYS, "final_goal_distance", "no_admissible_steps"):
        row[key] = metrics.get(key)
    row["astar_length"] = astar_length
    if navigator is None:
        navigator = planner_navigator(task.navigator, label, task.variants)
    row.update(navigation_columns(navigator, navigation))
    row.update(sensing_columns(planner_sensing(task.sensing, label, task.variants), sensing))
    row["message"] = message
    if not isinstance(planner, str):
        row.update(weight_columns(planner.weights))
    row.update(rejection_columns(metrics.get("rejections") or {}))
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
    # a planner is labelled as the run names it (a preset name or a preset file path)
    planners = [build_planner(label, overrides, task.variants, robot=task.robot)
                for label in task.planners]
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
        pairs = start_goal_pairs(task, grid, clearances[planners[0].name])
    except NoPathError as error:
        pairs = [Pair(task.start_goal, None, None, message=f"no_path: {error}")] * task.pairs
    except (MapError, ValueError) as error:
        pairs = [Pair(task.start_goal, None, None, message=str(error))] * task.pairs

    radius = max(p.params.robot_radius for p in planners)  # one start for every planner
    for pair_index, pair in enumerate(pairs):
        # the planners' own A* paths by (start, radius + margin, path_clearance)
        routes: dict[tuple, np.ndarray | str] = {}
        for seed in task.seeds:
            start = None if pair.start is None or pair.message else perturbed_start(
                grid, pair.start, seed, robot_radius=radius, key=f"{name}/{pair_index}")
            for planner in planners:
                if pair.start is None or pair.message:
                    reason = "no_path" if pair.message.startswith("no_path") else "error"
                    result.rows.append(_row(task, name, pair_index, pair, planner, seed,
                                            reason, pair.message.removeprefix("no_path: ")))
                    continue
                key = (start, clearances[planner.name], planner.params.path_clearance)
                if key not in routes:
                    try:
                        routes[key] = planner.plan_path(grid, start[:2], pair.goal)
                    except NoPathError as error:
                        routes[key] = str(error)
                route = routes[key]
                if isinstance(route, str):
                    result.rows.append(_row(task, name, pair_index, pair, planner, seed,
                                            "no_path", route, start=start))
                    continue
                length = path_length(route)
                try:
                    # a planner at another control period (MPPI: 0.05 s) gets the same
                    # simulated time: step limits scaled by its cycles per 0.1 s
                    scale = getattr(planner, "episode_step_scale", 1)
                    sensing = planner_sensing(task.sensing, planner.name, task.variants)
                    episode = simulate(grid, start, pair.goal, planner,
                                       max_steps=task.max_steps * scale, seed=seed,
                                       # sensing: the first path is planned on what is seen
                                       path=None if sensing.enabled else route,
                                       stuck_steps=STUCK_STEPS * scale,
                                       navigator=planner_navigator(task.navigator, planner.name,
                                                                   task.variants),
                                       sensing=sensing if sensing.enabled else None)
                except Exception as error:  # noqa: BLE001 - one bad episode must not end the run
                    # e.g. ValueError: the start disc overlaps an obstacle
                    result.rows.append(_row(task, name, pair_index, pair, planner, seed,
                                            "error", f"{type(error).__name__}: {error}",
                                            astar_length=length, start=start))
                    continue
                result.rows.append(_row(task, name, pair_index, pair, planner, seed,
                                        episode.reason, metrics=episode.metrics,
                                        astar_length=length, start=start,
                                        navigation=episode.navigation,
                                        sensing=episode.sensing))
                if task.keep_trajectories:
                    result.trajectories.append(Trajectory(
                        map=name, planner=planner.name, seed=seed, pair=pair_index,
                        reason=episode.reason, map_path=task.map_path,
                        resolution=task.resolution, positions=episode.states[:, :2].copy(),
                        path=route, start=np.asarray(start, float),
                        goal=np.asarray(pair.goal, float),
                        obstacle_positions=episode.obstacle_positions,
                        obstacle_radii=episode.obstacle_radii))
    return result


Progress = Callable[[int, int, int], None]  # (maps done, maps total, episodes done)


def run_tasks(tasks: Sequence[Any], *, executor: str = "local", workers: int | None = None,
              address: str | None = None, progress: Progress | None = None,
              runner: Callable[[Any], MapResult] = run_map_task) -> BenchResult:
    """Run tasks on an executor and collect the rows in a fixed order.

    Parameters
    ----------
    tasks : sequence of MapTask (or of what ``runner`` takes)
    executor, workers, address
        As for :func:`mcdwa.experiments.executors.run_on`.
    progress : callable(maps_done, maps_total, episodes_done), optional
        Called after each finished map.
    runner : callable(task) -> MapResult
        A module-level function (picklable); default :func:`run_map_task`
        (:func:`mcdwa.experiments.barn.run_barn_task` for the BARN protocol).

    Returns
    -------
    BenchResult
        Rows sorted by map index, then (pair, seed, planner) within a map.
    """
    began = time.perf_counter()
    results: list[MapResult] = []

    def collect(result: MapResult) -> None:
        results.append(result)
        if progress is not None:
            progress(len(results), len(tasks), sum(len(r.rows) for r in results))

    run_on(executor, runner, tasks, collect, workers=workers, address=address)
    results.sort(key=lambda r: r.index)
    return BenchResult(rows=[row for r in results for row in r.rows],
                       trajectories=[t for r in results for t in r.trajectories],
                       wall_time=time.perf_counter() - began)
