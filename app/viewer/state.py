"""The playground's model: one shared simulation, no viser import.

A :class:`Playground` holds the current map, planner, parameter overrides,
robot state, goal, start, executed trajectory and moving obstacles, plus an
optional set of "ghost" robots (other planners on the same map, compare
mode). Its :meth:`Playground.decision` is always the planning cycle for the
*current* state under the *current* parameters — what the robot will do
next — so a slider change is visible before the next step. :meth:`step`
executes that decision for one period Δt, moves the obstacles and plans the
next one.

The colour functions at the bottom turn a :class:`mcdwa.Decision` into the
arrays the scene draws: one RGB colour per candidate and one line segment per
rollout step.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import wraps
from pathlib import Path
from typing import Any

import numpy as np

from mcdwa import (
    CONSTRAINTS,
    PRESETS,
    TERMS,
    Decision,
    GridMap,
    MapError,
    NoPathError,
    ParameterError,
    Planner,
    load_map,
    make_planner,
    obstacle_states,
    parameter_specs,
)
from mcdwa.experiments.sim import Episode, advance, episode_end, episode_metrics
from mcdwa.maps.bundled import bundled_maps, resolve_map
from mcdwa.maps.obstacles import MovingObstacle

RUNNING = "running"
OUTCOMES = (RUNNING, "goal", "collision", "stuck", "max_steps")
DEFAULT_MAX_STEPS = 500  # Table I
#: Parameter groups whose overrides ghosts (other planners in compare mode) share:
#: robot limits, time and sampling describe the robot, not the planner.
SHARED_GROUPS = ("time", "limits", "sampling", "terms")


def _locked(method: Callable) -> Callable:
    @wraps(method)
    def wrapper(self: Playground, *args: Any, **kwargs: Any) -> Any:
        with self.lock:
            return method(self, *args, **kwargs)
    return wrapper


@dataclass
class Run:
    """One robot driven by one planner through the shared world.

    Attributes
    ----------
    planner : Planner
    path : ndarray of shape (M, 2), the A* global path, m
    states : list of ndarray of shape (5,), [x, y, yaw, v, yaw_rate] after each cycle
    commands : list of ndarray of shape (2,), executed [v, yaw_rate]
    obstacle_track : list of ndarray of shape (J, 2), obstacle centres at each state, m
    planning_times : list of float, s per cycle
    no_admissible : int, cycles without an admissible candidate
    outcome : one of :data:`OUTCOMES`
    decision : Decision or None, the cycle for the current state (None when finished)
    """

    planner: Planner
    path: np.ndarray
    states: list[np.ndarray]
    commands: list[np.ndarray] = field(default_factory=list)
    obstacle_track: list[np.ndarray] = field(default_factory=list)
    planning_times: list[float] = field(default_factory=list)
    no_admissible: int = 0
    outcome: str = RUNNING
    decision: Decision | None = None
    last_planning_time: float = 0.0

    @property
    def state(self) -> np.ndarray:
        return self.states[-1]

    @property
    def history(self) -> np.ndarray:
        """The previous [v, yaw_rate] the jerk terms read, ndarray of shape (H, 2), H <= 2.

        The same slice :func:`mcdwa.simulate` passes: the two states before the current one.
        """
        if len(self.states) < 2:
            return np.zeros((0, 2))
        return np.array(self.states[-3:-1])[:, 3:5]

    @property
    def trajectory(self) -> np.ndarray:
        """Executed states, ndarray of shape (T+1, 5)."""
        return np.array(self.states)


def ground_point(ray_origin: Any, ray_direction: Any, *, z: float = 0.0) -> np.ndarray | None:
    """Where a click ray meets the ground plane z = ``z``.

    Parameters
    ----------
    ray_origin, ray_direction : array-like of shape (3,)
        World coordinates (m) of the camera ray, as viser reports a scene click.

    Returns
    -------
    ndarray of shape (2,) or None
        World (x, y) in metres, or None if the ray is parallel to or points
        away from the plane.
    """
    origin = np.asarray(ray_origin, dtype=float).ravel()
    direction = np.asarray(ray_direction, dtype=float).ravel()
    if origin.size != 3 or direction.size != 3:
        raise ValueError("ray_origin and ray_direction must be 3-vectors")
    if abs(direction[2]) < 1e-12:
        return None
    distance = (z - origin[2]) / direction[2]
    if distance <= 0:
        return None
    return origin[:2] + distance * direction[:2]


CAMERA_VIEWS = ("robot", "follow robot", "map overview")


def camera_pose(grid: GridMap, start: Any, goal: Any,
                view: str = "robot") -> tuple[np.ndarray, np.ndarray]:
    """Where the camera sits and what it looks at, world metres.

    ``"robot"``: 3 m ahead of the start towards the goal, seen from 9 m
    behind and 9 m above (the candidates are legible); ``"follow robot"``: the
    same, with ``start`` the robot's current pose (x, y, yaw) and looking along
    its heading; ``"map overview"``: the map centre from the south, high enough
    to see the whole map.

    Returns
    -------
    position, look_at : ndarray of shape (3,)
    """
    pose = np.asarray(start, float).ravel()
    start, goal = pose[:2], np.asarray(goal, float)[:2]
    if view == "map overview":
        x0, y0, x1, y1 = grid.bounds
        look_at = np.array([(x0 + x1) / 2, (y0 + y1) / 2, 0.0])
        size = max(grid.width, grid.height)
        return look_at + np.array([0.0, -0.55 * size, 0.85 * size]), look_at
    if view not in CAMERA_VIEWS:
        raise ValueError(f"camera view {view!r}; known: {', '.join(CAMERA_VIEWS)}")
    if view == "follow robot" and pose.size >= 3:
        goal = start + np.array([math.cos(pose[2]), math.sin(pose[2])])
    offset = goal - start
    length = float(np.hypot(*offset))
    direction = offset / length if length > 1e-9 else np.array([1.0, 0.0])
    look_at = np.array([*(start + 3.0 * direction), 0.0])
    return look_at + np.array([*(-9.0 * direction), 9.0]), look_at


class Playground:
    """The shared simulation every viewer client sees.

    Parameters
    ----------
    map_source : str, path or GridMap
        A bundled map name, a map file path, or a loaded grid.
    planner_name : str
        One of :data:`mcdwa.PLANNER_NAMES`.
    overrides : dict, optional
        Parameter overrides (field names or term keys), validated like ``--set``.
    map_registrar : callable(GridMap) -> str, optional
        Called with every grid the playground loads; returns the id under which
        a REST client can reference it (the API's map registry). Without it the
        map id is the map's name.
    max_steps : int
        An episode ends after this many cycles (Table I: 500).

    All public methods take :attr:`lock`, so the simulation thread, GUI
    callbacks and the REST API's ``/scene`` can call them concurrently.
    """

    def __init__(self, map_source: str | Path | GridMap = "moving_00",
                 planner_name: str = "mc-dwa", *, overrides: dict[str, Any] | None = None,
                 map_registrar: Callable[[GridMap], str] | None = None,
                 max_steps: int = DEFAULT_MAX_STEPS) -> None:
        self.lock = threading.RLock()
        self.map_registrar = map_registrar
        self.max_steps = int(max_steps)
        self.planner_name = planner_name
        self.planner = make_planner(planner_name, **(overrides or {}))
        # typed values (a command line gives strings), so /scene carries numbers
        self.base_overrides: dict[str, Any] = {k: self.param_value(k) for k in overrides or {}}
        self.overrides: dict[str, Any] = dict(self.base_overrides)
        self.compare: tuple[str, ...] = ()
        self.ghosts: dict[str, Run] = {}
        self.version = 0  # bumped on every change; the viewer redraws when it moves
        self.map_files: dict[str, Path] = dict(bundled_maps())
        self._load(map_source)

    # ------------------------------------------------------------------ map
    def _load(self, source: str | Path | GridMap) -> None:
        if isinstance(source, GridMap):
            grid = source
            key = grid.name or "map"
        else:
            path = resolve_map(str(source))
            grid = load_map(path)
            key = str(source) if str(source) in self.map_files else (grid.name or path.stem)
            self.map_files.setdefault(key, path)
        if grid.start is None or grid.goal is None:
            raise MapError(f"{key}: the map defines no start/goal")
        self.grid = grid
        self.map_name = key
        self.map_id = self.map_registrar(grid) if self.map_registrar else key
        self.start = np.array(grid.start, dtype=float)
        self.goal = np.array(grid.goal, dtype=float)
        self.obstacles: tuple[MovingObstacle, ...] = tuple(grid.moving_obstacles)
        self._reset()

    @_locked
    def load_map(self, source: str | Path | GridMap) -> None:
        """Switch to another map (bundled name, file path or grid) and reset.

        Raises
        ------
        MapError, NoPathError, ValueError
            With a message naming the map; the current map stays loaded.
        """
        previous = (self.grid, self.map_name, self.map_id, self.start, self.goal,
                    self.obstacles)
        try:
            self._load(source)
        except Exception:
            (self.grid, self.map_name, self.map_id, self.start, self.goal,
             self.obstacles) = previous
            self._reset()
            raise

    @property
    def map_names(self) -> list[str]:
        """Bundled map names plus any map file loaded from the command line."""
        return list(self.map_files)

    # ----------------------------------------------------------- parameters
    @_locked
    def set_param(self, name: str, value: Any) -> None:
        """Change one parameter (field name or term key = weight); used from the next cycle.

        Raises
        ------
        ParameterError
            Unknown name, out of range or an inconsistent combination
            (e.g. v_min > v_max); the planner is left unchanged.
        """
        self.planner = self.planner.with_params(**{name: value})
        self.overrides[name] = self.param_value(name)
        for ghost in self.ghosts.values() if _shared(name) else ():
            try:
                ghost.planner = ghost.planner.with_params(**{name: value})
            except ParameterError:
                pass  # a ghost keeps its value if the combination is invalid for it
        self._replan_preview()

    def param_value(self, name: str) -> Any:
        """Current value of a parameter field or a term weight (0 when the term is unused)."""
        if name in TERMS:
            return float(self.planner.params.weights.get(name, 0.0))
        return getattr(self.planner.params, name)

    @_locked
    def reset_params(self) -> None:
        """Back to the planner's paper defaults (plus the command line's overrides)."""
        self.overrides = dict(self.base_overrides)
        self.planner = make_planner(self.planner_name, **self.overrides)
        for name, ghost in self.ghosts.items():
            ghost.planner = make_planner(name, **self._shared_overrides())
        self._replan_preview()

    @_locked
    def set_planner(self, name: str) -> None:
        """Switch planner; weight overrides are dropped (they belong to a planner),
        robot limits, sampling and term options are kept. The robot continues."""
        kept = {k: v for k, v in self.overrides.items() if k not in TERMS}
        planner = make_planner(name, **kept)
        self.planner_name, self.planner, self.overrides = name, planner, kept
        self.main.planner = planner
        self._replan_preview()

    def _shared_overrides(self) -> dict[str, Any]:
        return {k: v for k, v in self.overrides.items() if _shared(k)}

    # ---------------------------------------------------------- goal, start
    @_locked
    def set_goal(self, x: float, y: float) -> None:
        """Move the goal; every robot replans its A* path from where it is and continues.

        Raises
        ------
        ValueError
            The point is outside the map, blocked, or no path reaches it; nothing changes.
        """
        goal = self._check_point(x, y, "goal")
        paths = {key: self._plan(run.state[:2], goal, run.planner)
                 for key, run in self._runs().items()}
        self.goal = goal
        for key, run in self._runs().items():
            run.path = paths[key]
            if run.outcome != RUNNING:
                run.outcome = RUNNING
                run.commands, run.planning_times = [], []
                run.states = [run.state.copy()]
                run.obstacle_track = [run.obstacle_track[-1]]
                run.no_admissible = 0
        self._replan_preview()

    @_locked
    def set_start(self, x: float, y: float, yaw: float | None = None) -> None:
        """Move the start pose (yaw kept unless given, rad) and reset the episode.

        Raises
        ------
        ValueError
            Outside the map, in collision or no path to the goal; nothing changes.
        """
        point = self._check_point(x, y, "start")
        start = np.array([point[0], point[1], self.start[2] if yaw is None else float(yaw)])
        self._plan(start[:2], self.goal, self.planner)
        self.start = start
        self._reset()

    def _check_point(self, x: float, y: float, name: str) -> np.ndarray:
        point = np.array([float(x), float(y)])
        if not np.all(np.isfinite(point)):
            raise ValueError(f"{name} must be finite, got ({x}, {y})")
        if not self.grid.in_bounds(point):
            raise ValueError(f"{name} ({point[0]:.2f}, {point[1]:.2f}) m is outside the map "
                             f"{tuple(round(b, 2) for b in self.grid.bounds)}")
        radius = self.planner.params.robot_radius
        if self.grid.clearance_at(point) < radius:
            raise ValueError(f"{name} ({point[0]:.2f}, {point[1]:.2f}) m is too close to an "
                             f"obstacle for the robot disc of radius {radius} m")
        return point

    def _plan(self, start: np.ndarray, goal: np.ndarray, planner: Planner) -> np.ndarray:
        """The planner's global path, as :func:`mcdwa.simulate` plans it."""
        try:
            return planner.plan_path(self.grid, start, goal)
        except NoPathError as error:
            raise ValueError(f"no global path: {error}") from None

    # ------------------------------------------------------------- episode
    @_locked
    def reset(self) -> None:
        """Every robot back to the start, trajectory cleared, time 0."""
        self._reset()

    def _reset(self) -> None:
        self.sim_time = 0.0  # s since the episode start (moving obstacles' clock)
        self.steps = 0
        self.main = self._new_run(self.planner)
        self.ghosts = {name: self._new_run(make_planner(name, **self._shared_overrides()))
                       for name in self.compare if name != self.planner_name}
        self._replan_preview()

    def _new_run(self, planner: Planner) -> Run:
        start = np.array([*self.start[:3], 0.0, 0.0])
        path = self._plan(start[:2], self.goal, planner)
        positions, _, _ = obstacle_states(self.obstacles, 0.0)
        return Run(planner=planner, path=path, states=[start], obstacle_track=[positions])

    @_locked
    def set_compare(self, planner_names: list[str] | tuple[str, ...]) -> None:
        """Compare mode: these planners run as ghost robots beside the main one. Resets."""
        unknown = [n for n in planner_names if n not in PRESETS]
        if unknown:
            raise ParameterError(f"unknown planner(s) {', '.join(unknown)}; "
                                 f"known: {', '.join(PRESETS)}")
        self.compare = tuple(planner_names)
        self._reset()

    def _runs(self) -> dict[str, Run]:
        return {"": self.main, **self.ghosts}

    def obstacle_array(self, t: float | None = None) -> np.ndarray:
        """Moving obstacles at time ``t`` (default: now), ndarray of shape (J, 5):
        [x, y, vx, vy, radius] (m, m/s), the planner's ``obstacles`` input."""
        positions, velocities, radii = obstacle_states(self.obstacles,
                                                       self.sim_time if t is None else t)
        return np.concatenate([positions, velocities, radii[:, None]], axis=1)

    def _plan_cycle(self, run: Run, obstacles: np.ndarray) -> Decision:
        began = time.perf_counter()
        decision = run.planner.step(run.state, self.grid, run.path, self.goal,
                                    obstacles=obstacles, history=run.history)
        run.last_planning_time = time.perf_counter() - began
        return decision

    def _replan_preview(self) -> None:
        obstacles = self.obstacle_array()
        for run in self._runs().values():
            run.planner = self.planner if run is self.main else run.planner
            run.decision = self._plan_cycle(run, obstacles) if run.outcome == RUNNING else None
        self.version += 1

    @property
    def decision(self) -> Decision | None:
        """The main robot's planning cycle at the current state (None once the episode ended)."""
        return self.main.decision

    @property
    def outcome(self) -> str:
        return self.main.outcome

    @property
    def finished(self) -> bool:
        """True when every robot's episode has ended."""
        return all(run.outcome != RUNNING for run in self._runs().values())

    @_locked
    def step(self) -> bool:
        """Execute one control cycle Δt for every running robot, then plan the next cycle.

        Returns
        -------
        bool
            False when every episode had already ended (nothing moved).
        """
        if self.finished:
            return False
        dt = self.planner.params.dt
        now_positions, _, radii = obstacle_states(self.obstacles, self.sim_time)
        next_positions, _, _ = obstacle_states(self.obstacles, self.sim_time + dt)
        for run in self._runs().values():
            if run.outcome == RUNNING:
                self._advance(run, dt, now_positions, next_positions, radii)
        self.sim_time += dt
        self.steps += 1
        self._replan_preview()
        return True

    def _advance(self, run: Run, dt: float, now_positions: np.ndarray,
                 next_positions: np.ndarray, radii: np.ndarray) -> None:
        """One period of :func:`mcdwa.simulate`'s loop body for one robot."""
        decision = run.decision if run.decision is not None else self._plan_cycle(
            run, self.obstacle_array())
        state = run.state
        run.planning_times.append(run.last_planning_time)
        run.no_admissible += decision.status != "ok"
        new_state, collided, swept = advance(self.grid, state, decision.command, dt,
                                             run.planner.params.robot_radius, now_positions,
                                             next_positions, radii)
        run.commands.append(decision.command.copy())
        run.states.append(new_state)
        run.obstacle_track.append(next_positions)
        end = "collision" if collided else episode_end(run.states, swept, self.goal)
        if end is not None:
            run.outcome = end
        elif len(run.commands) >= self.max_steps:
            run.outcome = "max_steps"

    # ------------------------------------------------------------- reports
    @_locked
    def metrics(self, which: str = "") -> dict[str, Any]:
        """TS, PL, MSD, PC, jerk and outcome of a robot's episode so far.

        ``which`` is "" for the main robot or a ghost's planner name.
        """
        run = self._runs()[which]
        episode = Episode(
            map_name=self.grid.name, planner=run.planner.name, seed=None, goal=self.goal,
            states=run.trajectory, commands=np.array(run.commands).reshape(-1, 2),
            obstacle_positions=np.array(run.obstacle_track).reshape(
                len(run.states), len(self.obstacles), 2),
            obstacle_radii=obstacle_states(self.obstacles, 0.0)[2], path=run.path,
            reason=run.outcome, planning_times=np.array(run.planning_times),
            no_admissible_steps=run.no_admissible)
        out = episode_metrics(episode, self.grid, run.planner.params.robot_radius,
                              run.planner.params.dt)
        out.pop("planning_ms", None)
        out["outcome"] = run.outcome
        return out

    @_locked
    def scene_dict(self) -> dict[str, Any]:
        """The current scene as a ``POST /step`` body: posting it returns the viewer's
        current decision (same planner, overrides, state, goal, path, history, obstacles).

        Keys (exactly the API's StepRequest fields): ``map_id``, ``planner``,
        ``params`` (the overrides: field names and term keys), ``state`` (5,),
        ``goal`` (2,), ``path`` (M, 2), ``history`` (H, 2), ``obstacles`` (J, 5)
        [x, y, vx, vy, radius] at the current time.
        """
        run = self.main
        return {
            "map_id": self.map_id,
            "planner": self.planner_name,
            "params": {k: _plain(v) for k, v in self.overrides.items()},
            "state": run.state.tolist(),
            "goal": self.goal.tolist(),
            "path": run.path.tolist(),
            "history": run.history.tolist(),
            "obstacles": self.obstacle_array().tolist(),
        }

    @_locked
    def status(self) -> dict[str, Any]:
        """What the viewer shows besides the scene: time (s), step, outcome, map name,
        start (3,), the main decision's summary and each ghost's state and outcome."""
        decision = self.main.decision
        return {
            "map_name": self.map_name, "start": self.start.tolist(), "time": self.sim_time,
            "step": self.steps, "outcome": self.main.outcome,
            "decision": None if decision is None else decision.to_dict(),
            "ghosts": {name: {"state": g.state.tolist(), "outcome": g.outcome}
                       for name, g in self.ghosts.items()},
        }


