"""The work behind the routes: map resolution, planner building, limit checks.

Pure functions of the request (plus the map registry), so the same request
always gives the same answer. Routes call these from FastAPI's threadpool.
"""

from __future__ import annotations

import base64
import binascii
import dataclasses
import functools
import json
import math
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np
from pydantic import ValidationError

from mcdwa.astar import (
    MIN_SPACING,
    GlobalPath,
    NoPathError,
    PlanningBudgetError,
    plan_path,
    resample_path,
)
from mcdwa.checks import StartGoalError, check_pose, check_position
from mcdwa.dwa.params import ParameterError, Params
from mcdwa.dwa.planners import Planner, make_planner, planner_names
from mcdwa.dwa.presets import PRESETS, Preset
from mcdwa.dwa.robots import ROBOTS
from mcdwa.dwa.sensitivity import weight_sensitivity
from mcdwa.dwa.space import PARAMETERS
from mcdwa.experiments.stepper import GOAL_TOLERANCE, Simulation
from mcdwa.maps.formats import nav2_occupancy
from mcdwa.maps.grid import GridMap, MapError
from mcdwa.maps.images import PNG_SIGNATURE, decode_png
from mcdwa.maps.obstacles import MovingObstacle
from mcdwa.mppi.planner import MPPI_PRESETS, as_sequence
from mcdwa.nav import Navigator, get_navigator

from . import limits
from .errors import ApiError
from .models import (
    InlineMap,
    MapInfo,
    MapRequest,
    PlanRequest,
    PresetIn,
    SessionCreate,
    SessionGoal,
    SessionStepRequest,
    SimulateRequest,
    StepRequest,
)
from .sessions import Session, SessionStore
from .state import MapRegistry
from .store import decode_map, map_meta

if TYPE_CHECKING:
    from .body import Parsed


# ------------------------------------------------------------------ maps
def grid_from_inline(spec: InlineMap) -> GridMap:
    """Build a GridMap from an inline map; ApiError / MapError naming the field."""
    if spec.occupancy is not None:
        occupancy = np.asarray(spec.occupancy, dtype=np.int16)
    else:
        occupancy = _png_occupancy(spec.png_base64 or "")
    obstacles = tuple(MovingObstacle(tuple(o.start), tuple(o.end), o.speed, o.radius, o.phase)
                      for o in spec.moving_obstacles)
    grid = GridMap(occupancy=occupancy, resolution=spec.resolution, origin=tuple(spec.origin),
                   name=spec.name, description=spec.description,
                   start=tuple(spec.start) if spec.start is not None else None,
                   goal=tuple(spec.goal) if spec.goal is not None else None,
                   moving_obstacles=obstacles)
    check_map_points(grid, ["body", "map"])
    return grid


def check_map_points(grid: GridMap, loc: list[str]) -> None:
    """A map's own start and goal must be inside it and not in an obstacle (at upload)."""
    for name, point in (("start", grid.start), ("goal", grid.goal)):
        if point is None:
            continue
        try:  # refused at upload, not at the first request
            check_position(grid, np.asarray(point[:2], dtype=float), name, 0.0)
        except StartGoalError as exc:
            raise ApiError(422, [*loc, name], str(exc), exc.code) from None


def _png_occupancy(text: str) -> np.ndarray:
    loc = ["body", "map", "png_base64"]
    try:
        data = base64.b64decode(text, validate=True)
    except (binascii.Error, ValueError):
        raise ApiError(422, loc, "png_base64 is not valid base64", "invalid_image") from None
    if not data.startswith(PNG_SIGNATURE):
        raise ApiError(422, loc, "png_base64 does not decode to a PNG image (bad signature)",
                       "invalid_image")
    try:
        image = decode_png(data, source="png_base64", max_pixels=limits.MAX_MAP_CELLS)
    except MapError as exc:
        raise ApiError(422, loc, str(exc), "invalid_image") from None
    return nav2_occupancy(image, mode="trinary")[::-1]  # image top row = highest y


