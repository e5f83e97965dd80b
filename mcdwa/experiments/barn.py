"""The BARN protocol: BARN's start, goal, end conditions and metric, run by the bench.

What BARN's ``run.py`` does (the copy in ``../shared/fixtures/barn/run.py.txt``,
commit bf5a226), and what we do:

- Start (-2.25, 3, 1.57), goal (-2.25, 13) (:mod:`mcdwa.maps.barn`).
- Success: within 1 m of the goal, no collision, before 100 s. A collision ends
  the run. ``run.py`` has no "stuck": a robot that stops waits for the 100 s
  timeout. Without recoveries (navigator ``none``, today) a robot that has not
  moved 0.5 m in 10 s does not get out, so the episode ends early with reason
  ``stuck``; BARN would call it a timeout, and ``barn_status`` does.
- The metric: ``success * OT / clip(AT, 2 OT, 8 OT)``, ``OT = path_length / 2``
  (m/s). ``AT`` runs, as in run.py, from the moment the robot is first 0.1 m from
  its start (run.py: from the initial position) to the end of the episode.
- Runs: BARN runs each world 10 times in Gazebo, whose physics, sensor noise and
  timing make runs differ. Our simulator is deterministic, so the noise of run k
  is its start pose: run 0 starts exactly at BARN's start, run k > 0 moves it by
  up to ±0.1 m in x and y and ±0.1 rad in yaw, drawn reproducibly from (k, world)
  (:func:`mcdwa.experiments.pairs.perturbed_start`; run.py accepts any reset
  within 0.1 m of the start). The simulator's seed is the run number too (it only
  moves scripted obstacles, which BARN's static worlds do not have).
- The robot: BARN's Jackal (:data:`BARN_ROBOT`, the ``jackal-barn`` profile), unless
  ``--robot`` names another; ``--set`` applies on top.

An episode that cannot run (``no_path``: A* finds no path for the robot;
``error``) scores 0 and counts as a failure in the BARN columns.
"""

from __future__ import annotations

import csv
import math
import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from mcdwa.astar import NoPathError
from mcdwa.experiments.aggregate import bootstrap_mean_interval, wilson_interval
from mcdwa.experiments.bench import (
    MapResult,
    MapTask,
    Trajectory,
    _row,
    build_planner,
    planner_navigator,
    planner_sensing,
)
from mcdwa.experiments.pairs import Pair, perturbed_start
from mcdwa.experiments.sim import simulate
from mcdwa.geometry import path_length
from mcdwa.maps.barn import BARN_GOAL, BARN_START, is_barn_world, load_barn_world
from mcdwa.maps.grid import MapError
from mcdwa.mppi.planner import is_mppi_preset

PROTOCOLS = ("default", "barn")
SUCCESS_RADIUS = 1.0  # m: run.py ends the run within 1 m of the goal
TIMEOUT = 100.0  # s
OPTIMAL_SPEED = 2.0  # m/s: run.py's optimal_time = path_length / 2
MOVED_DISTANCE = 0.1  # m: run.py starts its clock once the robot is this far from the start
STUCK_TIME = 10.0  # s: no recoveries yet, so a robot this long within STUCK_DISTANCE is stuck
STUCK_DISTANCE = 0.5  # m

#: The robot under the protocol unless ``--robot`` names another: BARN's Jackal as move_base
#: runs it (mcdwa/robots/jackal-barn.yaml: TrajectoryPlannerROS limits, 20 Hz, the padded
#: 0.42 x 0.33 m footprint as a polygon).
BARN_ROBOT = "jackal-barn"

BARN_SPLITS = {  # --split under --protocol barn: world index -> in the split
    "barn-train": lambda index: index % 6 == 1,
    "barn-val": lambda index: index % 6 == 4,
    "barn-test": lambda index: index % 6 == 0,  # the challenge's 50 test worlds: never tune on
    "barn-all": lambda index: True,
}
BARN_COLUMNS = ("barn_status", "barn_time", "barn_path_length", "barn_optimal_time",
                "barn_metric")