def _shared(name: str) -> bool:
    spec = parameter_specs().get(name)
    return spec is not None and spec["group"] in SHARED_GROUPS


def _plain(value: Any) -> Any:
    return value.item() if isinstance(value, np.generic) else value


# ================================================================ colouring
# Colour maps: piecewise-linear through a few control points (sRGB, 0..255).
VIRIDIS = np.array([[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98],
                    [253, 231, 37]], dtype=float)
INADMISSIBLE_GREY = np.array([90, 90, 96], dtype=np.uint8)
#: One colour per constraint of :data:`mcdwa.CONSTRAINTS`, plus "admissible".
#: Hues kept away from the viridis scale (purple-blue-green-yellow) so a rejected cell
#: never reads as a score.
CONSTRAINT_COLORS: dict[str, tuple[int, int, int]] = {
    "admissible": (46, 204, 113),
    "kinematic": (140, 86, 75),
    "dynamic": (60, 60, 60),
    "lateral": (247, 129, 191),
    "collision": (214, 39, 40),
    "braking": (255, 127, 14),
}
assert set(CONSTRAINT_COLORS) == {"admissible", *CONSTRAINTS}
VALUE_KINDS = ("weighted", "normalised", "raw")
CHOSEN_COLOR = (255, 255, 255)
RUNNER_UP_COLOR = (0, 229, 255)


