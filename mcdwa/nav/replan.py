"""Re-planning the global path fast: one search from the goal, a path from any start.

move_base's navfn propagates its potential from the goal; on a map that does not
change, that potential is the same at every re-plan, and the path from wherever the
robot is follows it down. :class:`GoalTree` does the same with the planner's own
search (:func:`mcdwa.astar.plan_path`: 8-connected Dijkstra on the inflated grid,
the preferred-clearance cost, then the same shortcutting and resampling): the
search runs once from the goal (the grid graph is symmetric), and each re-plan walks
the predecessor tree from the start cell and smooths. The path has the same optimal
cost as ``plan_path`` from that start (ties between equal-cost cell paths may be
broken differently). A start inside the inflated zone needs ``plan_path``'s escape
zone, so it falls back to ``plan_path``.

A changed map (another grid object: the sensed costmap after a scan that changed it,
:mod:`mcdwa.sensing`) gets a new search only when the old tree's cell path from the start
is no longer passable on it (a cell inflated or blocked now), or the start is not; else
the old tree's cell path is smoothed on the new map. Newly blocked cells can only lengthen
paths, so a passable old path stays optimal then; a cleared cell could open a shorter
path, which this keeps out until the next new search.
"""

from __future__ import annotations

import importlib

import numpy as np
from scipy.sparse.csgraph import dijkstra

from mcdwa.astar import NoPathError
from mcdwa.maps.grid import GridMap

_astar = importlib.import_module("mcdwa.astar")  # the module (mcdwa.astar is also a function)


class GoalTree:
    """The search from one goal on one grid, for one clearance.

    Parameters
    ----------
    grid : GridMap
    goal : ndarray of shape (2,), m
    clearance : float, m (robot radius + safety margin)
    preferred_clearance : float or None, m (the planner's ``path_clearance``)
    """

    def __init__(self, grid: GridMap, goal: np.ndarray, clearance: float,
                 preferred_clearance: float | None) -> None:
        self.grid, self.goal = grid, np.asarray(goal, dtype=float)[:2]
        self.clearance, self.preferred_clearance = float(clearance), preferred_clearance
        inflated = _astar.inflate(grid, self.clearance)
        self.passable = ~inflated
        goal_rc = _astar._endpoint_cell(grid, self.goal, "goal")
        if inflated[goal_rc]:
            raise NoPathError(_astar._inflated_message(grid, self.goal, goal_rc, "goal",
                                                       self.clearance))
        self.width = grid.shape[1]
        self.target = goal_rc[0] * self.width + goal_rc[1]
        self.preferred = _astar._preferred(preferred_clearance, self.clearance)
        cell_cost = (None if self.preferred is None
                     else _astar._cell_cost(grid, self.clearance, self.preferred))
        self.distances, self.predecessors = dijkstra(
            _astar._grid_graph(self.passable, cell_cost), directed=True, indices=self.target,
            return_predecessors=True)

    def matches(self, grid: GridMap, goal: np.ndarray, clearance: float,
                preferred_clearance: float | None) -> bool:
        return (grid is self.grid and np.array_equal(np.asarray(goal, float)[:2], self.goal)
                and clearance == self.clearance
                and preferred_clearance == self.preferred_clearance)

    def matches_but_grid(self, grid: GridMap, goal: np.ndarray, clearance: float,
                         preferred_clearance: float | None) -> bool:
        """Same goal and clearances on a grid of the same geometry."""
        return (grid.shape == self.grid.shape and grid.resolution == self.grid.resolution
                and grid.origin == self.grid.origin
                and np.array_equal(np.asarray(goal, float)[:2], self.goal)
                and clearance == self.clearance
                and preferred_clearance == self.preferred_clearance)

    def passable_on(self, grid: GridMap, start: np.ndarray) -> bool:
        """Whether the tree's cell path from ``start`` is passable on ``grid`` (every cell
        centre at least ``clearance`` from its obstacles; false if the start is not
        passable here or not connected)."""
        start = np.asarray(start, dtype=float)[:2]
        start_rc = _astar._endpoint_cell(self.grid, start, "start")
        source = start_rc[0] * self.width + start_rc[1]
        if not self.passable[start_rc] or not np.isfinite(self.distances[source]):
            return False
        flat = [source]
        while flat[-1] != self.target:
            flat.append(int(self.predecessors[flat[-1]]))
        cells = np.stack(np.divmod(np.asarray(flat, dtype=np.intp), self.width), axis=1)
        centres = grid.cell_to_world(cells[:, 0], cells[:, 1])
        return bool((grid.clearance_at(centres) >= self.clearance).all()
                    and not grid.blocked[cells[:, 0], cells[:, 1]].any())

    def path(self, start: np.ndarray, *, grid: GridMap | None = None) -> np.ndarray | None:
        """The smoothed path from ``start`` (ndarray of shape (M, 2)), None when the start
        cell is not passable (inflated: use ``plan_path``'s escape zone).

        ``grid``: smooth on this map instead of the tree's own (a changed costmap on which
        :meth:`passable_on` holds).

        Raises
        ------
        NoPathError
            The start is not connected to the goal.
        """
        grid = self.grid if grid is None else grid
        start = np.asarray(start, dtype=float)[:2]
        start_rc = _astar._endpoint_cell(grid, start, "start")
        if not self.passable[start_rc]:
            return None
        source = start_rc[0] * self.width + start_rc[1]
        if not np.isfinite(self.distances[source]):
            raise NoPathError(f"no collision-free path from start ({start[0]:.6g}, "
                              f"{start[1]:.6g}) to the goal with clearance "
                              f"{self.clearance:.6g} m")
        flat = [source]
        while flat[-1] != self.target:
            flat.append(int(self.predecessors[flat[-1]]))
        if len(flat) == 1:
            flat = [flat[0], flat[0]]
        cells = np.stack(np.divmod(np.asarray(flat, dtype=np.intp), self.width), axis=1)
        raw = grid.cell_to_world(cells[:, 0], cells[:, 1])
        raw[0], raw[-1] = start, self.goal
        step = grid.resolution
        wanted = np.full(len(raw), self.clearance)
        if self.preferred is not None:
            wanted = np.clip(grid.clearance_at(raw), self.clearance, self.preferred)
        if len(raw) > _astar._GALLOP_ABOVE:
            vertices = _astar._shortcut_gallop(grid, raw, wanted, step)
        else:
            vertices = _astar._shortcut(grid, raw, wanted, step)
        spacing = max(grid.resolution, _astar.MIN_SPACING)
        return _astar._resample(grid, vertices, spacing, self.clearance, step)