def resolve_map(registry: MapRegistry, parsed: Parsed) -> tuple[str, GridMap]:
    """(id, grid) of the request's map; an inline map (built already when ``parsed.encoded``)
    is kept in this process (``MapRegistry.intern``: the same content again is the same
    decoded map, tables included), not in the shared store."""
    request: MapRequest = parsed.body
    if parsed.encoded is not None or request.map is not None:
        return registry.intern(built_grid(parsed.encoded, request.map))
    return request.map_id, registry.get(request.map_id)


def built_grid(encoded: tuple[bytes, bytes] | None, spec: InlineMap | None) -> GridMap:
    """The map the parse process built (``encoded``), else the inline ``spec`` built here."""
    return decode_map(*encoded) if encoded is not None else grid_from_inline(spec)


def map_info(registry: MapRegistry, map_id: str, grid: GridMap | None = None, *,
             include_grid: bool = False) -> MapInfo:
    """A map's metadata (from the store's meta alone when ``grid`` is None)."""
    meta = map_meta(grid) if grid is not None else registry.meta(map_id)
    return MapInfo(id=map_id, bundled=registry.is_bundled(map_id), **meta,
                   occupancy=grid.occupancy.tolist() if include_grid and grid is not None
                   else None)


def _default_point(value: list[float] | None, default: Any, field: str) -> np.ndarray:
    if value is not None:
        return np.asarray(value, dtype=float)
    if default is None:
        raise ApiError(422, ["body", field], f"{field} is required: the map defines no {field}",
                       "missing")
    return np.asarray(default, dtype=float)


# -------------------------------------------------------------- planners
def build_planner(planner: str | PresetIn, overrides: dict[str, Any],
                  robot: str | None = None) -> Planner:
    """make_planner with each override checked alone first, so the error names its field.

    ``planner`` is a registered preset name or an inline preset; ``robot`` a registered
    robot profile name (never a file: the API reads no server paths). Planners are
    immutable and a pure function of (preset, robot, overrides), so built ones are
    memoised; the key carries each value's type, so ``True`` and ``1`` (equal in Python)
    are not confused.
    """
    if isinstance(planner, PresetIn):
        if planner.robot is not None and planner.robot not in ROBOTS:
            raise ApiError(422, ["body", "planner", "robot"], unknown_robot(planner.robot),
                           "unknown_robot")
        try:
            preset = Preset.from_dict(planner.model_dump(exclude_none=True), source="planner",
                                      robot_files=False)
        except ParameterError as exc:
            raise ApiError(422, ["body", "planner"], str(exc), "parameter_error") from None
        planner_key: Any = json.dumps(preset.to_dict(), sort_keys=True)  # hashable
    elif planner in MPPI_PRESETS:  # the MPPI family: its own settings and critics
        for field, value in overrides.items():
            try:  # names the field, as below
                make_planner(planner, **{field: value})
            except (ParameterError, ValueError) as exc:
                raise ApiError(422, ["body", "params", field], str(exc),
                               "parameter_error") from None
        key = tuple(sorted((k, type(v).__name__, v) for k, v in overrides.items()))
        return _cached_planner(planner, None, key)
    elif planner in PRESETS:
        planner_key = planner
        if robot is None and PRESETS[planner].robot not in (None, *ROBOTS):
            raise ApiError(422, ["body", "planner"], f"preset {planner!r} names the robot "
                           f"file {PRESETS[planner].robot!r}; send a registered robot",
                           "unknown_robot")
    else:
        raise ApiError(422, ["body", "planner"],
                       f"unknown planner {planner!r}; known: {', '.join(planner_names())}",
                       "unknown_planner")
    if robot is not None and robot not in ROBOTS:
        raise ApiError(422, ["body", "robot"], unknown_robot(robot), "unknown_robot")
    for field, value in overrides.items():
        try:
            PARAMETERS.validate(field, value)  # names the field; one message everywhere
        except ParameterError as exc:
            raise ApiError(422, ["body", "params", field], str(exc), "parameter_error") from None
    key = tuple(sorted((k, type(v).__name__, v) for k, v in overrides.items()))
    return _cached_planner(planner_key, robot, key)


