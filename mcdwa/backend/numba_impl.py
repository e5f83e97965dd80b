"""The primitives as compiled loops (numba, ``pip install 'mcdwa[fast]'``).

Same functions and signatures as :mod:`mcdwa.backend.numpy_impl`. Each kernel does,
element for element, the same IEEE operations in the same order as the numpy code
(additions, products, square roots, minima; no trigonometry, which stays in numpy; no fused
multiply-add: numba compiles without fastmath), so both give bit-identical values;
``tests/test_kernels.py`` checks that. Importing this module fails without numba (the
selector then offers numpy only). Kernels compile on first use and are cached on disk.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from mcdwa.backend import ClearanceTable, OccupancyRows

NAME = "numba"
_compile = numba.njit(cache=True, nogil=True, error_model="numpy")  # x / 0 as numpy: inf, nan
BOX_SLACK = 1e-9  # m, the polygon test's box margin (numpy_impl.BOX_SLACK)


def _inner_last(*arrays):
    """The 2-D arrays of one shape, all transposed if the first one's last axis has the
    larger stride (the kernels' inner loop then walks its memory in order). The kernels do
    no bounds checks, so the shapes are checked here."""
    if any(array.shape != arrays[0].shape for array in arrays):
        raise ValueError(f"kernel arrays differ in shape: {[a.shape for a in arrays]}")
    if abs(arrays[0].strides[0]) < abs(arrays[0].strides[1]):
        return tuple(array.T for array in arrays)
    return arrays


def _as_2d(array: np.ndarray) -> np.ndarray:
    """(A, B) view or copy of an array of any rank (the last axis kept)."""
    if array.ndim == 2:
        return array
    return array.reshape(-1, array.shape[-1]) if array.ndim else array.reshape(1, 1)


# ---------------------------------------------------------------------------- kernels
@_compile
def _cumulative_sum_time_major(steps, sums):  # (N, K) views
    count = steps.shape[1]
    for k in range(count):
        sums[0, k] = steps[0, k]
    for i in range(1, steps.shape[0]):
        for k in range(count):
            sums[i, k] = sums[i - 1, k] + steps[i, k]


@_compile
def _square_gap_sq(corner_x, corner_y, x, y, resolution):
    gap_x = corner_x - x
    gap_x = max(max(gap_x, -gap_x - resolution), 0.0)
    gap_y = corner_y - y
    gap_y = max(max(gap_y, -gap_y - resolution), 0.0)
    return gap_x * gap_x + gap_y * gap_y


@_compile
def _static_point(table, x, y):  # the clearance of one point
    x_min, y_min, x_max, y_max = table.bounds
    resolution = table.resolution
    x = min(max(x, x_min), x_max)
    y = min(max(y, y_min), y_max)
    inverse = 1.0 / resolution
    cell = (int((y - y_min) * inverse) * table.framed_cols + int((x - x_min) * inverse)
            + table.framed_cols + 1)
    best = _square_gap_sq(table.corner_x[cell], table.corner_y[cell], x, y, resolution)
    start = table.extra_start[cell]
    for j in range(start, start + table.extra_count[cell]):
        best = min(best, _square_gap_sq(table.extra_x[j], table.extra_y[j], x, y, resolution))
    return math.sqrt(best)


@_compile
def _clearance(px, py, table, out):  # px, py, out: (A, B), any layout
    for a in range(px.shape[0]):
        last_x, last_y, last = np.nan, np.nan, 0.0
        for b in range(px.shape[1]):
            x, y = px[a, b], py[a, b]
            if x != last_x or y != last_y:  # the point before's value is this one's too
                last_x, last_y, last = x, y, _static_point(table, x, y)
            out[a, b] = last


@_compile
def _disc_gap(x, y, centre_x, centre_y, radius):  # the moving-disc distance, written once
    gap_x, gap_y = x - centre_x, y - centre_y
    return math.sqrt(gap_x * gap_x + gap_y * gap_y) - radius


@_compile
def _world_clearance(px, py, table, centre_x, centre_y, radius, out):  # (B, A) views
    for i in range(px.shape[0]):  # column i sees the discs at their i-th centres
        last_x, last_y, last = np.nan, np.nan, 0.0
        for k in range(px.shape[1]):  # contiguous for the time-major rollouts
            x, y = px[i, k], py[i, k]
            # a candidate's point equal to the one before (every point 0; the ramped
            # rollouts' early points, clipped alike) has its value: computed once
            if x == last_x and y == last_y:
                out[i, k] = last
                continue
            best = _static_point(table, x, y)
            for j in range(radius.shape[0]):
                cx, cy = centre_x[i, j], centre_y[i, j]
                # max(|dx|, |dy|) - r <= the disc distance, in floating point too (sqrt of a
                # rounded sum of squares is >= each |d|): a disc that cannot be nearer is
                # skipped without changing a bit of the result
                if max(abs(x - cx), abs(y - cy)) - radius[j] < best:
                    best = min(best, _disc_gap(x, y, cx, cy, radius[j]))
            out[i, k] = best
            last_x, last_y, last = x, y, best


@_compile
def _segment_bound(start_x, start_y, end_x, end_y, table, discs, duration, out):  # (K,)
    here = _static_point(table, start_x, start_y)
    for k in range(end_x.shape[0]):
        gap_x, gap_y = end_x[k] - start_x, end_y[k] - start_y
        length = math.sqrt(gap_x * gap_x + gap_y * gap_y)
        bound = (_static_point(table, end_x[k], end_y[k]) + here - length) * 0.5
        for j in range(discs.shape[0]):
            cx, cy, radius = discs[j, 0], discs[j, 1], discs[j, 4]
            speed = math.sqrt(discs[j, 2] * discs[j, 2] + discs[j, 3] * discs[j, 3])
            gap = (_disc_gap(end_x[k], end_y[k], cx, cy, radius)
                   + _disc_gap(start_x, start_y, cx, cy, radius) - length) * 0.5
            bound = min(bound, gap - speed * duration)
        out[k] = bound


@_compile
def _polyline_distance(px, py, vertices, out):  # px, py, out: (A, B), any layout
    for s in range(vertices.shape[0] - 1):  # segment by segment, as the numpy code
        ax, ay = vertices[s, 0], vertices[s, 1]
        ux, uy = vertices[s + 1, 0] - ax, vertices[s + 1, 1] - ay
        length_sq = max(ux * ux + uy * uy, 1e-18)
        for a in range(px.shape[0]):
            for b in range(px.shape[1]):
                ex, ey = px[a, b] - ax, py[a, b] - ay
                t = min(max((ex * ux + ey * uy) / length_sq, 0.0), 1.0)
                ex, ey = ex - t * ux, ey - t * uy
                distance_sq = ex * ex + ey * ey
                out[a, b] = distance_sq if s == 0 else min(out[a, b], distance_sq)
    for a in range(px.shape[0]):
        for b in range(px.shape[1]):
            out[a, b] = math.sqrt(out[a, b])


@_compile
def _project_onto_polyline(px, py, vertices, distance, along):  # (P,) points; (S+1, 2)
    segments = vertices.shape[0] - 1
    segment_length = np.empty(segments)
    start_arc = np.empty(segments)
    for s in range(segments):
        ux, uy = vertices[s + 1, 0] - vertices[s, 0], vertices[s + 1, 1] - vertices[s, 1]
        segment_length[s] = math.sqrt(max(ux * ux + uy * uy, 1e-18))
        start_arc[s] = 0.0 if s == 0 else start_arc[s - 1] + segment_length[s - 1]
    for p in range(px.shape[0]):
        nearest, nearest_along = np.inf, 0.0
        for s in range(segments):
            ax, ay = vertices[s, 0], vertices[s, 1]
            ux, uy = vertices[s + 1, 0] - ax, vertices[s + 1, 1] - ay
            length_sq = max(ux * ux + uy * uy, 1e-18)
            ex, ey = px[p] - ax, py[p] - ay
            t = min(max((ex * ux + ey * uy) / length_sq, 0.0), 1.0)
            ex, ey = ex - t * ux, ey - t * uy
            distance_sq = ex * ex + ey * ey
            if distance_sq < nearest:  # the first of equal minima, as np.argmin
                nearest, nearest_along = distance_sq, start_arc[s] + t * segment_length[s]
        distance[p], along[p] = math.sqrt(nearest), nearest_along


@_compile
def _curvature_ratio(x, y, y_only, eps, out):  # (N, K) time-major views; out (N-2, K)
    for i in range(x.shape[0] - 2):  # the inner loop runs along K, contiguous in memory
        if y_only:
            for k in range(x.shape[1]):
                before_x, before_y = x[i + 1, k] - x[i, k], y[i + 1, k] - y[i, k]
                after_y = y[i + 2, k] - y[i + 1, k]
                denominator = before_x * before_x + before_y * before_y + eps
                out[i, k] = abs(after_y - before_y) / denominator
        else:
            for k in range(x.shape[1]):
                before_x, before_y = x[i + 1, k] - x[i, k], y[i + 1, k] - y[i, k]
                after_x, after_y = x[i + 2, k] - x[i + 1, k], y[i + 2, k] - y[i + 1, k]
                denominator = before_x * before_x + before_y * before_y + eps
                bend = abs(before_x * after_y - before_y * after_x) / math.sqrt(denominator)
                out[i, k] = bend / denominator


@_compile
def _braking_slack_arc(v, edge_clearance, lengths, arc, threshold, dt, accel_max, out):
    for k in range(v.shape[0]):
        last = edge_clearance.shape[1] - 1
        available = arc[k, last - 1] + max(edge_clearance[k, last] - threshold, 0.0)
        for i in range(1, last + 1):
            if edge_clearance[k, i] < threshold:  # the first conflict point
                before, after = edge_clearance[k, i - 1], edge_clearance[k, i]
                fraction = min(max((before - threshold) / max(before - after, 1e-12), 0.0),
                               1.0)
                previous = arc[k, i - 2] if i >= 2 else 0.0
                available = previous + fraction * lengths[k, i - 1]
                break
        out[k] = available - (abs(v[k]) * dt + v[k] * v[k] / (2.0 * accel_max))


@_compile
def _ramp_sequence(state, targets, dt, reach_per_s_v, reach_per_s_w, v, yaw_rate):  # (N, K)
    for i in range(v.shape[0]):
        elapsed = dt * (i + 1.0)
        reach_v, reach_w = reach_per_s_v * elapsed, reach_per_s_w * elapsed
        for k in range(v.shape[1]):
            v[i, k] = min(max(targets[k, 0] - state[3], -reach_v), reach_v) + state[3]
            yaw_rate[i, k] = min(max(targets[k, 1] - state[4], -reach_w), reach_w) + state[4]


@_compile
def _yaw_sums(yaw0, yaw_rate, dt, yaw, heading):  # (N, K) views; heading (N-1, K) float32
    count = yaw_rate.shape[1]
    total = np.empty(count)  # the running sum of yaw_rate * dt
    for i in range(yaw_rate.shape[0]):
        for k in range(count):
            step = yaw_rate[i, k] * dt
            total[k] = step if i == 0 else total[k] + step
            yaw[i, k] = total[k] + yaw0
            if i + 1 < yaw_rate.shape[0]:
                heading[i, k] = np.float32(yaw[i, k])


@_compile
def _positions(x0, y0, cos0, sin0, v, cos_heading, sin_heading, dt, x, y):  # (N, K) views
    count = v.shape[1]
    total_x, total_y = np.empty(count), np.empty(count)
    for k in range(count):  # the first period: the current heading, in float64
        total_x[k], total_y[k] = v[0, k] * cos0 * dt, v[0, k] * sin0 * dt
        x[0, k], y[0, k] = total_x[k] + x0, total_y[k] + y0
    for i in range(1, v.shape[0]):
        for k in range(count):
            total_x[k] += v[i, k] * np.float64(cos_heading[i - 1, k]) * dt
            total_y[k] += v[i, k] * np.float64(sin_heading[i - 1, k]) * dt
            x[i, k], y[i, k] = total_x[k] + x0, total_y[k] + y0


@_compile
def _box_columns(low_x, high_x, origin_x, res, width):
    """The framed columns under [low_x, high_x] widened by BOX_SLACK, clipped as the strips'
    columns are: a superset of every strip's columns (numpy_impl._overlaps)."""
    box_first = int(min(max(math.floor((low_x - BOX_SLACK - origin_x) / res), 0), width - 1))
    box_last = int(min(max(math.ceil((high_x + BOX_SLACK - origin_x) / res) - 1, 0),
                       width - 1))
    return box_first, box_last


@_compile
def _box_count(area, first, last, box_first, box_last):  # blocked cells of a framed rectangle
    if box_first > box_last:
        return 0
    return (area[last + 1, box_last + 1] - area[first, box_last + 1]
            - area[last + 1, box_first] + area[first, box_first])


@_compile
def _polygon_overlaps(x, y, cos_yaw, sin_yaw, polygon, origin_x, origin_y, res, prefix,
                      area):
    """One posed polygon against the framed grid (see numpy_impl._overlaps; the rows
    whose part of the bounding box holds no blocked cell are skipped, the same answer)."""
    count = polygon.shape[0]
    height, width = prefix.shape[0], prefix.shape[1] - 1
    vx = np.empty(count)
    vy = np.empty(count)
    for i in range(count):
        vx[i] = x + (cos_yaw * polygon[i, 0] - sin_yaw * polygon[i, 1])
        vy[i] = y + (sin_yaw * polygon[i, 0] + cos_yaw * polygon[i, 1])
    low_y, high_y = vy.min(), vy.max()
    first = int(min(max(math.floor((low_y - origin_y) / res), 0), height - 1))
    last = int(min(max(math.ceil((high_y - origin_y) / res) - 1, 0), height - 1))
    box_first, box_last = _box_columns(vx.min(), vx.max(), origin_x, res, width)
    if _box_count(area, first, last, box_first, box_last) == 0:
        return False
    for row in range(first, last + 1):
        if prefix[row, box_last + 1] - prefix[row, box_first] == 0:
            continue  # no blocked cell of the row under the box, so none under the strip
        bottom = max(origin_y + row * res, low_y)
        top = min(origin_y + (row + 1) * res, high_y)
        left, right = np.inf, -np.inf
        for i in range(count):
            wx, wy = vx[i], vy[i]
            if wy >= bottom and wy <= top:
                left, right = min(left, wx), max(right, wx)
            j = i + 1 if i + 1 < count else 0
            qx, qy = vx[j], vy[j]
            if wy != qy:
                lower, upper = min(wy, qy), max(wy, qy)
                rise = qy - wy
                for level in (bottom, top):
                    if level >= lower and level <= upper:
                        at = wx + (level - wy) * (qx - wx) / rise
                        left, right = min(left, at), max(right, at)
        if left > right:
            continue
        col_first = int(min(max(math.floor((left - origin_x) / res), 0), width - 1))
        col_last = int(min(max(math.ceil((right - origin_x) / res) - 1, 0), width - 1))
        if col_first <= col_last and prefix[row, col_last + 1] - prefix[row, col_first] > 0:
            return True
    return False


@_compile
def _footprint_margin(x, y, cos_yaw, sin_yaw, centre, polygons, offsets, inscribed,
                      circumscribed, origin_x, origin_y, res, prefix, area, tiny,
                      out):  # (M,)
    levels = polygons.shape[0]
    for m in range(x.shape[0]):
        c = centre[m]
        if c < inscribed:
            out[m] = c - inscribed
            continue
        out[m] = c - circumscribed
        if c >= circumscribed:
            continue
        if _polygon_overlaps(x[m], y[m], cos_yaw[m], sin_yaw[m], polygons[0], origin_x,
                             origin_y, res, prefix, area):
            continue
        low, high = 0, levels
        while high - low > 1:
            middle = (low + high) // 2
            if _polygon_overlaps(x[m], y[m], cos_yaw[m], sin_yaw[m], polygons[middle],
                                 origin_x, origin_y, res, prefix, area):
                high = middle
            else:
                low = middle
        out[m] = offsets[low] if low > 0 else tiny


@_compile
def _footprint_disc_gap(x, y, cos_yaw, sin_yaw, polygon, centre_x, centre_y, radius,
                        out):  # (A, B)
    count = polygon.shape[0]
    for a in range(x.shape[0]):
        for b in range(x.shape[1]):
            best = np.inf
            for j in range(radius.shape[0]):
                dx, dy = centre_x[b, j] - x[a, b], centre_y[b, j] - y[a, b]
                qx = cos_yaw[a, b] * dx + sin_yaw[a, b] * dy
                qy = cos_yaw[a, b] * dy - sin_yaw[a, b] * dx
                nearest_sq = np.inf
                inside = True
                for i in range(count):
                    k = i + 1 if i + 1 < count else 0
                    ux, uy = polygon[k, 0] - polygon[i, 0], polygon[k, 1] - polygon[i, 1]
                    ex, ey = qx - polygon[i, 0], qy - polygon[i, 1]
                    inside = inside and ux * ey - uy * ex > 0.0
                    t = min(max((ex * ux + ey * uy) / (ux * ux + uy * uy), 0.0), 1.0)
                    fx, fy = ex - t * ux, ey - t * uy
                    nearest_sq = min(nearest_sq, fx * fx + fy * fy)
                distance = math.sqrt(nearest_sq)
                gap = (-distance if inside else distance) - radius[j]
                best = min(best, gap)
            out[a, b] = best


@_compile
def _clamp_accelerations(current, low, high, values):  # (N, K) views
    for i in range(values.shape[0]):
        for k in range(values.shape[1]):
            previous = current if i == 0 else values[i - 1, k]
            values[i, k] = min(max(values[i, k], previous + low), previous + high)


@_compile
def _sum_before_first(values, stop, out, stopped):  # (K, S); out, stopped (K,)
    for k in range(values.shape[0]):
        total = 0.0
        hit = False
        for s in range(values.shape[1]):
            if stop[k, s]:
                hit = True
                break
            total += values[k, s]
        out[k] = total
        stopped[k] = hit


@_compile
def _closest_path_point(distances, distance, start):  # utils::findClosestPathPt
    previous = 0.0 if start == 0 else distances[start]
    for i in range(start + 1, distances.shape[0]):
        current = distances[i]
        if current > distance:
            if distance - previous < current - distance:
                return i - 1
            return i
        previous = current
    return distances.shape[0] - 1


@_compile
def _path_align(px, py, path_x, path_y, distances, valid, out):  # (K, S); (P,); out (K,)
    for k in range(px.shape[0]):
        travelled = 0.0
        summed = 0.0
        count = 0
        index = 0
        for s in range(1, px.shape[1]):
            dx = px[k, s] - px[k, s - 1]
            dy = py[k, s] - py[k, s - 1]
            travelled += math.sqrt(dx * dx + dy * dy)
            index = _closest_path_point(distances, travelled, index)
            if valid[index]:
                ex = path_x[index] - px[k, s]
                ey = path_y[index] - py[k, s]
                summed += math.sqrt(ex * ex + ey * ey)
                count += 1
        out[k] = summed / count if count > 0 else 0.0


@_compile
def _savitzky_golay(sequence, history, coefficients):  # (T,), (4,), (9,)
    last = sequence.shape[0] - 1
    if last < 20:
        return
    for index in range(last):
        total = 0.0
        for offset in range(9):
            j = index + offset - 4
            value = history[4 + j] if j < 0 else sequence[min(j, last - 1)]
            total += value * coefficients[offset]
        sequence[index] = total


# ------------------------------------------------------------------------- primitives
def cumulative_sum(values: np.ndarray, out: np.ndarray) -> np.ndarray:
    """See :func:`mcdwa.backend.numpy_impl.cumulative_sum`."""
    _cumulative_sum_time_major(values.T, out.T)
    return out


def static_clearance(points: np.ndarray, table: ClearanceTable) -> np.ndarray:
    """See :func:`mcdwa.backend.numpy_impl.static_clearance` (here laid out like the
    points)."""
    px, py = _as_2d(points[..., 0]), _as_2d(points[..., 1])
    out = np.empty_like(px)  # laid out like the points
    px, py, inner_out = _inner_last(px, py, out)  # one decision for all three
    _clearance(px, py, table, inner_out)
    return out.reshape(points.shape[:-1])


def clearance(points: np.ndarray, table: ClearanceTable, centre_x: np.ndarray,
              centre_y: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """See :func:`mcdwa.backend.numpy_impl.clearance` (here laid out like the points)."""
    px, py = points[..., 0], points[..., 1]
    columns, count = px.shape[1], len(radius)
    if px.ndim != 2 or centre_x.shape != (columns, count) or centre_y.shape != (columns, count):
        raise ValueError(f"clearance shapes differ: points {points.shape}, centres "
                         f"{centre_x.shape}, {centre_y.shape}, radii {radius.shape}")
    out = np.empty_like(px)
    _world_clearance(px.T, py.T, table, centre_x, centre_y, radius, out.T)
    return out


def segment_bound(start: np.ndarray, ends: np.ndarray, table: ClearanceTable,
                  discs: np.ndarray, duration: float) -> np.ndarray:
    """See :func:`mcdwa.backend.numpy_impl.segment_bound`."""
    out = np.empty(len(ends))
    _segment_bound(float(start[0]), float(start[1]), ends[:, 0], ends[:, 1], table,
                   np.ascontiguousarray(discs, dtype=float), float(duration), out)
    return out


def polyline_distance(points: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """See :func:`mcdwa.backend.numpy_impl.polyline_distance`."""
    px, py = _as_2d(points[..., 0]), _as_2d(points[..., 1])
    out = np.empty_like(px)  # laid out like the points
    px, py, inner_out = _inner_last(px, py, out)
    _polyline_distance(px, py, np.ascontiguousarray(vertices, dtype=float), inner_out)
    return out.reshape(points.shape[:-1])


def project_onto_polyline(points: np.ndarray,
                          vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """See :func:`mcdwa.backend.numpy_impl.project_onto_polyline`."""
    flat = np.asarray(points, dtype=float).reshape(-1, 2)
    distance, along = np.empty(len(flat)), np.empty(len(flat))
    _project_onto_polyline(flat[:, 0], flat[:, 1], np.ascontiguousarray(vertices, dtype=float),
                           distance, along)
    return distance.reshape(points.shape[:-1]), along.reshape(points.shape[:-1])


def curvature_ratio(x: np.ndarray, y: np.ndarray, y_only: bool, eps: float) -> np.ndarray:
    """See :func:`mcdwa.backend.numpy_impl.curvature_ratio`."""
    out = np.empty((max(x.shape[1] - 2, 0), x.shape[0]))  # time-major, as the rollouts
    _curvature_ratio(x.T, y.T, bool(y_only), float(eps), out)
    return out.T


def braking_slack_arc(v: np.ndarray, edge_clearance: np.ndarray, lengths: np.ndarray,
                      arc: np.ndarray, threshold: float, dt: float,
                      accel_max: float) -> np.ndarray:
    """See :func:`mcdwa.backend.numpy_impl.braking_slack_arc`."""
    out = np.empty(len(v))
    _braking_slack_arc(np.asarray(v, dtype=float), edge_clearance, lengths, arc,
                       float(threshold), float(dt), float(accel_max), out)
    return out


def ramp_sequence(state: np.ndarray, targets: np.ndarray, dt: float,
                  accel_limits: tuple[float, float], v: np.ndarray,
                  yaw_rate: np.ndarray) -> None:
    """See :func:`mcdwa.backend.numpy_impl.ramp_sequence`."""
    _ramp_sequence(state, targets, float(dt), float(accel_limits[0]), float(accel_limits[1]),
                   v.T, yaw_rate.T)


def unicycle(state: np.ndarray, v: np.ndarray, yaw_rate: np.ndarray, dt: float,
             x: np.ndarray, y: np.ndarray, yaw: np.ndarray) -> None:
    """See :func:`mcdwa.backend.numpy_impl.unicycle`."""
    count, steps = v.shape
    heading = np.empty((max(steps - 1, 0), count), dtype=np.float32)  # (N-1, K)
    _yaw_sums(float(state[2]), yaw_rate.T, float(dt), yaw.T, heading)
    _positions(float(state[0]), float(state[1]), math.cos(state[2]), math.sin(state[2]), v.T,
               np.cos(heading), np.sin(heading), float(dt), x.T, y.T)


TINY = float(np.nextafter(0.0, 1.0))


def footprint_margin(x: np.ndarray, y: np.ndarray, cos_yaw: np.ndarray, sin_yaw: np.ndarray,
                     centre: np.ndarray, polygons: np.ndarray, offsets: np.ndarray,
                     inscribed: float, circumscribed: float,
                     rows: OccupancyRows) -> np.ndarray:
    """See :func:`mcdwa.backend.numpy_impl.footprint_margin`."""
    out = np.empty(len(x))
    _footprint_margin(*(np.ascontiguousarray(a, dtype=float) for a in (x, y, cos_yaw, sin_yaw,
                                                                       centre, polygons,
                                                                       offsets)),
                      float(inscribed), float(circumscribed), float(rows.origin_x),
                      float(rows.origin_y), float(rows.resolution), rows.prefix, rows.area,
                      TINY, out)
    return out


def footprint_disc_gap(x: np.ndarray, y: np.ndarray, cos_yaw: np.ndarray, sin_yaw: np.ndarray,
                       polygon: np.ndarray, centre_x: np.ndarray, centre_y: np.ndarray,
                       radius: np.ndarray) -> np.ndarray:
    """See :func:`mcdwa.backend.numpy_impl.footprint_disc_gap`."""
    out = np.empty(x.shape)
    _footprint_disc_gap(x, y, cos_yaw, sin_yaw, np.ascontiguousarray(polygon, dtype=float),
                        np.ascontiguousarray(centre_x, dtype=float),
                        np.ascontiguousarray(centre_y, dtype=float),
                        np.asarray(radius, dtype=float), out)
    return out


@_compile
def _raycast(blocked, origin_x, origin_y, resolution, x, y, cos, sin, hit_limits,
             clear_limits, count, hit_range, hit_cell, passed):  # blocked / passed: (H, W)
    rows, cols = blocked.shape
    own_row = math.floor((y - origin_y) / resolution)
    own_col = math.floor((x - origin_x) / resolution)
    passed[own_row, own_col] = True
    start_col, start_row = own_col, own_row
    for b in range(cos.shape[0]):
        c, s = cos[b], sin[b]
        step_x = 1 if c > 0 else -1
        step_y = 1 if s > 0 else -1
        first_x = start_col + (1 if c > 0 else 0)
        first_y = start_row + (1 if s > 0 else 0)
        best, cell = np.inf, -1
        hit_limit, clear_limit = hit_limits[b], clear_limits[b]
        i = j = 0  # crossings taken along x (vertical lines) and y (horizontal lines)
        while i < count or j < count:
            t_x = np.inf
            if i < count and c != 0.0:
                t_x = ((origin_x + (first_x + step_x * i) * resolution) - x) / c
            t_y = np.inf
            if j < count and s != 0.0:
                t_y = ((origin_y + (first_y + step_y * j) * resolution) - y) / s
            if t_x == np.inf and t_y == np.inf:
                break
            if t_x <= t_y:  # ties: the vertical line first, as numpy's concatenation
                t = t_x
                col = first_x + step_x * i - (0 if c > 0 else 1)
                row = math.floor(((y + t * s) - origin_y) / resolution)
                i += 1
            else:
                t = t_y
                row = first_y + step_y * j - (0 if s > 0 else 1)
                col = math.floor(((x + t * c) - origin_x) / resolution)
                j += 1
            if t > min(best, clear_limit) and (best < np.inf or t > hit_limit):
                break
            inside = 0 <= row < rows and 0 <= col < cols
            if best == np.inf and t <= hit_limit and (not inside or blocked[row, col]):
                best = t
                cell = row * cols + col if inside else -1
            if inside and t <= min(best, clear_limit):
                passed[row, col] = True
        hit_range[b] = best
        hit_cell[b] = cell


def raycast(blocked: np.ndarray, origin_x: float, origin_y: float, resolution: float,
            x: float, y: float, cos: np.ndarray, sin: np.ndarray, hit_limits: np.ndarray,
            clear_limits: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """See :func:`mcdwa.backend.numpy_impl.raycast`."""
    reach = float(max(np.max(hit_limits, initial=0.0), np.max(clear_limits, initial=0.0)))
    count = int(math.ceil(reach / resolution)) + 2
    beams = len(cos)
    hit_range, hit_cell = np.empty(beams), np.empty(beams, dtype=np.intp)
    passed = np.zeros(blocked.shape, dtype=np.bool_)
    _raycast(np.ascontiguousarray(blocked, dtype=np.bool_), float(origin_x), float(origin_y),
             float(resolution), float(x), float(y), np.ascontiguousarray(cos, dtype=float),
             np.ascontiguousarray(sin, dtype=float),
             np.ascontiguousarray(hit_limits, dtype=float),
             np.ascontiguousarray(clear_limits, dtype=float), count, hit_range, hit_cell,
             passed)
    return hit_range, hit_cell, passed


def clamp_accelerations(state: np.ndarray, v: np.ndarray, yaw_rate: np.ndarray, dt: float,
                        limits: tuple[float, float, float, float]) -> None:
    """See :func:`mcdwa.backend.numpy_impl.clamp_accelerations`."""
    a_min, a_max, alpha_min, alpha_max = limits
    _clamp_accelerations(float(state[3]), a_min * dt, a_max * dt, v.T)
    _clamp_accelerations(float(state[4]), alpha_min * dt, alpha_max * dt, yaw_rate.T)


def sum_before_first(values: np.ndarray, stop: np.ndarray, out: np.ndarray) -> np.ndarray:
    """See :func:`mcdwa.backend.numpy_impl.sum_before_first`."""
    if values.shape != stop.shape or out.shape != values.shape[:1]:
        raise ValueError(f"sum_before_first shapes differ: {values.shape}, {stop.shape}, "
                         f"{out.shape}")
    stopped = np.empty(len(values), dtype=bool)
    _sum_before_first(values, stop, out, stopped)
    return stopped


def path_align(px: np.ndarray, py: np.ndarray, path_x: np.ndarray, path_y: np.ndarray,
               distances: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """See :func:`mcdwa.backend.numpy_impl.path_align`."""
    if px.shape != py.shape or not path_x.shape == path_y.shape == distances.shape == \
            valid.shape:
        raise ValueError(f"path_align shapes differ: {px.shape}, {py.shape}; {path_x.shape}, "
                         f"{path_y.shape}, {distances.shape}, {valid.shape}")
    out = np.empty(px.shape[0])
    _path_align(px, py, path_x, path_y, distances, valid, out)
    return out


def savitzky_golay(sequence: np.ndarray, history: np.ndarray,
                   coefficients: np.ndarray) -> None:
    """See :func:`mcdwa.backend.numpy_impl.savitzky_golay`."""
    if history.shape != (4,) or coefficients.shape != (9,):
        raise ValueError(f"savitzky_golay needs 4 history values and 9 taps, got "
                         f"{history.shape}, {coefficients.shape}")
    _savitzky_golay(sequence, history, coefficients)


# ------------------------------------------------------- the cycle's per-candidate reductions
PAIRWISE_BLOCK = 128  # numpy's PW_BLOCKSIZE


@_compile
def _pairwise_sum(values, row, count):  # numpy's pairwise_sum of values[row, :count <= 128]
    if count < 8:
        total = 0.0
        for i in range(count):
            total += values[row, i]
        return total
    # eight running sums, then the rest in turn (numpy splits longer runs in halves first)
    r0, r1, r2, r3 = values[row, 0], values[row, 1], values[row, 2], values[row, 3]
    r4, r5, r6, r7 = values[row, 4], values[row, 5], values[row, 6], values[row, 7]
    end = count - count % 8
    for i in range(8, end, 8):
        r0 += values[row, i]
        r1 += values[row, i + 1]
        r2 += values[row, i + 2]
        r3 += values[row, i + 3]
        r4 += values[row, i + 4]
        r5 += values[row, i + 5]
        r6 += values[row, i + 6]
        r7 += values[row, i + 7]
    total = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    for i in range(end, count):
        total += values[row, i]
    return total


@_compile
def _row_mean(values, out):  # (K, M), any layout
    count = values.shape[1]
    for k in range(values.shape[0]):
        out[k] = (0.0 + _pairwise_sum(values, k, count)) / count


@_compile
def _row_mean_time_major(values, out):  # (M, K) view, M <= 128: _pairwise_sum along K
    count, width = values.shape
    if count < 8:
        for k in range(width):
            out[k] = 0.0
        for i in range(count):
            for k in range(width):
                out[k] += values[i, k]
    else:
        sums = np.empty((8, width))  # numpy's eight running sums, one row per candidate
        for j in range(8):
            for k in range(width):
                sums[j, k] = values[j, k]
        end = count - count % 8
        for i in range(8, end, 8):
            for j in range(8):
                for k in range(width):
                    sums[j, k] += values[i + j, k]
        for k in range(width):
            out[k] = (((sums[0, k] + sums[1, k]) + (sums[2, k] + sums[3, k]))
                      + ((sums[4, k] + sums[5, k]) + (sums[6, k] + sums[7, k])))
        for i in range(end, count):
            for k in range(width):
                out[k] += values[i, k]
    for k in range(width):
        out[k] = (0.0 + out[k]) / count


@_compile
def _polyline_turns(direction, moving, tolerance, keep):  # (S,), (S,), (S+1,)
    last = direction.shape[0]
    keep[0] = keep[last] = True
    for i in range(1, last):
        turn = abs((direction[i] - direction[i - 1] + math.pi) % (2.0 * math.pi) - math.pi)
        keep[i] = turn > tolerance or not moving[i - 1] or not moving[i]


@_compile
def _minimum(a, b):  # np.minimum(a, b) of two numbers: b when equal (+0.0 / -0.0 too)
    return a if a < b else b


@_compile
def _limit_margin(v, yaw_rate, v_lo, v_hi, v_span, w_lo, w_hi, w_span, tolerance, out):
    v_top, w_top = v_hi + tolerance, w_hi + tolerance
    for k in range(v.shape[0]):
        speed = _minimum(v[k] - v_lo + tolerance, v_top - v[k]) / v_span
        turn = _minimum(yaw_rate[k] - w_lo + tolerance, w_top - yaw_rate[k]) / w_span
        out[k] = _minimum(speed, turn)


@_compile
def _change_margin(v, yaw_rate, v0, w0, budget_v, budget_w, accel_v, accel_w, out):
    for k in range(v.shape[0]):
        speed = (budget_v - abs(v[k] - v0)) / accel_v
        turn = (budget_w - abs(yaw_rate[k] - w0)) / accel_w
        out[k] = _minimum(speed, turn)


@_compile
def _nearest_point(points, x, y):  # (M, 2); einsum's dx*dx + dy*dy, the first minimum
    best, index = np.inf, 0
    for m in range(points.shape[0]):
        dx, dy = points[m, 0] - x, points[m, 1] - y
        distance_sq = dx * dx + dy * dy
        if distance_sq < best:
            best, index = distance_sq, m
    return index


@_compile
def _wrapped_abs(angle, out):  # (K,): |wrap_angle|, Python's float % = numpy's remainder
    for k in range(angle.shape[0]):
        out[k] = abs((angle[k] + math.pi) % (2.0 * math.pi) - math.pi)


@_compile
def _peak_abs_product(a, b, out):  # (M, K) time-major views
    for k in range(a.shape[1]):
        out[k] = -np.inf
    for i in range(a.shape[0]):
        for k in range(a.shape[1]):
            out[k] = max(out[k], abs(a[i, k] * b[i, k]))


@_compile
def _polyline_distance_max(px, py, vertices, nearest, out):  # (M, K) views; (K,), (K,)
    for k in range(out.shape[0]):
        out[k] = -np.inf
    for m in range(px.shape[0]):  # the inner loops run along K, contiguous in memory
        for s in range(vertices.shape[0] - 1):
            ax, ay = vertices[s, 0], vertices[s, 1]
            ux, uy = vertices[s + 1, 0] - ax, vertices[s + 1, 1] - ay
            length_sq = max(ux * ux + uy * uy, 1e-18)
            for k in range(px.shape[1]):
                ex, ey = px[m, k] - ax, py[m, k] - ay
                t = min(max((ex * ux + ey * uy) / length_sq, 0.0), 1.0)
                ex, ey = ex - t * ux, ey - t * uy
                distance_sq = ex * ex + ey * ey
                nearest[k] = distance_sq if s == 0 else min(nearest[k], distance_sq)
        for k in range(px.shape[1]):
            out[k] = max(out[k], nearest[k])
    for k in range(out.shape[0]):
        out[k] = math.sqrt(out[k])  # sqrt is monotone and correctly rounded: max of the roots


@_compile
def _collision_nearest(clearance, lengths, arc, command_v, accel_max, full, bound,
                       out):  # clearance (N+1, K), lengths / arc (N, K) views; (K,)
    count = out.shape[0]
    steps = lengths.shape[0]
    for k in range(count):
        out[k] = min(clearance[1, k], np.inf)
    for i in range(1, steps):
        for k in range(count):
            v = command_v[k]
            if full or arc[i - 1, k] < lengths[0, k] + v * v / (2.0 * accel_max):
                out[k] = min(out[k], clearance[i + 1, k])
    for k in range(count):
        out[k] = _minimum(out[k], bound[k])


@_compile
def _minmax_weigh(raw, reference, floors, weights, normalised, weighted, total):  # (T, K)
    rows, count = raw.shape
    for t in range(rows):
        low, high = np.inf, -np.inf
        for k in range(count):
            if reference[k]:
                low = min(low, raw[t, k])
                high = max(high, raw[t, k])
        if high - low > 1e-12 * max(1.0, abs(high)):
            span = max(high - low, floors[t])
            for k in range(count):
                normalised[t, k] = 1.0 - (high - raw[t, k]) / span
        else:
            for k in range(count):
                normalised[t, k] = 0.0
        for k in range(count):
            weighted[t, k] = normalised[t, k] * weights[t]
    for k in range(count):
        total[k] = weighted[0, k] if rows else 0.0
    for t in range(1, rows):
        for k in range(count):
            total[k] += weighted[t, k]


@_compile
def _first_negative(margins, out):  # (C, K)
    for k in range(margins.shape[1]):
        out[k] = 0
        for c in range(margins.shape[0]):
            if margins[c, k] < 0:
                out[k] = c + 1
                break


@_compile
def _best_two(total, admissible):
    best, second = -1, -1
    for k in range(total.shape[0]):
        if admissible[k] and (best < 0 or total[k] > total[best]):
            best = k
    for k in range(total.shape[0]):
        if admissible[k] and k != best and (second < 0 or total[k] > total[second]):
            second = k
    return best, second


def row_mean(values: np.ndarray) -> np.ndarray:
    """See :func:`mcdwa.backend.numpy_impl.row_mean` (numpy's pairwise order, here
    without the copy; rows longer than numpy's block, which it sums in halves: numpy)."""
    if values.ndim != 2 or values.shape[1] > PAIRWISE_BLOCK:
        return np.ascontiguousarray(values).mean(axis=1)
    out = np.empty(values.shape[0])
    if values.strides[0] < values.strides[1]:  # time-major: the same sums, along K
        _row_mean_time_major(values.T, out)
    else:
        _row_mean(values, out)
    return out


def polyline_turns(direction: np.ndarray, moving: np.ndarray, tolerance: float) -> np.ndarray:
    """See :func:`mcdwa.backend.numpy_impl.polyline_turns`."""
    if direction.ndim != 1 or moving.shape != direction.shape or len(direction) == 0:
        raise ValueError(f"polyline_turns takes (S >= 1,) directions and flags, got "
                         f"{direction.shape}, {moving.shape}")
    keep = np.empty(len(direction) + 1, dtype=np.bool_)
    _polyline_turns(np.asarray(direction, dtype=float), np.asarray(moving, dtype=np.bool_),
                    float(tolerance), keep)
    return keep


def limit_margin(v: np.ndarray, yaw_rate: np.ndarray, limits: tuple[float, ...],
                 tolerance: float) -> np.ndarray:
    """See :func:`mcdwa.backend.numpy_impl.limit_margin`."""
    out = np.empty(v.shape)
    _limit_margin(v, yaw_rate, *(float(x) for x in limits), float(tolerance), out)
    return out


def change_margin(v: np.ndarray, yaw_rate: np.ndarray, current: tuple[float, float],
                  budgets: tuple[float, float], accelerations: tuple[float, float]
                  ) -> np.ndarray:
    """See :func:`mcdwa.backend.numpy_impl.change_margin`."""
    out = np.empty(v.shape)
    _change_margin(v, yaw_rate, float(current[0]), float(current[1]), float(budgets[0]),
                   float(budgets[1]), float(accelerations[0]), float(accelerations[1]), out)
    return out


def nearest_point(points: np.ndarray, x: float, y: float) -> int:
    """See :func:`mcdwa.backend.numpy_impl.nearest_point`."""
    if points.ndim != 2 or points.shape[1] != 2 or len(points) == 0:
        raise ValueError(f"nearest_point takes points of shape (M >= 1, 2), got {points.shape}")
    return int(_nearest_point(points, float(x), float(y)))


def wrapped_abs(angle: np.ndarray) -> np.ndarray:
    """See :func:`mcdwa.backend.numpy_impl.wrapped_abs`."""
    angle = np.asarray(angle, dtype=float)
    out = np.empty(angle.shape)
    _wrapped_abs(angle.reshape(-1), out.reshape(-1))
    return out


def peak_abs_product(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """See :func:`mcdwa.backend.numpy_impl.peak_abs_product`."""
    if a.shape != b.shape or a.ndim != 2:
        raise ValueError(f"peak_abs_product shapes differ: {a.shape}, {b.shape}")
    out = np.empty(a.shape[0])
    _peak_abs_product(a.T, b.T, out)  # (M, K): contiguous for the time-major rollouts
    return out


def polyline_distance_max(points: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """See :func:`mcdwa.backend.numpy_impl.polyline_distance_max`."""
    if points.ndim != 3 or len(vertices) < 2:
        raise ValueError(f"polyline_distance_max takes (K, M, 2) points and >= 2 vertices, "
                         f"got {points.shape}, {np.shape(vertices)}")
    out, nearest = np.empty(points.shape[0]), np.empty(points.shape[0])
    _polyline_distance_max(points[..., 0].T, points[..., 1].T,
                           np.ascontiguousarray(vertices, dtype=float), nearest, out)
    return out


def collision_nearest(clearance: np.ndarray, lengths: np.ndarray, arc: np.ndarray,
                      command_v: np.ndarray, accel_max: float, full: bool,
                      bound: np.ndarray) -> np.ndarray:
    """See :func:`mcdwa.backend.numpy_impl.collision_nearest`."""
    count, steps = lengths.shape
    if clearance.shape != (count, steps + 1) or arc.shape != lengths.shape or \
            command_v.shape != (count,) or bound.shape != (count,):
        raise ValueError(f"collision_nearest shapes differ: {clearance.shape}, "
                         f"{lengths.shape}, {arc.shape}, {command_v.shape}, {bound.shape}")
    out = np.empty(count)
    _collision_nearest(clearance.T, lengths.T, arc.T, np.asarray(command_v, dtype=float),
                       float(accel_max), bool(full), np.asarray(bound, dtype=float), out)
    return out


def minmax_weigh(raw: np.ndarray, reference: np.ndarray, floors: np.ndarray,
                 weights: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """See :func:`mcdwa.backend.numpy_impl.minmax_weigh`."""
    normalised, weighted = np.empty_like(raw), np.empty_like(raw)
    total = np.empty(raw.shape[1])
    _minmax_weigh(raw, reference, np.asarray(floors, dtype=float),
                  np.asarray(weights, dtype=float), normalised, weighted, total)
    return normalised, weighted, total


def first_negative(margins: np.ndarray) -> np.ndarray:
    """See :func:`mcdwa.backend.numpy_impl.first_negative`."""
    out = np.empty(margins.shape[1], dtype=np.intp)
    _first_negative(margins, out)
    return out


def best_two(total: np.ndarray, admissible: np.ndarray) -> tuple[int, int]:
    """See :func:`mcdwa.backend.numpy_impl.best_two`."""
    best, second = _best_two(total, admissible)
    return int(best), int(second)


@_compile
def _ring(ti, tj, k, tile_rows, tile_cols, out):
    """Write the blocks at Chebyshev distance ``k`` (in blocks) from block (ti, tj) that lie
    on the grid of blocks into ``out``, row by row; return how many."""
    count = 0
    for di in range(-k, k + 1):
        i = ti + di
        if i < 0 or i >= tile_rows:
            continue
        step = 1 if (di == -k or di == k) else 2 * k
        for dj in range(-k, k + 1, max(step, 1)):
            j = tj + dj
            if 0 <= j < tile_cols:
                out[count] = i * tile_cols + j
                count += 1
    return count


@_compile
def _sparse_candidates(blocked, x_min, y_min, x_max, y_max, h, tile):  # see the wrapper
    rows, cols = blocked.shape
    framed_rows, framed_cols = rows + 2, cols + 2
    fx, fy = x_min - h, y_min - h
    tile_rows, tile_cols = -(-framed_rows // tile), -(-framed_cols // tile)
    blocks = tile_rows * tile_cols
    # the blocked squares bucketed by block, row-major within a bucket
    bucket_count = np.zeros(blocks + 1, dtype=np.intp)
    for r in range(rows):
        for c in range(cols):
            if blocked[r, c]:
                bucket_count[((r + 1) // tile) * tile_cols + (c + 1) // tile + 1] += 1
    bucket_start = np.cumsum(bucket_count)  # (blocks + 1,), bucket b is [b, b + 1)
    fill = bucket_start[:-1].copy()
    square_flat = np.empty(bucket_start[-1], dtype=np.intp)
    for r in range(rows):
        for c in range(cols):
            if blocked[r, c]:
                b = ((r + 1) // tile) * tile_cols + (c + 1) // tile
                square_flat[fill[b]] = r * cols + c
                fill[b] += 1
    # each block's Chebyshev distance (in blocks) to the nearest block with a square: the
    # rings nearer than that are empty and skipped (breadth-first over the 8 neighbours)
    nearest_ring = np.full(blocks, -1, dtype=np.intp)
    queue = np.empty(blocks, dtype=np.intp)
    head, tail = 0, 0
    for b in range(blocks):
        if bucket_start[b + 1] > bucket_start[b]:
            nearest_ring[b] = 0
            queue[tail] = b
            tail += 1
    while head < tail:
        b = queue[head]
        head += 1
        bi, bj = b // tile_cols, b % tile_cols
        for di in range(-1, 2):
            for dj in range(-1, 2):
                i, j = bi + di, bj + dj
                if 0 <= i < tile_rows and 0 <= j < tile_cols and nearest_ring[
                        i * tile_cols + j] < 0:
                    nearest_ring[i * tile_cols + j] = nearest_ring[b] + 1
                    queue[tail] = i * tile_cols + j
                    tail += 1
    count = np.zeros(blocks, dtype=np.intp)
    capacity = 16 * blocks + 16
    out_x, out_y = np.empty(capacity), np.empty(capacity)
    used = 0
    chosen = np.empty(square_flat.shape[0] + 1, dtype=np.intp)
    reach_rings = max(tile_rows, tile_cols)
    ring = np.empty(8 * reach_rings + 1, dtype=np.intp)  # one ring's blocks (_ring)
    for ti in range(tile_rows):
        for tj in range(tile_cols):
            b = ti * tile_cols + tj
            row0, col0 = ti * tile, tj * tile
            row1, col1 = min(row0 + tile, framed_rows), min(col0 + tile, framed_cols)
            bx0 = min(max(fx + col0 * h, x_min), x_max)
            bx1 = min(max(fx + col1 * h, x_min), x_max)
            by0 = min(max(fy + row0 * h, y_min), y_max)
            by1 = min(max(fy + row1 * h, y_min), y_max)
            lower_0, lower_1, lower_2, lower_3 = bx0 - x_min, x_max - bx1, by0 - y_min, y_max - by1
            bound = min(min(min(bx1 - x_min, x_max - bx0), by1 - y_min), y_max - by0)
            # pass 1: the smallest upper distance, ring after ring of blocks (ring k's
            # squares are at least (k - 1) * tile * h from this block)
            rings = 0
            empty = nearest_ring[b] if nearest_ring[b] >= 0 else reach_rings + 1
            for k in range(empty, reach_rings + 1):
                if k >= 1 and (k - 1) * tile * h > bound + 1e-6:
                    break
                rings = k + 1
                for n in range(_ring(ti, tj, k, tile_rows, tile_cols, ring)):
                    other = ring[n]
                    for q in range(bucket_start[other], bucket_start[other + 1]):
                        flat = square_flat[q]
                        sx0 = x_min + (flat % cols) * h
                        sy0 = y_min + (flat // cols) * h
                        far_x = max(max(abs(sx0 + 0.5 * h - bx0),
                                        abs(sx0 + 0.5 * h - bx1)) - 0.5 * h, 0.0)
                        far_y = max(max(abs(sy0 + 0.5 * h - by0),
                                        abs(sy0 + 0.5 * h - by1)) - 0.5 * h, 0.0)
                        bound = min(bound, math.sqrt(far_x * far_x + far_y * far_y))
            # pass 2: the squares whose lower distance is within the bound
            taken = 0
            for k in range(empty, rings):
                for n in range(_ring(ti, tj, k, tile_rows, tile_cols, ring)):
                    other = ring[n]
                    for q in range(bucket_start[other], bucket_start[other + 1]):
                        flat = square_flat[q]
                        sx0 = x_min + (flat % cols) * h
                        sy0 = y_min + (flat // cols) * h
                        gap_x = max(max(sx0 - bx1, bx0 - sx0 - h), 0.0)
                        gap_y = max(max(sy0 - by1, by0 - sy0 - h), 0.0)
                        if math.sqrt(gap_x * gap_x + gap_y * gap_y) <= bound + 1e-9:
                            chosen[taken] = flat
                            taken += 1
            for a in range(1, taken):  # row-major order (insertion sort; a few squares)
                value = chosen[a]
                z = a - 1
                while z >= 0 and chosen[z] > value:
                    chosen[z + 1] = chosen[z]
                    z -= 1
                chosen[z + 1] = value
            sides = 0
            if lower_0 <= bound + 1e-9:
                sides += row1 - row0
            if lower_1 <= bound + 1e-9:
                sides += row1 - row0
            if lower_2 <= bound + 1e-9:
                sides += col1 - col0
            if lower_3 <= bound + 1e-9:
                sides += col1 - col0
            need = used + taken + sides
            if need > capacity:
                capacity = 2 * need
                grown_x, grown_y = np.empty(capacity), np.empty(capacity)
                grown_x[:used], grown_y[:used] = out_x[:used], out_y[:used]
                out_x, out_y = grown_x, grown_y
            for a in range(taken):
                out_x[used] = x_min + (chosen[a] % cols) * h
                out_y[used] = y_min + (chosen[a] // cols) * h
                used += 1
            if lower_0 <= bound + 1e-9:
                for r in range(row0, row1):
                    out_x[used], out_y[used] = x_min - h, fy + r * h
                    used += 1
            if lower_1 <= bound + 1e-9:
                for r in range(row0, row1):
                    out_x[used], out_y[used] = x_max, fy + r * h
                    used += 1
            if lower_2 <= bound + 1e-9:
                for c in range(col0, col1):
                    out_x[used], out_y[used] = fx + c * h, y_min - h
                    used += 1
            if lower_3 <= bound + 1e-9:
                for c in range(col0, col1):
                    out_x[used], out_y[used] = fx + c * h, y_max
                    used += 1
            count[b] = taken + sides
    all_x, all_y = out_x[:used].copy(), out_y[:used].copy()
    # each framed cell -> its block's list: the first square, then the rest
    start = np.cumsum(count) - count
    cells = framed_rows * framed_cols
    corner_x, corner_y = np.empty(cells), np.empty(cells)
    extra_count, extra_start = np.empty(cells, dtype=np.int32), np.empty(cells, dtype=np.intp)
    for r in range(framed_rows):
        for c in range(framed_cols):
            b = (r // tile) * tile_cols + c // tile
            cell = r * framed_cols + c
            first = start[b]
            corner_x[cell], corner_y[cell] = all_x[first], all_y[first]
            extra_count[cell] = count[b] - 1
            extra_start[cell] = first + 1
    return corner_x, corner_y, extra_count, extra_start, all_x, all_y


def sparse_candidates(blocked: np.ndarray, bounds: tuple[float, float, float, float],
                      resolution: float, tile: int) -> tuple[np.ndarray, ...]:
    """See :func:`mcdwa.backend.numpy_impl.sparse_candidates` (here the squares of each
    block are found ring after ring of neighbouring blocks instead of with a KD-tree)."""
    x_min, y_min, x_max, y_max = (float(v) for v in bounds)
    return _sparse_candidates(np.ascontiguousarray(blocked, dtype=np.bool_), x_min, y_min,
                              x_max, y_max, float(resolution), int(tile))


@_compile
def _segment_clear(start_x, start_y, delta_x, delta_y, length, intervals, needed, table):
    """One segment's test of numpy_impl.farthest_clear, stopping at the first failure."""
    h = length / intervals
    previous = 0.0
    for k in range(int(intervals) + 1):
        t = min(k / intervals, 1.0)
        here = _static_point(table, start_x + t * delta_x, start_y + t * delta_y)
        if here < needed:
            return False
        # 0.5 * min(pairs) > 0 iff every 0.5 * pair > 0 (rounding is monotone)
        if k > 0 and not 0.5 * (previous + here - h) > 0.0:
            return False
        previous = here
    return True


@_compile
def _farthest_clear(start_x, start_y, delta_x, delta_y, length, fine, coarse, use_coarse,
                    needed, table):
    for i in range(delta_x.shape[0] - 1, -1, -1):  # farthest first: the first clear wins
        if use_coarse and not _segment_clear(start_x, start_y, delta_x[i], delta_y[i],
                                             length[i], coarse[i], needed[i], table):
            continue
        if _segment_clear(start_x, start_y, delta_x[i], delta_y[i], length[i], fine[i],
                          needed[i], table):
            return i
    return -1


def farthest_clear(start: np.ndarray, ends: np.ndarray, needed: np.ndarray, step: float,
                   subdivide: int, coarse: bool, table: ClearanceTable) -> int:
    """See :func:`mcdwa.backend.numpy_impl.farthest_clear` (here segment after segment,
    farthest first, each stopping at its first failing sample)."""
    start = np.asarray(start, dtype=float)
    delta = np.atleast_2d(ends) - np.atleast_2d(start)  # numpy's arithmetic, as the twin's
    length = np.hypot(delta[:, 0], delta[:, 1])
    cells = np.maximum(np.ceil(length / step), 1.0)
    return int(_farthest_clear(float(start[0]), float(start[1]),
                               np.ascontiguousarray(delta[:, 0]),
                               np.ascontiguousarray(delta[:, 1]), length, cells * subdivide,
                               cells * 1, bool(coarse),
                               np.ascontiguousarray(needed, dtype=float), table))


_NEIGHBOUR_ROWS = np.array([-1, -1, -1, 0, 0, 1, 1, 1])
_NEIGHBOUR_COLS = np.array([-1, 0, 1, -1, 1, -1, 0, 1])


@_compile
def _grid_graph(passable, cell_cost, use_cost, neighbour_rows, neighbour_cols, data,
                indices, indptr):  # returns the edge count
    height, width = passable.shape
    diagonal = math.sqrt(2.0)
    count = 0
    for row in range(height):
        for col in range(width):
            source = row * width + col
            indptr[source] = count
            if not passable[row, col]:
                continue
            for k in range(8):
                d_row, d_col = neighbour_rows[k], neighbour_cols[k]
                r, c = row + d_row, col + d_col
                if r < 0 or r >= height or c < 0 or c >= width or not passable[r, c]:
                    continue
                weight = 1.0
                if d_row != 0 and d_col != 0:
                    if not (passable[r, col] and passable[row, c]):
                        continue
                    weight = diagonal
                target = r * width + c
                if use_cost:
                    weight = weight * 0.5 * (cell_cost[source] + cell_cost[target])
                data[count] = weight
                indices[count] = target
                count += 1
    indptr[height * width] = count
    return count


def grid_graph(passable: np.ndarray, cell_cost: np.ndarray | None
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """See :func:`mcdwa.backend.numpy_impl.grid_graph` (here one pass over the cells)."""
    passable = np.ascontiguousarray(passable, dtype=np.bool_)
    n_cells = passable.size
    data = np.empty(8 * n_cells)
    indices = np.empty(8 * n_cells, dtype=np.int32)
    indptr = np.empty(n_cells + 1, dtype=np.int32)
    cost = np.zeros(1) if cell_cost is None else np.ascontiguousarray(cell_cost, dtype=float)
    count = _grid_graph(passable, cost, cell_cost is not None, _NEIGHBOUR_ROWS,
                        _NEIGHBOUR_COLS, data, indices, indptr)
    return data[:count].copy(), indices[:count].copy(), indptr
