"""The playground's model: one shared world, no viser import.

A :class:`Playground` holds the current map, planner, parameter overrides,
start and goal, and one :class:`mcdwa.experiments.sim.Simulation` per robot:
the main one plus optional "ghosts" (other planners on the same map, compare
mode). A simulation's :meth:`~mcdwa.experiments.sim.Simulation.decision` is
the planning cycle for the *current* state under the *current* parameters —
what the robot will do next — so a slider change is visible before the next
step; :meth:`Playground.step` executes it for one period Δt.

The colours and HTML the viewer draws of a decision are in :mod:`app.viewer.colours`.
"""

from __future__ import annotations

import contextlib
import math
import threading
from collections import deque
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, replace
from functools import wraps
from pathlib import Path
from typing import Any

import numpy as np

from mcdwa import (
    PRESETS,
    Decision,
    GridMap,
    MapError,
    NoPathError,
    ParameterError,
    Params,
    Planner,
    load_map,
    make_planner,
    obstacle_states,
)
from mcdwa.dwa.evaluate import edge_clearance
from mcdwa.dwa.presets import (
    SHIPPED_PRESETS,
    preset_from_yaml,
    preset_to_yaml,
    register_preset,
)
from mcdwa.dwa.robots import RobotProfile, registered_name
from mcdwa.dwa.space import PARAMETERS, FieldKey, OptionKey
from mcdwa.experiments.sim import RUNNING, Simulation, check_max_steps, check_point
from mcdwa.maps.bundled import bundled_maps, resolve_map
from mcdwa.maps.obstacles import MovingObstacle

DEFAULT_MAX_STEPS = 500  # Table I
#: Parameter groups whose overrides ghosts (other planners in compare mode) share:
#: robot limits, time and sampling describe the robot, not the planner.
SHARED_GROUPS = ("time", "limits", "sampling", "term", "path", "evaluation")
#: Executed cycles kept whole (rollouts and all) per robot for the history scrub bar;
#: 200 cycles of K = 800, N = 20 are about 130 MB. The time plots keep every cycle.
HISTORY_CYCLES = 200
#: The quantities of the time plots, besides one contribution per term.
SERIES = ("time", "v", "yaw_rate", "total", "admissible", "clearance")


@dataclass(frozen=True)
class CycleRecord:
    """One executed planning cycle of one robot, exactly as it was planned.

    Attributes
    ----------
    step : int, the playground's cycle number (0 = the first since the reset)
    sim_step : int, the cycle's number in its simulation (differs after a goal click
        restarted an ended episode)
    simulation : int, ``id`` of the Simulation that ran it
    time : float, s on the obstacles' clock
    state : ndarray of shape (5,), the state the cycle planned from
    obstacles : ndarray of shape (J, 5), the moving obstacles it saw
    decision : Decision
    params : Params
    goal : ndarray of shape (2,), path : ndarray of shape (M, 2)
    """

    step: int
    sim_step: int
    simulation: int
    time: float
    state: np.ndarray
    obstacles: np.ndarray
    decision: Decision
    params: Params
    goal: np.ndarray
    path: np.ndarray


def cycle_series(record: CycleRecord, grid: GridMap) -> dict[str, float]:
    """One row of the time plots: t (s), v (m/s), ω (rad/s), the chosen total, the admissible
    count, the robot's edge clearance (m, static and moving obstacles) and each term's
    contribution (weighted, normalised value) of the chosen candidate (NaN without one)."""
    decision = record.decision
    best = decision.best
    here = decision.rollouts[max(best, 0):max(best, 0) + 1, :1]  # point 0 = the state
    clearance = float(edge_clearance(here, grid, record.obstacles, record.params)[0, 0])
    row = {"step": float(record.step), "time": record.time, "v": float(record.state[3]),
           "yaw_rate": float(record.state[4]),
           "total": float(decision.total[best]) if best >= 0 else math.nan,
           "admissible": float(decision.admissible.sum()), "clearance": clearance}
    for key in decision.term_keys:
        row[f"term:{key}"] = float(decision.weighted[key][best]) if best >= 0 else math.nan
    return row


def _locked(method: Callable) -> Callable:
    @wraps(method)
    def wrapper(self: Playground, *args: Any, **kwargs: Any) -> Any:
        with self.lock:
            return method(self, *args, **kwargs)
    return wrapper


