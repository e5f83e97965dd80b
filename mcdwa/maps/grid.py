"""Occupancy grid with a precomputed clearance field.

Array layout follows ROS/Nav2 ``nav_msgs/OccupancyGrid``: ``occupancy[row, col]``
with row 0 the *lowest* y (the image's bottom row) and col 0 the lowest x.
Cell ``(row, col)`` covers ``[ox + col*res, ox + (col+1)*res) x
[oy + row*res, oy + (row+1)*res)`` in world metres, where ``(ox, oy)`` is the
origin (the lower-left corner of cell (0, 0)). The origin's yaw is stored but,
as in Nav2's costmaps, not applied: planning happens in the map frame.

Values: 0..100 occupancy probability in percent, -1 unknown. A cell is
*blocked* when it is unknown or its value is >= ``BLOCKED_AT`` (50).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from mcdwa import backend
from mcdwa.backend import ClearanceTable, OccupancyRows
from mcdwa.maps.obstacles import MovingObstacle

BLOCKED_AT = 50  # occupancy percent from which a cell counts as an obstacle
MAX_CELLS = 4_000_000  # 2000 x 2000; larger grids are refused


class MapError(ValueError):
    """A map file or array is malformed; the message names the source and the problem."""


@dataclass(frozen=True, eq=False)
class GridMap:
    """Occupancy grid plus clearance field.

    Parameters
    ----------
    occupancy : ndarray of shape (H, W), int8
        0..100 occupancy percent, -1 unknown; row 0 is the lowest y.
    resolution : float
        Cell size in metres.
    origin : (x, y, yaw)
        World pose of the lower-left corner of cell (0, 0); yaw is not applied.
    start : (x, y, yaw) or None
        Suggested start pose (from the map file), metres and radians.
    goal : (x, y) or None
        Suggested goal position, metres.
    moving_obstacles : tuple of MovingObstacle
        Scripted moving obstacles that belong to the map.
    """

    occupancy: np.ndarray
    resolution: float
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
    name: str = ""
    description: str = ""
    start: tuple[float, float, float] | None = None
    goal: tuple[float, float] | None = None
    moving_obstacles: tuple[MovingObstacle, ...] = ()
    blocked: np.ndarray = field(init=False, repr=False)
    # Per cell of the framed grid, the blocked squares that can be nearest to a point of the
    # cell (see _nearest_square_candidates), built on the first clearance query.
    _clearance_tables: ClearanceTable | None = field(init=False, repr=False, default=None)
    _occupancy_rows: OccupancyRows | None = field(init=False, repr=False, default=None)
    _cell_clearance: np.ndarray | None = field(init=False, repr=False, default=None,
                                               compare=False)

    def __post_init__(self) -> None:
        occupancy = np.asarray(self.occupancy)
        source = self.name or "map"
        if occupancy.ndim != 2 or occupancy.shape[0] < 2 or occupancy.shape[1] < 2:
            raise MapError(f"{source}: occupancy must be a 2-D array of at least 2 x 2 cells, "
                           f"got shape {occupancy.shape}")
        if occupancy.size > MAX_CELLS:
            raise MapError(f"{source}: {occupancy.size} cells exceeds the limit of {MAX_CELLS}")
        if not np.issubdtype(occupancy.dtype, np.integer):
            raise MapError(f"{source}: occupancy must be integers in -1..100, "
                           f"got {occupancy.dtype}")
        if occupancy.size and (occupancy.min() < -1 or occupancy.max() > 100):
            raise MapError(f"{source}: occupancy values must lie in -1..100")
        resolution = float(self.resolution)
        if not np.isfinite(resolution) or not 1e-4 <= resolution <= 100.0:
            raise MapError(f"{source}: resolution = {self.resolution!r} m/cell is outside "
                           "[0.0001, 100]")
        origin = tuple(float(v) for v in self.origin)
        if len(origin) == 2:
            origin = (*origin, 0.0)
        if len(origin) != 3 or not all(np.isfinite(origin)):
            raise MapError(f"{source}: origin must be finite [x, y, yaw], got {self.origin!r}")
        occupancy = occupancy.astype(np.int8)
        occupancy.setflags(write=False)
        blocked = (occupancy < 0) | (occupancy >= BLOCKED_AT)
        blocked.setflags(write=False)
        # The map is framed by a ring of blocked cells, so the map edge is an obstacle too.
        object.__setattr__(self, "occupancy", occupancy)
        object.__setattr__(self, "resolution", resolution)
        object.__setattr__(self, "origin", origin)
        object.__setattr__(self, "blocked", blocked)

    def clearance_table(self) -> ClearanceTable:
        """What the backend's clearance lookup reads (built once, ~2 µs per cell; shared by
        :meth:`with_metadata`)."""
        if self._clearance_tables is not None:
            return self._clearance_tables
        # The map is framed by a ring of blocked cells, so the map edge is an obstacle too.
        framed = np.pad(self.blocked, 1, constant_values=True)
        cell, square = _nearest_square_candidates(framed)  # sorted by cell, then square
        framed_cols, resolution = framed.shape[1], self.resolution
        ox, oy = self.origin[0] - resolution, self.origin[1] - resolution  # framed (0, 0)
        corner_x = ox + (square % framed_cols) * resolution
        corner_y = oy + (square // framed_cols) * resolution
        first = np.flatnonzero(np.r_[True, cell[1:] != cell[:-1]])  # one run per cell
        extra = np.ones(len(cell), dtype=bool)
        extra[first] = False
        extra_count = np.bincount(cell[extra], minlength=framed.size).astype(np.int32)
        extra_start = (np.cumsum(extra_count) - extra_count).astype(np.intp)
        tables = ClearanceTable(self.bounds, resolution, framed_cols, corner_x[first],
                                corner_y[first], extra_count, extra_start, corner_x[extra],
                                corner_y[extra])
        object.__setattr__(self, "_clearance_tables", tables)
        return tables

    def cell_clearance(self) -> np.ndarray:
        """:meth:`clearance_at` of every cell centre, ndarray of shape (H, W), m, read-only
        (computed once: A*'s inflation and its clearance cost both read it)."""
        if self._cell_clearance is None:
            rows, cols = np.indices(self.shape)
            centres = self.clearance_at(self.cell_to_world(rows, cols))
            centres.setflags(write=False)
            object.__setattr__(self, "_cell_clearance", centres)
        return self._cell_clearance

    def occupancy_rows(self) -> OccupancyRows:
        """What the backend's polygon-footprint test reads: per-row prefix counts of the
        blocked cells of the map framed by a ring of blocked cells (built once)."""
        if self._occupancy_rows is not None:
            return self._occupancy_rows
        framed = np.pad(self.blocked, 1, constant_values=True)
        prefix = np.zeros((framed.shape[0], framed.shape[1] + 1), dtype=np.int32)
        np.cumsum(framed, axis=1, out=prefix[:, 1:])
        area = np.zeros((framed.shape[0] + 1, framed.shape[1] + 1), dtype=np.int32)
        np.cumsum(prefix[:, 1:], axis=0, out=area[1:, 1:])
        rows = OccupancyRows(self.origin[0] - self.resolution, self.origin[1] - self.resolution,
                             self.resolution, prefix, area)
        object.__setattr__(self, "_occupancy_rows", rows)
        return rows

    # ------------------------------------------------------------------ shape
    @property
    def shape(self) -> tuple[int, int]:
        """(H, W) in cells."""
        return self.occupancy.shape

    @property
    def width(self) -> float:
        """Map extent along x, metres."""
        return self.shape[1] * self.resolution

    @property
    def height(self) -> float:
        """Map extent along y, metres."""
        return self.shape[0] * self.resolution

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(x_min, y_min, x_max, y_max) in metres."""
        ox, oy, _ = self.origin
        return ox, oy, ox + self.width, oy + self.height

    # ------------------------------------------------------------ conversion
    def world_to_cell(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Cell indices of world points (unclipped).

        Parameters
        ----------
        points : ndarray of shape (..., 2)
            World (x, y), metres.

        Returns
        -------
        rows, cols : ndarray of shape (...), int
        """
        points = np.asarray(points, dtype=float)
        cols = np.floor((points[..., 0] - self.origin[0]) / self.resolution).astype(np.intp)
        rows = np.floor((points[..., 1] - self.origin[1]) / self.resolution).astype(np.intp)
        return rows, cols

    def cell_to_world(self, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """World centres of cells, ndarray of shape (..., 2)."""
        x = self.origin[0] + (np.asarray(cols) + 0.5) * self.resolution
        y = self.origin[1] + (np.asarray(rows) + 0.5) * self.resolution
        return np.stack([x, y], axis=-1)

    def in_bounds(self, points: np.ndarray) -> np.ndarray:
        """Whether each world point lies inside the map rectangle, shape (...)."""
        points = np.asarray(points, dtype=float)
        x_min, y_min, x_max, y_max = self.bounds
        return ((points[..., 0] >= x_min) & (points[..., 0] < x_max)
                & (points[..., 1] >= y_min) & (points[..., 1] < y_max))

    # ------------------------------------------------------------- clearance
    def clearance_at(self, points: np.ndarray) -> np.ndarray:
        """Exact Euclidean distance from each point to the nearest obstacle, m.

        Obstacles are the blocked cells, as closed squares, and everything outside
        the map rectangle (the map edge is a wall). The value is
        ``min over blocked squares S of dist(point, S)``, also ``min(...,`` distance to
        the map edge ``)``, exactly (up to floating-point rounding): every caller
        (the planner's edge clearance and constraints, the simulator's contact
        check, the MSD metric, start / goal checks, A*) reads this one function.
        Points inside a blocked cell or outside the map get 0.

        Each cell stores the few blocked squares that can be nearest to some point
        of it (:func:`_nearest_square_candidates`; one square for ~97 % of the
        cells of a typical map), so a lookup is one gather plus, for the cells
        with several candidates, a short minimum over them.

        Parameters
        ----------
        points : ndarray of shape (..., 2)
            World (x, y), metres.

        Returns
        -------
        clearance : ndarray of shape (...)
            Metres, >= 0.
        """
        points = np.asarray(points, dtype=float)
        if points.ndim == 1:
            return self.clearance_at(points[None])[0]
        return backend.get().static_clearance(points, self.clearance_table())

    def is_free(self, points: np.ndarray, radius: float = 0.0) -> np.ndarray:
        """Whether a disc of ``radius`` metres at each point touches no obstacle, shape (...)."""
        return self.clearance_at(points) > radius + 1e-9

    # --------------------------------------------------------------- factory
    @classmethod
    def from_array(cls, array: np.ndarray, resolution: float, *,
                   origin: tuple[float, ...] = (0.0, 0.0, 0.0), **metadata) -> GridMap:
        """Build a map from a boolean or numeric array whose row 0 is the lowest y.

        Booleans mean blocked (True) / free (False); numbers are occupancy
        percent (0..100, -1 unknown).
        """
        array = np.asarray(array)
        if array.dtype == bool:
            array = np.where(array, 100, 0).astype(np.int8)
        elif np.issubdtype(array.dtype, np.floating):
            if not np.all(np.isfinite(array)):
                raise MapError(f"{metadata.get('name') or 'map'}: occupancy contains NaN or inf")
            if np.any(array != np.round(array)):
                raise MapError(f"{metadata.get('name') or 'map'}: occupancy must be integers "
                               "in -1..100 (or booleans)")
            array = array.astype(np.int64)
        return cls(occupancy=array, resolution=resolution, origin=tuple(origin), **metadata)

    def with_metadata(self, **changes) -> GridMap:
        """A copy with other start / goal / name / obstacles (the grid is shared)."""
        kwargs = dict(occupancy=self.occupancy, resolution=self.resolution, origin=self.origin,
                      name=self.name, description=self.description, start=self.start,
                      goal=self.goal, moving_obstacles=self.moving_obstacles)
        kwargs.update(changes)
        copy = GridMap(**kwargs)
        if self._clearance_tables is not None and {"occupancy", "resolution",
                                                   "origin"}.isdisjoint(changes):
            object.__setattr__(copy, "_clearance_tables", self._clearance_tables)
        return copy


# ------------------------------------------------------------------------------------------
# Exact clearance: which blocked squares can be nearest to a point of a cell.
#
# Work in cell units on the framed grid (the map plus a ring of blocked cells): cell (i, j)
# is the unit square [j, j+1] x [i, i+1]; lattice vertex (i, j) is the point (j, i). U is
# the union of the blocked squares. Three facts make the candidate sets exact:
#
# 1. Star shape. If the square S is nearest to a point p (at q in S), it is also nearest
#    to every point of the segment [q, p]; for p in a free cell C that segment leaves C
#    through its boundary, so S is nearest to some point of one of C's four edges.
# 2. On a lattice line, say y = Y, the distance to U is the minimum of the vertical gap to
#    the nearest blocked square in the point's own column and of the distance to the
#    nearest blocked lattice vertex (a corner of a blocked square): a square whose column
#    does not contain x is nearest at one of its corners. Corners in vertex column k are
#    at best H_k = (vertical distance from Y to the nearest blocked vertex in that column)
#    away, so along the line the squared distance is min_k (x - k)^2 + H_k^2, a lower
#    envelope of parabolas with equal curvature: the winning k is non-decreasing in x.
#    The winners on the edge [c, c+1] therefore lie between the columns of the nearest
#    blocked vertices of its end points (the exact EDT of the vertex lattice gives those)
#    and each reaches the edge at no more than ((D(c) + D(c+1) + 1) / 2)^2 (the distance
#    is 1-Lipschitz), which removes the columns in between that cannot win.
# 3. Dominance. dist(p, S)^2 = gx(x)^2 + gy(y)^2 separates into an x and a y part, each
#    linear or zero over a cell, so "S' is at least as near as S at every point of C" is
#    min_x [gx_S^2 - gx_S'^2] + min_y [gy_S^2 - gy_S'^2] >= 0, evaluated in closed form;
#    squares dominated by the cell's best worst-case square are dropped.
# ------------------------------------------------------------------------------------------


def _nearest_blocked_1d(blocked: np.ndarray, axis: int) -> tuple[np.ndarray, np.ndarray]:
    """Index of the nearest blocked entry at or before / at or after each entry along axis.

    int32; missing ones are -1 (before) and ``blocked.shape[axis]`` (after).
    """
    length = blocked.shape[axis]
    shape = [1, 1]
    shape[axis] = length
    index = np.arange(length, dtype=np.int32).reshape(shape)
    before = np.maximum.accumulate(np.where(blocked, index, np.int32(-1)), axis=axis)
    after = np.flip(np.minimum.accumulate(np.flip(np.where(blocked, index, np.int32(length)),
                                                  axis), axis=axis), axis)
    return before, after


def _expand_ranges(low: np.ndarray, high: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every (range number, value) with ``low[r] <= value <= high[r]``, shape (P,) each."""
    length = high - low + 1
    owner = np.repeat(np.arange(len(low)), length)
    start = np.cumsum(length) - length
    return owner, np.arange(len(owner)) - np.repeat(start - low, length)


def _end_gaps(offset: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Gap, in cells, from the two ends of a cell's span to a span ``offset`` cells away.

    A point at u in [0, 1] across the cell is max(offset - u, u - offset - 1, 0) from the
    other span: linear and monotone in u (or 0), so squares of such gaps and their
    differences are extreme at u = 0 or u = 1.
    """
    return (np.maximum(np.maximum(offset, -offset - 1), 0),
            np.maximum(np.maximum(offset - 1, -offset), 0))


# Candidate pairs (and the arrays of the same length behind them) built at once: bounds the
# tables' working memory to a few hundred MB whatever the map's size.
_BLOCK_PAIRS = 1 << 20


def _nearest_square_candidates(framed: np.ndarray, *,
                               block_pairs: int = _BLOCK_PAIRS) -> tuple[np.ndarray, np.ndarray]:
    """For every cell of the framed grid, the blocked squares that can be nearest to a point.

    See the comment above: the union of each cell's candidates is exact, i.e.
    ``min over candidates of dist(p, S) == min over all blocked S of dist(p, S)`` for
    every point p of the cell (edges included).

    The per-vertex and per-line lookups are computed for the whole grid (a few arrays of
    its size); the candidates, whose count can be many times the cells', are generated,
    deduplicated and pruned a block of cell rows at a time (about ``block_pairs`` pairs
    each; a cell's candidates all come from its own row's edges and lines), so the working
    memory stays bounded. The result does not depend on the blocks.

    Parameters
    ----------
    framed : ndarray of shape (R, C), bool
        Blocked cells, with a blocked outer ring.
    block_pairs : int, keyword-only
        Candidate pairs generated per block (at least one row per block).

    Returns
    -------
    cell, square : ndarray of shape (P,), int
        Flat indices (row * C + col) of a cell and of one of its candidate squares,
        sorted by cell then square, without duplicates; every cell has at least one.
    """
    rows, cols = framed.shape
    vertex_blocked = np.zeros((rows + 1, cols + 1), dtype=bool)  # corners of blocked squares
    for di in (0, 1):
        for dj in (0, 1):
            vertex_blocked[di:di + rows, dj:dj + cols] |= framed
    vertex_distance, (near_row, near_col) = ndimage.distance_transform_edt(
        ~vertex_blocked, return_indices=True)
    lookups = {"vertex_distance": vertex_distance, "near_row": near_row, "near_col": near_col,
               "vertical": _nearest_blocked_1d(vertex_blocked, 0),  # along each vertex column
               "horizontal": _nearest_blocked_1d(vertex_blocked, 1),  # along each vertex row
               "cell_lines": (_nearest_blocked_1d(framed, 0), _nearest_blocked_1d(framed, 1))}
    del vertex_blocked
    # one blocked square owning each blocked vertex
    padded = np.pad(framed, 1)
    owner = np.full((rows + 1, cols + 1), -1, dtype=np.int32)
    vertex_row, vertex_col = np.mgrid[0:rows + 1, 0:cols + 1]
    for di in (0, 1):
        for dj in (0, 1):
            take = (owner < 0) & padded[di:di + rows + 1, dj:dj + cols + 1]
            owner[take] = ((vertex_row + di - 1) * cols + vertex_col + dj - 1)[take]
    del padded, vertex_row, vertex_col
    lookups["owner"] = owner
    # pairs each cell row adds: 4 line neighbours per cell, plus the expanded column
    # (row) ranges of its horizontal edges (the row's lower edge line) and vertical edges
    horizontal_pairs = near_col[:, -1] - near_col[:, 0] + cols  # sum of range lengths per line
    vertical_pairs = (near_row[1:] - near_row[:-1] + 1).sum(axis=1)
    row_pairs = 4 * cols + 2 * horizontal_pairs[:-1] + 2 * vertical_pairs
    cells, squares = [], []
    begin = 0
    while begin < rows:
        end = begin + 1 + int(np.searchsorted(np.cumsum(row_pairs[begin + 1:]),
                                              block_pairs - row_pairs[begin], side="right"))
        cell, square = _block_candidates(framed, begin, min(end, rows), lookups)
        cells.append(cell)
        squares.append(square)
        begin = end
    return np.concatenate(cells), np.concatenate(squares)


def _block_candidates(framed: np.ndarray, begin: int, end: int,
                      lookups: dict) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_nearest_square_candidates` for the cells of rows ``begin`` to ``end - 1``."""
    rows, cols = framed.shape
    vertex_distance, near_row, near_col = (lookups[name] for name in
                                           ("vertex_distance", "near_row", "near_col"))
    below, above = lookups["vertical"]
    left, right = lookups["horizontal"]
    owner = lookups["owner"]
    cells, squares = [], []
    # the nearest blocked square straight below / above / left / right, in the cell's column
    # or row (a gap perpendicular to a square's edge)
    cell_row, cell_col = np.mgrid[begin:end, 0:cols]
    flat = (cell_row * cols + cell_col).ravel()
    for (before, after), same, length in zip(lookups["cell_lines"], (cell_col, cell_row),
                                              (rows, cols), strict=True):
        for line in (before[begin:end], after[begin:end]):
            found = ((line >= 0) & (line < length)).ravel()
            square = (line * cols + same if same is cell_col else same * cols + line).ravel()
            cells.append(flat[found])
            squares.append(square[found])
    # the corner winners on each cell edge; horizontal edges first, then vertical ones
    for horizontal in (True, False):
        if horizontal:  # edge from vertex (line, k) to (line, k + 1); lines begin..end
            line, k = (a.ravel() for a in np.mgrid[begin:end + 1, 0:cols])
            ends = near_col[line, k], near_col[line, k + 1]
            reach = vertex_distance[line, k] + vertex_distance[line, k + 1]
        else:  # edge from vertex (k, line) to (k + 1, line); rows begin..end - 1
            k, line = (a.ravel() for a in np.mgrid[begin:end, 0:cols + 1])
            ends = near_row[k, line], near_row[k + 1, line]
            reach = vertex_distance[k, line] + vertex_distance[k + 1, line]
        bound_sq = ((reach + 1.0) / 2.0) ** 2
        edge, across = _expand_ranges(*ends)  # vertex columns (rows) that may win on the edge
        edge_line, edge_k = line[edge], k[edge]
        along = np.maximum(np.maximum(across - edge_k - 1, edge_k - across), 0)
        nearest = ((below, above) if horizontal else (left, right))
        for site in nearest:
            site_at = site[edge_line, across] if horizontal else site[across, edge_line]
            keep = (site_at >= 0) & (site_at <= (rows if horizontal else cols))
            keep &= along**2 + (site_at - edge_line) ** 2 <= bound_sq[edge] + 1e-9
            site_at = site_at[keep]
            square = owner[site_at, across[keep]] if horizontal else owner[across[keep], site_at]
            for side in (edge_line[keep] - 1, edge_line[keep]):  # the two cells sharing the edge
                if horizontal:  # cells of this block's rows only
                    inside = (side >= begin) & (side < end)
                else:
                    inside = (side >= 0) & (side < cols)
                along_k = edge_k[keep][inside]
                cells.append(side[inside] * cols + along_k if horizontal
                             else along_k * cols + side[inside])
                squares.append(square[inside])
    key = np.sort(np.concatenate(cells) * framed.size + np.concatenate(squares))
    key = key[np.r_[True, key[1:] != key[:-1]]]
    cell, square = key // framed.size, key % framed.size
    # drop the squares that the cell's best worst-case square dominates: the squared
    # distance is gx^2 + gy^2 with each part extreme at an end of the cell's span, so one
    # square is at least as near as another over the whole cell iff it is at its corners
    col_gaps = _end_gaps((square % cols - cell % cols).astype(np.int32))
    row_gaps = _end_gaps((square // cols - cell // cols).astype(np.int32))
    worst = np.maximum(*col_gaps) ** 2 + np.maximum(*row_gaps) ** 2
    first = np.flatnonzero(np.r_[True, cell[1:] != cell[:-1]])
    count = np.diff(np.r_[first, len(cell)])
    anchor = np.flatnonzero(worst == np.repeat(np.minimum.reduceat(worst, first), count))
    anchor = anchor[np.r_[True, cell[anchor][1:] != cell[anchor][:-1]]]  # first best per cell
    margin = np.zeros(len(cell), dtype=np.int64)  # min over the cell of d(S)^2 - d(anchor)^2
    for low, high in (col_gaps, row_gaps):
        anchor_low, anchor_high = np.repeat(low[anchor], count), np.repeat(high[anchor], count)
        margin += np.minimum(low**2 - anchor_low**2, high**2 - anchor_high**2)
    dominated = margin >= 0
    dominated[anchor] = False
    return cell[~dominated], square[~dominated]