def colormap(fraction: np.ndarray) -> np.ndarray:
    """Viridis-like colours for values in [0, 1] (clipped), ndarray of shape (..., 3) uint8."""
    fraction = np.clip(np.nan_to_num(np.asarray(fraction, dtype=float)), 0.0, 1.0)
    position = fraction * (len(VIRIDIS) - 1)
    low = np.minimum(position.astype(int), len(VIRIDIS) - 2)
    weight = (position - low)[..., None]
    return np.rint(VIRIDIS[low] * (1 - weight) + VIRIDIS[low + 1] * weight).astype(np.uint8)


def quantities(decision: Decision) -> list[str]:
    """What the candidates can be coloured by: "total", "rejected_by", then every term key."""
    return ["total", "rejected_by", *decision.term_keys]


@dataclass(frozen=True)
class Coloring:
    """Candidate colours of one cycle and their legend.

    Attributes
    ----------
    colors : ndarray of shape (K, 3), uint8
    score : ndarray of shape (K,), the coloured value scaled to [0, 1] (0 for inadmissible);
        the lift-by-score option raises each rollout by ``score * scale``
    low, high : float, the value range the colour scale spans (over admissible candidates)
    label : str, e.g. "total" or "path_adherence (weighted)"
    legend : str, markdown
    """

    colors: np.ndarray
    score: np.ndarray
    low: float
    high: float
    label: str
    legend: str


