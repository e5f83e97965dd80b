"""Global path planning on a :class:`~mcdwa.maps.grid.GridMap`.

The planner answers "which way round the obstacles?" for the local planner:
an optimal path on the 8-connected cell graph of the *inflated* grid (the
configuration space of a disc robot of radius ``clearance``), optionally
smoothed into a polyline with evenly spaced points that a path-adherence
score can follow.

Search
    Cells are nodes; a cell is traversable when its centre is at least
    ``clearance`` metres from every blocked cell and from the map edge
    (:func:`inflate`). Moves go to the 8 neighbours and cost 1 (orthogonal)
    or sqrt(2) (diagonal) cells -- the *octile* metric. Corner cutting is
    refused: a diagonal move needs both orthogonal cells it passes between
    to be traversable, so the path never squeezes between two obstacles
    that touch at a corner.

    The search is **Dijkstra's algorithm**, not A*: the graph is built
    vectorised as a :mod:`scipy.sparse` CSR matrix and solved by
    :func:`scipy.sparse.csgraph.dijkstra` from the start node, which runs in
    compiled code and is much faster than any pure-Python A* despite
    exploring more nodes. It finds a path of the minimum octile cost (A* with
    the consistent octile heuristic is exactly as optimal; when several
    optimal paths exist they may differ). The tests cross-check the cost
    against a pure-Python :mod:`heapq` A* reference (``tests/reference_astar.py``).

Preferred clearance (``preferred_clearance``, optional)
    A shortest path on the inflated grid grazes every inflated corner, so a
    robot tracking it runs at exactly ``clearance`` from obstacles. With
    ``preferred_clearance = c_p > clearance`` every move costs its length times
    ``1 + CLEARANCE_COST * p`` where ``p = clip((c_p - c) / (c_p - clearance), 0, 1)``
    is the mean of its two cells' shortfall (``c`` = cell-centre clearance):
    the path keeps ``c_p`` where the map allows and narrows to ``clearance``
    only where it must (doors). Shortcutting then keeps, on every shortcut,
    at least the smallest clearance of the raw points it replaces (capped at
    ``c_p``), so the smoothing does not undo it.

Smoothing (``smooth=True``, the default)
    The raw 8-connected path is a staircase of cell centres. It is
    post-processed in two steps:

    1. *Line-of-sight shortcutting*: from the current point jump to the
       farthest later raw point whose straight segment is collision-free,
       i.e. ``grid.clearance_at(p) >= clearance`` at samples no more than
       ``resolution / 4`` apart (the exact clearance of each sample, not
       only of cell centres), and ``d_k + d_(k+1) > h`` for consecutive
       sample clearances ``h`` apart -- since the clearance is 1-Lipschitz
       this proves that the segment touches no blocked cell, so it cannot
       slip between two obstacles that touch at a corner even with
       ``clearance=0``. Candidates are examined in forward windows of
       doubling size (8, 16, 32, ... raw points), the farthest visible one
       of a window winning; the next window is examined only while the last
       point of the current one is visible, so "farthest" means farthest
       within the windows reached. If no later point is visible (start
       inside the inflated zone, see below) the next raw point is taken, so
       shortcutting never makes the path worse than the raw one.
    2. *Uniform resampling*: points are placed every ``spacing`` metres of
       arc length along the shortcut polyline (default ``spacing =
       max(resolution, 0.05 m)``), so M consecutive points cover
       (M - 1) * spacing metres of path; the last piece before the goal is
       in (0, 1.001 * spacing]. Where the straight chord between two
       consecutive samples would cut a polyline corner and come closer to
       an obstacle than the polyline itself (or than ``clearance``), that
       corner vertex is kept as an extra point, splitting that one piece in
       two; the cumulative arc length of every point is unchanged.

    Every segment of the result therefore lies on a checked line-of-sight
    segment or a raw grid step (which stays inside traversable cells), or is
    a chord checked to be no worse; the total length is <= the raw path's
    (triangle inequality). Between samples the clearance can be lower than
    ``clearance`` by at most half the sample spacing (``resolution / 8``).
    All of this is relative to ``GridMap.clearance_at``, which is trusted to
    be the exact, 1-Lipschitz distance field.

Start inside the inflated zone
    A robot pressed against a wall is collision-free yet its cell may be
    inflated. If the start cell is inflated but not blocked, the cells that
    are inflated but not blocked within ``clearance + resolution`` metres of
    the start (the *escape zone*, large enough to back away from one wall)
    are also made traversable, at the normal cost, so the path can leave the
    inflated zone by the shortest route. Pass ``start_escape=False`` to get a
    :class:`NoPathError` instead. A goal in the inflated zone is always an
    error.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from mcdwa import backend
from mcdwa.geometry import path_length
from mcdwa.maps.grid import GridMap

SQRT2 = math.sqrt(2.0)
MIN_SPACING = 0.05  # m, lower bound of the default resampling spacing
# 8-neighbourhood (d_row, d_col) in increasing flat-index order, so CSR rows come out sorted
_NEIGHBOURS = ((-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1))
_WINDOW = 8  # first window of line-of-sight candidates, raw points
_SUBDIVIDE = 4  # segment samples per cell length: spacing <= resolution / 4
_COARSE_ABOVE = 256  # coarse pre-check of a window when its segments exceed ~this many cells
_GALLOP_ABOVE = 4096  # raw paths longer than this are shortcut by _shortcut_gallop
_END_PIECE_MIN = 1e-3  # a final piece shorter than this fraction of `spacing` is merged
CLEARANCE_COST = 4.0  # extra cost per metre of a move with the full clearance shortfall


class PlanningBudgetError(ValueError):
    """Smoothing a path would take more clearance samples than ``max_samples`` allows.

    Attributes
    ----------
    limit : int
        The ``max_samples`` given to :func:`plan_path`.
    """

    def __init__(self, message: str, limit: int) -> None:
        super().__init__(message)
        self.limit = limit


class NoPathError(ValueError):
    """No collision-free path exists, or the start or goal is unusable.

    The message names the endpoint (start or goal), its coordinates and the
    reason (outside the map, in a blocked cell, inside the inflated zone, or
    not connected).
    """


@dataclass(frozen=True, eq=False)
class GlobalPath:
    """Result of :func:`plan_path`.

    Attributes
    ----------
    points : ndarray of shape (M, 2)
        The path in world metres: ``points[0]`` is the start position and
        ``points[-1]`` the goal, exactly. Smoothed and resampled if
        ``smooth=True``, else equal to ``raw_points``.
    cells : ndarray of shape (K, 2), int
        (row, col) of the cells of the optimal grid path, start cell first;
        aligned with ``raw_points`` (K >= 2; a start and goal in the same cell
        give that cell twice).
    cost_m : float
        Octile cost of the cell path in metres: (orthogonal moves + sqrt(2) *
        diagonal moves) * resolution. This is the optimised quantity; it
        differs from ``path_length(raw_points)`` by the start's and goal's
        offsets from their cell centres.
    raw_points : ndarray of shape (K, 2)
        Cell centres of ``cells`` with the first replaced by the start and
        the last by the goal, metres.
    vertices : ndarray of shape (V, 2) or None
        The shortcut polyline that ``points`` resamples (``raw_points`` when
        not smoothed): :func:`resample_path` of it gives ``points`` again.
    """

    points: np.ndarray
    cells: np.ndarray
    cost_m: float
    raw_points: np.ndarray
    vertices: np.ndarray | None = None

    @property
    def length_m(self) -> float:
        """Length of ``points`` as a polyline, metres."""
        return path_length(self.points)


# ------------------------------------------------------------------ public API
def inflate(grid: GridMap, clearance: float) -> np.ndarray:
    """Configuration space of a disc robot: cells too close to an obstacle.

    A cell is inflated when it is blocked or its *centre* is closer than
    ``clearance`` metres to a blocked cell or the map edge
    (``grid.clearance_at(centre) < clearance``). A cell whose centre is
    exactly ``clearance`` away stays free.

    Parameters
    ----------
    grid : GridMap
    clearance : float
        Robot radius plus safety margin, metres, >= 0. With 0 the result
        equals ``grid.blocked``.

    Returns
    -------
    inflated : ndarray of shape (H, W), bool
        True where the robot centre may not be.
    """
    clearance = _as_clearance(clearance)
    if clearance == 0.0:  # clearance_at is never < 0
        return grid.blocked.copy()
    return grid.blocked | (grid.cell_clearance() < clearance)


def plan_path(grid: GridMap, start, goal, *, clearance: float = 0.0, smooth: bool = True,
              spacing: float | None = None, start_escape: bool = True,
              preferred_clearance: float | None = None,
              max_samples: int | None = None) -> GlobalPath:
    """Optimal 8-connected grid path from ``start`` to ``goal``, with details.

    See the module docstring for the search, the smoothing and the escape
    zone around a start inside the inflated zone.

    Parameters
    ----------
    grid : GridMap
    start : array_like of shape (2,) or (3,)
        Start (x, y) in metres; a pose (x, y, yaw) is accepted, yaw ignored.
    goal : array_like of shape (2,) or (3,)
        Goal (x, y) in metres (a third element is ignored).
    clearance : float
        Required distance from obstacles and the map edge, metres, >= 0
        (robot radius plus margin). 0 plans for a point robot.
    smooth : bool
        Shortcut and resample the raw path (default True).
    spacing : float or None
        Resampling step in metres, > 0; None means ``max(grid.resolution,
        0.05)``. Ignored when ``smooth`` is False.
    start_escape : bool
        Allow leaving the inflated zone when the start cell is inflated but
        not blocked (default True); if False that is a NoPathError.
    preferred_clearance : float or None
        Metres; > ``clearance`` makes moves closer than this to obstacles cost
        more (see the module docstring). None or <= ``clearance``: shortest path.
    max_samples : int or None
        Work budget of the shortcutting of a raw path longer than
        ``_GALLOP_ABOVE`` points, in clearance samples; None: unbounded.

    Returns
    -------
    GlobalPath

    Raises
    ------
    ValueError
        A malformed argument (the message names it).
    NoPathError
        Start or goal outside the map, in a blocked cell, the goal (or with
        ``start_escape=False`` the start) in the inflated zone, or no
        connection.
    PlanningBudgetError
        The shortcutting would exceed ``max_samples``.
    """
    if not isinstance(grid, GridMap):
        raise TypeError(f"grid must be a GridMap, got {type(grid).__name__}")
    start_xy = _as_xy(start, "start")
    goal_xy = _as_xy(goal, "goal")
    clearance = _as_clearance(clearance)
    if spacing is None:
        spacing = max(grid.resolution, MIN_SPACING)
    else:
        try:
            spacing = float(spacing)
        except (TypeError, ValueError):
            raise ValueError(f"spacing must be a finite number > 0 metres, "
                             f"got {spacing!r}") from None
        if not (math.isfinite(spacing) and spacing > 0.0):
            raise ValueError(f"spacing must be a finite number > 0 metres, got {spacing!r}")

    inflated = inflate(grid, clearance)
    start_rc = _endpoint_cell(grid, start_xy, "start")
    goal_rc = _endpoint_cell(grid, goal_xy, "goal")
    if inflated[goal_rc]:
        raise NoPathError(_inflated_message(grid, goal_xy, goal_rc, "goal", clearance))
    passable = ~inflated
    if inflated[start_rc]:
        if not start_escape:
            raise NoPathError(_inflated_message(grid, start_xy, start_rc, "start", clearance)
                              + " (start_escape=False)")
        _open_escape_zone(grid, passable, start_xy, clearance)

    width = grid.shape[1]
    source = start_rc[0] * width + start_rc[1]
    target = goal_rc[0] * width + goal_rc[1]
    preferred = _preferred(preferred_clearance, clearance)
    cell_cost = None if preferred is None else _cell_cost(grid, clearance, preferred)
    flat_cells = _search_dijkstra(passable, source, target, cell_cost)
    if flat_cells is None:
        reason = (f"no collision-free path from start ({start_xy[0]:.6g}, {start_xy[1]:.6g}) "
                  f"to goal ({goal_xy[0]:.6g}, {goal_xy[1]:.6g}) with clearance "
                  f"{clearance:.6g} m: the goal is not connected to the start")
        if inflated[start_rc]:
            reason += (" (the start lies in the inflated zone; only cells within "
                       f"{clearance + grid.resolution:.6g} m of it were opened to leave it)")
        raise NoPathError(reason)

    if len(flat_cells) == 1:
        flat_cells = [flat_cells[0], flat_cells[0]]
    cells = np.stack(np.divmod(np.asarray(flat_cells, dtype=np.intp), width), axis=1)
    raw_points = grid.cell_to_world(cells[:, 0], cells[:, 1])
    raw_points[0] = start_xy
    raw_points[-1] = goal_xy
    cost_m = _octile_cost(cells) * grid.resolution

    if smooth:
        step = grid.resolution  # segments are sampled every <= step / _SUBDIVIDE
        wanted = np.full(len(raw_points), clearance)
        if preferred is not None:
            wanted = np.clip(grid.clearance_at(raw_points), clearance, preferred)
        if len(raw_points) > _GALLOP_ABOVE:
            vertices = _shortcut_gallop(grid, raw_points, wanted, step, max_samples=max_samples)
        else:
            vertices = _shortcut(grid, raw_points, wanted, step)
        points = _resample(grid, vertices, spacing, clearance, step)
    else:
        points = vertices = raw_points.copy()
    return GlobalPath(points=points, cells=cells, cost_m=cost_m, raw_points=raw_points,
                      vertices=vertices)


def resample_path(grid: GridMap, vertices, *, clearance: float = 0.0,
                  spacing: float | None = None) -> np.ndarray:
    """The resampling step of :func:`plan_path` applied to a given polyline.

    ``resample_path(grid, plan.vertices, clearance=c)`` equals ``plan.points`` of a
    smoothed ``plan_path(..., clearance=c)`` with the default spacing.

    Parameters
    ----------
    grid : GridMap
    vertices : array_like of shape (V, 2)
        Polyline, metres, V >= 1.
    clearance : float
        Metres, as given to :func:`plan_path` (corner chords keep it).
    spacing : float or None
        Metres; None means ``max(grid.resolution, 0.05)``.

    Returns
    -------
    points : ndarray of shape (M, 2)
        Metres, every ``spacing`` of arc length, ends exact.
    """
    vertices = np.asarray(vertices, dtype=float).reshape(-1, 2)
    if spacing is None:
        spacing = max(grid.resolution, MIN_SPACING)
    return _resample(grid, vertices, float(spacing), _as_clearance(clearance), grid.resolution)


def astar(grid: GridMap, start, goal, *, clearance: float = 0.0, smooth: bool = True,
          spacing: float | None = None, start_escape: bool = True,
          preferred_clearance: float | None = None) -> np.ndarray:
    """Optimal grid path from ``start`` to ``goal`` as world points.

    Despite the name the search is Dijkstra's algorithm (scipy, compiled),
    which finds a path of the same minimum octile cost as A*. Parameters,
    behaviour and exceptions are those of :func:`plan_path`, which also
    returns the cell path and its cost.

    Returns
    -------
    points : ndarray of shape (M, 2)
        Metres; first point = start position, last = goal, exactly.
    """
    return plan_path(grid, start, goal, clearance=clearance, smooth=smooth, spacing=spacing,
                     start_escape=start_escape,
                     preferred_clearance=preferred_clearance).points


# ------------------------------------------------------------ input checking
def _as_xy(value, name: str) -> np.ndarray:
    """(x, y) from a 2- or 3-vector, as float array of shape (2,); ValueError naming ``name``."""
    message = f"{name} must be a finite (x, y) or (x, y, yaw) in metres, got {value!r}"
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(message) from None
    if array.shape not in ((2,), (3,)) or not np.all(np.isfinite(array[:2])):
        raise ValueError(message)
    return array[:2].copy()


def _as_clearance(value) -> float:
    """Validated clearance in metres (finite, >= 0)."""
    message = f"clearance must be a finite number >= 0 metres, got {value!r}"
    try:
        clearance = float(value)
    except (TypeError, ValueError):
        raise ValueError(message) from None
    if not (math.isfinite(clearance) and clearance >= 0.0):
        raise ValueError(message)
    return clearance


def _endpoint_cell(grid: GridMap, point: np.ndarray, name: str) -> tuple[int, int]:
    """(row, col) of ``point``; NoPathError if it is outside the map or in a blocked cell."""
    x, y = point
    if not grid.in_bounds(point):
        x_min, y_min, x_max, y_max = grid.bounds
        raise NoPathError(f"{name} ({x:.6g}, {y:.6g}) is outside the map: x must be in "
                          f"[{x_min:.6g}, {x_max:.6g}) and y in [{y_min:.6g}, {y_max:.6g}) m")
    rows, cols = grid.world_to_cell(point)
    row = int(np.clip(rows, 0, grid.shape[0] - 1))  # clip guards float rounding at the edge
    col = int(np.clip(cols, 0, grid.shape[1] - 1))
    if grid.blocked[row, col]:
        raise NoPathError(f"{name} ({x:.6g}, {y:.6g}) lies in blocked cell (row {row}, "
                          f"col {col}) (occupancy {int(grid.occupancy[row, col])}, "
                          "occupied or unknown)")
    return row, col


def _inflated_message(grid: GridMap, point: np.ndarray, cell: tuple[int, int], name: str,
                      clearance: float) -> str:
    centre_clearance = float(grid.clearance_at(grid.cell_to_world(*cell)))
    return (f"{name} ({point[0]:.6g}, {point[1]:.6g}) is in the inflated zone: the centre of "
            f"its cell (row {cell[0]}, col {cell[1]}) is {centre_clearance:.6g} m from the "
            f"nearest obstacle or map edge, less than clearance {clearance:.6g} m")


def _open_escape_zone(grid: GridMap, passable: np.ndarray, start: np.ndarray,
                      clearance: float) -> None:
    """Make unblocked cells whose centre is within ``clearance + resolution`` of ``start``
    traversable, in place."""
    radius = clearance + grid.resolution
    (row0, row1), (col0, col1) = grid.world_to_cell(np.array([start - radius, start + radius]))
    row0, col0 = max(int(row0), 0), max(int(col0), 0)
    row1, col1 = min(int(row1), grid.shape[0] - 1), min(int(col1), grid.shape[1] - 1)
    rows, cols = np.mgrid[row0:row1 + 1, col0:col1 + 1]
    centres = grid.cell_to_world(rows, cols)
    near = np.hypot(*(centres - start).transpose(2, 0, 1)) <= radius
    window = (slice(row0, row1 + 1), slice(col0, col1 + 1))
    passable[window] |= near & ~grid.blocked[window]


# -------------------------------------------------------------------- search
def _octile_cost(cells: np.ndarray) -> float:
    """Cost of a cell path (K, 2) in cells: orthogonal moves + sqrt(2) * diagonal moves."""
    steps = np.abs(np.diff(cells, axis=0))
    diagonal = int(np.count_nonzero((steps[:, 0] == 1) & (steps[:, 1] == 1)))
    orthogonal = int(np.count_nonzero(steps.sum(axis=1) == 1))
    return orthogonal + SQRT2 * diagonal


def _preferred(value, clearance: float) -> float | None:
    """Validated preferred clearance, or None when it adds nothing."""
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ValueError(f"preferred_clearance = {value!r}: expected a finite number of metres")
    return float(value) if value > clearance else None


def _cell_cost(grid: GridMap, clearance: float, preferred: float) -> np.ndarray:
    """Per-cell cost multiplier ``1 + CLEARANCE_COST * shortfall``, ndarray of shape (H*W,)."""
    centre_clearance = grid.cell_clearance().ravel()
    shortfall = np.clip((preferred - centre_clearance) / (preferred - clearance), 0.0, 1.0)
    return 1.0 + CLEARANCE_COST * shortfall


def _grid_graph(passable: np.ndarray, cell_cost: np.ndarray | None = None) -> csr_matrix:
    """8-connected graph of the traversable cells, without corner cutting.

    Parameters
    ----------
    passable : ndarray of shape (H, W), bool

    Returns
    -------
    graph : csr_matrix of shape (H * W, H * W)
        Node = flat cell index ``row * W + col``; edge weights 1 (orthogonal)
        and sqrt(2) (diagonal), in cells, times the mean ``cell_cost`` of the
        two cells when given. Untraversable cells have no edges.
    """
    n_cells = passable.size
    data, indices, indptr = backend.get().grid_graph(passable, cell_cost)
    return csr_matrix((data, indices, indptr), shape=(n_cells, n_cells))


def _search_dijkstra(passable: np.ndarray, source: int, target: int,
                     cell_cost: np.ndarray | None = None) -> list[int] | None:
    """Minimum-cost cell path (flat indices, source first) by scipy's Dijkstra, or None."""
    distances, predecessors = dijkstra(_grid_graph(passable, cell_cost), directed=True,
                                       indices=source, return_predecessors=True)
    if not np.isfinite(distances[target]):
        return None
    path = [target]
    while path[-1] != source:
        path.append(int(predecessors[path[-1]]))
    return path[::-1]