#: Under the protocol each deployed stack runs with its own navigator unless ``--navigator``
#: names one (BARN scores a whole navigation stack; docs/DECISIONS.md "MPPI, fourth part"):
#: by planner family, MPPI is Nav2's default controller (bt_navigator's re-planning tree);
#: by preset name, DWB is Nav2's controller before Jazzy and base_local_planner move_base's.
#: The paper's planners have no stack and keep ``none``. Only the protocol reads these: the
#: presets' own navigator on the other splits is :data:`mcdwa.nav.PLANNER_NAVIGATORS`.
BARN_FAMILY_NAVIGATORS: Mapping[str, str] = MappingProxyType({"mppi": "nav2"})
BARN_STACK_NAVIGATORS: Mapping[str, str] = MappingProxyType({
    "move-base-dwa": "move-base", "ros-dwa": "move-base", "dwb": "nav2"})

_WORLD = re.compile(r"^world_(\d+)$")


def barn_metric(success: bool | np.ndarray, actual_time: float | np.ndarray,
                path_length: float | np.ndarray) -> float | np.ndarray:
    """BARN's navigation metric, ``success * OT / clip(AT, 2 OT, 8 OT)``.

    Parameters
    ----------
    success : bool or ndarray of shape (E,)
    actual_time : float or ndarray of shape (E,)
        AT, s.
    path_length : float or ndarray of shape (E,)
        The reference path length, m; OT = path_length / 2 m/s.

    Returns
    -------
    float or ndarray of shape (E,)
        In [0, 0.5].

    Raises
    ------
    ValueError
        A path length that is not finite and > 0, or a negative or non-finite time
        where the episode succeeded.
    """
    length = np.asarray(path_length, dtype=float)
    time = np.asarray(actual_time, dtype=float)
    won = np.asarray(success, dtype=bool)
    if not (np.isfinite(length).all() and (length > 0).all()):
        raise ValueError(f"path_length must be finite and > 0 m, got {path_length!r}")
    if not (np.isfinite(time[won]).all() and (time[won] >= 0).all()):
        raise ValueError(f"actual_time of a success must be finite and >= 0 s, "
                         f"got {actual_time!r}")
    optimal = length / OPTIMAL_SPEED
    clipped = np.clip(np.where(won, time, 0.0), 2.0 * optimal, 8.0 * optimal)
    value = np.where(won, optimal / clipped, 0.0)
    return float(value) if value.ndim == 0 else value


def barn_status(reason: str) -> str:
    """run.py's status of an episode: ``succeeded``, ``collided`` or ``timeout``.

    ``stuck`` and ``max_steps`` are timeouts in BARN's terms; ``no_path`` and
    ``error`` (episodes that did not run) are kept as they are.
    """
    return {"goal": "succeeded", "collision": "collided", "stuck": "timeout",
            "max_steps": "timeout"}.get(reason, reason)


def moving_time(positions: np.ndarray, dt: float) -> float:
    """When the robot is first ``MOVED_DISTANCE`` from its first position, s (run.py's clock
    start); the episode's end if it never is.

    Parameters
    ----------
    positions : ndarray of shape (T+1, 2), m
    dt : float, s per step
    """
    away = np.hypot(*(positions - positions[0]).T) >= MOVED_DISTANCE
    return float(np.argmax(away) * dt) if away.any() else float((len(positions) - 1) * dt)


def world_index(path: str | os.PathLike) -> int | None:
    """N of ``world_N.world``, else None."""
    match = _WORLD.match(Path(path).stem)
    return int(match.group(1)) if match else None


def select_worlds(paths: Sequence[Path], split: str | None) -> list[Path]:
    """The BARN worlds of ``paths`` (``.world`` files), in one split, sorted by index.

    Raises
    ------
    ValueError
        A path that is not a BARN world, an unknown split, or no world left.
    """
    if split is not None and split not in BARN_SPLITS:
        raise ValueError(f"--split {split!r} under --protocol barn: expected one of "
                         f"{', '.join(BARN_SPLITS)}")
    bad = [str(p) for p in paths if not is_barn_world(p)]
    if bad:
        raise ValueError(f"--protocol barn runs BARN Gazebo worlds (.world); not one: {bad[0]}")
    worlds = [p for p in paths if split is None or (
        world_index(p) is not None and BARN_SPLITS[split](world_index(p)))]
    if not worlds:
        raise ValueError(f"--split {split}: none of the {len(paths)} worlds given is in it")
    return sorted(worlds, key=lambda p: (world_index(p) is None, world_index(p) or 0, str(p)))


def barn_overrides(user: dict[str, Any] | None = None) -> dict[str, Any]:
    """The protocol's parameter overrides: the user's ``--set`` (BARN's Jackal is the robot
    profile, :data:`BARN_ROBOT`)."""
    return dict(user or {})


