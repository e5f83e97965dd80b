"""Compiled inner loops (numba), optional: ``pip install 'mcdwa[fast]'``.

Each kernel does, element for element, the same IEEE operations in the same order as
the numpy code it replaces (additions, products, square roots, minima; no
trigonometry, no fused multiply-add: numba compiles without fastmath), so both give
bit-identical values and the planner the same decisions; ``tests/test_kernels.py``
checks that. Without numba, :data:`AVAILABLE` is False and the callers keep their
numpy code. Kernels are compiled on first use and cached on disk.
"""

from __future__ import annotations

import math

import numpy as np

try:
    import numba
except ImportError:  # the pure-numpy fallback
    numba = None

AVAILABLE = numba is not None


def inner_last(*arrays):
    """The 2-D arrays of one shape, all transposed if the first one's last axis has the
    larger stride (the kernels' inner loop then walks its memory in order). The kernels do
    no bounds checks, so the shapes are checked here."""
    if any(array.shape != arrays[0].shape for array in arrays):
        raise ValueError(f"kernel arrays differ in shape: {[a.shape for a in arrays]}")
    if abs(arrays[0].strides[0]) < abs(arrays[0].strides[1]):
        return tuple(array.T for array in arrays)
    return arrays


def cumulative_sum_time_major(steps, sums):  # (N, K) views
    count = steps.shape[1]
    for k in range(count):
        sums[0, k] = steps[0, k]
    for i in range(1, steps.shape[0]):
        for k in range(count):
            sums[i, k] = sums[i - 1, k] + steps[i, k]


def clearance(px, py, bounds, resolution, framed_cols, corner_x, corner_y, extra_count,
               extra_start, extra_x, extra_y, out):  # px, py, out: (A, B), any layout
    x_min, y_min, x_max, y_max = bounds
    inverse = 1.0 / resolution
    for a in range(px.shape[0]):
        for b in range(px.shape[1]):
            x = min(max(px[a, b], x_min), x_max)
            y = min(max(py[a, b], y_min), y_max)
            cell = (int((y - y_min) * inverse) * framed_cols + int((x - x_min) * inverse)
                    + framed_cols + 1)
            best = square_gap_sq(corner_x[cell], corner_y[cell], x, y, resolution)
            start = extra_start[cell]
            for j in range(start, start + extra_count[cell]):
                best = min(best, square_gap_sq(extra_x[j], extra_y[j], x, y, resolution))
            out[a, b] = math.sqrt(best)


def square_gap_sq(corner_x, corner_y, x, y, resolution):
    gap_x = corner_x - x
    gap_x = max(max(gap_x, -gap_x - resolution), 0.0)
    gap_y = corner_y - y
    gap_y = max(max(gap_y, -gap_y - resolution), 0.0)
    return gap_x * gap_x + gap_y * gap_y


def disc_clearance(x, y, obstacles, dt, predict, distance):  # x, y, distance: (K, N+1)
    for j in range(obstacles.shape[0]):
        obstacle_x, obstacle_y = obstacles[j, 0], obstacles[j, 1]
        vx, vy, radius = obstacles[j, 2], obstacles[j, 3], obstacles[j, 4]
        for i in range(x.shape[1]):
            centre_x, centre_y = obstacle_x, obstacle_y
            if predict:
                time = i * dt
                centre_x, centre_y = obstacle_x + vx * time, obstacle_y + vy * time
            for k in range(x.shape[0]):
                gap_x, gap_y = x[k, i] - centre_x, y[k, i] - centre_y
                gap = math.sqrt(gap_x * gap_x + gap_y * gap_y) - radius
                distance[k, i] = min(distance[k, i], gap)


def polyline_distance(px, py, vertices, out):  # px, py, out: (A, B), any layout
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


def ramp_velocities(state, controls, dt, accel_limits, ramp, v, yaw_rate, yaw, heading):
    """v, yaw_rate, yaw (float64) and the float32 heading, all (N, K) views (time-major)."""
    count = controls.shape[0]
    total = np.empty(count)  # the running sum of yaw_rate * dt
    for k in range(count):
        heading[0, k] = np.float32(state[2])
    for i in range(v.shape[0]):
        elapsed = dt * (i + 1.0)
        reach_v, reach_w = accel_limits[0] * elapsed, accel_limits[1] * elapsed
        for k in range(count):
            if ramp:
                v[i, k] = min(max(controls[k, 0] - state[3], -reach_v), reach_v) + state[3]
                yaw_rate[i, k] = (min(max(controls[k, 1] - state[4], -reach_w), reach_w)
                                  + state[4])
                step = yaw_rate[i, k] * dt
                total[k] = step if i == 0 else total[k] + step
                yaw[i, k] = total[k] + state[2]
            else:
                v[i, k], yaw_rate[i, k] = controls[k, 0], controls[k, 1]
                yaw[i, k] = controls[k, 1] * dt * (i + 1.0) + state[2]
            if i + 1 < v.shape[0]:
                heading[i + 1, k] = np.float32(yaw[i, k])


def integrate_positions(state, v, cos_heading, sin_heading, dt, x, y):
    """x, y from the per-period speeds and float32 heading cosines, all (N, K) views."""
    count = v.shape[1]
    total_x, total_y = np.empty(count), np.empty(count)
    for i in range(v.shape[0]):
        for k in range(count):
            distance = v[i, k] * dt
            step_x = distance * np.float64(cos_heading[i, k])
            step_y = distance * np.float64(sin_heading[i, k])
            total_x[k] = step_x if i == 0 else total_x[k] + step_x
            total_y[k] = step_y if i == 0 else total_y[k] + step_y
            x[i, k], y[i, k] = total_x[k] + state[0], total_y[k] + state[1]


def project_onto_polyline(px, py, vertices, distance, along):  # (P,) points; (S+1, 2)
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


def curvature_ratio(x, y, y_only, eps, out):  # x, y: (K, N) views; out: (K, N-2), C order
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


def braking_slack_arc(v, edge_clearance, lengths, arc, threshold, dt, accel_max, out):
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


if AVAILABLE:  # compiled in place; square_gap_sq first, as clearance calls it by name
    _compile = numba.njit(cache=True, nogil=True)
    square_gap_sq = _compile(square_gap_sq)
    cumulative_sum_time_major = _compile(cumulative_sum_time_major)
    clearance = _compile(clearance)
    disc_clearance = _compile(disc_clearance)
    polyline_distance = _compile(polyline_distance)
    ramp_velocities = _compile(ramp_velocities)
    integrate_positions = _compile(integrate_positions)
    project_onto_polyline = _compile(project_onto_polyline)
    curvature_ratio = _compile(curvature_ratio)
    braking_slack_arc = _compile(braking_slack_arc)
