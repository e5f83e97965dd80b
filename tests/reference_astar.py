"""A readable pure-Python A* on the cell graph: the tests' reference for mcdwa.astar.

:func:`search_astar` has the signature of ``mcdwa.astar._search_dijkstra``, and
:func:`plan_path_astar` runs :func:`mcdwa.astar.plan_path` (inflation, escape
zone, clearance costs, smoothing) with it as the search, so the two searches
can be compared on everything that surrounds them.
"""

from __future__ import annotations

import heapq
import importlib
import math
from unittest import mock

import numpy as np

from mcdwa.astar import GlobalPath, plan_path
from mcdwa.maps.grid import GridMap

# the module itself: the package attribute mcdwa.astar is the astar() function
ASTAR_MODULE = importlib.import_module("mcdwa.astar")

SQRT2 = math.sqrt(2.0)
# 8-neighbourhood (d_row, d_col)
NEIGHBOURS = ((-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1))


def search_astar(passable: np.ndarray, source: int, target: int,
                 cell_cost: np.ndarray | None = None) -> list[int] | None:
    """Minimum-cost cell path (flat indices, source first) by heapq A*, or None.

    Parameters
    ----------
    passable : ndarray of shape (H, W), bool
        Traversable cells.
    source, target : int
        Flat cell indices ``row * W + col``.
    cell_cost : ndarray of shape (H * W,), optional
        Per-cell cost factor; a move costs its length times the mean factor of
        its two cells (1 when omitted).

    Returns
    -------
    list of int or None
        None when the target is not reachable.

    Notes
    -----
    Moves cost 1 (orthogonal) or sqrt(2) (diagonal); a diagonal needs both
    orthogonal cells it passes between to be traversable (no corner cutting).
    The octile heuristic is consistent for these costs (factors are >= 1), so
    the first time the target is popped its cost is optimal; ties in f are
    broken towards the larger cost-so-far, i.e. nodes closer to the goal.
    """
    height, width = passable.shape
    free = passable.ravel().tolist()
    factor = [1.0] * len(free) if cell_cost is None else cell_cost.tolist()
    goal_row, goal_col = divmod(target, width)
    moves = [(d_row, d_col, SQRT2 if d_row and d_col else 1.0) for d_row, d_col in NEIGHBOURS]

    def heuristic(row: int, col: int) -> float:
        d_row, d_col = abs(row - goal_row), abs(col - goal_col)
        return d_row + d_col + (SQRT2 - 2.0) * min(d_row, d_col)

    cost = {source: 0.0}
    parent = {source: -1}
    closed = bytearray(height * width)
    heap = [(heuristic(*divmod(source, width)), -0.0, source)]
    while heap:
        _, neg_cost, node = heapq.heappop(heap)
        if closed[node]:
            continue
        if node == target:
            path = [node]
            while parent[path[-1]] >= 0:
                path.append(parent[path[-1]])
            return path[::-1]
        closed[node] = 1
        row, col = divmod(node, width)
        for d_row, d_col, step in moves:
            n_row, n_col = row + d_row, col + d_col
            if not (0 <= n_row < height and 0 <= n_col < width):
                continue
            neighbour = n_row * width + n_col
            if not free[neighbour] or closed[neighbour]:
                continue
            if d_row and d_col and not (free[row * width + n_col] and free[n_row * width + col]):
                continue
            new_cost = -neg_cost + step * 0.5 * (factor[node] + factor[neighbour])
            if new_cost < cost.get(neighbour, math.inf):
                cost[neighbour] = new_cost
                parent[neighbour] = node
                heapq.heappush(heap, (new_cost + heuristic(n_row, n_col), -new_cost, neighbour))
    return None


def plan_path_astar(grid: GridMap, start, goal, **kwargs) -> GlobalPath:
    """:func:`mcdwa.astar.plan_path` with :func:`search_astar` as its search (slow)."""
    with mock.patch.object(ASTAR_MODULE, "_search_dijkstra", search_astar):
        return plan_path(grid, start, goal, **kwargs)
