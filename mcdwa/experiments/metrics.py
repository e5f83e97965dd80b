"""Episode metrics (Table II's MSD, PL, PC, TS, plus success and jerk), defined exactly.

- **TS** (steps): control cycles executed.
- **PL** (m): Σ ||p_{i+1} - p_i|| over the executed positions.
- **MSD** (m): minimum over executed poses of the distance from the robot's
  *edge* to the nearest static cell or moving obstacle (0 on contact).
- **PC** (1/m): Σ |Δψ| / PL, where ψ_i is the direction of travel of segment
  i and Δψ the wrapped change between consecutive moving segments (segments
  shorter than 1 mm are skipped). This is the length-weighted mean of the
  absolute curvature: a circle of radius R gives 1/R, a straight line 0.
- **PC_eq12** (1/m): the paper's Eq. 12 itself applied to the executed
  positions p_0..p_T, one per control cycle: mean over i of
  |y_{i+2} - 2 y_{i+1} + y_i| / (|p_{i+1} - p_i|² + ε), ε = 1e-4 m² (the
  planner's own constant). The y-only second difference is not rotation
  invariant and depends on the speed profile; see docs/DECISIONS.md.
- **jerk_linear / jerk_angular** (m/s³, rad/s³): mean |Δ²v| / Δt² and
  mean |Δ²ω| / Δt² of the executed velocities.
- **planning_ms**: mean wall time of one planning cycle.
"""

from __future__ import annotations

import numpy as np

from mcdwa.dwa.terms import CURVATURE_EPS
from mcdwa.geometry import wrap_angle
from mcdwa.maps.grid import GridMap
from mcdwa.world import World

__all__ = ["mean_jerk", "min_edge_clearance", "path_curvature", "path_curvature_eq12",
           "resample_by_arc_length"]

MIN_SEGMENT = 1e-3  # m; shorter segments carry no direction


def path_curvature(positions: np.ndarray) -> float:
    """PC: total absolute turning of the direction of travel per metre, 1/m."""
    step = np.diff(positions, axis=0)
    length = np.hypot(step[:, 0], step[:, 1])
    moving = length > MIN_SEGMENT
    if moving.sum() < 2:
        return 0.0
    direction = np.arctan2(step[moving, 1], step[moving, 0])
    turning = np.abs(wrap_angle(np.diff(direction))).sum()
    return float(turning / length.sum())


def resample_by_arc_length(positions: np.ndarray, spacing: float) -> np.ndarray:
    """Points every ``spacing`` m of arc length along the polyline (linear interpolation).

    Parameters
    ----------
    positions : ndarray of shape (T, 2)
    spacing : float
        m, > 0.

    Returns
    -------
    ndarray of shape (S, 2)
        Starts at the first position; the last point is the one at
        ``floor(PL / spacing) * spacing`` (the remainder is dropped).
    """
    if not spacing > 0:
        raise ValueError(f"spacing must be > 0 m, got {spacing!r}")
    step = np.hypot(*np.diff(positions, axis=0).T)
    arc = np.concatenate([[0.0], np.cumsum(step)])
    keep = np.concatenate([[True], step > 0])  # np.interp needs increasing arc lengths
    stations = np.arange(0.0, arc[-1] + 1e-12, spacing)
    return np.stack([np.interp(stations, arc[keep], positions[keep, 0]),
                     np.interp(stations, arc[keep], positions[keep, 1])], axis=1)


def path_curvature_eq12(positions: np.ndarray, *, eps: float = CURVATURE_EPS,
                        spacing: float | None = None) -> float:
    """PC_eq12: Eq. 12's y-only second difference over the executed path, 1/m.

    Parameters
    ----------
    positions : ndarray of shape (T, 2)
        One position per control cycle.
    eps : float
        ε of Eq. 12, m² (default the planner's 1e-4).
    spacing : float, optional
        Resample at this arc length first (m); None uses the positions as they are.

    Returns
    -------
    float
        mean_i |y_{i+2} - 2 y_{i+1} + y_i| / ((x_{i+1} - x_i)² + (y_{i+1} - y_i)² + eps),
        0 with fewer than three points.
    """
    points = positions if spacing is None else resample_by_arc_length(positions, spacing)
    if len(points) < 3:
        return 0.0
    step = np.diff(points, axis=0)
    bend = np.abs(np.diff(points[:, 1], n=2))
    return float((bend / ((step[:-1] ** 2).sum(axis=1) + eps)).mean())


def mean_jerk(series: np.ndarray, dt: float) -> float:
    """Mean |second difference| / dt² of a velocity series (T,)."""
    if len(series) < 3:
        return 0.0
    return float(np.abs(np.diff(series, n=2)).mean() / dt**2)


def min_edge_clearance(positions: np.ndarray, grid: GridMap, robot_radius: float,
                       obstacle_positions: np.ndarray | None = None,
                       obstacle_radii: np.ndarray | None = None) -> float:
    """MSD: smallest robot-edge distance to any obstacle over the positions, m.

    Parameters
    ----------
    positions : ndarray of shape (T, 2)
    obstacle_positions : ndarray of shape (T, J, 2), optional
        Moving obstacle centres at the same instants.
    obstacle_radii : ndarray of shape (J,), optional
    """
    if obstacle_positions is None or obstacle_positions.shape[1] == 0:
        distance = World(grid).clearance(positions)
    else:
        distance = World.with_radii(grid, obstacle_radii).clearance(positions,
                                                                    centres=obstacle_positions)
    return float(max(distance.min() - robot_radius, 0.0))