def unknown_robot(name: str) -> str:
    """The API's message for a robot that is not a registered profile name."""
    return f"unknown robot {name!r}; known: {', '.join(ROBOTS)}"


@functools.lru_cache(maxsize=256)
def _cached_planner(preset: str, robot: str | None,
                    key: tuple[tuple[str, str, Any], ...]) -> Planner:
    """``preset``: a registered name, or an inline preset's JSON."""
    source = json.loads(preset) if preset.startswith("{") else preset
    try:
        planner = make_planner(source, robot=robot, **{k: v for k, _, v in key})
    except ParameterError as exc:
        raise ApiError(422, ["body", "params"], str(exc), "parameter_error") from None
    check_work(planner.params)
    return planner


def check_work(params: Params, *, dumped: bool = False, sim_steps: int = 0,
               mppi: Any = None) -> None:
    """The API's per-request work limits on K, N, K*(N+1) (and episode length).

    ``mppi``: an MPPI planner's settings; K is then its batch_size, N its time_steps, and
    the rollout points count every iteration of a cycle (a soft reset after every sample
    collided, at most ``retry_attempt_limit`` times, repeats them: Nav2's bringup 1).
    """
    if mppi is None:
        k, n, iterations = params.candidates, params.steps, 1
        k_field, n_field, hint = "v_samples", "horizon", "v_samples, yaw_rate_samples or horizon"
        k_says = f"v_samples * yaw_rate_samples = {k} candidates"
        n_says = f"horizon / dt = {n} rollout steps"
        points_says = "K * (N + 1)"
    else:
        k, n, iterations = mppi.batch_size, mppi.time_steps, mppi.iteration_count
        k_field, n_field, hint = "batch_size", "time_steps", "batch_size (params)"
        k_says, n_says = f"batch_size = {k} samples", f"time_steps = {n}"
        points_says = "batch_size * (time_steps + 1) * iteration_count"  # Nav2's 2000 x 57 x 1
    loc = ["body", "params"]
    if k > limits.MAX_CANDIDATES:
        raise ApiError(422, [*loc, k_field], f"{k_says} exceeds the API limit of "
                                             f"{limits.MAX_CANDIDATES}", "limit_exceeded")
    if n > limits.MAX_ROLLOUT_STEPS:
        raise ApiError(422, [*loc, n_field], f"{n_says} exceeds the API limit of "
                                             f"{limits.MAX_ROLLOUT_STEPS}", "limit_exceeded")
    points = k * (n + 1) * iterations
    if points > limits.MAX_ROLLOUT_POINTS:
        raise ApiError(422, loc, f"{points_says} = {points} rollout points exceeds the API "
                                 f"limit of {limits.MAX_ROLLOUT_POINTS}", "limit_exceeded")
    if dumped and k * (n + 1) > limits.MAX_DUMPED_POINTS:
        raise ApiError(422, ["body", "include_rollouts"],
                       f"include_rollouts with {k * (n + 1)} rollout points (K * (N + 1)) "
                       f"exceeds the limit of {limits.MAX_DUMPED_POINTS}; lower {hint}, or "
                       "leave include_rollouts false", "limit_exceeded")
    if sim_steps and points * sim_steps > limits.MAX_SIM_WORK:
        raise ApiError(422, ["body", "max_steps"],
                       f"max_steps * rollout points = {sim_steps} * {points} exceeds the limit "
                       f"of {limits.MAX_SIM_WORK}; lower max_steps or {hint}", "limit_exceeded")


def _is_mppi(planner: Any) -> bool:
    return getattr(planner, "family", "dwa") == "mppi"


def checked_warm_start(planner: Any, request: Any) -> np.ndarray | None:
    """The request's ``warm_start`` checked against an MPPI planner's time_steps (422
    naming the field and the shape), None when absent."""
    warm = getattr(request, "warm_start", None)
    if warm is None:
        return None
    if not _is_mppi(planner):
        raise ApiError(422, ["body", "warm_start"], f"warm_start applies to MPPI presets "
                       f"({', '.join(MPPI_PRESETS)}); {planner.name} is a DWA planner",
                       "parameter_error")
    try:
        return as_sequence(warm, planner.settings.time_steps)
    except ValueError as exc:
        raise ApiError(422, ["body", "warm_start"], str(exc), "parameter_error") from None


