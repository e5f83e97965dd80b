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

from mcdwa.backend import ClearanceTable

NAME = "numba"
_compile = numba.njit(cache=True, nogil=True)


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
def _clearance(px, py, bounds, resolution, framed_cols, corner_x, corner_y, extra_count,
               extra_start, extra_x, extra_y, out):  # px, py, out: (A, B), any layout
    x_min, y_min, x_max, y_max = bounds
    inverse = 1.0 / resolution
    for a in range(px.shape[0]):
        for b in range(px.shape[1]):
            x = min(max(px[a, b], x_min), x_max)
            y = min(max(py[a, b], y_min), y_max)
            cell = (int((y - y_min) * inverse) * framed_cols + int((x - x_min) * inverse)
                    + framed_cols + 1)
            best = _square_gap_sq(corner_x[cell], corner_y[cell], x, y, resolution)
            start = extra_start[cell]
            for j in range(start, start + extra_count[cell]):
                best = min(best, _square_gap_sq(extra_x[j], extra_y[j], x, y, resolution))
            out[a, b] = math.sqrt(best)


@_compile
def _disc_clearance(x, y, centre_x, centre_y, radius, out):  # x, y, out: (A, B)
    for j in range(radius.shape[0]):
        for i in range(x.shape[1]):
            cx, cy = centre_x[i, j], centre_y[i, j]
            for k in range(x.shape[0]):
                gap_x, gap_y = x[k, i] - cx, y[k, i] - cy
                gap = math.sqrt(gap_x * gap_x + gap_y * gap_y) - radius[j]
                out[k, i] = min(out[k, i], gap)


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
def _curvature_ratio(x, y, y_only, eps, out):  # x, y: (K, N) views; out: (K, N-2), C order
    for i in range(x.shape[1] - 2):  # time-major input: the inner loop runs along K
        if y_only:
            for k in range(x.shape[0]):
                before_x, before_y = x[k, i + 1] - x[k, i], y[k, i + 1] - y[k, i]
                after_y = y[k, i + 2] - y[k, i + 1]
                denominator = before_x * before_x + before_y * before_y + eps
                out[k, i] = abs(after_y - before_y) / denominator
        else:
            for k in range(x.shape[0]):
                before_x, before_y = x[k, i + 1] - x[k, i], y[k, i + 1] - y[k, i]
                after_x, after_y = x[k, i + 2] - x[k, i + 1], y[k, i + 2] - y[k, i + 1]
                denominator = before_x * before_x + before_y * before_y + eps
                bend = abs(before_x * after_y - before_y * after_x) / math.sqrt(denominator)
                out[k, i] = bend / denominator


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
    for i in range(v.shape[0]):
        for k in range(count):
            if i == 0:
                step_x, step_y = v[i, k] * cos0 * dt, v[i, k] * sin0 * dt
                total_x[k], total_y[k] = step_x, step_y
            else:
                step_x = v[i, k] * np.float64(cos_heading[i - 1, k]) * dt
                step_y = v[i, k] * np.float64(sin_heading[i - 1, k]) * dt
                total_x[k] += step_x
                total_y[k] += step_y
            x[i, k], y[i, k] = total_x[k] + x0, total_y[k] + y0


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
    _clearance(px, py, table.bounds, table.resolution, table.framed_cols, table.corner_x,
               table.corner_y, table.extra_count, table.extra_start, table.extra_x,
               table.extra_y, inner_out)
    return out.reshape(points.shape[:-1])


def disc_clearance(x: np.ndarray, y: np.ndarray, centre_x: np.ndarray, centre_y: np.ndarray,
                   radius: np.ndarray, out: np.ndarray) -> np.ndarray:
    """See :func:`mcdwa.backend.numpy_impl.disc_clearance`."""
    if not x.shape == y.shape == out.shape or centre_x.shape != (x.shape[1], len(radius)) \
            or centre_y.shape != centre_x.shape:
        raise ValueError(f"disc_clearance shapes differ: points {x.shape}, {y.shape}, out "
                         f"{out.shape}, centres {centre_x.shape}, radii {radius.shape}")
    _disc_clearance(x, y, centre_x, centre_y, radius, out)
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
    out = np.empty((x.shape[0], max(x.shape[1] - 2, 0)))
    _curvature_ratio(x, y, bool(y_only), float(eps), out)
    return out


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