@dataclass(frozen=True)
class BarnTask:
    """One world of a BARN run: every planner x run on it.

    Attributes
    ----------
    task : MapTask
        Map, planners, seeds (the runs), overrides (Jackal + ``--set``) and
        ``keep_trajectories``; its ``max_steps`` is ignored (the timeout is 100 s).
    resolution : float or None
        Raster cell size, m (None: 0.025).
    """

    task: MapTask
    resolution: float | None = None


def make_barn_tasks(world_paths: Sequence[str | os.PathLike], planners: Sequence[str],
                    runs: int, *, overrides: dict[str, Any] | None = None,
                    resolution: float | None = None,
                    keep_trajectories: bool = False,
                    navigator: str | None = None,
                    robot: str | None = None,
                    sensing: str | None = "on") -> list[BarnTask]:
    """One :class:`BarnTask` per world (runs 0..runs-1), planners and overrides checked once.

    Raises
    ------
    ValueError
        ``runs`` outside 1..1000; :class:`mcdwa.ParameterError` for a bad override or
        navigator.

    ``navigator``: a navigator preset or file for every planner (None: each planner's
    stack's, :func:`stack_navigator`: ``nav2`` for MPPI and dwb, ``move-base`` for
    move-base-dwa and ros-dwa, else ``none``). ``robot``: a profile name or file
    (None: :data:`BARN_ROBOT`). ``sensing``: ``on`` (the protocol's default: the robot
    sees the world through BARN's laser, :mod:`mcdwa.sensing`), ``off``, or None for each
    planner's own.
    """
    if isinstance(runs, bool) or not 1 <= int(runs) <= 1000:
        raise ValueError(f"--runs must be in 1..1000, got {runs!r}")
    merged = barn_overrides(overrides)
    robot = BARN_ROBOT if robot is None else robot
    for name in planners:
        build_planner(name, merged, robot=robot)  # ParameterError naming a bad key or value
        barn_navigator(navigator, name)  # NavigatorError naming a bad navigator
        planner_sensing(sensing, name)  # ParameterError naming a bad switch
    frozen = tuple((str(k), str(v)) for k, v in merged.items())
    return [BarnTask(MapTask(index=i, map_path=str(path), planners=tuple(planners),
                             seeds=tuple(range(int(runs))), overrides=frozen,
                             start_goal="map", keep_trajectories=keep_trajectories,
                             navigator=navigator, robot=robot, sensing=sensing),
                     resolution=resolution)
            for i, path in enumerate(world_paths)]


def _barn_columns(reason: str, time: float | None, length: float | None) -> dict[str, Any]:
    status = barn_status(reason)
    optimal = None if length is None else length / OPTIMAL_SPEED
    metric = 0.0
    if status == "succeeded" and length is not None and time is not None:
        metric = barn_metric(True, time, length)
    elif length is None:
        metric = None
    return {"barn_status": status, "barn_time": time, "barn_path_length": length,
            "barn_optimal_time": optimal, "barn_metric": metric}


def barn_navigator(navigator: str | None, planner: Any):
    """The planner's navigator under the protocol: run.py, not the navigator, decides when the
    goal is reached (within SUCCESS_RADIUS), so the navigator's own goal tolerances are
    dropped; its re-planning, progress checks and recoveries stay.

    Parameters
    ----------
    navigator : str or None
        The run's ``--navigator`` (it wins); None: the stack's own,
        :func:`stack_navigator`.
    planner : Planner, MPPIPlanner or str
        A built planner (its ``family`` counts) or a preset name.
    """
    config = planner_navigator(stack_navigator(navigator, planner),
                               planner if isinstance(planner, str) else planner.name)
    if config.is_none:
        return config
    return config.replace(goal_xy_tolerance=None, goal_yaw_tolerance=None)


def stack_navigator(navigator: str | None, planner: Any) -> str | None:
    """The navigator a planner runs under the protocol when the run names none: its stack's
    (:data:`BARN_FAMILY_NAVIGATORS` by family, then :data:`BARN_STACK_NAVIGATORS` by preset
    name); an explicit ``navigator`` wins; None leaves it to the preset's own
    (:data:`mcdwa.nav.PLANNER_NAVIGATORS`, else ``none``)."""
    if navigator is not None:
        return navigator
    if isinstance(planner, str):
        name, family = planner, "mppi" if is_mppi_preset(planner) else "dwa"
    else:
        name, family = planner.name, getattr(planner, "family", "dwa")
    return BARN_FAMILY_NAVIGATORS.get(family) or BARN_STACK_NAVIGATORS.get(name)


