"""The primitives in vectorised numpy (always available; the reference of the numba ones).

Every function here has a twin of the same name and signature in
:mod:`mcdwa.backend.numba_impl`; see :mod:`mcdwa.backend`.
"""

from __future__ import annotations

import math

import numpy as np

from mcdwa.backend import ClearanceTable, OccupancyRows

NAME = "numpy"
BOX_SLACK = 1e-9  # m: a strip's edge crossings lie within rounding (~1e-15 m) of the vertices'
# x-range, so the polygon's x-range widened by this holds every strip's extent


def cumulative_sum(values: np.ndarray, out: np.ndarray) -> np.ndarray:
    """``np.cumsum(values, axis=1)`` bit for bit, one vectorised addition per step.

    Parameters
    ----------
    values, out : ndarray of shape (K, N), any layout

    Returns
    -------
    out, with ``out[:, i] = values[:, 0] + ... + values[:, i]``
    """
    steps, sums = values.T, out.T  # (N, K) views: row i is step i of every candidate
    sums[0] = steps[0]
    for previous, step, total in zip(sums[:-1], steps[1:], sums[1:], strict=True):
        np.add(previous, step, out=total)
    return out


def static_clearance(points: np.ndarray, table: ClearanceTable) -> np.ndarray:
    """Exact distance from each point to the nearest blocked square or the map edge, m.

    Parameters
    ----------
    points : ndarray of shape (..., 2), at least 2-D, any layout
    table : ClearanceTable

    Returns
    -------
    clearance : ndarray of shape (...), C order
    """
    x_min, y_min, x_max, y_max = table.bounds
    # C-ordered working arrays of shape (...), whatever the layout of the points (rollout
    # points are time-major); outside points project onto the map edge
    px = np.clip(points[..., 0], x_min, x_max, out=np.empty(points.shape[:-1]))
    py = np.clip(points[..., 1], y_min, y_max, out=np.empty(points.shape[:-1]))
    inverse = 1.0 / table.resolution
    framed_cols = table.framed_cols
    # rows/cols of clipped points lie inside the framed grid (+1: the frame ring)
    flat = ((py - y_min) * inverse).astype(np.intp)
    flat *= framed_cols
    flat += ((px - x_min) * inverse).astype(np.intp)
    flat += framed_cols + 1
    distance_sq = _square_distance_sq(table.corner_x[flat], table.corner_y[flat], px, py,
                                      table.resolution)
    extra_count = table.extra_count
    several = np.flatnonzero(extra_count[flat])
    if len(several):  # cells with more candidates: minimum over the rest of them
        cells = flat.ravel()[several]
        count = extra_count[cells]
        owner = np.repeat(several, count)
        run_start = np.cumsum(count) - count
        index = (np.arange(len(owner)) - np.repeat(run_start, count)
                 + np.repeat(table.extra_start[cells], count))
        other_sq = _square_distance_sq(table.extra_x[index], table.extra_y[index],
                                       px.ravel()[owner], py.ravel()[owner], table.resolution)
        flat_sq = distance_sq.ravel()  # a view: C-ordered
        flat_sq[several] = np.minimum(flat_sq[several], np.minimum.reduceat(other_sq, run_start))
    return np.sqrt(distance_sq, out=distance_sq)


def _square_distance_sq(corner_x: np.ndarray, corner_y: np.ndarray, px: np.ndarray,
                        py: np.ndarray, resolution: float) -> np.ndarray:
    """Squared distance from points to the squares with these lower-left corners, m².

    The gathered corner arrays are overwritten (scratch).
    """
    gaps = []
    for corner, p in ((corner_x, px), (corner_y, py)):
        gap = np.subtract(corner, p, out=corner)  # > 0: the point is before the square
        beyond = np.negative(gap)
        beyond -= resolution  # > 0: the point is past the square
        np.maximum(gap, beyond, out=gap)
        np.maximum(gap, 0.0, out=gap)
        gap *= gap
        gaps.append(gap)
    gaps[0] += gaps[1]
    return gaps[0]