# ---------------------------------------------------------------- smoothing
def _segments_min_clearance(grid: GridMap, a: np.ndarray, b: np.ndarray, step: float,
                            subdivide: int = _SUBDIVIDE) -> np.ndarray:
    """Sampled clearance statistics of each segment a -> b.

    A segment of length L is cut into ``n = ceil(L / step) * subdivide`` equal
    intervals of length ``h = L / n`` and sampled at their ends (the samples
    with ``subdivide=1`` are a subset of those with the default, so a coarse
    pass only rejects what the fine pass would reject too).

    Parameters
    ----------
    a, b : ndarray of shape (N, 2) or (2,)
        Segment end points, metres (broadcast against each other).
    step : float
        Metres; the samples are at most ``step / subdivide`` apart.
    subdivide : int
        Samples per ``step``.

    Returns
    -------
    ndarray of shape (N, 2)
        Metres. Column 0: smallest sample clearance. Column 1: a lower bound
        of the clearance everywhere on the segment, ``min_k (d_k + d_(k+1) -
        h) / 2`` over consecutive samples, valid because the clearance is
        1-Lipschitz; > 0 proves the segment touches no blocked cell.
    """
    a = np.atleast_2d(a)
    delta = np.atleast_2d(b) - a
    length = np.hypot(delta[:, 0], delta[:, 1])
    intervals = np.maximum(np.ceil(length / step), 1.0) * subdivide
    # (N, S) parameters; shorter segments repeat their end point, which leaves the minimum alone
    k = np.arange(int(intervals.max()) + 1)
    t = np.minimum(k / intervals[:, None], 1.0)
    clear = grid.clearance_at(a[:, None, :] + t[:, :, None] * delta[:, None, :])
    pair = clear[:, :-1] + clear[:, 1:] - (length / intervals)[:, None]
    pair[k[None, :-1] >= intervals[:, None]] = np.inf  # padding pairs
    return np.stack([clear.min(axis=1), 0.5 * pair.min(axis=1)], axis=1)


