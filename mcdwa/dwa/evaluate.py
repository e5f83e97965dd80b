"""One planning cycle's evaluation: context, normalisation, weighting, the Decision.

Nothing short-circuits: every candidate gets every term, every constraint
mask is kept, and a rejected candidate records the first constraint (in
:data:`mcdwa.dwa.window.CONSTRAINTS` order) that failed.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mcdwa.dwa.params import Params
from mcdwa.dwa.registry import CycleContext
from mcdwa.dwa.window import CONSTRAINTS, Window
from mcdwa.geometry import path_length, simplify_polyline
from mcdwa.maps.grid import GridMap
from mcdwa.world import World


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
    if not np.all(np.isfinite(array)) or np.any(array[:, 4] <= 0):
        raise ValueError("obstacles must be finite with radius > 0")
    return array


def edge_clearance(rollouts: np.ndarray, grid: GridMap, obstacles: np.ndarray,
                   params: Params) -> np.ndarray:
    """Robot-edge distance to the nearest static cell or moving obstacle, (K, N+1), m.

    Moving obstacles are taken where they are now (snapshot), or, with
    ``predict_obstacles``, where a constant-velocity prediction puts them at
    the same time step as the rollout point (:meth:`mcdwa.world.World.clearance`).
    """
    times = np.arange(rollouts.shape[1]) * params.dt if params.predict_obstacles else None
    distance = World(grid, obstacles).clearance(rollouts[:, :, :2], times=times)
    distance -= params.robot_radius
    return distance


def first_period_clearance(rollouts: np.ndarray, grid: GridMap, obstacles: np.ndarray,
                           params: Params) -> np.ndarray:
    """A lower bound of the robot-edge clearance along the whole first period, (K,), m.

    The simulator executes the first period as the straight segment from rollout point 0
    to point 1 (:meth:`mcdwa.world.World.segment_bound` bounds the clearance along it,
    moving obstacles included, whatever the planner predicts of them).
    """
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
    offsets = path - position[None, :2]
    nearest = int(np.argmin(np.einsum("md,md->m", offsets, offsets)))
    return path[nearest:nearest + params.path_points], nearest


TANGENT_POINTS = 6  # path points (0.5 m at 0.1 m spacing) that define the tangent at i*


def path_heading(path: np.ndarray | None, local_path: np.ndarray, params: Params) -> float | None:
    """θ_final (Eq. 5), rad: direction of the last segment of the global path
    (``path_heading="global_final"``, literal), of P_local (``"local"``), or the
    path's own direction where the robot is, over its first ``TANGENT_POINTS``
    points from i* (``"tangent"``)."""
    source = path
    if params.path_heading == "local" and len(local_path) >= 2:
        source = local_path
    elif params.path_heading == "tangent" and len(local_path) >= 2:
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


def build_context(state: np.ndarray, rollouts: np.ndarray, grid: GridMap,
                  path: np.ndarray | None, goal: np.ndarray, obstacles: np.ndarray,
                  history: np.ndarray, params: Params) -> CycleContext:
    local, nearest = local_path_segment(path, state, params)
    remaining = None
    if params.goal_source != "final" and len(local):
        goal = local[-1]
        if params.goal_source == "path_progress":
            remaining = path_length(path[nearest:])
    return CycleContext(
        state=state, goal=goal, params=params,
        edge_clearance=edge_clearance(rollouts, grid, obstacles, params),
        first_period_clearance=first_period_clearance(rollouts, grid, obstacles, params),
        local_path=local, local_polyline=simplify_polyline(local),
        path_heading=path_heading(path, local, params), path_remaining=remaining,
        velocity_history=history)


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
    constraints : dict of constraint name -> ndarray of shape (K,), bool, True = satisfied
    admissible : ndarray of shape (K,), bool
    rejected_by : ndarray of shape (K,), str; "" when admissible
    best : int, index of the chosen candidate, -1 when none is admissible
    runner_up : int, second-best admissible index, -1 if none
    command : ndarray of shape (2,), the [v, yaw_rate] to execute
    status : "ok" or "no_admissible"; then ``command`` is the candidate with the smallest
        braking deficit among those breaking only V_safe, else maximum braking
    window : Window
    local_path : ndarray of shape (M, 2)
    path_heading : float or None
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
                                for name in CONSTRAINTS},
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
    if not admissible.any():
        return -1, -1
    masked = np.where(admissible, total, -np.inf)
    best = int(np.argmax(masked))  # the first of equal maxima
    if np.count_nonzero(admissible) < 2:
        return best, -1
    masked[best] = -np.inf
    return best, int(np.argmax(masked))


def rejection_reasons(constraints: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """(admissible (K,) bool, rejected_by (K,) str) from the constraint masks."""
    count = len(next(iter(constraints.values())))
    rejected_by = np.full(count, "", dtype="<U10")
    for name in reversed(CONSTRAINTS):  # earlier constraints overwrite later ones
        rejected_by[~constraints[name]] = name
    admissible = rejected_by == ""
    return admissible.astype(bool), rejected_by
