"""The clearance tables' candidate search as it was before it was split into row blocks
(issue 12): the whole framed grid at once. The tests' reference for
``mcdwa.maps.grid._nearest_square_candidates``, which must give the same arrays.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage


def _nearest_blocked_1d(blocked: np.ndarray, axis: int) -> tuple[np.ndarray, np.ndarray]:
    """Index of the nearest blocked entry at or before / at or after each entry along axis.

    Missing ones are -2**40 (before) and 2**40 (after).
    """
    shape = [1, 1]
    shape[axis] = blocked.shape[axis]
    index = np.arange(blocked.shape[axis]).reshape(shape)
    before = np.maximum.accumulate(np.where(blocked, index, -(1 << 40)), axis=axis)
    after = np.flip(np.minimum.accumulate(np.flip(np.where(blocked, index, 1 << 40), axis),
                                          axis=axis), axis)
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


def nearest_square_candidates_whole(framed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For every cell of the framed grid, the blocked squares that can be nearest to a point.

    See the comment above: the union of each cell's candidates is exact, i.e.
    ``min over candidates of dist(p, S) == min over all blocked S of dist(p, S)`` for
    every point p of the cell (edges included).

    Parameters
    ----------
    framed : ndarray of shape (R, C), bool
        Blocked cells, with a blocked outer ring.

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
    below, above = _nearest_blocked_1d(vertex_blocked, 0)  # along each vertex column
    left, right = _nearest_blocked_1d(vertex_blocked, 1)  # along each vertex row
    # one blocked square owning each blocked vertex
    padded = np.pad(framed, 1)
    owner = np.full((rows + 1, cols + 1), -1, dtype=np.int64)
    vertex_row, vertex_col = np.mgrid[0:rows + 1, 0:cols + 1]
    for di in (0, 1):
        for dj in (0, 1):
            take = (owner < 0) & padded[di:di + rows + 1, dj:dj + cols + 1]
            owner[take] = ((vertex_row + di - 1) * cols + vertex_col + dj - 1)[take]

    cells, squares = [], []
    # the nearest blocked square straight below / above / left / right, in the cell's column
    # or row (a gap perpendicular to a square's edge)
    cell_row, cell_col = np.mgrid[0:rows, 0:cols]
    flat = (cell_row * cols + cell_col).ravel()
    for before, after, same in (_nearest_blocked_1d(framed, 0) + (cell_col,),
                                _nearest_blocked_1d(framed, 1) + (cell_row,)):
        for line in (before, after):
            found = ((line >= 0) & (line < max(rows, cols))).ravel()
            square = (line * cols + same if same is cell_col else same * cols + line).ravel()
            cells.append(flat[found])
            squares.append(square[found])
    # the corner winners on each cell edge; horizontal edges first, then vertical ones
    for horizontal in (True, False):
        if horizontal:  # edge from vertex (line, k) to (line, k + 1)
            line, k = (a.ravel() for a in np.mgrid[0:rows + 1, 0:cols])
            ends = near_col[line, k], near_col[line, k + 1]
            reach = vertex_distance[line, k] + vertex_distance[line, k + 1]
        else:  # edge from vertex (k, line) to (k + 1, line)
            k, line = (a.ravel() for a in np.mgrid[0:rows, 0:cols + 1])
            ends = near_row[k, line], near_row[k + 1, line]
            reach = vertex_distance[k, line] + vertex_distance[k + 1, line]
        bound_sq = ((reach + 1.0) / 2.0) ** 2
        edge, across = _expand_ranges(*ends)  # vertex columns (rows) that may win on the edge
        edge_line, edge_k = line[edge], k[edge]
        along = np.maximum(np.maximum(across - edge_k - 1, edge_k - across), 0)
        nearest = ((below, above) if horizontal else (left, right))
        for site in nearest:
            site_at = site[edge_line, across] if horizontal else site[across, edge_line]
            keep = (site_at >= 0) & (site_at < (1 << 40))
            keep &= along**2 + (site_at - edge_line) ** 2 <= bound_sq[edge] + 1e-9
            site_at = site_at[keep]
            square = owner[site_at, across[keep]] if horizontal else owner[across[keep], site_at]
            for side in (edge_line[keep] - 1, edge_line[keep]):  # the two cells sharing the edge
                inside = (side >= 0) & (side < (rows if horizontal else cols))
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