def outcome_of(simulation: Simulation) -> str:
    """"running" or the simulation's end reason."""
    return simulation.reason or RUNNING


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


#: The (v, ω) window card in the scene: its width and the gap between its near edge and
#: the robot's edge, as shares of the camera's distance to what it looks at (so the card
#: fills the same part of the screen in every camera preset); the height its lowest edge
#: keeps above the ground (over the raised blocks and the obstacles), m; its largest tilt.
CARD_WIDTH_SHARE, CARD_GAP_SHARE, CARD_Z = 0.4, 0.1, 0.6
CARD_MAX_TILT = math.radians(75.0)


@dataclass(frozen=True)
class WindowCard:
    """The velocity-space figure as a card in the scene, beside the robot, to be clicked.

    The card faces the camera preset: its ω axis runs along :attr:`right` (horizontal),
    its v axis along :attr:`up`, which is ``forward`` (the view direction on the ground)
    tilted up by ``tilt`` (0: lying flat, as seen from straight above). Image column 0
    is its left edge, row 0 its top edge.

    Attributes
    ----------
    centre : ndarray of shape (3,), m
    forward : ndarray of shape (2,), unit vector
    tilt : float, rad
    width, height : float, m
    """

    centre: np.ndarray
    forward: np.ndarray
    tilt: float
    width: float
    height: float

    @property
    def right(self) -> np.ndarray:
        """Unit (3,): the card's +x, the figure's ω axis."""
        return np.array([self.forward[1], -self.forward[0], 0.0])

    @property
    def up(self) -> np.ndarray:
        """Unit (3,): the card's +y, the figure's v axis."""
        return np.array([*(math.cos(self.tilt) * self.forward), math.sin(self.tilt)])

    @property
    def normal(self) -> np.ndarray:
        """Unit (3,): right x up, towards the camera."""
        return np.cross(self.right, self.up)

    def world(self, column: float, row: float, size: tuple[int, int]) -> np.ndarray:
        """World (x, y, z), m, of pixel (column, row) of a figure of ``size`` (width, height)."""
        x = (column / size[0] - 0.5) * self.width
        y = (0.5 - row / size[1]) * self.height
        return self.centre + x * self.right + y * self.up

    def figure_pixel(self, ray_origin: Any, ray_direction: Any,
                     size: tuple[int, int]) -> tuple[float, float] | None:
        """(column, row) of a figure of ``size`` that a click ray meets on the card, or None
        if it passes beside it, along it or points away (ray as viser reports a click,
        world m)."""
        origin = np.asarray(ray_origin, float).ravel()
        direction = np.asarray(ray_direction, float).ravel()
        normal = self.normal
        along = float(direction @ normal)
        if abs(along) < 1e-12:
            return None
        distance = float((self.centre - origin) @ normal) / along
        if distance <= 0:
            return None
        offset = origin + distance * direction - self.centre
        x, y = float(offset @ self.right), float(offset @ self.up)
        if abs(x) > self.width / 2 or abs(y) > self.height / 2:
            return None
        return (x / self.width + 0.5) * size[0], (0.5 - y / self.height) * size[1]


def window_card(robot_xy: Any, view: Any, robot_radius: float, aspect: float) -> WindowCard:
    """The card beside a robot at ``robot_xy`` (m) for a camera looking along ``view``
    ((3,), look-at minus position, m): to the left of the robot as the camera looks, so
    the fan ahead and the panel on the right of the screen stay clear, sized by the
    view's length (:data:`CARD_WIDTH_SHARE`, :data:`CARD_GAP_SHARE`), and turned to face
    the camera (tilted up by 90° minus the view's depression, at most
    :data:`CARD_MAX_TILT`). ``aspect`` = figure height / width."""
    view = np.asarray(view, float).ravel()
    ground, distance = float(np.hypot(view[0], view[1])), float(np.linalg.norm(view))
    forward = view[:2] / ground if ground > 1e-9 else np.array([0.0, 1.0])
    tilt = min(math.atan2(ground, max(-view[2], 1e-9)), CARD_MAX_TILT)
    width = CARD_WIDTH_SHARE * distance
    height = width * aspect
    right = np.array([forward[1], -forward[0]])
    side = robot_radius + CARD_GAP_SHARE * distance + width / 2
    centre = np.asarray(robot_xy, float)[:2] - side * right + height / 4 * forward
    lift = CARD_Z + height / 2 * math.sin(tilt)  # the lower edge at CARD_Z
    return WindowCard(np.array([*centre, lift]), forward, tilt, width, height)


