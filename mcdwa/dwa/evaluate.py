"""One planning cycle's evaluation: context, normalisation, weighting, the Decision.

Nothing short-circuits: every candidate gets every term, every constraint's
margin is kept, and a rejected candidate records the first constraint (in
:data:`mcdwa.dwa.constraints.CONSTRAINTS` order) with a negative margin.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np

from mcdwa import backend
from mcdwa.dwa.params import Params
from mcdwa.dwa.window import Window, cumulative_sum, step_lengths
from mcdwa.geometry import path_length, simplify_polyline
from mcdwa.maps.grid import GridMap
from mcdwa.world import Footprint, World


def as_obstacle_array(obstacles: Any) -> np.ndarray:
    """Moving obstacles as ndarray of shape (J, 5): [x, y, vx, vy, radius] (m, m/s, m)."""
    if obstacles is None:
        return np.zeros((0, 5))
    array = np.asarray(obstacles, dtype=float)
    if array.size == 0:
        return np.zeros((0, 5))
    if array.ndim != 2 or array.shape[1] != 5:
        raise ValueError(f"obstacles must have shape (J, 5) [x, y, vx, vy, radius], "
                         f"got {array.shape}")
    if not np.isfinite(array).all() or (array[:, 4] <= 0).any():
        raise ValueError("obstacles must be finite with radius > 0")
    return array


def edge_clearance(rollouts: np.ndarray, grid: GridMap, obstacles: np.ndarray,
                   params: Params, *, footprint: Footprint | None = None) -> np.ndarray:
    """Robot-edge distance to the nearest static cell or moving obstacle, (K, N+1), m.

    Moving obstacles are taken where they are now (snapshot), or, with
    ``predict_obstacles``, where a constant-velocity prediction puts them at
    the same time step as the rollout point (:meth:`mcdwa.world.World.clearance`).
    A polygon ``footprint`` gives its margin at each rollout pose instead
    (:meth:`mcdwa.world.World.footprint_clearance`: >= 0 exactly where the polygon is
    free); None or a disc: the disc of ``params.robot_radius``.
    """
    times = np.arange(rollouts.shape[1]) * params.dt if params.predict_obstacles else None
    if footprint is not None and not footprint.is_disc:
        return World(grid, obstacles).footprint_clearance(rollouts[:, :, :3], footprint,
                                                          times=times)
    distance = World(grid, obstacles).clearance(rollouts[:, :, :2], times=times)
    distance -= params.robot_radius
    return distance


def first_period_clearance(rollouts: np.ndarray, grid: GridMap, obstacles: np.ndarray,
                           params: Params, *, footprint: Footprint | None = None) -> np.ndarray:
    """A lower bound of the robot-edge clearance along the whole first period, (K,), m.

    The simulator executes the first period as the straight segment from rollout point 0
    to point 1 (:meth:`mcdwa.world.World.segment_bound` bounds the clearance along it,
    moving obstacles included, whatever the planner predicts of them). A polygon
    ``footprint``: its smallest margin at the poses the simulator checks
    (:meth:`mcdwa.world.World.first_period_margin`).
    """
    if footprint is not None and not footprint.is_disc:
        return World(grid, obstacles).first_period_margin(rollouts[0, 0, :3],
                                                          rollouts[:, 1, :3], footprint,
                                                          params.dt)
    bound = World(grid, obstacles).segment_bound(rollouts[0, 0, :2], rollouts[:, 1, :2],
                                                 params.dt)
    bound -= params.robot_radius
    return bound


def local_path_segment(path: np.ndarray | None, position: np.ndarray,
                       params: Params) -> tuple[np.ndarray, int]:
    """P_local (Eq. 9-10): M points from the path point nearest the robot.

    Returns
    -------
    local_path : ndarray of shape (M', 2), M' <= M (empty without a path)
    nearest_index : int, i* (-1 without a path)
    """
    if path is None or len(path) == 0:
        return np.zeros((0, 2)), -1
    nearest = backend.get().nearest_point(np.asarray(path, dtype=float), float(position[0]),
                                          float(position[1]))
    return path[nearest:nearest + params.path_points], nearest


TANGENT_POINTS = 6  # path points (0.5 m at 0.1 m spacing) that define the tangent at i*


GOAL_SOURCES = ("final", "path_lookahead", "path_progress")
PATH_HEADINGS = ("global_final", "local", "tangent")


def path_heading(path: np.ndarray | None, local_path: np.ndarray,
                 mode: str = "global_final") -> float | None:
    """θ_final (Eq. 5), rad: direction of the last segment of the global path
    (``mode="global_final"``, literal), of P_local (``"local"``), or the
    path's own direction where the robot is, over its first ``TANGENT_POINTS``
    points from i* (``"tangent"``)."""
    source = path
    if mode == "local" and len(local_path) >= 2:
        source = local_path
    elif mode == "tangent" and len(local_path) >= 2:
        ahead = local_path[:TANGENT_POINTS]
        delta = ahead[-1] - ahead[0]
        if np.hypot(*delta) > 1e-9:
            return float(np.arctan2(delta[1], delta[0]))
    if source is None or len(source) < 2:
        return None
    steps = np.diff(source, axis=0)
    moving = np.flatnonzero(np.hypot(steps[:, 0], steps[:, 1]) > 1e-9)
    if len(moving) == 0:
        return None
    delta = steps[moving[-1]]  # the last segment of non-zero length
    return float(np.arctan2(delta[1], delta[0]))


class PathMemo:
    """Path-derived values carried from cycle to cycle while they cannot change.

    P_local's polyline, the remaining path length and the θ_final readings depend only on
    the path, i* and M (``params.path_points``). A memo keeps the last such key (the path
    compared byte for byte) and the values computed under it; a cycle under another key
    starts an empty one. The same inputs give the same bits, so a carried value is the
    value the cycle would compute. One memo per :class:`mcdwa.dwa.planners.Planner`.
    """

    __slots__ = ("_entry",)

    def __init__(self) -> None:
        self._entry: tuple[Any, dict[str, Any]] = (None, {})

    def values_for(self, path: np.ndarray, nearest_index: int, path_points: int
                   ) -> dict[str, Any]:
        """The values kept under this key (a new, empty dict when the key changed)."""
        key = (path.dtype.str, path.shape, path.tobytes(), nearest_index, path_points)
        entry = self._entry  # read once: another thread may replace it meanwhile
        if entry[0] != key:
            entry = (key, {})
            self._entry = entry
        return entry[1]


class cached_property:  # noqa: N801 (functools' name, its behaviour)
    """``functools.cached_property`` without Python 3.11's lock: 3.11 holds one lock per
    attribute across every instance, so the cycles of concurrent planners (a classroom's
    sandboxes, the API's threads) wait on each other's shared values (3.12 dropped it).
    The value is kept in the instance's ``__dict__``, which then shadows this descriptor;
    a Cycle belongs to one thread, so nothing is computed twice."""

    def __init__(self, compute: Callable[[Any], Any]) -> None:
        self.compute, self.__doc__ = compute, compute.__doc__

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name

    def __get__(self, instance: Any, owner: type | None = None) -> Any:
        if instance is None:
            return self
        value = instance.__dict__[self.name] = self.compute(instance)
        return value


class Cycle:
    """One planning cycle's inputs and the values terms and constraints share.

    Built once per cycle (:meth:`mcdwa.dwa.planners.Controller.plan`). Each shared value
    is computed the first time something reads it and then kept (:class:`cached_property`),
    so a term or constraint that needs the edge clearance, the local path or the path
    projection pays for it once per cycle and only if some term asks. Terms may share
    their own prepared work through :meth:`shared`. Nothing here changes during the cycle.

    Parameters
    ----------
    state : ndarray of shape (5,)
        [x, y, yaw, v, yaw_rate] (m, m, rad, m/s, rad/s).
    goal : ndarray of shape (2,)
        The final goal; :attr:`goal` is what the heading and goal terms aim at.
    params : Params
    rollouts : ndarray of shape (K, N+1, 5), optional
    controls : ndarray of shape (K, 2), optional
        The sampled [v, yaw_rate] targets (default: each rollout's first-period velocity).
    grid : GridMap, optional
    path : ndarray of shape (M, 2), optional
        The global path.
    obstacles : ndarray of shape (J, 5), optional
        Moving obstacles [x, y, vx, vy, radius].
    velocity_history : ndarray of shape (H, 2), optional
        The robot's previous [v, yaw_rate], oldest first.
    footprint : Footprint, optional
        The robot's body (None: the disc of ``params.robot_radius``).
    **given
        Values of the shared attributes below, taken as they are instead of computed
        (for tests and hand-built cycles).

    Attributes (computed when first read)
    -------------------------------------
    edge_clearance : ndarray of shape (K, N+1)
        Robot-edge distance to the nearest static or moving obstacle, m.
    first_period_clearance : ndarray of shape (K,)
        A lower bound of the robot-edge clearance along the whole first period, m.
    step_lengths, arc_lengths : ndarray of shape (K, N)
        Distance driven in each period, and to points 1..N, m.
    local_path : ndarray of shape (M', 2)
        P_local (Eq. 10); empty without a path. ``nearest_index``: i* (-1 without).
    local_polyline : ndarray of shape (S+1, 2)
        P_local with collinear interior points dropped (same polyline, fewer vertices).
    path_heading : float or None
        θ_final (Eq. 5) read from the last segment of the global path, rad; None without
        a path (:meth:`path_heading_for` gives the other readings).
    path_remaining : float or None
        Path length from P_local's first point to the goal, m; None without a path.
    goal : ndarray of shape (2,)
        The final goal (:meth:`goal_for` gives the carrot on the path).
    options : mapping
        Empty here; a function term sees its own options through :meth:`for_term`, and
        there ``goal``, ``path_heading`` and ``path_remaining`` follow its options
        ``goal_source`` and ``path_heading``.
    """

    _SHARED = ("edge_clearance", "first_period_clearance", "step_lengths", "arc_lengths",
               "local_path", "nearest_index", "local_polyline", "path_heading",
               "path_remaining", "options")

    def __init__(self, *, state: np.ndarray, goal: np.ndarray, params: Params,
                 rollouts: np.ndarray | None = None, controls: np.ndarray | None = None,
                 grid: GridMap | None = None, path: np.ndarray | None = None,
                 obstacles: np.ndarray | None = None,
                 velocity_history: np.ndarray | None = None,
                 footprint: Footprint | None = None, memo: PathMemo | None = None,
                 **given: Any) -> None:
        unknown = set(given) - set(self._SHARED)
        if unknown:
            raise TypeError(f"Cycle got unknown values {sorted(unknown)}; "
                            f"known: {', '.join(self._SHARED)}")
        self.state, self.goal, self.params = state, np.asarray(goal, float), params
        self.rollouts, self.grid, self.path = rollouts, grid, path
        if controls is None and rollouts is not None:
            controls = rollouts[:, 1, 3:5]
        self.controls = controls
        self.footprint = (Footprint.disc(params.robot_radius) if footprint is None
                          else footprint)
        self.obstacles = np.zeros((0, 5)) if obstacles is None else obstacles
        self.velocity_history = (np.zeros((0, 2)) if velocity_history is None
                                 else velocity_history)
        self._shared: dict[str, Any] = {}
        self._memo, self._carried = memo, None
        self.__dict__.update({"options": MappingProxyType({}), **given})

    # ------------------------------------------------------------ shared values
    @cached_property
    def edge_clearance(self) -> np.ndarray:
        return edge_clearance(self.rollouts, self.grid, self.obstacles, self.params,
                              footprint=self.footprint)

    @cached_property
    def first_period_clearance(self) -> np.ndarray:
        return first_period_clearance(self.rollouts, self.grid, self.obstacles, self.params,
                                      footprint=self.footprint)

    @cached_property
    def step_lengths(self) -> np.ndarray:
        return step_lengths(self.rollouts, self.params.dt)

    @cached_property
    def arc_lengths(self) -> np.ndarray:
        return cumulative_sum(self.step_lengths)

    @cached_property
    def _local_path_and_index(self) -> tuple[np.ndarray, int]:
        return local_path_segment(self.path, self.state, self.params)

    @cached_property
    def nearest_index(self) -> int:
        return self._local_path_and_index[1]

    @cached_property
    def local_path(self) -> np.ndarray:
        return self._local_path_and_index[0]

    @cached_property
    def local_polyline(self) -> np.ndarray:
        return self._carry("local_polyline", lambda: simplify_polyline(self.local_path))

    @cached_property
    def path_heading(self) -> float | None:
        return self._carry("path_heading", lambda: path_heading(self.path, self.local_path))

    @cached_property
    def path_remaining(self) -> float | None:
        if self.path is None or not len(self.local_path):
            return None
        return self._carry("path_remaining",
                           lambda: path_length(self.path[self.nearest_index:]))

    def _carry(self, key: str, compute: Callable[[], Any]) -> Any:
        """A path-derived value, computed once: from the :class:`PathMemo` when it holds
        one for this path, i* and M, else ``compute()`` (kept there, an array read-only)."""
        carried = self._carried
        if carried is None:  # without a memo (or a path): kept for this cycle only
            carried = self._carried = (
                {} if self._memo is None or self.path is None else
                self._memo.values_for(self.path, self.nearest_index, self.params.path_points))
        if key not in carried:
            value = compute()
            if self._memo is not None and isinstance(value, np.ndarray) and value.base is None:
                value.setflags(write=False)  # shared by later cycles: no one may write it
            carried[key] = value
        return carried[key]

    def path_heading_for(self, mode: str) -> float | None:
        """θ_final read as ``mode`` (one of :data:`PATH_HEADINGS`), rad; None without a path."""
        if mode == "global_final":
            return self.path_heading
        return self._carry(f"path_heading:{mode}",
                           lambda: path_heading(self.path, self.local_path, mode))

    def goal_for(self, source: str) -> np.ndarray:
        """What a term aims at (one of :data:`GOAL_SOURCES`): the final goal, or the last
        point of P_local (``"path_lookahead"``, ``"path_progress"``) when there is a path."""
        if source != "final" and len(self.local_path):
            return self.local_path[-1]
        return self.goal

    def shared(self, key: str, compute: Callable[[], Any]) -> Any:
        """``compute()`` the first time ``key`` is asked for in this cycle, then the same
        value: work several terms need (a projection, a cost field) done once."""
        if key not in self._shared:
            self._shared[key] = compute()
        return self._shared[key]

    def for_term(self, options: Mapping[str, Any]) -> TermView:
        """This cycle as one term sees it: every value above, plus its own ``options``."""
        return TermView(self, options)


class TermView:
    """A :class:`Cycle` with one term's options (what a function term reads as ``ctx``);
    reads go to the cycle, so shared values are still computed once per cycle.

    ``goal``, ``path_heading`` and ``path_remaining`` follow the term's own options
    ``goal_source`` (default "final") and ``path_heading`` (default "global_final"):
    ``path_remaining`` is set only with ``goal_source="path_progress"``.
    """

    __slots__ = ("_cycle", "options")

    def __init__(self, cycle: Cycle, options: Mapping[str, Any]) -> None:
        self._cycle, self.options = cycle, options

    def __getattr__(self, name: str) -> Any:
        return getattr(self._cycle, name)

    @property
    def goal(self) -> np.ndarray:
        return self._cycle.goal_for(self.options.get("goal_source", "final"))

    @property
    def path_heading(self) -> float | None:
        return self._cycle.path_heading_for(self.options.get("path_heading", "global_final"))

    @property
    def path_remaining(self) -> float | None:
        if self.options.get("goal_source") != "path_progress":
            return None
        return self._cycle.path_remaining


#: The name terms and weight rules have used for the cycle since core v2.
CycleContext = Cycle


def build_context(state: np.ndarray, rollouts: np.ndarray, grid: GridMap,
                  path: np.ndarray | None, goal: np.ndarray, obstacles: np.ndarray,
                  history: np.ndarray, params: Params, *,
                  controls: np.ndarray | None = None,
                  footprint: Footprint | None = None) -> Cycle:
    """The :class:`Cycle` of these inputs (its shared values are computed when read)."""
    return Cycle(state=state, goal=goal, params=params, rollouts=rollouts, controls=controls,
                 grid=grid, path=path, obstacles=obstacles, velocity_history=history,
                 footprint=footprint)


def normalise(raw: np.ndarray, admissible: np.ndarray, method: str, *,
              span_floor: float = 0.0) -> np.ndarray:
    """Normalise one term across candidates, using the admissible ones as reference.

    - ``minmax``: 1 - (max - raw) / span with span = max(max - min, span_floor)
      on the admissible set: the best candidate gets 1, the worst 0 (or more,
      when the spread is below the term's floor); a term that is constant there
      normalises to 0 for everyone.
    - ``sum``: raw / Σ|raw| (classic DWA implementations); 0 if the sum is 0.
    - ``none``: raw as is (the paper's Eq. 17 literally).

    Parameters
    ----------
    raw : ndarray of shape (K,)
    admissible : ndarray of shape (K,), bool; all-False means "use every candidate".
    """
    if method == "none":
        return raw.copy()
    some = bool(admissible.any())
    if method == "sum":
        total = np.abs(raw[admissible] if some else raw).sum()
        return raw / total if total > 0 else np.zeros_like(raw)
    where = admissible if some else True
    low = raw.min(where=where, initial=np.inf)
    high = raw.max(where=where, initial=-np.inf)
    if not high - low > 1e-12 * max(1.0, abs(high)):
        return np.zeros_like(raw)
    return 1.0 - (high - raw) / max(high - low, span_floor)


def weigh(raw: Mapping[str, np.ndarray], admissible: np.ndarray, method: str,
          floors: Mapping[str, float], weights: Mapping[str, float]
          ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray], np.ndarray]:
    """Every term normalised (:func:`normalise`), weighted, and the total of one cycle.

    The same values as :func:`normalise` per term, ``weight * normalised`` and their sum in
    term order; ``minmax`` runs as one backend call over all terms (``minmax_weigh``).

    Parameters
    ----------
    raw : mapping of term key -> ndarray of shape (K,), finite
    admissible : ndarray of shape (K,), bool
    method : str, ``params.normalization``
    floors, weights : mapping of term key -> float, the span floor and weight of each term

    Returns
    -------
    normalised, weighted : dict of term key -> ndarray of shape (K,)
    total : ndarray of shape (K,)
    """
    keys = list(raw)
    if not keys:
        return {}, {}, np.zeros(len(admissible))
    if method == "minmax":
        reference = admissible if admissible.any() else np.ones(len(admissible), dtype=bool)
        stacked = np.empty((len(keys), len(admissible)))  # np.stack, without its checks
        for row, key in zip(stacked, keys, strict=True):
            row[...] = raw[key]
        normalised, weighted, total = backend.get().minmax_weigh(
            stacked, reference,
            np.array([floors[key] for key in keys], dtype=float),
            np.array([weights[key] for key in keys], dtype=float))
        return dict(zip(keys, normalised, strict=True)), \
            dict(zip(keys, weighted, strict=True)), total
    normalised = {key: normalise(raw[key], admissible, method, span_floor=floors[key])
                  for key in keys}
    weighted = {key: weights[key] * normalised[key] for key in keys}
    return normalised, weighted, np.sum(list(weighted.values()), axis=0)


@dataclass
class Decision:
    """Everything about one planning cycle, for every candidate.

    Attributes
    ----------
    controls : ndarray of shape (K, 2), [v, yaw_rate]
    rollouts : ndarray of shape (K, N+1, 5)
    raw, normalised, weighted : dict of term key -> ndarray of shape (K,)
    weights : dict of term key -> float (this cycle's weights, after any hook)
    total : ndarray of shape (K,), Σ weighted
    margins : dict of constraint key -> ndarray of shape (K,), float
        Each constraint's margin in its own unit (:mod:`mcdwa.dwa.constraints`), in
        attribution order; >= 0 where it is satisfied.
    constraints : dict of constraint key -> ndarray of shape (K,), bool, ``margins >= 0``
    admissible : ndarray of shape (K,), bool
    rejected_by : ndarray of shape (K,), str; the first constraint with a negative margin,
        "" when admissible
    best : int, index of the chosen candidate, -1 when none is admissible
    runner_up : int, second-best admissible index, -1 if none
    command : ndarray of shape (2,), the [v, yaw_rate] to execute
    status : "ok" or "no_admissible"; then ``command`` is the candidate with the smallest
        braking deficit among those breaking only V_safe, else maximum braking
        (:func:`mcdwa.dwa.constraints.fallback_command`)
    window : Window
    local_path : ndarray of shape (M, 2)
    path_heading : float or None
    state : ndarray of shape (5,) or None, the robot state the cycle planned from
    """

    planner: str
    controls: np.ndarray
    rollouts: np.ndarray
    raw: dict[str, np.ndarray]
    normalised: dict[str, np.ndarray]
    weighted: dict[str, np.ndarray]
    weights: dict[str, float]
    total: np.ndarray
    constraints: dict[str, np.ndarray]
    admissible: np.ndarray
    rejected_by: np.ndarray
    best: int
    runner_up: int
    command: np.ndarray
    status: str
    window: Window
    local_path: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    path_heading: float | None = None
    margins: dict[str, np.ndarray] = field(default_factory=dict)
    state: np.ndarray | None = None

    def __post_init__(self) -> None:
        if not self.margins:  # a hand-built decision: margins of ±1 from the masks
            self.margins = {key: np.where(mask, 1.0, -1.0)
                            for key, mask in self.constraints.items()}

    @property
    def term_keys(self) -> list[str]:
        return list(self.raw)

    def breakdown(self, index: int) -> dict[str, dict[str, float]]:
        """Per-term raw / normalised / weight / contribution of one candidate."""
        return {key: {"raw": float(self.raw[key][index]),
                      "normalised": float(self.normalised[key][index]),
                      "weight": float(self.weights[key]),
                      "weighted": float(self.weighted[key][index])} for key in self.raw}

    def to_dict(self, *, include_candidates: bool = False,
                include_rollouts: bool = True) -> dict[str, Any]:
        """Plain JSON-ready data (lists, floats, strings)."""
        out: dict[str, Any] = {
            "planner": self.planner,
            "status": self.status,
            "command": {"v": float(self.command[0]), "yaw_rate": float(self.command[1])},
            "best": self.best,
            "runner_up": self.runner_up,
            "candidate_count": int(len(self.controls)),
            "admissible_count": int(self.admissible.sum()),
            "rejected_counts": {name: int((self.rejected_by == name).sum())
                                for name in self.constraints},
            "weights": {k: float(v) for k, v in self.weights.items()},
            "window": self.window.to_dict(),
            "best_breakdown": self.breakdown(self.best) if self.best >= 0 else None,
            "local_path": self.local_path.tolist(),
            "path_heading": self.path_heading,
        }
        if include_candidates:
            candidates: dict[str, Any] = {
                "controls": self.controls.tolist(),
                "total": self.total.tolist(),
                "admissible": self.admissible.tolist(),
                "rejected_by": self.rejected_by.tolist(),
                "margins": {key: [m if np.isfinite(m) else None for m in values.tolist()]
                            for key, values in self.margins.items()},
                "terms": {key: {"raw": self.raw[key].tolist(),
                                "normalised": self.normalised[key].tolist(),
                                "weighted": self.weighted[key].tolist()} for key in self.raw},
            }
            if include_rollouts:
                candidates["rollouts"] = self.rollouts.tolist()
            out["candidates"] = candidates
        return out


def choose(total: np.ndarray, admissible: np.ndarray) -> tuple[int, int]:
    """Indices of the best and second-best admissible totals (-1 where missing).

    Ties go to the lowest index, so the choice is deterministic.
    """
    return backend.get().best_two(np.asarray(total, dtype=float),
                                  np.asarray(admissible, dtype=bool))