# -------------------------------------------------------------- planning
def global_path(grid: GridMap, start: np.ndarray, goal: np.ndarray, *, clearance: float,
                preferred_clearance: float | None, smooth: bool = True,
                field: str = "start") -> GlobalPath:
    """plan_path within the API's smoothing budget, its vertex count within the path limit.

    ``field`` names the request field the path starts at (``start`` or ``state``).
    """
    try:
        result = plan_path(grid, start, goal, clearance=clearance, smooth=smooth,
                           preferred_clearance=preferred_clearance,
                           max_samples=limits.MAX_SMOOTHING_SAMPLES)
    except PlanningBudgetError as exc:
        raise ApiError(422, ["body", "map"], f"{exc} (max_smoothing_samples); send a path",
                       "limit_exceeded") from None
    except NoPathError as exc:
        message = str(exc)
        if field == "state":  # the path starts at the state: name that field
            where = "goal" if message.startswith("goal") else "state"
            message = "no path planned from the state: " + message
        else:
            where = next((name for name in ("start", "goal") if message.startswith(name)), None)
        raise ApiError(422, ["body", where] if where else ["body"], message, "no_path") from None
    vertices = result.vertices
    if len(vertices) > limits.MAX_PATH_POINTS:
        loc = ["body", "smooth"] if not smooth else ["body", "map"]
        raise ApiError(422, loc, f"the path has {len(vertices)} points, more than the limit of "
                                 f"{limits.MAX_PATH_POINTS} (max_path_points) that /step and "
                                 "/simulate accept" + (" (send smooth=true)" if not smooth else ""),
                       "limit_exceeded")
    return result


def followed_path(grid: GridMap, path: list | None, clearance: float) -> np.ndarray | None:
    """A posted path as the planner follows it: resampled every ``max(resolution, 0.05)``
    metres when it is a sparse polyline (a segment longer than 1.5 spacings, such as the
    ``path`` of ``POST /plan``), unchanged when it is already dense."""
    if path is None:
        return None
    points = np.asarray(path, dtype=float)
    spacing = max(grid.resolution, MIN_SPACING)
    lengths = np.hypot(*np.diff(points, axis=0).T)
    if lengths.size == 0 or lengths.max() <= 1.5 * spacing:
        return points
    count = int(np.ceil(lengths.sum() / spacing)) + 1
    if count > limits.MAX_FOLLOWED_POINTS:
        raise ApiError(422, ["body", "path"], f"the path is {lengths.sum():g} m long: "
                                              f"{count} points at {spacing:g} m, more than "
                                              f"the limit of {limits.MAX_FOLLOWED_POINTS}",
                       "limit_exceeded")
    return resample_path(grid, points, clearance=clearance, spacing=spacing)


def run_plan(registry: MapRegistry, parsed: Parsed, *, paths: Any = None) -> dict[str, Any]:
    request: PlanRequest = parsed.body
    map_id, grid = resolve_map(registry, parsed)
    start = _default_point(request.start, grid.start, "start")[:2]
    goal = _default_point(request.goal, grid.goal, "goal")[:2]
    check_position(grid, start, "start", 0.0)
    check_position(grid, goal, "goal", 0.0)
    clearance = request.robot_radius + request.safety_margin
    result = plan_global(paths, map_id, grid, start, goal, clearance=clearance,
                         smooth=request.smooth, preferred_clearance=request.path_clearance)
    return {"map_id": map_id, "start": start.tolist(), "goal": goal.tolist(),
            "clearance": clearance, "path": result.vertices.tolist(),
            "length": result.length_m, "grid_cost": result.cost_m,
            "point_count": len(result.vertices), "followed_point_count": len(result.points),
            "spacing": max(grid.resolution, MIN_SPACING)}


def run_step(registry: MapRegistry, parsed: Parsed, *, paths: Any = None,
             default_robot: str | None = None) -> dict[str, Any]:
    """One Planner.step; returns Decision.to_dict plus map_id, fallback, planned_path."""
    return step_cycle(prepare_step(registry, parsed, paths=paths, default_robot=default_robot))