def run_barn_task(barn: BarnTask) -> MapResult:
    """Run every planner x run of one BARN world; never raises for a bad world.

    Returns
    -------
    MapResult
        The bench's rows (:func:`mcdwa.experiments.bench.run_map_task`'s columns) plus
        :data:`BARN_COLUMNS`, ordered by (run, planner).
    """
    task = barn.task
    path = Path(task.map_path)
    overrides = dict(task.overrides)
    planners = [build_planner(label, overrides, robot=task.robot or BARN_ROBOT)
                for label in task.planners]
    result = MapResult(task.index, [])
    try:
        world = load_barn_world(path, resolution=barn.resolution)
        if world.path_length is None:
            raise MapError(f"{path}: no path file path_files/path_{world.index}.npy next to "
                           "the world or in the folder above it (BARN's metric needs it)")
    except (MapError, OSError, ValueError) as error:
        for seed in task.seeds:
            for label, planner in zip(task.planners, planners, strict=True):
                row = _row(task, path.stem, 0, None, label, seed, "error", str(error),
                           navigator=barn_navigator(task.navigator, planner))
                result.rows.append({**row, **_barn_columns("error", None, None)})
        return result
    grid, length = world.grid, world.path_length
    name = grid.name or path.stem
    pair = Pair("barn", BARN_START, BARN_GOAL)
    largest = max(planners, key=lambda p: p.params.robot_radius)  # one start for all
    routes: dict[tuple, np.ndarray | str] = {}
    for seed in task.seeds:
        start = perturbed_start(grid, BARN_START, seed, robot_radius=largest.params.robot_radius,
                                key=f"{name}/0", footprint=largest.footprint)
        for planner in planners:
            params = planner.params
            navigator = barn_navigator(task.navigator, planner)
            key = (start, planner.path_clearance_radius(), params.path_clearance)
            if key not in routes:
                try:
                    routes[key] = planner.plan_path(grid, start[:2], BARN_GOAL)
                except NoPathError as error:
                    routes[key] = str(error)
            route = routes[key]
            if isinstance(route, str):
                row = _row(task, name, 0, pair, planner, seed, "no_path", route, start=start,
                           navigator=navigator)
                result.rows.append({**row, **_barn_columns("no_path", None, length)})
                continue
            steps = math.ceil(round(TIMEOUT / params.dt, 6))
            sensing = planner_sensing(task.sensing, planner.name)
            try:
                episode = simulate(grid, start, BARN_GOAL, planner, max_steps=steps, seed=seed,
                                   # sensing: the first path is planned on what is seen
                                   path=None if sensing.enabled else route,
                                   goal_tolerance=SUCCESS_RADIUS,
                                   stuck_steps=math.ceil(round(STUCK_TIME / params.dt, 6)),
                                   stuck_distance=STUCK_DISTANCE, navigator=navigator,
                                   sensing=sensing if sensing.enabled else None)
            except Exception as error:  # noqa: BLE001 - one bad episode must not end the run
                row = _row(task, name, 0, pair, planner, seed, "error",
                           f"{type(error).__name__}: {error}", astar_length=path_length(route),
                           start=start, navigator=navigator)
                result.rows.append({**row, **_barn_columns("error", None, length)})
                continue
            positions = episode.states[:, :2]
            elapsed = len(episode.commands) * params.dt - moving_time(positions, params.dt)
            row = _row(task, name, 0, pair, planner, seed, episode.reason,
                       metrics=episode.metrics, astar_length=path_length(route), start=start,
                       navigation=episode.navigation, sensing=episode.sensing,
                       navigator=navigator)
            result.rows.append({**row, **_barn_columns(episode.reason, elapsed, length)})
            if task.keep_trajectories:
                result.trajectories.append(Trajectory(
                    map=name, planner=planner.name, seed=seed, pair=0, reason=episode.reason,
                    map_path=task.map_path, resolution=barn.resolution,
                    positions=positions.copy(), path=route, start=np.asarray(start, float),
                    goal=np.asarray(BARN_GOAL, float),
                    obstacle_positions=episode.obstacle_positions,
                    obstacle_radii=episode.obstacle_radii))
    return result