def _is_clear(stats: np.ndarray, clearance: float | np.ndarray) -> np.ndarray:
    """Free test on segment statistics (N, 2): samples >= clearance, no blocked cell touched."""
    return (stats[:, 0] >= clearance) & (stats[:, 1] > 0.0)


def _shortcut(grid: GridMap, points: np.ndarray, wanted: np.ndarray, step: float) -> np.ndarray:
    """Greedy line-of-sight shortcutting of a polyline (K, 2) -> (V, 2), ends kept.

    A shortcut from point i to point j must keep ``min(wanted[i..j])`` metres
    of clearance (``wanted`` of shape (K,)).

    A window of long segments is first checked with samples ``step`` apart;
    only the survivors, farthest first, get the fine check (``step /
    _SUBDIVIDE``), which decides (the backend's ``farthest_clear``: the farthest
    segment of the window passing both, the same answer whatever the order the
    segments are tested in).
    """
    n_points = len(points)
    table = grid.clearance_table()
    keep = [0]
    current = 0
    while current < n_points - 1:
        best = current + 1  # fallback: the next raw point (a grid step)
        low, size = current + 1, _WINDOW
        needed = np.empty(n_points)
        needed[current:] = np.minimum.accumulate(wanted[current:])
        while low < n_points:
            high = min(n_points, low + size)
            reach = np.hypot(*(points[high - 1] - points[current]))
            coarse = reach * (high - low) > _COARSE_ABOVE * step  # long segments: pre-check
            found = backend.get().farthest_clear(points[current], points[low:high],
                                                 needed[low:high], step, _SUBDIVIDE, coarse,
                                                 table)
            if found < 0:
                break
            visible = low + found
            best = max(best, visible)
            if visible != high - 1:  # the line of sight ends inside this window
                break
            low, size = high, 2 * size
        keep.append(best)
        current = best
    return points[keep]