CAMERA_VIEWS = ("robot", "follow robot", "top-down", "map overview")
#: Views whose camera moves with the robot (by its displacement: zoom, orbit and pan stay).
FOLLOWING_VIEWS = ("robot", "follow robot", "top-down")
TOP_DOWN_HEIGHT = 14.0  # m above the robot


def follow(camera: Any, delta: Any) -> None:
    """Shift a camera (anything with ``position`` and ``look_at``) by ``delta`` (3,), m:
    the view keeps its distance, angle and zoom, and the robot stays where it was on screen."""
    delta = np.asarray(delta, float)
    look_at = np.asarray(camera.look_at, float) + delta  # read first: viser's position
    camera.position = tuple(np.asarray(camera.position, float) + delta)  # setter moves
    camera.look_at = tuple(look_at)  # look_at along, so adding delta again doubled it


def camera_pose(grid: GridMap, start: Any, goal: Any,
                view: str = "robot") -> tuple[np.ndarray, np.ndarray]:
    """Where the camera sits and what it looks at, world metres.

    ``"robot"``: 3 m ahead of the start towards the goal, seen from 9 m
    behind and 9 m above (the candidates are legible); ``"follow robot"``: the
    same, with ``start`` the robot's current pose (x, y, yaw) and looking along
    its heading; ``"top-down"``: straight down on ``start`` from
    :data:`TOP_DOWN_HEIGHT` (a hair south, so "up" on screen is +y); ``"map overview"``:
    the map centre from the south, high enough to see the whole map.

    Returns
    -------
    position, look_at : ndarray of shape (3,)
    """
    pose = np.asarray(start, float).ravel()
    start, goal = pose[:2], np.asarray(goal, float)[:2]
    if view == "map overview":  # the map left of the panel (the right third of the screen)
        x0, y0, x1, y1 = grid.bounds
        size = max(grid.width, grid.height)
        look_at = np.array([(x0 + x1) / 2 + 0.2 * size, (y0 + y1) / 2 + 0.05 * size, 0.0])
        return look_at + np.array([0.0, -0.6 * size, 1.05 * size]), look_at
    if view not in CAMERA_VIEWS:
        raise ValueError(f"camera view {view!r}; known: {', '.join(CAMERA_VIEWS)}")
    if view == "top-down":
        look_at = np.array([*start, 0.0])
        return look_at + np.array([0.0, -0.01, TOP_DOWN_HEIGHT]), look_at
    if view == "follow robot" and pose.size >= 3:
        goal = start + np.array([math.cos(pose[2]), math.sin(pose[2])])
    offset = goal - start
    length = float(np.hypot(*offset))
    direction = offset / length if length > 1e-9 else np.array([1.0, 0.0])
    look_at = np.array([*(start + 3.0 * direction), 0.0])
    return look_at + np.array([*(-9.0 * direction), 9.0]), look_at