def prepare_step(registry: MapRegistry, parsed: Parsed, *, paths: Any = None,
                 default_robot: str | None = None) -> dict[str, Any]:
    """Everything of a ``/step`` but the cycle: planner, map, checks, path (planned in the
    path process ``paths`` when given), as the arguments of :func:`step_cycle`."""
    request: StepRequest = parsed.body
    planner = build_planner(request.planner, request.params, request.robot or default_robot)
    check_work(planner.params, dumped=request.include_candidates and request.include_rollouts,
               mppi=getattr(planner, "settings", None))
    warm_start = checked_warm_start(planner, request)
    map_id, grid = resolve_map(registry, parsed)
    state = np.asarray(request.state, dtype=float)
    goal = _default_point(request.goal, grid.goal, "goal")
    _check_state(grid, state, planner)
    check_position(grid, goal, "goal", 0.0)
    obstacles = np.asarray(request.obstacles, dtype=float).reshape(-1, 5)
    planned = None
    if request.path is None:
        planned = planner_path(planner, grid, state[:2], goal, paths=paths, map_id=map_id)
        path = planned.points
    else:
        path = followed_path(grid, request.path, _inflation(planner.params))
    history = np.asarray(request.history, dtype=float).reshape(-1, 2) if request.history else None
    return {"request": request, "planner": planner, "map_id": map_id, "grid": grid,
            "state": state, "goal": goal, "path": path, "obstacles": obstacles,
            "history": history, "planned": planned, "warm_start": warm_start}


def step_cycle(prepared: dict[str, Any]) -> dict[str, Any]:
    """The planning cycle of a prepared ``/step`` (:func:`prepare_step`) and its answer."""
    request, planner, planned = prepared["request"], prepared["planner"], prepared["planned"]
    warm = {} if prepared.get("warm_start") is None else {"warm_start": prepared["warm_start"]}
    decision = planner.step(prepared["state"], prepared["grid"], prepared["path"],
                            prepared["goal"], obstacles=prepared["obstacles"],
                            history=prepared["history"], **warm)
    out = decision.to_dict(include_candidates=request.include_candidates,
                           include_rollouts=request.include_rollouts)
    out.update(map_id=prepared["map_id"], fallback=decision.status != "ok",
               planned_path=planned.vertices.tolist() if planned is not None else None)
    if request.include_sensitivity:
        out["sensitivity"] = weight_sensitivity(decision)
    return out


def _inflation(params: Params) -> float:
    return params.robot_radius + params.safety_margin


def planner_path(planner: Planner, grid: GridMap, start: np.ndarray, goal: np.ndarray, *,
                 field: str = "state", paths: Any = None, map_id: str = "") -> GlobalPath:
    """``planner.plan_path``'s path (same clearance and preferred clearance) with its
    vertices; in the path process ``paths`` (:class:`~app.api.budget.PathPool`, the map
    known there as ``map_id``) when given."""
    return plan_global(paths, map_id, grid, start, goal, clearance=_inflation(planner.params),
                       preferred_clearance=planner.params.path_clearance, field=field)


def plan_global(paths: Any, map_id: str, grid: GridMap, start: np.ndarray, goal: np.ndarray,
                **options: Any) -> GlobalPath:
    """:func:`global_path` here (``paths`` None) or in the path process."""
    if paths is None:
        return global_path(grid, start, goal, **options)
    from .paths import remote_path

    return remote_path(paths, map_id, grid, np.asarray(start, dtype=float),
                       np.asarray(goal, dtype=float), **options)