def candidate_colors(decision: Decision, quantity: str = "total",
                     kind: str = "weighted") -> Coloring:
    """Colour every candidate of ``decision`` by one quantity.

    Parameters
    ----------
    decision : Decision
    quantity : str
        "total", "rejected_by" (one colour per constraint of ``CONSTRAINTS``,
        plus admissible) or a term key present in the decision.
    kind : str
        For a term: "raw", "normalised" or "weighted" (ignored otherwise).

    Returns
    -------
    Coloring
        Values are mapped to the colour scale over the admissible candidates
        (the set the planner normalises and chooses over); inadmissible
        candidates are grey. With no admissible candidate, over all of them.

    Raises
    ------
    ValueError
        Unknown quantity or kind.
    """
    count = len(decision.controls)
    admissible = decision.admissible
    if quantity == "rejected_by":
        colors = np.empty((count, 3), dtype=np.uint8)
        colors[admissible] = CONSTRAINT_COLORS["admissible"]
        lines = []
        for name in ("admissible", *CONSTRAINTS):
            mask = admissible if name == "admissible" else decision.rejected_by == name
            colors[mask] = CONSTRAINT_COLORS[name]
            lines.append(f"{swatch(CONSTRAINT_COLORS[name])} <b>{name}</b>: {int(mask.sum())}")
        score = _scaled(decision.total, admissible)[0]
        return Coloring(colors, score, 0.0, 1.0, "rejected_by", _html(
            "Candidates by the first constraint that rejected them (lift uses the total):"
            "<br/>" + "<br/>".join(lines)))
    if quantity == "total":
        values, label = decision.total, "total"
    elif quantity in decision.raw:
        if kind not in VALUE_KINDS:
            raise ValueError(f"value kind {kind!r}; known: {', '.join(VALUE_KINDS)}")
        values = getattr(decision, kind)[quantity]
        label = f"{quantity} ({kind})"
    else:
        raise ValueError(f"cannot colour by {quantity!r}; known: "
                         f"{', '.join(quantities(decision))}")
    score, low, high = _scaled(values, admissible)
    colors = colormap(score)
    reference = admissible if admissible.any() else np.ones(count, bool)
    colors[~reference] = INADMISSIBLE_GREY
    unit = TERMS[quantity].unit if quantity in TERMS and kind == "raw" else ""
    legend = _html(f"<b>{label}</b> over the {int(reference.sum())} admissible candidates "
                   f"(higher is better):<br/>{swatch(colormap(0.0))} <b>{_number(low)}</b> {unit}"
                   f" → {swatch(colormap(1.0))} <b>{_number(high)}</b> {unit}<br/>"
                   f"{swatch(INADMISSIBLE_GREY)} inadmissible: {int((~reference).sum())}")
    return Coloring(colors, np.where(reference, score, 0.0), low, high, label, legend)