class Playground:
    """The shared world every viewer client sees.

    Parameters
    ----------
    map_source : str, path or GridMap
        A bundled map name, a map file path, or a loaded grid.
    planner_name : str
        One of :data:`mcdwa.PLANNER_NAMES`.
    overrides : dict, optional
        Parameter overrides (field names or term keys), validated like ``--set``.
    robot : str, path or RobotProfile, optional
        The robot profile every robot runs (name or profile file); None: the preset's,
        else Table I. A profile from a file is registered under its name (``-loaded``
        appended if a different profile has it), so the scene's ``robot`` works in the API.
    map_registrar : callable(GridMap) -> str, optional
        Called with every grid the playground loads; returns the id under which
        a REST client can reference it (the API's map registry). Without it the
        map id is the map's name.
    max_steps : int
        An episode ends after this many cycles (Table I: 500).
    history_cycles : int
        Executed cycles kept whole for the scrub bar (each is a whole Decision).
    compact_history : bool
        Keep the kept cycles' rollouts as float32 (half their memory: 336 kB instead of
        672 kB a cycle at K = 800, N = 20; the drawn lines and the re-scores do not
        change, every score is kept at float64). A classroom's sandboxes do.

    Attributes
    ----------
    main : Simulation
        The main robot, driven by :attr:`planner`.
    ghosts : dict of str -> Simulation
        Compare mode: one robot per other planner.

    All public methods take :attr:`lock`, so the simulation thread, GUI
    callbacks and the REST API's ``/scene`` can call them concurrently.
    """

    def __init__(self, map_source: str | Path | GridMap = "moving_00",
                 planner_name: str = "mc-dwa", *, overrides: dict[str, Any] | None = None,
                 robot: str | Path | RobotProfile | None = None,
                 map_registrar: Callable[[GridMap], str] | None = None,
                 max_steps: int = DEFAULT_MAX_STEPS,
                 history_cycles: int = HISTORY_CYCLES,
                 compact_history: bool = False) -> None:
        self.lock = threading.RLock()
        self.history_cycles = int(history_cycles)  # a classroom's sandboxes keep fewer
        self.compact_history = bool(compact_history)
        self.map_registrar = map_registrar
        self._max_steps = check_max_steps(max_steps)
        self.planner_name = planner_name
        self.robot_name: str | None = None if robot is None else registered_name(robot)
        self.planner = make_planner(planner_name, robot=self.robot_name, **(overrides or {}))
        self.navigator = "none"  # mcdwa.nav preset around the main robot's planner
        self.sensing = "off"  # "on": every robot sees the map through its laser (mcdwa.sensing)
        # typed values (a command line gives strings), so /scene carries numbers
        self.base_overrides: dict[str, Any] = {k: self.param_value(k) for k in overrides or {}}
        self.overrides: dict[str, Any] = dict(self.base_overrides)
        self.compare: tuple[str, ...] = ()
        self.ghosts: dict[str, Simulation] = {}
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
        self.goal = np.array(grid.goal, dtype=float)
        self.obstacles: tuple[MovingObstacle, ...] = tuple(grid.moving_obstacles)
        self._reset(np.array(grid.start, dtype=float))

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

    @property
    def max_steps(self) -> int:
        """Step limit of every robot's episode; a change applies to the running episodes."""
        return self._max_steps

    @max_steps.setter
    def max_steps(self, value: int) -> None:
        with self.lock:
            self._max_steps = check_max_steps(value)
            for simulation in self._runs().values():
                simulation.max_steps = self._max_steps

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
        """Current value of a parameter field, a term weight (0 when the term is unused) or a
        term option ``<term>.<option>``."""
        return self.planner.value(name)

    @_locked
    def reset_params(self) -> None:
        """Back to the planner's paper defaults (plus the command line's overrides)."""
        self.overrides = dict(self.base_overrides)
        self.planner = make_planner(self.planner_name, robot=self.robot_name, **self.overrides)
        self._rebuild_ghosts()
        self._replan_preview()

    def preset_yaml(self) -> tuple[str, str]:
        """(file name, YAML text): the current planner and every slider as a preset file,
        named ``<planner>-custom`` so loading it back never replaces a shipped preset."""
        name = self.planner_name.removesuffix("-custom") + "-custom"
        return f"{name}.yaml", preset_to_yaml(self.planner.to_preset(name=name))

    @_locked
    def load_preset_yaml(self, text: str, source: str) -> str:
        """Register an uploaded preset file and run it as it is (its parameters replace the
        sliders' overrides); a shipped preset's name gets ``-loaded`` appended. Returns
        the planner name. Raises PresetError naming the file and the key."""
        preset = preset_from_yaml(text, source=source, robot_files=False)  # an upload
        if preset.name in SHIPPED_PRESETS:
            preset = replace(preset, name=f"{preset.name}-loaded")
        register_preset(preset)
        self.planner_name, self.planner, self.overrides = preset.name, make_planner(preset), {}
        self.robot_name = None if self.planner.robot is None else self.planner.robot.name
        self._rebuild_ghosts()
        self._replan_preview()
        return preset.name

    @_locked
    def set_planner(self, name: str) -> None:
        """Switch planner; weight overrides are dropped (they belong to a planner),
        robot limits, sampling and the options of terms the new planner uses are kept.
        The robot continues."""
        base = make_planner(name, robot=self.robot_name)
        same_family = _family(base) == _family(self.planner)
        # across families (DWA <-> MPPI) every override is dropped: their control periods,
        # sampling and terms differ; the robot continues under the new planner
        kept = {k: v for k, v in self.overrides.items()
                if same_family and _kept_on_switch(k, base.weights)}
        planner = base.with_params(**kept) if kept else base
        self.planner_name, self.planner, self.overrides = name, planner, kept
        self._replan_preview()

    @_locked
    def set_robot(self, robot: str | Path | RobotProfile | None) -> None:
        """Switch every robot to another profile (name or file; None: the preset's, else
        Table I). The overrides are kept; the robot continues.

        Raises
        ------
        ParameterError
            An unknown profile, or an override that does not fit the new limits (named);
            nothing changes.
        """
        name = None if robot is None else registered_name(robot)
        planner = make_planner(self.planner_name, robot=name, **self.overrides)
        ghosts = {key: make_planner(key, robot=name, **self._shared_overrides())
                  for key in self.ghosts}
        self.robot_name, self.planner = name, planner
        for key, ghost in self.ghosts.items():
            ghost.planner = ghosts[key]
        self._replan_preview()

    def set_navigator(self, name: str) -> None:
        """Run every robot with the navigator ``name`` (a :data:`mcdwa.nav.NAVIGATORS` key):
        re-planning and recoveries around its planner; the episode starts over.

        Raises
        ------
        mcdwa.nav.NavigatorError
            An unknown name; nothing changes.
        """
        from mcdwa.nav import get_navigator

        self.navigator = get_navigator(name).name
        self._reset()
        self.version += 1

    def set_sensing(self, value: str | bool) -> None:
        """Every robot sees the map only through its laser (``on``) or knows it (``off``);
        the episode starts over.

        Raises
        ------
        mcdwa.ParameterError
            Not on / off; nothing changes.
        """
        from mcdwa.sensing import get_sensing

        self.sensing = get_sensing(value).name
        self._reset()
        self.version += 1

    def _rebuild_ghosts(self) -> None:
        """Every ghost's planner anew with the shared overrides only."""
        for name, ghost in self.ghosts.items():
            ghost.planner = make_planner(name, robot=self.robot_name,
                                         **self._shared_overrides())

    def _shared_overrides(self) -> dict[str, Any]:
        return {k: v for k, v in self.overrides.items() if _shared(k)}

    # ---------------------------------------------------------- goal, start
    @_locked
    def set_goal(self, x: float, y: float) -> None:
        """Move the goal; every robot replans its global path from where it is and
        continues (a robot whose episode ended starts a new one from there, now).

        Raises
        ------
        ValueError
            The point is outside the map, blocked, or no path reaches it; nothing changes.
        """
        goal = check_point(self.grid, (x, y), "goal", self.planner.params.robot_radius)
        runs = self._runs()
        with _no_path_is_a_value_error():
            paths = {key: sim.planner.plan_path(self.grid, sim.state[:2], goal)
                     for key, sim in runs.items()}
        restarted = {key: self._new_simulation(sim.planner, sim.state, goal, path=paths[key],
                                               start_time=self.sim_time)
                     for key, sim in runs.items() if sim.done}
        self.goal = goal
        for key, sim in runs.items():
            if key not in restarted:
                sim.set_goal(goal, paths[key])
        if "" in restarted:
            self.main = restarted.pop("")
        self.ghosts.update(restarted)
        self._replan_preview()

    @_locked
    def set_start(self, x: float, y: float, yaw: float | None = None) -> None:
        """Move the start pose (yaw kept unless given, rad) and reset the episode.

        Raises
        ------
        ValueError
            Outside the map, in collision or no path to the goal; nothing changes.
        """
        self._reset(np.array([float(x), float(y), self.start[2] if yaw is None else float(yaw)]))

    def _new_simulation(self, planner: Planner, start: np.ndarray, goal: np.ndarray, *,
                        path: np.ndarray | None = None, start_time: float = 0.0) -> Simulation:
        with _no_path_is_a_value_error():
            return Simulation(self.grid, start, goal, planner, max_steps=self.max_steps,
                              obstacles=self.obstacles, path=path, start_time=start_time,
                              navigator=self.navigator,
                              sensing="on" if self.sensing == "on" else None)

    # ------------------------------------------------------------- episode
    @_locked
    def reset(self) -> None:
        """Every robot back to the start, trajectory cleared, time 0."""
        self._reset()

    def _reset(self, start: np.ndarray | None = None) -> None:
        """New episodes from ``start`` (default: the current start), or nothing changes."""
        start = self.start if start is None else start
        main = self._new_simulation(self.planner, start, self.goal)
        ghosts = {name: self._new_simulation(make_planner(name, robot=self.robot_name,
                                                          **self._shared_overrides()),
                                             start, self.goal)
                  for name in self.compare if name != self.planner_name}
        self.start, self.main, self.ghosts = start, main, ghosts
        self.steps = 0
        self.records: dict[str, deque[CycleRecord]] = {}
        self.series: dict[str, list[dict[str, float]]] = {}
        self._replan_preview()

    @_locked
    def set_compare(self, planner_names: list[str] | tuple[str, ...]) -> None:
        """Compare mode: these planners run as ghost robots beside the main one. Resets."""
        unknown = [n for n in planner_names if n not in PRESETS]
        if unknown:
            raise ParameterError(f"unknown planner(s) {', '.join(unknown)}; "
                                 f"known: {', '.join(PRESETS)}")
        previous = self.compare
        self.compare = tuple(planner_names)
        try:
            self._reset()
        except ValueError:
            self.compare = previous
            raise

    def _runs(self) -> dict[str, Simulation]:
        return {"": self.main, **self.ghosts}

    @property
    def sim_time(self) -> float:
        """s since the episode start on the moving obstacles' clock (the latest robot's)."""
        return max(simulation.time for simulation in self._runs().values())

    def obstacle_array(self, t: float | None = None) -> np.ndarray:
        """Moving obstacles at time ``t`` (default: now), ndarray of shape (J, 5):
        [x, y, vx, vy, radius] (m, m/s), the planner's ``obstacles`` input."""
        positions, velocities, radii = obstacle_states(self.obstacles,
                                                       self.sim_time if t is None else t)
        return np.concatenate([positions, velocities, radii[:, None]], axis=1)

    def _replan_preview(self) -> None:
        """The main robot follows :attr:`planner`; each robot plans its next cycle when it is
        first asked for (:meth:`Simulation.decision` is lazy), so a weight change on a frozen
        past cycle does not pay for live previews nobody draws."""
        self.main.planner = self.planner
        self.version += 1

    @property
    def decision(self) -> Decision | None:
        """The main robot's planning cycle at the current state (None once the episode ended)."""
        return self.main.decision()

    @property
    def outcome(self) -> str:
        return outcome_of(self.main)

    @property
    def finished(self) -> bool:
        """True when every robot's episode has ended."""
        return all(simulation.done for simulation in self._runs().values())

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
        for key, simulation in self._runs().items():
            if not simulation.done:
                record = CycleRecord(
                    step=self.steps, sim_step=simulation.steps, simulation=id(simulation),
                    time=simulation.time, state=simulation.state,
                    obstacles=simulation.obstacle_array(), decision=simulation.decision(),
                    params=simulation.planner.params, goal=simulation.goal,
                    path=simulation.path)
                self.series.setdefault(key, []).append(cycle_series(record, self.grid))
                if self.compact_history:
                    rollouts = record.decision.rollouts.astype(np.float32)
                    record = replace(record, decision=replace(record.decision,
                                                              rollouts=rollouts))
                self.records.setdefault(key, deque(maxlen=self.history_cycles)).append(record)
                simulation.step()
        self.steps += 1
        self._replan_preview()
        return True

    @_locked
    def plan_next(self) -> None:
        """Plan every running robot's next cycle now (the simulation thread does, after each
        step while playing: the next step needs it anyway, and a draw thread that found it
        unplanned would plan it under the lock, inside its frame)."""
        for simulation in self._runs().values():
            simulation.decision()

    def record(self, step: int, which: str = "") -> CycleRecord | None:
        """The executed cycle ``step`` of a robot ("" = main), or None if not kept
        (older than :data:`HISTORY_CYCLES`, or the robot had stopped)."""
        records = self.records.get(which)
        if not records or not records[0].step <= step <= records[-1].step:
            return None
        return records[step - records[0].step]

    @property
    def first_kept_step(self) -> int:
        """The oldest cycle the scrub bar can show (the main robot's)."""
        records = self.records.get("")
        return records[0].step if records else 0

    @_locked
    def resume_from(self, step: int) -> None:
        """Cut the episode back to cycle ``step``: every robot that ran it returns to the
        state it planned from, and continues from there with the current parameters.

        Raises
        ------
        ValueError
            The cycle is not kept (see :meth:`record`).
        """
        main = self.record(step)
        if main is None:
            raise ValueError(f"cycle {step} is not in the kept history "
                             f"({self.first_kept_step}..{self.steps - 1})")
        if main.simulation != id(self.main):
            raise ValueError(f"the main robot's episode restarted after cycle {step}")
        for key, simulation in self._runs().items():
            record = self.record(step, key)
            if record is not None and record.simulation == id(simulation):
                simulation.rewind(record.sim_step)
                records = self.records[key]
                while records and records[-1].step >= step:
                    records.pop()
                self.series[key] = [row for row in self.series[key] if row["step"] < step]
        self.goal = main.goal.copy()
        self.steps = step
        self._replan_preview()

    # ------------------------------------------------------------- reports
    @_locked
    def metrics(self, which: str = "") -> dict[str, Any]:
        """TS, PL, MSD, PC, jerk and outcome of a robot's episode so far.

        ``which`` is "" for the main robot or a ghost's planner name.
        """
        simulation = self._runs()[which]
        out = simulation.metrics()
        out.pop("planning_ms", None)
        out["outcome"] = outcome_of(simulation)
        return out

    @_locked
    def scene_dict(self) -> dict[str, Any]:
        """The current scene as a ``POST /step`` body: posting it returns the viewer's
        current decision (same planner, overrides, state, goal, path, history, obstacles).

        Keys (exactly the API's StepRequest fields): ``map_id``, ``planner``,
        ``robot`` (the profile's name, None: the preset's), ``params`` (the overrides:
        field names and term keys), ``state`` (5,),
        ``goal`` (2,), ``path`` (M, 2), ``history`` (H, 2), ``obstacles`` (J, 5)
        [x, y, vx, vy, radius] at the main robot's current time.
        """
        main = self.main
        return {
            "map_id": self.map_id,
            "planner": self.planner_name,
            "robot": self.robot_name,
            "params": {k: _plain(v) for k, v in self.overrides.items()},
            "state": main.state.tolist(),
            "goal": self.goal.tolist(),
            "path": main.path.tolist(),
            "history": main.planner_history.tolist(),
            "obstacles": main.obstacle_array().tolist(),
        }

    @_locked
    def status(self) -> dict[str, Any]:
        """What the viewer shows besides the scene: time (s), step, outcome, map name,
        start (3,), the main decision's summary and each ghost's state and outcome."""
        decision = self.decision
        return {
            "map_name": self.map_name, "start": self.start.tolist(), "time": self.sim_time,
            "step": self.steps, "outcome": self.outcome,
            "decision": None if decision is None else decision.to_dict(),
            "ghosts": {name: {"state": g.state.tolist(), "outcome": outcome_of(g)}
                       for name, g in self.ghosts.items()},
        }