# -------------------------------------------------------------- sessions
def create_session(registry: MapRegistry, sessions: SessionStore, parsed: Parsed, *,
                   client: str = "", paths: Any = None,
                   default_robot: str | None = None,
                   scenarios: Any = None) -> dict[str, Any]:
    request: SessionCreate = parsed.body
    if request.scenario_code is not None:
        request = _with_coded_scenario(request, scenarios)
        parsed = dataclasses.replace(parsed, body=request)
    planner = build_planner(request.planner, request.params, request.robot or default_robot)
    check_work(planner.params, mppi=getattr(planner, "settings", None))
    map_id, grid = resolve_map(registry, parsed)
    start = _default_point(request.start, grid.start, "start")[:2]
    goal = _default_point(request.goal, grid.goal, "goal")[:2]
    check_position(grid, start, "start", planner.params.robot_radius)
    check_position(grid, goal, "goal", 0.0)
    planned = planner_path(planner, grid, start, goal, field="start", paths=paths,
                           map_id=map_id)
    corridor = request.corridor or max(1.0, 2.0 * _inflation(planner.params))
    config = get_navigator(request.navigator,
                           planner=request.planner if isinstance(request.planner, str) else None)
    if sessions.shared and not config.is_none:
        raise ApiError(422, ["body", "navigator"], f"navigator {config.name!r}: a session with a "
                       "navigator keeps its recovery state in one process, and this API shares "
                       "sessions between workers; run `mcdwa api --store memory` (one worker) "
                       "for navigator sessions, or navigator 'none'", "navigator_unshared")
    navigator = None if config.is_none else Navigator(config, planned.points,
                                                      goal_tolerance=GOAL_TOLERANCE)
    if sessions.shared and parsed.body.map_id is None:  # other workers read it from the store
        registry.add(grid, evictable=True)
    spec = request.planner if isinstance(request.planner, str) else request.planner.model_dump()
    session = sessions.add(client=client, planner_spec=spec, params=dict(request.params),
                           robot=request.robot or default_robot,
                           map_id=map_id, grid=grid, planner=planner, goal=goal,
                           vertices=planned.vertices, path=planned.points, corridor=corridor,
                           last_position=start, navigator=navigator)
    return session.info()


def _with_coded_scenario(request: SessionCreate, scenarios: Any) -> SessionCreate:
    """The body with the scenario of its ``scenario_code`` (``scenarios``: the playground's
    code -> scenario lookup, None when this API runs without one)."""
    loc = ["body", "scenario_code"]
    if scenarios is None:
        raise ApiError(422, loc, "scenario codes live in the playground of `mcdwa serve`; this "
                       "API runs without one (give the scenario file's JSON as `scenario`)",
                       "no_playground")
    try:
        scenario = scenarios(request.scenario_code)
    except ValueError as error:  # ScenarioError: no such code
        raise ApiError(404, loc, str(error), "not_found") from None
    given = request.model_dump(exclude_unset=True, exclude={"scenario_code"})
    try:
        return SessionCreate.model_validate({**given, "scenario": scenario})
    except ValidationError as error:
        raise ApiError(422, loc, f"the scenario of code {request.scenario_code}: "
                       f"{error.errors()[0]['msg']}", "invalid_scenario") from None


REPLAN = object()  # session_step's answer when the state has left the corridor


def session_step(sessions: SessionStore, session_id: str, request: SessionStepRequest, *,
                 bounded: Callable[..., Any] | None = None,
                 planned: GlobalPath | None = None, replan_later: bool = False) -> Any:
    """One cycle of a session; re-plans first when the state is off the corridor.

    With ``replan_later`` an off-corridor state changes nothing and returns :data:`REPLAN`:
    the caller plans the path (:func:`session_replan`, outside the thread that runs cycles)
    and calls again with it as ``planned``. Otherwise ``bounded(fn, *args)`` runs the
    re-plan (the one unbounded part: a path search on the map) within a time limit; the
    cycle itself is bounded by :func:`check_work`'s limits.
    """
    return session_cycle(sessions, sessions.get(session_id), request, bounded=bounded,
                         planned=planned, replan_later=replan_later)