def _scaled(values: np.ndarray, admissible: np.ndarray) -> tuple[np.ndarray, float, float]:
    reference = values[admissible] if admissible.any() else values
    finite = reference[np.isfinite(reference)]
    if finite.size == 0:
        return np.zeros_like(values), 0.0, 0.0
    low, high = float(finite.min()), float(finite.max())
    span = high - low
    if span <= 1e-12 * max(1.0, abs(high)):
        return np.full(values.shape, 0.5), low, high
    return np.clip((values - low) / span, 0.0, 1.0), low, high


def swatch(color: Any) -> str:
    """An HTML square of an RGB colour (0..255)."""
    r, g, b = (int(c) for c in np.asarray(color).ravel()[:3])
    return f'<span style="color:rgb({r},{g},{b});font-size:1.2em">&#9632;</span>'


def _html(body: str) -> str:
    return f'<div style="font-size:0.85em;line-height:1.5">{body}</div>'


def _number(value: float, digits: int = 4) -> str:
    """Compact number: ``digits`` significant digits, no negative zero."""
    return f"{float(value) + 0.0:.{digits}g}"


def colorbar(width: int = 256, height: int = 14) -> np.ndarray:
    """The colour scale, low (left) to high (right), ndarray of shape (height, width, 3) uint8."""
    return np.repeat(colormap(np.linspace(0.0, 1.0, width))[None], height, axis=0)


