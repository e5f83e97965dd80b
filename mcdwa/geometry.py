"""Geometry helpers shared by the core: angles, polylines, path lengths (SI units, radians)."""

from __future__ import annotations

import numpy as np

from mcdwa import backend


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
    return backend.get().project_onto_polyline(np.asarray(points, dtype=float),
                                               np.asarray(vertices, dtype=float))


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
    return backend.get().polyline_distance(points, np.asarray(vertices, dtype=float))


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
    moving = np.hypot(step[:, 0], step[:, 1]) > 1e-12
    return points[backend.get().polyline_turns(direction, moving, float(tolerance))]