def session_cycle(sessions: SessionStore, session: Session, request: SessionStepRequest, *,
                  bounded: Callable[..., Any] | None = None, planned: GlobalPath | None = None,
                  replan_later: bool = False, commit: bool = True) -> Any:
    """:func:`session_step` on a session already read (``sessions.get``); ``commit=False``
    leaves ``sessions.commit(session, path_changed=out["replanned"])`` to the caller (a
    shared store's write, outside the thread that runs cycles)."""
    params = session.planner.params
    check_work(params, dumped=request.include_candidates and request.include_rollouts,
               mppi=getattr(session.planner, "settings", None))
    checked_warm_start(session.planner, request)
    state = np.asarray(request.state, dtype=float)
    with session.lock:
        _check_state(session.grid, state, session.planner)
        replanned = planned is not None or session.off_corridor(state)
        if replanned and planned is None:
            if replan_later:
                return REPLAN
            planned = (bounded or _call)(planner_path, session.planner, session.grid,
                                         state[:2], session.goal)
        if replanned:
            session.vertices, session.path = planned.vertices, planned.points
            session.replans += 1
            if session.navigator is not None:
                session.navigator.path = session.path
        obstacles = session.track_obstacles(
            None if request.obstacles is None
            else np.asarray(request.obstacles, dtype=float).reshape(-1, 5))
        history = np.asarray(session.history, dtype=float).reshape(-1, 2)
        began = time.perf_counter()
        navigator = session.navigator
        if navigator is None:
            decision = session.controller.plan(state, session.grid, session.path, session.goal,
                                               obstacles=obstacles, history=history)
        else:  # re-planning and recoveries around the controller (mcdwa.nav)
            decision = navigator.plan(session.controller, state, session.grid, session.goal,
                                      obstacles=obstacles, history=history,
                                      time=session.steps * params.dt)
            if navigator.path is not session.path:  # the navigator re-planned
                session.path = session.vertices = navigator.path
                replanned = True
        session.controller.debrief(decision)
        session.step_seconds += time.perf_counter() - began
        session.history.append([float(decision.command[0]), float(decision.command[1])])
        if session.last_position is not None:
            session.distance += float(np.hypot(*(state[:2] - session.last_position)))
        session.last_position = state[:2]
        session.steps += 1
        session.fallbacks += decision.status != "ok"
        out = decision.to_dict(include_candidates=request.include_candidates,
                               include_rollouts=request.include_rollouts)
        if navigator is not None:
            out.update(recovery=None if navigator.active is None else navigator.active.kind,
                       navigation=navigator.status())
        out.update(map_id=session.map_id, fallback=decision.status != "ok", replanned=replanned,
                   planned_path=session.vertices.tolist() if replanned else None)
        if request.include_sensitivity:
            out["sensitivity"] = weight_sensitivity(decision)
        if commit:
            sessions.commit(session, path_changed=replanned)
    return out


def session_replan(sessions: SessionStore, session_id: str, request: SessionStepRequest, *,
                   paths: Any = None) -> GlobalPath:
    """The path from the step's state to the session's goal (in the path process ``paths``
    when given), for :func:`session_step`'s ``planned``."""
    return session_path(sessions.get(session_id), request, paths=paths)


def session_path(session: Session, request: SessionStepRequest, *,
                 paths: Any = None) -> GlobalPath:
    """:func:`session_replan` for a session already read."""
    state = np.asarray(request.state, dtype=float)
    return planner_path(session.planner, session.grid, state[:2], session.goal, paths=paths,
                        map_id=session.map_id)


def _call(fn: Callable[..., Any], *args: Any) -> Any:
    return fn(*args)


def session_goal(sessions: SessionStore, session_id: str, request: SessionGoal, *,
                 paths: Any = None) -> dict[str, Any]:
    """A new goal: the path is re-planned from the last reported position."""
    session = sessions.get(session_id)
    goal = np.asarray(request.goal, dtype=float)
    with session.lock:
        check_position(session.grid, goal, "goal", 0.0)
        planned = planner_path(session.planner, session.grid, session.last_position, goal,
                               paths=paths, map_id=session.map_id)
        session.goal, session.vertices, session.path = goal, planned.vertices, planned.points
        session.replans += 1
        session.controller.reset()  # a new plan resets the terms' memory, as DWB's setPlan
        sessions.commit(session, path_changed=True)
        return session.info()


