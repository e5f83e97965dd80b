"""Geometry helpers shared by the core: angles, polylines, path lengths (SI units, radians)."""

from __future__ import annotations

import numpy as np

from mcdwa import kernels


def wrap_angle(angle: np.ndarray) -> np.ndarray:
    """Wrap radians to [-π, π)."""
    return (np.asarray(angle) + np.pi) % (2.0 * np.pi) - np.pi


def path_length(points: np.ndarray) -> float:
    """Sum of the segment lengths of a polyline.

    Parameters
    ----------
    points : array_like of shape (M, 2)
        Vertices in metres; M may be 0 or 1 (length 0).

    Returns
    -------
    float
        Length in metres.
    """
    points = np.asarray(points, dtype=float)
    if points.ndim != 2 or points.shape[1] != 2:
        raise ValueError(f"points must have shape (M, 2), got {points.shape}")
    if len(points) < 2:
        return 0.0
    return float(np.hypot(*np.diff(points, axis=0).T).sum())


def project_onto_polyline(points: np.ndarray,
                          vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance of each point to a polyline and the arc length of its nearest point.

    For the distance alone, :func:`polyline_distance` is cheaper.

    Parameters
    ----------
    points : ndarray of shape (..., 2)
    vertices : ndarray of shape (S+1, 2), S >= 1

    Returns
    -------
    distance, along : ndarrays of shape (...), m
    """
    if kernels.AVAILABLE:
        flat = np.asarray(points, dtype=float).reshape(-1, 2)
        distance, along = np.empty(len(flat)), np.empty(len(flat))
        kernels.project_onto_polyline(flat[:, 0], flat[:, 1],
                                      np.ascontiguousarray(vertices, dtype=float), distance, along)
        return distance.reshape(points.shape[:-1]), along.reshape(points.shape[:-1])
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


def polyline_distance(points: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """Distance of each point to a polyline, as :func:`project_onto_polyline` computes it.

    Meant for large batches such as every rollout point: the segments are visited in
    turn, each over all points at once, keeping the running minimum, so the working
    arrays stay of shape (...) instead of (..., S) (several times faster once S > 1).

    Parameters
    ----------
    points : ndarray of shape (..., 2)
    vertices : ndarray of shape (S+1, 2), S >= 1

    Returns
    -------
    distance : ndarray of shape (...), m
    """
    px, py = points[..., 0], points[..., 1]  # (...)
    if kernels.AVAILABLE and px.ndim == 2:
        out = np.empty_like(px)  # laid out like the points
        px, py, inner_out = kernels.inner_last(px, py, out)
        kernels.polyline_distance(px, py, np.ascontiguousarray(vertices, dtype=float),
                                  inner_out)
        return out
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


def simplify_polyline(points: np.ndarray, *, tolerance: float = 1e-6) -> np.ndarray:
    """Drop interior points where the polyline does not turn (same segment direction).

    A point is dropped only if the segments on both sides have the same
    direction within ``tolerance`` rad, so a gently curving path keeps its points.

    Parameters
    ----------
    points : ndarray of shape (M, 2)

    Returns
    -------
    vertices : ndarray of shape (S+1, 2), the same polyline
    """
    if len(points) <= 2:
        return points
    step = np.diff(points, axis=0)
    direction = np.arctan2(step[:, 1], step[:, 0])
    turn = np.abs((np.diff(direction) + np.pi) % (2.0 * np.pi) - np.pi)
    moving = np.hypot(step[:, 0], step[:, 1]) > 1e-12
    keep_inner = (turn > tolerance) | ~moving[:-1] | ~moving[1:]
    keep = np.concatenate([[True], keep_inner, [True]])
    return points[keep]