@contextlib.contextmanager
def _no_path_is_a_value_error() -> Iterator[None]:
    """A planner finding no global path is the user's bad click: a ValueError saying so."""
    try:
        yield
    except NoPathError as error:
        raise ValueError(f"no global path: {error}") from None


def _family(planner: Any) -> str:
    """"dwa" or "mppi" (:class:`mcdwa.mppi.planner.MPPIPlanner`)."""
    return getattr(planner, "family", "dwa")


def _shared(name: str) -> bool:
    """Whether ghosts share an override: a field of a shared group or a term option (an
    MPPI optimizer setting is not: the ghosts are DWA planners)."""
    try:
        key = PARAMETERS.resolve(name)
    except ParameterError:
        return False
    return isinstance(key, OptionKey) or (isinstance(key, FieldKey)
                                          and key.spec["group"] in SHARED_GROUPS)


def _kept_on_switch(name: str, used: Mapping[str, float]) -> bool:
    """Whether an override survives a planner switch: not a weight (weights belong to a
    planner), and an option only of a term the new planner uses; an MPPI setting when the
    new planner is MPPI too."""
    try:
        key = PARAMETERS.resolve(name)
    except ParameterError:  # an MPPI optimizer setting (temperature, gamma, ...)
        return True
    if isinstance(key, OptionKey):
        return key.term.key in used
    return isinstance(key, FieldKey)


def _plain(value: Any) -> Any:
    return value.item() if isinstance(value, np.generic) else value