def run_simulate(registry: MapRegistry, parsed: Parsed, *,
                 default_robot: str | None = None) -> dict[str, Any]:
    request: SimulateRequest = parsed.body
    planner = build_planner(request.planner, request.params, request.robot or default_robot)
    check_work(planner.params, sim_steps=request.max_steps,
               mppi=getattr(planner, "settings", None))
    map_id, grid = resolve_map(registry, parsed)
    path = followed_path(grid, request.path, _inflation(planner.params))
    simulation = Simulation(grid, request.start, request.goal, planner,  # StartGoalError: 422
                            max_steps=request.max_steps, seed=request.seed, path=path,
                            obstacles=None if request.moving_obstacles else ())
    while not simulation.done:
        simulation.step()
    out = simulation.episode().to_dict(include_trajectory=request.include_trajectory)
    out["metrics"] = {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                      for k, v in out["metrics"].items()}
    out["map_id"] = map_id
    return out


def _check_state(grid, state: np.ndarray, planner) -> None:
    """A state's position check: the disc of the robot's radius, or a polygon robot's
    footprint at the state's yaw (:func:`mcdwa.checks.check_pose`)."""
    footprint = planner.footprint
    if footprint.is_disc or len(state) < 3:
        check_position(grid, state[:2], "state", planner.params.robot_radius)
    else:
        check_pose(grid, state, "state", footprint)


# -------------------------------------------------------------- export (issue 21)
def export_planner(name: str, robot: str | None) -> Any:
    """The registered preset ``name`` (a DWA-family or an MPPI preset) on ``robot``, for
    an export; 404 for an unknown name, 422 for an unknown robot. An MPPI preset on a
    robot is built as ``make_planner(name, robot=robot)`` builds it (the profile replaces
    the preset's robot keys: limits, accelerations, footprint)."""
    from mcdwa.mppi.planner import MPPI_PRESETS, make_mppi_planner

    if name not in PRESETS and name not in MPPI_PRESETS:
        known = ", ".join([*PRESETS, *MPPI_PRESETS])
        raise ApiError(404, ["path", "name"], f"unknown planner {name!r}; known: {known}",
                       "not_found")
    if robot is not None and robot not in ROBOTS:
        raise ApiError(422, ["query", "robot"], unknown_robot(robot), "unknown_robot")
    if name in MPPI_PRESETS:
        try:
            return make_mppi_planner(name, robot=robot)
        except ParameterError as exc:
            raise ApiError(422, ["query", "robot"], str(exc), "parameter_error") from None
    if robot is None and PRESETS[name].robot not in (None, *ROBOTS):
        raise ApiError(422, ["path", "name"], f"preset {name!r} names the robot file "
                       f"{PRESETS[name].robot!r}; send a registered robot", "unknown_robot")
    return make_planner(name, robot=robot)


def posted_planner(request: Any) -> Any:
    """The planner of a posted export request (an inline DWA or MPPI preset); 422 naming
    the field otherwise."""
    from mcdwa.mppi.planner import MPPIPreset, make_mppi_planner

    spec = request.planner.model_dump(exclude_none=True)
    if spec.get("family") == "mppi":
        robot = request.robot
        if robot is not None and robot not in ROBOTS:
            raise ApiError(422, ["body", "robot"], unknown_robot(robot), "unknown_robot")
        named = spec.get("robot")
        if robot is None and named is not None and named not in ROBOTS:
            raise ApiError(422, ["body", "planner", "robot"], unknown_robot(named),
                           "unknown_robot")  # a file path is not read on the server
        try:
            return make_mppi_planner(MPPIPreset.from_dict(spec, source="planner"), robot=robot)
        except ParameterError as exc:
            raise ApiError(422, ["body", "planner"], str(exc), "parameter_error") from None
    return build_planner(request.planner, {}, request.robot)


def export_yaml(planner: Any, *, fmt: str, distro: str, controller: str,
                loc: list[str]) -> str:
    """:func:`mcdwa.bridge.export_text`; 422 naming why when it cannot be exported."""
    from mcdwa import bridge

    try:
        return bridge.export_text(planner, fmt=fmt, distro=distro, controller=controller)
    except bridge.BridgeError as exc:
        raise ApiError(422, loc, str(exc), "not_exportable") from None