def segments(rollouts: np.ndarray, *, lift: np.ndarray | float = 0.0,
             height: float = 0.03) -> np.ndarray:
    """Line segments of every rollout step, for one ``add_line_segments`` call.

    Parameters
    ----------
    rollouts : ndarray of shape (K, N+1, 5)
    lift : float or ndarray of shape (K,)
        Extra height of each rollout, m (lift-by-score: score × scale).
    height : float
        Base height above the ground, m.

    Returns
    -------
    ndarray of shape (K*N, 2, 3), float32: segment k*N + i joins rollout k's
    points i and i+1.
    """
    count, points, _ = rollouts.shape
    z = np.broadcast_to(np.asarray(lift, dtype=float) + height, (count,))
    xyz = np.empty((count, points, 3), dtype=np.float32)
    xyz[:, :, :2] = rollouts[:, :, :2]
    xyz[:, :, 2] = z[:, None]
    out = np.stack([xyz[:, :-1], xyz[:, 1:]], axis=2)  # (K, N, 2, 3)
    return out.reshape(-1, 2, 3)


def segment_colors(colors: np.ndarray, steps: int) -> np.ndarray:
    """Per-candidate colours (K, 3) repeated for each of its N segments: (K*N, 2, 3) uint8."""
    colors = np.asarray(colors, dtype=np.uint8)
    return np.repeat(colors[:, None, None, :], steps, axis=1).repeat(2, axis=2).reshape(-1, 2, 3)