def clearance(points: np.ndarray, table: ClearanceTable, centre_x: np.ndarray,
              centre_y: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """Distance from each point to the nearest blocked square, the map edge or disc edge, m.

    Parameters
    ----------
    points : ndarray of shape (A, B, 2); column b is seen at the discs' b-th positions
    table : ClearanceTable
    centre_x, centre_y : ndarray of shape (B, J), the disc centres for each column, m
    radius : ndarray of shape (J,), m

    Returns
    -------
    clearance : ndarray of shape (A, B), negative inside a disc
    """
    distance = static_clearance(points, table)
    x, y = points[..., 0], points[..., 1]
    for j in range(len(radius)):  # J is small; A x B is not
        np.minimum(distance, _disc_gap(x, y, centre_x[:, j], centre_y[:, j], radius[j]),
                   out=distance)
    return distance


def _disc_gap(x: np.ndarray, y: np.ndarray, centre_x: np.ndarray | float,
              centre_y: np.ndarray | float, radius: np.ndarray | float) -> np.ndarray:
    """The moving-disc distance, written once (with its numba twin):
    ``sqrt((x - cx)² + (y - cy)²) - r``, negative inside the disc; arrays broadcast."""
    gap_sq = np.square(x - centre_x)  # then the squared centre distance
    gap_sq += np.square(y - centre_y)
    gap = np.sqrt(gap_sq, out=gap_sq)
    gap -= radius
    return gap


def segment_bound(start: np.ndarray, ends: np.ndarray, table: ClearanceTable,
                  discs: np.ndarray, duration: float) -> np.ndarray:
    """A lower bound of the clearance along the straight segments from ``start`` (2,) to
    each of ``ends`` (K, 2), driven within ``duration`` s, (K,), m: the smallest of
    ``(s0 + s1 - L) / 2`` (static clearance, 1-Lipschitz) and, for each disc of ``discs``
    (J, 5) [x, y, vx, vy, r], ``(f0 + f1 - L) / 2 - |v| duration`` (its edge distances now,
    less the most it can move); see :meth:`mcdwa.world.World.segment_bound`."""
    count = len(ends)
    points = np.empty((count + 1, 2))  # the ends, then the start: one lookup for all
    points[:count] = ends
    points[count] = start
    gap_x, gap_y = points[:count, 0] - start[0], points[:count, 1] - start[1]
    length = np.sqrt(gap_x * gap_x + gap_y * gap_y)
    static = static_clearance(points, table)
    bound = static[:count]
    bound += static[count]
    bound -= length
    bound *= 0.5
    if len(discs):
        column = discs[:, :, None]  # (J, 5, 1): the rows below run along the points
        gap = _disc_gap(points[:, 0], points[:, 1], column[:, 0], column[:, 1], column[:, 4])
        gap, here = gap[:, :count], gap[:, count:]  # (J, K), (J, 1)
        gap += here
        gap -= length
        gap *= 0.5
        gap -= np.sqrt(column[:, 2] * column[:, 2] + column[:, 3] * column[:, 3]) * duration
        np.minimum(bound, gap.min(axis=0), out=bound)
    return bound


def polyline_distance(points: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """Distance of each point to the polyline through ``vertices`` (S+1, 2), S >= 1, m.

    The segments are visited in turn, each over all points at once, keeping the running
    minimum, so the working arrays stay of shape (...).

    Parameters
    ----------
    points : ndarray of shape (..., 2)
    vertices : ndarray of shape (S+1, 2)

    Returns
    -------
    distance : ndarray of shape (...), laid out like the points
    """
    px, py = points[..., 0], points[..., 1]  # (...)
    nearest_sq = None
    t, scratch = np.empty_like(px), np.empty_like(px)  # (...), laid out like the points
    for (ax, ay), (bx, by) in zip(vertices[:-1].tolist(), vertices[1:].tolist(), strict=True):
        ux, uy = bx - ax, by - ay
        length_sq = max(ux * ux + uy * uy, 1e-18)
        ex, ey = px - ax, py - ay  # offsets from the segment start, then from the foot point
        np.multiply(ex, ux, out=t)  # t = clip((e · u) / |u|², 0, 1), in place
        t += np.multiply(ey, uy, out=scratch)
        t /= length_sq
        np.clip(t, 0.0, 1.0, out=t)
        ex -= np.multiply(t, ux, out=scratch)
        ey -= np.multiply(t, uy, out=scratch)
        ex *= ex
        ey *= ey
        ex += ey  # squared distance to this segment
        nearest_sq = ex if nearest_sq is None else np.minimum(nearest_sq, ex, out=nearest_sq)
    return np.sqrt(nearest_sq, out=nearest_sq)


def project_onto_polyline(points: np.ndarray,
                          vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance of each point (..., 2) to the polyline through ``vertices`` (S+1, 2) and the
    arc length of its nearest point, each of shape (...), m
    (:func:`mcdwa.geometry.project_onto_polyline`); the first of equal minima wins."""
    px, py = points[..., 0, None], points[..., 1, None]  # (..., 1)
    ax, ay = vertices[:-1, 0], vertices[:-1, 1]  # (S,)
    ux, uy = vertices[1:, 0] - ax, vertices[1:, 1] - ay
    length_sq = np.maximum(ux * ux + uy * uy, 1e-18)
    t = np.clip(((px - ax) * ux + (py - ay) * uy) / length_sq, 0.0, 1.0)  # (..., S)
    ex, ey = px - ax - t * ux, py - ay - t * uy
    distance_sq = ex * ex + ey * ey
    nearest = np.argmin(distance_sq, axis=-1)[..., None]
    start_arc = np.concatenate([[0.0], np.cumsum(np.sqrt(length_sq))[:-1]])
    arc = start_arc + t * np.sqrt(length_sq)
    return (np.sqrt(np.take_along_axis(distance_sq, nearest, axis=-1)[..., 0]),
            np.take_along_axis(arc, nearest, axis=-1)[..., 0])


def curvature_ratio(x: np.ndarray, y: np.ndarray, y_only: bool, eps: float) -> np.ndarray:
    """Per-point bend over squared step of every rollout (Eq. 12's summand), 1/m.

    Parameters
    ----------
    x, y : ndarray of shape (K, N), the rollout points 1..N
    y_only : bool
        True: ``|Δ²y| / (|d_i|² + eps)`` (the paper's formula); False: the part of the
        second difference across the motion, ``|d_i × d_{i+1}| / |d_i| / (|d_i|² + eps)``.
    eps : float, m²

    Returns
    -------
    ratio : ndarray of shape (K, N-2)
    """
    step_x, step_y = x[:, 1:] - x[:, :-1], y[:, 1:] - y[:, :-1]  # (K, N-1)
    before_x, before_y = step_x[:, :-1], step_y[:, :-1]  # d_i, (K, N-2)
    denominator = before_x * before_x + before_y * before_y + eps
    if y_only:
        bend = np.abs(step_y[:, 1:] - before_y)
    else:  # |d_i × d_{i+1}| / |d_i|
        cross = before_x * step_y[:, 1:] - before_y * step_x[:, 1:]
        bend = np.abs(cross) / np.sqrt(denominator)
    return bend / denominator


def braking_slack_arc(v: np.ndarray, edge_clearance: np.ndarray, lengths: np.ndarray,
                      arc: np.ndarray, threshold: float, dt: float,
                      accel_max: float) -> np.ndarray:
    """V_safe's arc reading: free distance to the first conflict minus the stopping need, m.

    Parameters
    ----------
    v : ndarray of shape (K,), the command held in the first period, m/s
    edge_clearance : ndarray of shape (K, N+1), m
    lengths, arc : ndarray of shape (K, N), distance driven in each period and to points
        1..N, m
    threshold : float, the clearance below which a point is a conflict, m
    dt, accel_max : float, s and m/s²

    Returns
    -------
    slack : ndarray of shape (K,), see :func:`mcdwa.dwa.window.braking_slack`
    """
    conflict = edge_clearance[:, 1:] < threshold  # (K, N)
    first = np.argmax(conflict, axis=1)  # the first conflict, or 0 when there is none
    rows = np.arange(len(v))
    has_conflict = conflict[rows, first]
    first += 1  # rollout index of the first conflict point
    before, after = edge_clearance[rows, first - 1], edge_clearance[rows, first]
    fraction = np.clip((before - threshold) / np.maximum(before - after, 1e-12), 0.0, 1.0)
    previous = np.where(first >= 2, arc[rows, first - 2], 0.0)  # distance to point first-1
    to_conflict = previous + fraction * lengths[rows, first - 1]
    free_end = arc[:, -1] + np.maximum(edge_clearance[:, -1] - threshold, 0.0)
    available = np.where(has_conflict, to_conflict, free_end)
    return available - (np.abs(v) * dt + v**2 / (2.0 * accel_max))


def ramp_sequence(state: np.ndarray, targets: np.ndarray, dt: float,
                  accel_limits: tuple[float, float], v: np.ndarray,
                  yaw_rate: np.ndarray) -> None:
    """Velocities ramping from the current ones toward each target at the limits.

    ``v[:, i] = v0 + clip(target - v0, -a (i+1) dt, a (i+1) dt)``, the same for the yaw rate.

    Parameters
    ----------
    state : ndarray of shape (5,), [x, y, yaw, v0, yaw_rate0]
    targets : ndarray of shape (K, 2), [v, yaw_rate]
    accel_limits : (a_max, yaw_accel_max), m/s², rad/s²
    v, yaw_rate : ndarray of shape (K, N), written: the velocity held in each period
    """
    elapsed = dt * np.arange(1, v.shape[1] + 1)[None, :]  # (1, N)
    reach_v, reach_w = accel_limits[0] * elapsed, accel_limits[1] * elapsed  # (1, N)
    # current + (target - current) clamped to ±reach, written straight into the views
    np.maximum(targets[:, :1] - state[3], -reach_v, out=v)
    np.minimum(v, reach_v, out=v)
    v += state[3]
    np.maximum(targets[:, 1:] - state[4], -reach_w, out=yaw_rate)
    np.minimum(yaw_rate, reach_w, out=yaw_rate)
    yaw_rate += state[4]


def unicycle(state: np.ndarray, v: np.ndarray, yaw_rate: np.ndarray, dt: float,
             x: np.ndarray, y: np.ndarray, yaw: np.ndarray) -> None:
    """Integrate the unicycle (Euler) over each candidate's velocity sequence.

    ``yaw[i] = yaw0 + Σ_{j<=i} ω_j dt``; ``x[i] = x0 + Σ_{j<=i} v_j cos(θ_j) dt`` (y with
    sin), θ_j the yaw at the start of period j. The first period's cos / sin are those of
    the current yaw in float64 (``math.cos``), the same numbers a one-period step (the
    simulator) uses; the later periods' are float32 (~5x faster, a 20-period rollout moves
    by < 1 µm).

    Parameters
    ----------
    state : ndarray of shape (5,), [x0, y0, yaw0, ...]
    v, yaw_rate : ndarray of shape (K, N), the velocity held in each period
    x, y, yaw : ndarray of shape (K, N), written: the pose after each period
    """
    distance_x, distance_y = np.empty_like(v), np.empty_like(v)  # (K, N), laid out like v
    np.multiply(v[:, :1], math.cos(state[2]), out=distance_x[:, :1])
    np.multiply(v[:, :1], math.sin(state[2]), out=distance_y[:, :1])
    cumulative_sum(yaw_rate * dt, yaw)
    yaw += state[2]
    heading = yaw[:, :-1].astype(np.float32)  # the yaw at the start of periods 1..N-1
    np.multiply(v[:, 1:], np.cos(heading), out=distance_x[:, 1:])
    np.multiply(v[:, 1:], np.sin(heading), out=distance_y[:, 1:])
    distance_x *= dt
    distance_y *= dt
    cumulative_sum(distance_x, x)
    x += state[0]
    cumulative_sum(distance_y, y)
    y += state[1]


# ------------------------------------------------------------------ polygon footprint
TINY = float(np.nextafter(0.0, 1.0))  # the margin of a pose that is free but closer than
# the smallest offset level: > 0 (admissible), and no claim about the distance


def footprint_margin(x: np.ndarray, y: np.ndarray, cos_yaw: np.ndarray, sin_yaw: np.ndarray,
                     centre: np.ndarray, polygons: np.ndarray, offsets: np.ndarray,
                     inscribed: float, circumscribed: float,
                     rows: OccupancyRows) -> np.ndarray:
    """Static margin of a convex polygon robot at each pose, m: >= 0 exactly where the
    polygon overlaps no blocked cell (as a closed square, positive area) and stays on the
    map; see :meth:`mcdwa.world.World.footprint_clearance`.

    - centre clearance ``c >= circumscribed``: ``c - circumscribed`` (the disc around the
      polygon is free; a lower bound of the polygon's distance);
    - ``c < inscribed``: ``c - inscribed`` < 0 (an obstacle inside the inscribed disc);
    - in between, the exact test (:func:`_overlaps`): a collision gives
      ``c - circumscribed`` < 0; a free pose the largest offset ``offsets[k]`` whose
      polygon ``polygons[k]`` (edges moved out by that distance) is free too, found by
      bisection: a lower bound of the distance to the nearest blocked cell within a factor
      of 2; :data:`TINY` when only the polygon itself is free.

    Parameters
    ----------
    x, y, cos_yaw, sin_yaw, centre : ndarray of shape (M,)
        Poses (m, and the cosine / sine of the yaw) and their centre clearance
        (:meth:`mcdwa.maps.grid.GridMap.clearance_at`), m.
    polygons : ndarray of shape (L + 1, P, 2)
        The polygon (robot frame, counter-clockwise) and its offset copies, by increasing
        offset; ``offsets`` (L + 1,) starts with 0.
    inscribed, circumscribed : float, m
    rows : OccupancyRows

    Returns
    -------
    margin : ndarray of shape (M,)
    """
    margin = centre - circumscribed
    inner = centre < inscribed
    margin[inner] = centre[inner] - inscribed
    band = np.flatnonzero(~inner & (centre < circumscribed))
    if not len(band):
        return margin
    bx, by, bc, bs = x[band], y[band], cos_yaw[band], sin_yaw[band]
    hit = _overlaps(bx, by, bc, bs, np.broadcast_to(polygons[0], (len(band),
                                                                   *polygons.shape[1:])), rows)
    free = np.flatnonzero(~hit)
    low = np.zeros(len(free), dtype=np.intp)  # the largest level known free
    high = np.full(len(free), len(polygons), dtype=np.intp)  # the smallest known in contact
    while True:
        active = np.flatnonzero(high - low > 1)
        if not len(active):
            break
        middle = (low[active] + high[active]) // 2
        poses = free[active]
        contact = _overlaps(bx[poses], by[poses], bc[poses], bs[poses], polygons[middle], rows)
        high[active[contact]] = middle[contact]
        low[active[~contact]] = middle[~contact]
    margin[band[free]] = np.where(low > 0, offsets[low], TINY)
    return margin


def _overlaps(x: np.ndarray, y: np.ndarray, cos_yaw: np.ndarray, sin_yaw: np.ndarray,
              polygons: np.ndarray, rows: OccupancyRows) -> np.ndarray:
    """Whether each posed convex polygon overlaps a blocked framed cell with positive area.

    Row by row of the framed grid: the polygon's part in the row's strip is convex, its
    x-extent [L, R] is spanned by its vertices in the strip and its edges' crossings of the
    strip's two lines; it overlaps a cell of the row with positive area iff the open
    intervals (L, R) and the cell's x-range intersect (a convex body is more than a point
    above every interior point of its projection), so the row's blocked cells of columns
    ``floor((L - x0) / res) .. ceil((R - x0) / res) - 1`` are counted from the prefix sums.
    Those columns lie inside the bounding box's (the polygon's x-range widened by
    :data:`BOX_SLACK`), so a polygon whose box holds no blocked cell (four reads of the
    summed-area table) is answered without the strips.

    Parameters
    ----------
    x, y, cos_yaw, sin_yaw : ndarray of shape (M,)
    polygons : ndarray of shape (M, P, 2), robot frame

    Returns
    -------
    overlaps : ndarray of shape (M,), bool
    """
    count = len(x)
    if not count:
        return np.zeros(0, dtype=bool)
    px, py = polygons[..., 0], polygons[..., 1]  # (M, P)
    vx = x[:, None] + (cos_yaw[:, None] * px - sin_yaw[:, None] * py)
    vy = y[:, None] + (sin_yaw[:, None] * px + cos_yaw[:, None] * py)
    res, prefix = rows.resolution, rows.prefix
    height, width = prefix.shape[0], prefix.shape[1] - 1
    low_y, high_y = vy.min(axis=1), vy.max(axis=1)
    first = np.clip(np.floor((low_y - rows.origin_y) / res), 0, height - 1).astype(np.intp)
    last = np.clip(np.ceil((high_y - rows.origin_y) / res) - 1, 0, height - 1).astype(np.intp)
    # Pre-check: a polygon whose bounding box (widened by BOX_SLACK) holds no blocked cell
    # overlaps none; every strip's columns lie inside the box's, so the answer is the same.
    box_first = np.clip(np.floor((vx.min(axis=1) - BOX_SLACK - rows.origin_x) / res), 0,
                        width - 1).astype(np.intp)
    box_last = np.clip(np.ceil((vx.max(axis=1) + BOX_SLACK - rows.origin_x) / res) - 1, 0,
                       width - 1).astype(np.intp)
    area = rows.area
    in_box = np.where(box_first <= box_last,
                      area[last + 1, box_last + 1] - area[first, box_last + 1]
                      - area[last + 1, box_first] + area[first, box_first], 0)
    near = np.flatnonzero(in_box > 0)
    result = np.zeros(count, dtype=bool)
    if not len(near):
        return result
    vx, vy, low_y, high_y, first, last = (a[near] for a in (vx, vy, low_y, high_y, first,
                                                             last))
    spans = np.arange(int((last - first).max()) + 1)
    row = first[:, None] + spans[None]  # (M, S)
    valid = row <= last[:, None]
    bottom = np.maximum(rows.origin_y + row * res, low_y[:, None])  # (M, S)
    top = np.minimum(rows.origin_y + (row + 1) * res, high_y[:, None])
    wx, wy = vx[:, None, :], vy[:, None, :]  # (M, 1, P)
    in_strip = (wy >= bottom[..., None]) & (wy <= top[..., None])  # (M, S, P)
    left = np.where(in_strip, wx, np.inf).min(axis=2)
    right = np.where(in_strip, wx, -np.inf).max(axis=2)
    qx, qy = np.roll(vx, -1, axis=1)[:, None, :], np.roll(vy, -1, axis=1)[:, None, :]
    lower, upper = np.minimum(wy, qy), np.maximum(wy, qy)
    sloped = wy != qy
    rise = np.where(sloped, qy - wy, 1.0)
    for line in (bottom, top):
        level = line[..., None]
        crosses = sloped & (level >= lower) & (level <= upper)
        at = wx + (level - wy) * (qx - wx) / rise
        np.minimum(left, np.where(crosses, at, np.inf).min(axis=2), out=left)
        np.maximum(right, np.where(crosses, at, -np.inf).max(axis=2), out=right)
    ok = valid & (left <= right)
    left, right = np.where(ok, left, rows.origin_x), np.where(ok, right, rows.origin_x)
    col_first = np.clip(np.floor((left - rows.origin_x) / res), 0, width - 1).astype(np.intp)
    col_last = np.clip(np.ceil((right - rows.origin_x) / res) - 1, 0,
                       width - 1).astype(np.intp)
    ok &= col_first <= col_last
    row = np.where(ok, row, 0)
    blocked = prefix[row, col_last + 1] - prefix[row, col_first]
    result[near] = (ok & (blocked > 0)).any(axis=1)
    return result


def footprint_disc_gap(x: np.ndarray, y: np.ndarray, cos_yaw: np.ndarray, sin_yaw: np.ndarray,
                       polygon: np.ndarray, centre_x: np.ndarray, centre_y: np.ndarray,
                       radius: np.ndarray) -> np.ndarray:
    """Signed distance from a convex polygon robot to the nearest moving disc, m.

    Each disc's centre is taken into the robot frame; its distance to the polygon is the
    smallest distance to an edge, negated when the centre is inside (strictly left of every
    counter-clockwise edge); the disc's radius is subtracted. Negative: overlap.

    Parameters
    ----------
    x, y, cos_yaw, sin_yaw : ndarray of shape (A, B), poses
    polygon : ndarray of shape (P, 2), robot frame, counter-clockwise
    centre_x, centre_y : ndarray of shape (B, J), the disc centres for each column, m
    radius : ndarray of shape (J,), m

    Returns
    -------
    gap : ndarray of shape (A, B); +inf without discs
    """
    best = np.full(x.shape, np.inf)
    ax, ay = polygon[:, 0], polygon[:, 1]
    ux, uy = np.roll(ax, -1) - ax, np.roll(ay, -1) - ay
    length_sq = ux * ux + uy * uy
    for j in range(len(radius)):
        dx, dy = centre_x[:, j] - x, centre_y[:, j] - y  # (A, B)
        qx = cos_yaw * dx + sin_yaw * dy  # the centre in the robot frame
        qy = cos_yaw * dy - sin_yaw * dx
        nearest_sq = np.full(x.shape, np.inf)
        inside = np.ones(x.shape, dtype=bool)
        for i in range(len(ax)):
            ex, ey = qx - ax[i], qy - ay[i]
            inside &= ux[i] * ey - uy[i] * ex > 0.0
            t = np.clip((ex * ux[i] + ey * uy[i]) / length_sq[i], 0.0, 1.0)
            fx, fy = ex - t * ux[i], ey - t * uy[i]
            np.minimum(nearest_sq, fx * fx + fy * fy, out=nearest_sq)
        distance = np.sqrt(nearest_sq)
        gap = np.where(inside, -distance, distance) - radius[j]
        np.minimum(best, gap, out=best)
    return best


def _crossings(start: float, origin: float, resolution: float, direction: np.ndarray,
               count: int) -> tuple[np.ndarray, np.ndarray]:
    """The first ``count`` grid lines a ray crosses along one axis: their parameters t
    (distance along the ray, m; inf where the ray is parallel) and the index of the cell
    entered along that axis, each ndarray of shape (B, count)."""
    cell = math.floor((start - origin) / resolution)
    step = np.where(direction > 0, 1, -1)[:, None]  # (B, 1)
    k = np.arange(count)[None, :]
    line = cell + (direction > 0)[:, None] + step * k  # (B, count) grid-line indices
    with np.errstate(divide="ignore", invalid="ignore"):
        t = ((origin + line * resolution) - start) / direction[:, None]
    t = np.where(direction[:, None] == 0.0, np.inf, t)
    return t, line - (direction <= 0)[:, None]


def raycast(blocked: np.ndarray, origin_x: float, origin_y: float, resolution: float,
            x: float, y: float, cos: np.ndarray, sin: np.ndarray, hit_limits: np.ndarray,
            clear_limits: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cast beams from (x, y) over a grid: the first blocked cell each one enters, and the
    cells each one passes through.

    A beam walks the cells its ray enters, in order of the distance t at which it enters
    them (the grid lines it crosses: t = (line - start) / direction along each axis; the
    cell entered across a vertical line is the line's, its row is floor of y there, and
    likewise across a horizontal line). Leaving the grid counts as a hit of no cell (the
    map edge is a wall, as for :class:`mcdwa.maps.grid.GridMap`).

    Parameters
    ----------
    blocked : ndarray of shape (H, W), bool
        Row 0 is the lowest y (GridMap layout).
    origin_x, origin_y, resolution : float
        Lower-left corner of cell (0, 0) and the cell size, m.
    x, y : float
        The sensor, m; inside the grid.
    cos, sin : ndarray of shape (B,)
        Each beam's direction (unit vector).
    hit_limits : ndarray of shape (B,)
        How far each beam looks for a blocked cell, m.
    clear_limits : ndarray of shape (B,)
        How far each beam marks the cells it passes through, m.

    Returns
    -------
    hit_range : ndarray of shape (B,)
        t of the first blocked cell (or of the map edge) within the beam's hit limit, m;
        inf if none.
    hit_cell : ndarray of shape (B,), intp
        Its flat index (row * W + col); -1 for none or for the map edge.
    passed : ndarray of shape (H, W), bool
        The cells some beam entered at t <= min(hit_range, clear_limit), the sensor's own
        cell included.
    """
    rows, cols = blocked.shape
    reach = float(max(np.max(hit_limits, initial=0.0), np.max(clear_limits, initial=0.0)))
    count = int(math.ceil(reach / resolution)) + 2
    t_x, col_x = _crossings(x, origin_x, resolution, cos, count)
    t_y, row_y = _crossings(y, origin_y, resolution, sin, count)
    with np.errstate(invalid="ignore"):
        row_x = np.floor(((y + t_x * sin[:, None]) - origin_y) / resolution)
        col_y = np.floor(((x + t_y * cos[:, None]) - origin_x) / resolution)
    t = np.concatenate([t_x, t_y], axis=1)  # (B, 2 count)
    row = np.concatenate([np.where(np.isfinite(t_x), row_x, -1), row_y], axis=1)
    col = np.concatenate([col_x, np.where(np.isfinite(t_y), col_y, -1)], axis=1)
    row = np.nan_to_num(row, nan=-1.0).astype(np.intp)
    col = np.nan_to_num(col, nan=-1.0).astype(np.intp)
    inside = (row >= 0) & (row < rows) & (col >= 0) & (col < cols)
    flat = np.where(inside, row * cols + col, -1)
    wall = ~inside | blocked.ravel()[np.where(inside, flat, 0)]
    candidate = np.where(wall & (t <= hit_limits[:, None]), t, np.inf)
    first = np.argmin(candidate, axis=1)
    beams = np.arange(len(cos))
    hit_range = candidate[beams, first]
    hit_cell = np.where(np.isfinite(hit_range), flat[beams, first], -1)
    passed = np.zeros(rows * cols, dtype=bool)
    own = math.floor((y - origin_y) / resolution) * cols + math.floor((x - origin_x) / resolution)
    passed[own] = True
    through = inside & (t <= np.minimum(hit_range, clear_limits)[:, None])
    passed[flat[through]] = True
    return hit_range, hit_cell, passed.reshape(rows, cols)


# ------------------------------------------------------------------ MPPI
def clamp_accelerations(state: np.ndarray, v: np.ndarray, yaw_rate: np.ndarray, dt: float,
                        limits: tuple[float, float, float, float]) -> None:
    """Each period's velocity clamped to one period of acceleration from the previous one.

    ``v[:, i] = min(max(v[:, i], v[:, i-1] + a_min dt), v[:, i-1] + a_max dt)``, with
    ``v[:, -1]`` the state's v (the yaw rate likewise with α_min, α_max): Nav2 MPPI's
    ``MotionModel::predict``, in place and in order (each clamped value bounds the next).

    Parameters
    ----------
    state : ndarray of shape (5,), [x, y, yaw, v0, yaw_rate0]
    v, yaw_rate : ndarray of shape (K, N), changed in place
    limits : (a_min, a_max, α_min, α_max), m/s², rad/s²; a_min, α_min <= 0
    """
    a_min, a_max, alpha_min, alpha_max = limits
    for values, current, low, high in ((v, float(state[3]), a_min * dt, a_max * dt),
                                       (yaw_rate, float(state[4]), alpha_min * dt,
                                        alpha_max * dt)):
        previous = np.full(values.shape[0], current)
        for i in range(values.shape[1]):  # N is small; K is not
            column = values[:, i]
            np.maximum(column, previous + low, out=column)
            np.minimum(column, previous + high, out=column)
            previous = column


def sum_before_first(values: np.ndarray, stop: np.ndarray, out: np.ndarray) -> np.ndarray:
    """Each row's sum of ``values`` before its first ``stop`` (all of it without one).

    The additions run in column order and end at the first stop (MPPI's Cost and
    Obstacles critics: a trajectory's cost stops growing at its first colliding point).

    Parameters
    ----------
    values : ndarray of shape (K, S)
    stop : ndarray of shape (K, S), bool
    out : ndarray of shape (K,), written: the sums

    Returns
    -------
    stopped : ndarray of shape (K,), bool, whether the row has a stop
    """
    going = np.ones(len(values), dtype=bool)
    out[:] = 0.0
    for s in range(values.shape[1]):  # S is small; K is not
        np.logical_and(going, ~stop[:, s], out=going)
        np.add(out, values[:, s], out=out, where=going)
    return ~going


def path_align(px: np.ndarray, py: np.ndarray, path_x: np.ndarray, path_y: np.ndarray,
               distances: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Nav2 MPPI's PathAlignCritic per sample (``path_align_critic.cpp``).

    Walking each trajectory's points 1..S-1, the integrated distance along it picks the
    path point of nearest integrated distance (``utils::findClosestPathPt``, searching
    forward from the last one); the result is the mean distance from the trajectory
    points to their path points, over the points whose path point is valid (0 if none).

    Parameters
    ----------
    px, py : ndarray of shape (K, S), the (strided) trajectory points, m
    path_x, path_y : ndarray of shape (P,), the path points, m
    distances : ndarray of shape (P,), their integrated distance along the path, m
    valid : ndarray of shape (P,), bool

    Returns
    -------
    mean_distance : ndarray of shape (K,), m
    """
    size = distances.shape[0]
    travelled = np.zeros(px.shape[0])
    summed = np.zeros(px.shape[0])
    count = np.zeros(px.shape[0], dtype=np.int64)
    index = np.zeros(px.shape[0], dtype=np.int64)
    for s in range(1, px.shape[1]):
        dx = px[:, s] - px[:, s - 1]
        dy = py[:, s] - py[:, s - 1]
        travelled += np.sqrt(dx * dx + dy * dy)
        # findClosestPathPt, vectorised: the first point beyond `travelled` after `index`
        first = np.maximum(np.searchsorted(distances, travelled, side="right"), index + 1)
        beyond = first >= size
        first = np.minimum(first, size - 1)
        previous = distances[first - 1]
        nearer_before = travelled - previous < distances[first] - travelled
        index = np.where(beyond, size - 1, np.where(nearer_before, first - 1, first))
        use = valid[index]
        ex = path_x[index] - px[:, s]
        ey = path_y[index] - py[:, s]
        np.add(summed, np.sqrt(ex * ex + ey * ey), out=summed, where=use)
        count += use
    return np.where(count > 0, summed / np.maximum(count, 1), 0.0)


def savitzky_golay(sequence: np.ndarray, history: np.ndarray,
                   coefficients: np.ndarray) -> None:
    """Nav2's ``utils::savitskyGolayFilter`` of one control axis, in place and in order.

    Each filtered value feeds the next window; the window's left end is padded with
    ``history``, its right end with the control before the last; the last control is not
    filtered; a sequence of fewer than 21 controls is left alone. A sequential recursion
    over T ~ 56 values: plain Python floats here (the same IEEE operations as numba's).

    Parameters
    ----------
    sequence : ndarray of shape (T,), changed in place
    history : ndarray of shape (4,), the previous commands, oldest first
    coefficients : ndarray of shape (9,), the filter taps
    """
    last = sequence.shape[0] - 1
    if last < 20:
        return
    values, past, taps = sequence.tolist(), history.tolist(), coefficients.tolist()
    for index in range(last):
        total = 0.0
        for offset in range(9):
            j = index + offset - 4
            total += (past[4 + j] if j < 0 else values[min(j, last - 1)]) * taps[offset]
        values[index] = total
    sequence[:] = values


# ------------------------------------------------------- the cycle's per-candidate reductions
def row_mean(values: np.ndarray) -> np.ndarray:
    """Mean over axis 1 in numpy's pairwise order whatever the memory layout, (K, M) -> (K,).

    numpy sums a strided axis sequentially but a contiguous one pairwise; the copy to C
    order keeps the pairwise order, so a score never depends on its input's layout.
    """
    return np.ascontiguousarray(values).mean(axis=1)


def polyline_turns(direction: np.ndarray, moving: np.ndarray, tolerance: float) -> np.ndarray:
    """Which vertices of a polyline to keep: its ends, and every interior one where the
    direction turns by more than ``tolerance`` or a segment beside it has no length.

    Parameters
    ----------
    direction : ndarray of shape (S,), each segment's direction, rad
    moving : ndarray of shape (S,), bool, the segment has a length
    tolerance : float, rad

    Returns
    -------
    keep : ndarray of shape (S+1,), bool
    """
    turn = np.abs((np.diff(direction) + np.pi) % (2.0 * np.pi) - np.pi)
    keep_inner = (turn > tolerance) | ~moving[:-1] | ~moving[1:]
    return np.concatenate([[True], keep_inner, [True]])


def limit_margin(v: np.ndarray, yaw_rate: np.ndarray, limits: tuple[float, ...],
                 tolerance: float) -> np.ndarray:
    """V_kin's margin: ``min((v - v_lo + tol), (v_hi + tol) - v) / v_span``, the same for
    the yaw rate, the smaller of the two (``limits``: v_lo, v_hi, v_span, w_lo, w_hi,
    w_span), (K,)."""
    v_lo, v_hi, v_span, w_lo, w_hi, w_span = limits
    speed = np.minimum(v - v_lo + tolerance, v_hi + tolerance - v) / v_span
    turn = np.minimum(yaw_rate - w_lo + tolerance, w_hi + tolerance - yaw_rate) / w_span
    return np.minimum(speed, turn)


def change_margin(v: np.ndarray, yaw_rate: np.ndarray, current: tuple[float, float],
                  budgets: tuple[float, float], accelerations: tuple[float, float]
                  ) -> np.ndarray:
    """V_dyn's margin: ``(budget - |v - v0|) / a``, the same for the yaw rate, the smaller,
    (K,)."""
    speed = (budgets[0] - np.abs(v - current[0])) / accelerations[0]
    turn = (budgets[1] - np.abs(yaw_rate - current[1])) / accelerations[1]
    return np.minimum(speed, turn)


def nearest_point(points: np.ndarray, x: float, y: float) -> int:
    """Index of the point (M, 2), M >= 1, nearest to (x, y): the first of equal squared
    distances ``dx² + dy²``."""
    offsets = points - np.array([x, y])
    return int(np.argmin(np.einsum("md,md->m", offsets, offsets)))


def wrapped_abs(angle: np.ndarray) -> np.ndarray:
    """``|wrap_angle(angle)|``: the size of each angle wrapped to [-π, π), rad in [0, π]."""
    wrapped = np.add(angle, np.pi)
    wrapped %= 2.0 * np.pi
    wrapped -= np.pi
    return np.abs(wrapped, out=wrapped)


def peak_abs_product(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``max |a·b|`` over axis 1, (K, M) -> (K,) (V_lat's largest |v·ω|)."""
    return np.abs(a * b).max(axis=1)


def polyline_distance_max(points: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """The largest :func:`polyline_distance` of each row of points, (K, M, 2) -> (K,), m."""
    return polyline_distance(points, vertices).max(axis=1)


def collision_nearest(clearance: np.ndarray, lengths: np.ndarray, arc: np.ndarray,
                      command_v: np.ndarray, accel_max: float, full: bool,
                      bound: np.ndarray) -> np.ndarray:
    """The smallest edge clearance where a contact counts, and the first-period bound, m.

    Point i >= 1 counts when i = 1, when ``full``, or when the distance to point i-1 is
    below the stopping distance ``lengths[:, 0] + v² / (2 a_max)``.

    Parameters
    ----------
    clearance : ndarray of shape (K, N+1), the edge clearance of every rollout point, m
    lengths, arc : ndarray of shape (K, N), m
    command_v : ndarray of shape (K,), m/s
    bound : ndarray of shape (K,), the first period's clearance bound, m

    Returns
    -------
    nearest : ndarray of shape (K,), ``min(bound, min over counted points)``
    """
    counted = np.empty_like(arc, dtype=bool)  # (K, N): a contact at point i counts
    counted[:, 0] = True
    if full:
        counted[:, 1:] = True
    else:
        stopping = lengths[:, 0] + command_v**2 / (2.0 * accel_max)
        np.less(arc[:, :-1], stopping[:, None], out=counted[:, 1:])
    # (N, K) views: the reduction then runs along contiguous K (min is exact in any order)
    nearest = np.where(counted.T, clearance[:, 1:].T, np.inf).min(axis=0)
    return np.minimum(nearest, bound)


def minmax_weigh(raw: np.ndarray, reference: np.ndarray, floors: np.ndarray,
                 weights: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Min-max normalisation of every term over the reference candidates, weights, total.

    Row t: ``1 - (high - raw) / max(high - low, floors[t])`` with low / high its minimum /
    maximum over ``reference``; a row whose spread there is below
    ``1e-12 max(1, |high|)`` normalises to 0. ``weighted = weights[t] * normalised``;
    ``total`` the sum of the weighted rows, added in row order.

    Parameters
    ----------
    raw : ndarray of shape (T, K), finite
    reference : ndarray of shape (K,), bool, not all False
    floors, weights : ndarray of shape (T,)

    Returns
    -------
    normalised, weighted : ndarray of shape (T, K)
    total : ndarray of shape (K,)
    """
    normalised = np.zeros_like(raw)
    for values, out, floor in zip(raw, normalised, floors.tolist(), strict=True):
        low = values.min(where=reference, initial=np.inf)
        high = values.max(where=reference, initial=-np.inf)
        if high - low > 1e-12 * max(1.0, abs(high)):
            np.subtract(high, values, out=out)
            out /= max(high - low, floor)
            np.subtract(1.0, out, out=out)
    weighted = normalised * weights[:, None]
    total = weighted[0].copy() if len(weighted) else np.zeros(raw.shape[1])
    for row in weighted[1:]:
        total += row
    return normalised, weighted, total


def first_negative(margins: np.ndarray) -> np.ndarray:
    """1 + the index of the first row with a negative value in each column, 0 if none,
    (C, K) -> (K,) intp."""
    first = np.zeros(margins.shape[1], dtype=np.intp)
    for index in range(len(margins), 0, -1):  # earlier rows overwrite later ones
        first[margins[index - 1] < 0] = index
    return first


def best_two(total: np.ndarray, admissible: np.ndarray) -> tuple[int, int]:
    """Indices of the largest and second-largest admissible totals (-1 where missing);
    ties go to the lowest index."""
    if not admissible.any():
        return -1, -1
    masked = np.where(admissible, total, -np.inf)
    best = int(np.argmax(masked))  # the first of equal maxima
    if np.count_nonzero(admissible) < 2:
        return best, -1
    masked[best] = -np.inf
    return best, int(np.argmax(masked))


def sparse_candidates(blocked: np.ndarray, bounds: tuple[float, float, float, float],
                      resolution: float, tile: int) -> tuple[np.ndarray, ...]:
    """A clearance table's arrays (:class:`mcdwa.backend.ClearanceTable`) whose candidate
    lists are shared per ``tile`` x ``tile`` block of the framed grid: the squares that can
    be nearest to one of the block's points (:func:`mcdwa.sensing.sparse_clearance_table`).

    For a block B (clipped to the map rectangle, where lookups clip their points) and a
    blocked square S, ``lower(B, S)`` is the smallest and ``upper(B, S)`` the largest
    distance from a point of B to S. The nearest square of any point of B is within
    ``U = min(min_S upper(B, S), the largest distance from B to its nearest map edge)``, so
    every S with ``lower(B, S) <= U + 1e-9`` is kept (a KD-tree on the square centres finds
    the candidates). The map edge (the frame ring) enters through the frame squares straight
    across from the block's rows and columns, kept per side by the same test.

    Parameters
    ----------
    blocked : ndarray of shape (H, W), bool (row 0 the lowest y)
    bounds : (x_min, y_min, x_max, y_max), m
    resolution : float, m per cell
    tile : int, >= 1

    Returns
    -------
    corner_x, corner_y : ndarray of shape ((H + 2) * (W + 2),), m
        Per framed cell, its block's first candidate's lower-left corner.
    extra_count : ndarray of shape ((H + 2) * (W + 2),), int32
        Per framed cell, its block's other candidates.
    extra_start : ndarray of shape ((H + 2) * (W + 2),), intp
        Where they start in ``extra_x`` / ``extra_y``.
    extra_x, extra_y : ndarray of shape (E,), m
        Every block's candidates' lower-left corners, block after block (blocks row-major
        over the framed grid; every block has one at least); within a block, the blocked
        squares in row-major order, then the frame squares of the left, right, bottom and
        top edges in row / column order.
    """
    from scipy.spatial import cKDTree

    rows, cols = blocked.shape
    h = float(resolution)
    x_min, y_min, x_max, y_max = bounds
    framed_rows, framed_cols = rows + 2, cols + 2
    fx, fy = x_min - h, y_min - h  # framed (0, 0)
    tile_rows, tile_cols = -(-framed_rows // tile), -(-framed_cols // tile)
    ti, tj = (a.ravel() for a in np.mgrid[0:tile_rows, 0:tile_cols])
    row0, col0 = ti * tile, tj * tile
    row1, col1 = np.minimum(row0 + tile, framed_rows), np.minimum(col0 + tile, framed_cols)
    # the block's rectangle, clipped to the map (lookups clip their points to it)
    bx0 = np.clip(fx + col0 * h, x_min, x_max)
    bx1 = np.clip(fx + col1 * h, x_min, x_max)
    by0 = np.clip(fy + row0 * h, y_min, y_max)
    by1 = np.clip(fy + row1 * h, y_min, y_max)
    # the four edges: lower / upper distance of the block to each
    wall_lower = np.stack([bx0 - x_min, x_max - bx1, by0 - y_min, y_max - by1], axis=1)
    wall_upper = np.stack([bx1 - x_min, x_max - bx0, by1 - y_min, y_max - by0], axis=1)
    bound = wall_upper.min(axis=1)  # (P,)
    block_rows, block_cols = np.nonzero(blocked)
    sx0, sy0 = x_min + block_cols * h, y_min + block_rows * h  # squares' lower-left corners
    half_diagonal = 0.5 * np.hypot(bx1 - bx0, by1 - by0)
    cx, cy = 0.5 * (bx0 + bx1), 0.5 * (by0 + by1)
    owner = np.zeros(0, dtype=np.intp)
    square = np.zeros(0, dtype=np.intp)
    if len(sx0):
        # the ball around the block's centre that holds every kept square: the nearest
        # centre's square is within centre_gap + half_diagonal of every point of the block,
        # more than its upper distance, so the ball's radius only prunes the search
        tree = cKDTree(np.column_stack([sx0 + 0.5 * h, sy0 + 0.5 * h]))
        centre_gap, _ = tree.query(np.column_stack([cx, cy]))
        reach = np.minimum(bound, centre_gap + half_diagonal + h / math.sqrt(2))
        found = tree.query_ball_point(np.column_stack([cx, cy]),
                                      reach + half_diagonal + h / math.sqrt(2) + 1e-6,
                                      return_sorted=True)
        counts = np.fromiter((len(f) for f in found), dtype=np.intp, count=len(found))
        owner = np.repeat(np.arange(len(found)), counts)
        square = (np.concatenate([np.asarray(f, dtype=np.intp) for f in found])
                  if counts.sum() else np.zeros(0, dtype=np.intp))
    if len(square):
        gap_x = np.maximum(np.maximum(sx0[square] - bx1[owner], bx0[owner] - sx0[square] - h), 0)
        gap_y = np.maximum(np.maximum(sy0[square] - by1[owner], by0[owner] - sy0[square] - h), 0)
        lower = np.sqrt(gap_x * gap_x + gap_y * gap_y)
        far_x = np.maximum(np.maximum(np.abs(sx0[square] + 0.5 * h - bx0[owner]),
                                      np.abs(sx0[square] + 0.5 * h - bx1[owner])) - 0.5 * h, 0)
        far_y = np.maximum(np.maximum(np.abs(sy0[square] + 0.5 * h - by0[owner]),
                                      np.abs(sy0[square] + 0.5 * h - by1[owner])) - 0.5 * h, 0)
        upper = np.sqrt(far_x * far_x + far_y * far_y)
        best = np.full(len(bound), np.inf)
        np.minimum.at(best, owner, upper)
        bound = np.minimum(bound, best)
        keep = lower <= bound[owner] + 1e-9
        owner, square = owner[keep], square[keep]
    corner_x, corner_y = [sx0[square]], [sy0[square]]
    owners = [owner]
    for side in range(4):  # frame squares across from the block, for the sides that pass
        take = np.flatnonzero(wall_lower[:, side] <= bound + 1e-9)
        if side < 2:  # left / right edge: one frame square per framed row of the block
            span = row1[take] - row0[take]
            block = np.repeat(take, span)
            framed_row = np.arange(span.sum()) - np.repeat(np.cumsum(span) - span, span)
            framed_row += np.repeat(row0[take], span)
            corner_x.append(np.full(len(block), x_min - h if side == 0 else x_max))
            corner_y.append(fy + framed_row * h)
        else:  # bottom / top edge: one per framed column
            span = col1[take] - col0[take]
            block = np.repeat(take, span)
            framed_col = np.arange(span.sum()) - np.repeat(np.cumsum(span) - span, span)
            framed_col += np.repeat(col0[take], span)
            corner_x.append(fx + framed_col * h)
            corner_y.append(np.full(len(block), y_min - h if side == 2 else y_max))
        owners.append(block)
    owner = np.concatenate(owners)
    order = np.argsort(owner, kind="stable")
    count = np.bincount(owner, minlength=len(bound))
    all_x, all_y = np.concatenate(corner_x)[order], np.concatenate(corner_y)[order]
    start = np.cumsum(count) - count
    # each framed cell -> its block's list: the first square, then the rest
    cell_rows, cell_cols = np.indices((framed_rows, framed_cols))
    block_of = ((cell_rows // tile) * tile_cols + cell_cols // tile).ravel()
    first = start[block_of]
    return (all_x[first], all_y[first], (count[block_of] - 1).astype(np.int32),
            (first + 1).astype(np.intp), all_x, all_y)


_FINE_BATCH = 8  # segments per fine pass after a coarse one (astar's first window)


def _segment_stats(start: np.ndarray, ends: np.ndarray, step: float, subdivide: int,
                   table: ClearanceTable) -> np.ndarray:
    """:func:`mcdwa.astar._segments_min_clearance` from one start, on a table: (N, 2)."""
    a = np.atleast_2d(start)
    delta = np.atleast_2d(ends) - a
    length = np.hypot(delta[:, 0], delta[:, 1])
    intervals = np.maximum(np.ceil(length / step), 1.0) * subdivide
    k = np.arange(int(intervals.max()) + 1)
    t = np.minimum(k / intervals[:, None], 1.0)
    clear = static_clearance(a[:, None, :] + t[:, :, None] * delta[:, None, :], table)
    pair = clear[:, :-1] + clear[:, 1:] - (length / intervals)[:, None]
    pair[k[None, :-1] >= intervals[:, None]] = np.inf  # padding pairs
    return np.stack([clear.min(axis=1), 0.5 * pair.min(axis=1)], axis=1)


def farthest_clear(start: np.ndarray, ends: np.ndarray, needed: np.ndarray, step: float,
                   subdivide: int, coarse: bool, table: ClearanceTable) -> int:
    """The last segment ``start -> ends[i]`` that is clear, or -1 (the line-of-sight test
    of :func:`mcdwa.astar._shortcut`'s windows).

    A segment of length L is sampled at the ends of ``n = max(ceil(L / step), 1) *
    subdivide`` equal intervals of length ``h = L / n`` (clearances ``d_k``); it is clear
    when every ``d_k >= needed[i]`` and every ``0.5 * (d_k + d_(k+1) - h) > 0`` (nothing
    blocked is touched between samples: the clearance is 1-Lipschitz). With ``coarse`` a
    segment must also pass that test with ``subdivide`` 1 (astar's pre-check of long
    windows; its samples are a subset, its pair bound is not implied).

    Parameters
    ----------
    start : ndarray of shape (2,), m
    ends : ndarray of shape (N, 2), m, N >= 1
    needed : ndarray of shape (N,), m
    step : float, m
    subdivide : int, >= 1
    coarse : bool
    table : ClearanceTable

    Returns
    -------
    int, in -1 .. N - 1
    """
    survivors = np.arange(len(ends))
    batch = len(ends)  # one fine pass over every segment ...
    if coarse:  # ... or the coarse survivors, farthest first, a few at a time
        stats = _segment_stats(start, ends, step, 1, table)
        survivors = survivors[(stats[:, 0] >= needed) & (stats[:, 1] > 0.0)]
        batch = _FINE_BATCH
    for end in range(len(survivors), 0, -batch):
        chosen = survivors[max(0, end - batch):end]
        fine = _segment_stats(start, ends[chosen], step, subdivide, table)
        passed = chosen[(fine[:, 0] >= needed[chosen]) & (fine[:, 1] > 0.0)]
        if len(passed):
            return int(passed[-1])
    return -1


_NEIGHBOURS = ((-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1))


def grid_graph(passable: np.ndarray, cell_cost: np.ndarray | None
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The CSR arrays of the 8-connected cell graph (:func:`mcdwa.astar._grid_graph`).

    Parameters
    ----------
    passable : ndarray of shape (H, W), bool
    cell_cost : ndarray of shape (H * W,) or None
        Per-cell multiplier; an edge weighs its length (1 or sqrt(2) cells) times the mean
        of its two cells' multipliers.

    Returns
    -------
    data : ndarray of shape (E,), float64
    indices : ndarray of shape (E,), int32, the target cells, sorted within a source
    indptr : ndarray of shape (H * W + 1,), int32
        Node = flat cell ``row * W + col``; a diagonal edge needs both orthogonal cells it
        passes between passable (no corner cutting); impassable cells have no edges.
    """
    height, width = passable.shape
    n_cells = height * width
    padded = np.zeros((height + 2, width + 2), dtype=bool)
    padded[1:-1, 1:-1] = passable
    valid = np.empty((height, width, len(_NEIGHBOURS)), dtype=bool)  # edge (cell, direction)
    for k, (d_row, d_col) in enumerate(_NEIGHBOURS):
        ok = passable & padded[1 + d_row:height + 1 + d_row, 1 + d_col:width + 1 + d_col]
        if d_row and d_col:  # diagonal: both orthogonal cells must be free (no corner cutting)
            ok &= padded[1 + d_row:height + 1 + d_row, 1:width + 1]
            ok &= padded[1:height + 1, 1 + d_col:width + 1 + d_col]
        valid[:, :, k] = ok
    valid = valid.reshape(n_cells, len(_NEIGHBOURS))
    offsets = np.array([d_row * width + d_col for d_row, d_col in _NEIGHBOURS], dtype=np.int32)
    weights = np.array([math.sqrt(2.0) if d_row and d_col else 1.0
                        for d_row, d_col in _NEIGHBOURS])
    indptr = np.zeros(n_cells + 1, dtype=np.int32)
    np.cumsum(valid.view(np.uint8).sum(axis=1, dtype=np.int32), out=indptr[1:])
    edge = np.flatnonzero(valid)  # row-major: grouped by source, sorted within a row
    indices = (np.arange(n_cells, dtype=np.int32)[:, None] + offsets).ravel()[edge]
    data = np.tile(weights, n_cells)[edge]
    if cell_cost is not None:
        sources = np.repeat(np.arange(n_cells), len(_NEIGHBOURS))[edge]
        data = data * 0.5 * (cell_cost[sources] + cell_cost[indices])
    return data, indices, indptr
