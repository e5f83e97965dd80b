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
    # lower-left corner (x, y) of the blocked cell nearest to each cell of the framed grid
    _corner_x: np.ndarray = field(init=False, repr=False)
    _corner_y: np.ndarray = field(init=False, repr=False)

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
        framed = np.pad(blocked, 1, constant_values=True)
        _, nearest = ndimage.distance_transform_edt(~framed, return_indices=True)
        ox, oy = origin[0] - resolution, origin[1] - resolution  # corner of framed cell (0, 0)
        corner_x = (ox + nearest[1] * resolution).ravel()
        corner_y = (oy + nearest[0] * resolution).ravel()
        object.__setattr__(self, "occupancy", occupancy)
        object.__setattr__(self, "resolution", resolution)
        object.__setattr__(self, "origin", origin)
        object.__setattr__(self, "blocked", blocked)
        object.__setattr__(self, "_corner_x", corner_x)
        object.__setattr__(self, "_corner_y", corner_y)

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
    def clearance_at(self, points: np.ndarray, *, window: int = 1) -> np.ndarray:
        """Distance from each point to the nearest blocked cell or the map edge.

        The nearest blocked cell is looked up in the precomputed Euclidean
        distance transform (O(1) per point) and the exact point-to-square
        distance to it is returned. The transform records the blocked cell
        nearest to a cell's *centre*, which can be farther from an off-centre
        point than another blocked cell (an overestimate of up to ~1.4 cells);
        ``window=3`` or ``5`` takes the minimum over the cells recorded for the
        3x3 / 5x5 neighbourhood, which is exact in practice (5x5: no error in
        random trials). Points inside a blocked cell or outside the map get 0.

        Parameters
        ----------
        points : ndarray of shape (..., 2)
            World (x, y), metres.
        window : {1, 3, 5}
            Neighbourhood of cells whose nearest blocked cell is considered.

        Returns
        -------
        clearance : ndarray of shape (...)
            Metres, >= 0.
        """
        points = np.asarray(points, dtype=float)
        x_min, y_min, x_max, y_max = self.bounds
        px = np.clip(points[..., 0], x_min, x_max)  # outside points project onto the edge
        py = np.clip(points[..., 1], y_min, y_max)
        inverse = 1.0 / self.resolution
        framed_rows, framed_cols = self.shape[0] + 2, self.shape[1] + 2
        cols = ((px - x_min) * inverse).astype(np.intp) + 1  # +1: the frame ring
        rows = ((py - y_min) * inverse).astype(np.intp) + 1
        if window == 1:  # rows/cols of clipped points already lie inside the framed grid
            flat = rows * framed_cols + cols
            return np.sqrt(self._square_distance_sq(flat, px, py))
        best = None
        half = window // 2
        for d_row in range(-half, half + 1):
            for d_col in range(-half, half + 1):
                flat = (np.clip(rows + d_row, 0, framed_rows - 1) * framed_cols
                        + np.clip(cols + d_col, 0, framed_cols - 1))
                distance_sq = self._square_distance_sq(flat, px, py)
                best = distance_sq if best is None else np.minimum(best, distance_sq)
        return np.sqrt(best)

    def _square_distance_sq(self, flat: np.ndarray, px: np.ndarray, py: np.ndarray) -> np.ndarray:
        """Squared distance from points to the blocked cell the EDT recorded at ``flat``, m²."""
        corner_x = self._corner_x[flat]
        corner_y = self._corner_y[flat]
        dx = np.maximum(np.maximum(corner_x - px, px - corner_x - self.resolution), 0.0)
        dy = np.maximum(np.maximum(corner_y - py, py - corner_y - self.resolution), 0.0)
        return dx * dx + dy * dy

    def is_free(self, points: np.ndarray, radius: float = 0.0) -> np.ndarray:
        """Whether a disc of ``radius`` metres at each point touches no obstacle, shape (...)."""
        return self.clearance_at(points, window=5) > radius + 1e-9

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
        return GridMap(**kwargs)