def speed_colors(states: np.ndarray, v_max: float) -> np.ndarray:
    """Colour of each executed segment by its speed, (T, 2, 3) uint8 over [0, v_max] m/s."""
    speed = np.asarray(states)[1:, 3]
    colors = colormap(np.abs(speed) / max(float(v_max), 1e-9))
    return np.repeat(colors[:, None, :], 2, axis=1)


def velocity_space_image(decision: Decision, v_samples: int, yaw_rate_samples: int, *,
                         cell_px: int = 8) -> np.ndarray:
    """Fox's figure: the sampled (v, ω) grid as an image.

    Admissible cells are coloured by total (same scale as :func:`candidate_colors`),
    inadmissible ones by the constraint that rejected them, the chosen cell
    white and the runner-up cyan. v grows upwards, ω to the right.

    Parameters
    ----------
    decision : Decision with K = v_samples * yaw_rate_samples candidates
    cell_px : int, pixels per cell side

    Returns
    -------
    ndarray of shape (v_samples*cell_px, yaw_rate_samples*cell_px, 3), uint8
    """
    count = v_samples * yaw_rate_samples
    if len(decision.controls) != count:
        raise ValueError(f"decision has {len(decision.controls)} candidates, expected "
                         f"{v_samples} x {yaw_rate_samples} = {count}")
    colors = candidate_colors(decision, "total").colors.copy()
    for name in CONSTRAINTS:
        colors[decision.rejected_by == name] = CONSTRAINT_COLORS[name]
    if decision.runner_up >= 0:
        colors[decision.runner_up] = RUNNER_UP_COLOR
    if decision.best >= 0:
        colors[decision.best] = CHOSEN_COLOR
    grid = colors.reshape(v_samples, yaw_rate_samples, 3)[::-1]  # v slowest; top row = v_hi
    image = np.repeat(np.repeat(grid, cell_px, axis=0), cell_px, axis=1)
    if cell_px >= 4:  # thin dark grid lines between cells
        image[::cell_px, :] = image[::cell_px, :] // 2
        image[:, ::cell_px] = image[:, ::cell_px] // 2
    return image