class Replanner:
    """A planner's global re-planning for one episode, with a :class:`GoalTree` cache.

    ``plan(planner, grid, start, goal)`` returns what ``planner.plan_path`` would (same
    optimal cost), reusing the search while the grid, goal and clearances stay the same.
    """

    def __init__(self) -> None:
        self.tree: GoalTree | None = None
        self.searches = 0  # searches run (new GoalTrees)
        self.reused = 0  # re-plans answered by the last path (nothing they read changed)
        self._last: tuple | None = None  # (planner, grid, start, goal, clearances, path)

    def plan(self, planner, grid: GridMap, start: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """The path from ``start`` to ``goal`` on ``grid`` (ndarray of shape (M, 2), a new
        array).

        The same start and goal on the same grid object, for the same planner and
        clearances, give the last path again without smoothing it anew (a robot standing
        still on an unchanged costmap re-plans at move_base's 20 Hz): the search, the
        shortcutting and the resampling are deterministic functions of those inputs.

        Raises
        ------
        NoPathError
            As ``planner.plan_path``.
        """
        p = planner.params
        clearance = (planner.path_clearance_radius() if hasattr(planner, "path_clearance_radius")
                     else p.robot_radius + p.safety_margin)
        preferred = p.path_clearance
        start = np.array(start, dtype=float)[:2]
        goal = np.array(goal, dtype=float)[:2]
        key = (planner, grid, start.tobytes(), goal.tobytes(), clearance, preferred)
        last = self._last
        if last is not None and last[0] is planner and last[1] is grid and last[2:6] == key[2:]:
            self.reused += 1
            return last[6].copy()
        path = np.array(self._plan(planner, grid, start, goal, clearance, preferred),
                        dtype=float)
        self._last = (*key, path)
        return path.copy()

    def _plan(self, planner, grid: GridMap, start: np.ndarray, goal: np.ndarray,
              clearance: float, preferred: float | None) -> np.ndarray:
        tree = self.tree
        if tree is not None and tree.grid is not grid and tree.matches_but_grid(
                grid, goal, clearance, preferred) and tree.passable_on(grid, start):
            path = tree.path(start, grid=grid)  # a changed map that leaves the path free
            return planner.plan_path(grid, start, goal) if path is None else path
        if tree is None or not tree.matches(grid, goal, clearance, preferred):
            self.tree = GoalTree(grid, goal, clearance, preferred)
            self.searches += 1
        path = self.tree.path(start)
        return planner.plan_path(grid, start, goal) if path is None else path