def _shortcut_gallop(grid: GridMap, points: np.ndarray, wanted: np.ndarray, step: float, *,
                     max_samples: int | None = None) -> np.ndarray:
    """Line-of-sight shortcutting of a polyline (K, 2) -> (V, 2) in O(K log K) segment work.

    The same visibility test and clearance rule as :func:`_shortcut` (a shortcut
    from i to j keeps ``min(wanted[i..j])``), but the target is found by
    galloping: offsets 2, 4, 8, ... from the current point until one is not
    visible (three per batch), then a search between the last visible and the
    first hidden offset (three midpoints per batch). The target is a visible
    point whose successor tested hidden, not necessarily the farthest visible
    one. Each probe costs its segment's length in samples, so the total is
    about the path's length times ``log K``, not its square.

    Parameters
    ----------
    max_samples : int or None
        Clearance samples allowed in total; :class:`PlanningBudgetError` beyond.
    """
    n_points = len(points)
    last = n_points - 1
    spent = 0

    def visible(current: int, targets: list[int]) -> np.ndarray:
        nonlocal spent
        ends = np.asarray(targets)
        needed = np.array([wanted[current:end + 1].min() for end in targets])
        result = np.zeros(len(ends), dtype=bool)
        for subdivide in (1, _SUBDIVIDE):  # coarse, then fine on the coarse survivors
            alive = np.flatnonzero(result) if subdivide != 1 else np.arange(len(ends))
            if len(alive) == 0:
                break
            reach = np.hypot(*(points[ends[alive]] - points[current]).T).max()
            spent += len(alive) * (int(np.ceil(reach / step)) * subdivide + 1)
            if max_samples is not None and spent > max_samples:
                raise PlanningBudgetError(
                    f"smoothing this path needs more than max_samples = {max_samples} "
                    f"clearance samples ({n_points} raw points)", max_samples)
            stats = _segments_min_clearance(grid, points[current], points[ends[alive]], step,
                                            subdivide)
            result[:] = False
            # the coarse samples are a subset of the fine ones: only their minimum may reject
            result[alive] = (stats[:, 0] >= needed[alive] if subdivide == 1
                             else _is_clear(stats, needed[alive]))
        return result

    keep = [0]
    current = 0
    while current < last:
        good, bad, offset = current + 1, None, 2
        while bad is None and good < last:  # gallop
            probes = sorted({min(current + offset * 2 ** k, last) for k in range(3)})
            probes = [p for p in probes if p > good]
            seen = visible(current, probes)
            hidden = np.flatnonzero(~seen)
            if len(hidden):
                bad = probes[int(hidden[0])]
                good = max([good, *(p for p, ok in zip(probes, seen, strict=True)
                                     if ok and p < bad)])
            else:
                good = probes[-1]
            offset *= 8
        while bad is not None and bad - good > 1:  # search (good visible, bad hidden)
            probes = sorted({good + (bad - good) * k // 4 for k in (1, 2, 3)} - {good, bad})
            seen = visible(current, probes)
            for probe, ok in zip(probes, seen, strict=True):
                if ok:
                    good = probe
                else:
                    bad = probe
                    break
        keep.append(good)
        current = good
    return points[keep]


def _resample(grid: GridMap, vertices: np.ndarray, spacing: float, clearance: float,
              step: float) -> np.ndarray:
    """Points every ``spacing`` metres of arc length along a polyline (V, 2), ends exact.

    Corner vertices are kept where the chord between two samples would pass
    closer to obstacles than ``min(clearance, polyline)`` does.
    """
    lengths = np.hypot(*np.diff(vertices, axis=0).T)
    vertices = vertices[np.concatenate([[True], lengths > 0.0])]  # drop repeated points
    lengths = lengths[lengths > 0.0]
    if len(vertices) < 2:  # start == goal
        return np.array([vertices[0], vertices[0]])
    arc = np.concatenate([[0.0], np.cumsum(lengths)])
    total = arc[-1]
    n_pieces = max(1, math.ceil(total / spacing - 1e-9))
    inner = np.arange(1, n_pieces) * spacing
    if len(inner) and total - inner[-1] < _END_PIECE_MIN * spacing:
        inner = inner[:-1]
    sample_arc = np.concatenate([[0.0], inner, [total]])
    samples = np.stack([np.interp(sample_arc, arc, vertices[:, 0]),
                        np.interp(sample_arc, arc, vertices[:, 1])], axis=1)
    samples[0], samples[-1] = vertices[0], vertices[-1]

    # Interior vertices strictly inside a piece make that piece's chord cut a corner.
    inner_vertex = np.arange(1, len(vertices) - 1)
    piece = np.searchsorted(sample_arc, arc[inner_vertex], side="right") - 1
    on_sample = np.isclose(arc[inner_vertex], sample_arc[piece], rtol=0.0, atol=1e-12)
    inner_vertex, piece = inner_vertex[~on_sample], piece[~on_sample]
    if len(inner_vertex) == 0:
        return samples
    # Chain sample -> vertex ... vertex -> next sample of each such piece, as sub-segments.
    pieces, first = np.unique(piece, return_index=True)
    groups = np.split(inner_vertex, first[1:])
    chains = [np.concatenate([samples[k:k + 1], vertices[group], samples[k + 1:k + 2]])
              for k, group in zip(pieces, groups, strict=True)]
    sub_stats = _segments_min_clearance(grid, np.concatenate([c[:-1] for c in chains]),
                                        np.concatenate([c[1:] for c in chains]), step)
    sub_starts = np.concatenate([[0], np.cumsum([len(g) + 1 for g in groups[:-1]])])
    polyline = np.minimum.reduceat(sub_stats, sub_starts.astype(np.intp), axis=0)
    chord = _segments_min_clearance(grid, samples[pieces], samples[pieces + 1], step)
    # A chord must be free wherever the polyline is, and no closer than min(polyline, clearance).
    cutting = ((chord[:, 0] < np.minimum(polyline[:, 0], clearance))
               | ((chord[:, 1] <= 0.0) & (polyline[:, 1] > 0.0)))
    keep_vertex = inner_vertex[np.isin(piece, pieces[cutting])]
    if len(keep_vertex) == 0:
        return samples
    order = np.argsort(np.concatenate([sample_arc, arc[keep_vertex]]), kind="stable")
    return np.concatenate([samples, vertices[keep_vertex]])[order]