def breakdown_table(decision: Decision) -> str:
    """HTML: the chosen candidate's per-term weight / raw / normalised / contribution,
    then the runner-up's, with Δ = chosen − runner-up contribution per term."""
    if decision.best < 0:
        rejected = decision.to_dict()["rejected_counts"]
        reasons = ", ".join(f"{k} {v}" for k, v in rejected.items() if v)
        return _html(f"<b>No admissible candidate</b> ({reasons}). Fallback command "
                     f"v = {decision.command[0]:.3f} m/s, ω = {decision.command[1]:.3f} rad/s.")
    cell = 'style="padding:1px 5px;text-align:right"'

    def table(index: int, title: str, extra: dict[str, float] | None) -> str:
        v, w = decision.controls[index]
        head = (f"<b>{title}</b> #{index}: v {v:.3f} m/s, ω {w:+.3f} rad/s, "
                f"total <b>{_number(decision.total[index])}</b>")
        names = ["term", "weight", "raw", "norm", "contrib"] + (["Δ"] if extra else [])
        rows = ["<tr>" + "".join(f"<th {cell}>{n}</th>" for n in names) + "</tr>"]
        for key, row in decision.breakdown(index).items():
            values = [key, _number(row["weight"], 3), _number(row["raw"]),
                      f"{row['normalised'] + 0.0:.3f}", f"{row['weighted'] + 0.0:.3f}"]
            if extra:
                values.append(f"{extra[key] + 0.0:+.3f}")
            rows.append("<tr>" + "".join(f"<td {cell}>{v}</td>" for v in values) + "</tr>")
        return (_html(head) + '<table style="border-collapse:collapse;font-size:0.8em;'
                f'margin-bottom:6px">{"".join(rows)}</table>')

    out = table(decision.best, "chosen (white)", None)
    if decision.runner_up >= 0:
        best, second = decision.breakdown(decision.best), decision.breakdown(decision.runner_up)
        delta = {key: best[key]["weighted"] - second[key]["weighted"] for key in best}
        out += table(decision.runner_up, "runner-up (cyan)", delta)
    return out