def barn_summary(rows: Sequence[dict], planners: Sequence[str]) -> dict[str, dict]:
    """Per planner, BARN's figures over every episode of the run.

    Returns
    -------
    dict
        planner -> {``n`` (episodes), ``metric`` (mean BARN metric, failures and
        episodes that did not run scoring 0), ``metric_ci`` (bootstrap 95 %),
        ``success``, ``collision``, ``timeout`` (BARN's statuses; stuck counts as a
        timeout), ``stuck``, ``no_path``, ``error`` (rates over all episodes) with
        ``<rate>_ci`` (Wilson 95 %), ``time`` (mean AT over the successes, s)}.
    """
    summary: dict[str, dict] = {}
    for name in planners:
        own = [r for r in rows if r["planner"] == name]
        n = len(own)
        metrics = [float(r["barn_metric"] or 0.0) for r in own]
        entry: dict[str, Any] = {
            "n": n, "metric": float(np.mean(metrics)) if metrics else None,
            "metric_ci": bootstrap_mean_interval(metrics)}
        counts = {
            "success": sum(r["barn_status"] == "succeeded" for r in own),
            "collision": sum(r["barn_status"] == "collided" for r in own),
            "timeout": sum(r["barn_status"] == "timeout" for r in own),
            "stuck": sum(r["reason"] == "stuck" for r in own),
            "no_path": sum(r["reason"] == "no_path" for r in own),
            "error": sum(r["reason"] == "error" for r in own)}
        for key, count in counts.items():
            entry[key] = count / n if n else None
            entry[f"{key}_ci"] = wilson_interval(count, n)
        times = [float(r["barn_time"]) for r in own if r["barn_status"] == "succeeded"]
        entry["time"] = float(np.mean(times)) if times else None
        ran = [r for r in own if r["reason"] not in ("no_path", "error")]
        entry["navigator"] = own[0].get("navigator") if own else None
        for key in ("recoveries", "recovery_time", "replans"):  # per episode that ran
            entry[key] = float(np.mean([r[key] or 0 for r in ran])) if ran else None
        summary[name] = entry
    return summary


def barn_markdown(summary: dict[str, dict]) -> str:
    """:func:`barn_summary` as a Markdown table (rates in %, [95 % interval])."""
    def pct(value, interval):
        if value is None:
            return "—"
        text = f"{100 * value:.1f}"
        return text + (f" [{100 * interval[0]:.1f}, {100 * interval[1]:.1f}]"
                       if interval else "")

    lines = ["### BARN protocol (metric: success · OT / clip(AT, 2 OT, 8 OT); rates over "
             "all episodes, %; [95 % interval]; stuck is part of timeout)", "",
             "| planner | navigator | episodes | BARN metric | success | collision | timeout "
             "| stuck | no path | error | time (s) | recoveries / ep. | re-plans / ep. |",
             "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: "
             "| ---: |"]
    for name, e in summary.items():
        metric = "—" if e["metric"] is None else f"{e['metric']:.4f}" + (
            f" [{e['metric_ci'][0]:.4f}, {e['metric_ci'][1]:.4f}]" if e["metric_ci"] else "")
        rates = " | ".join(pct(e[k], e[f"{k}_ci"]) for k in
                           ("success", "collision", "timeout", "stuck", "no_path", "error"))
        time = "—" if e["time"] is None else f"{e['time']:.2f}"
        nav = " | ".join("—" if e.get(k) is None else f"{e[k]:.2f}"
                         for k in ("recoveries", "replans"))
        lines.append(f"| {name} | {e.get('navigator') or 'none'} | {e['n']} | {metric} | "
                     f"{rates} | {time} | {nav} |")
    return "\n".join(lines) + "\n"


BARN_CSV_COLUMNS = ("world", "index", "planner", "run", "start_x", "start_y", "start_yaw",
                    "reason", "barn_status", "barn_time", "barn_path_length",
                    "barn_optimal_time", "barn_metric", "navigator", "recoveries",
                    "recovery_time", "replans", "sensing", "cells_seen", "cells_marked",
                    "message")


def write_barn_csv(rows: Sequence[dict], path: str | os.PathLike) -> Path:
    """One line per episode in BARN's terms (``barn_episodes.csv``): world, planner, run,
    start, reason, BARN status, time, path length, optimal time, metric ('' = None)."""
    path = Path(path)
    with path.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(BARN_CSV_COLUMNS)
        for row in rows:
            values = {**row, "world": row["map"], "index": world_index(row["map_path"]),
                      "run": row["seed"]}
            writer.writerow(["" if values.get(c) is None else
                             repr(float(values[c])) if isinstance(values[c], float)
                             else str(values[c]) for c in BARN_CSV_COLUMNS])
    return path
