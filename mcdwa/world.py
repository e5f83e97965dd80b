"""The world the robot moves in: static cells and moving discs, one clearance for both.

:class:`World` answers "how far is this point, at this time, from the nearest obstacle":
the exact distance to the nearest blocked cell or the map edge
(:meth:`mcdwa.maps.grid.GridMap.clearance_at`) and to the edge of every moving disc, the
minimum of the two. It is the one place the moving-disc distance is computed (through
the backend primitive ``disc_clearance``): the planner's edge clearance and first-period
bound (:mod:`mcdwa.dwa.evaluate`), the simulator's contact check and the MSD metric all
read it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mcdwa import backend
from mcdwa.maps.grid import GridMap


@dataclass(frozen=True, eq=False)
class World:
    """A map and the moving discs on it.

    Parameters
    ----------
    grid : GridMap
    discs : ndarray of shape (J, 5), optional
        [x, y, vx, vy, radius] (m, m/s, m): each disc's centre at time 0 and its constant
        velocity (the planner's prediction; time 0 is "now"). Validate untrusted input
        with :func:`mcdwa.dwa.evaluate.as_obstacle_array` first.
    """

    grid: GridMap
    discs: np.ndarray = field(default_factory=lambda: np.zeros((0, 5)))

    @classmethod
    def with_radii(cls, grid: GridMap, radii: np.ndarray) -> World:
        """Discs of these radii (J,), m, whose centres each query gives (``centres=``)."""
        radii = np.asarray(radii, dtype=float).reshape(-1)
        discs = np.zeros((len(radii), 5))
        discs[:, 4] = radii
        return cls(grid, discs)

    def centres(self, times: np.ndarray | None) -> np.ndarray:
        """The disc centres at each time (B,), s (None: time 0), ndarray of shape (B, J, 2)."""
        now = self.discs[:, :2]
        if times is None:
            return now[None]
        times = np.asarray(times, dtype=float)
        return now[None] + self.discs[None, :, 2:4] * times[:, None, None]

    def clearance(self, points: np.ndarray, *, times: np.ndarray | None = None,
                  centres: np.ndarray | None = None) -> np.ndarray:
        """Distance from each point to the nearest blocked cell, map edge or disc edge, m.

        Negative inside a disc (by how much), 0 inside a blocked cell or off the map.

        Parameters
        ----------
        points : ndarray of shape (..., B, 2)
            The points along the last-but-one axis are seen at the times (B,).
        times : ndarray of shape (B,), optional
            s from now; None: every point sees the discs where they are now.
        centres : ndarray of shape (B, J, 2), optional
            The discs' centres at each of the B instants, instead of the constant-velocity
            model (the simulator's record of scripted obstacles).

        Returns
        -------
        clearance : ndarray of shape (...,  B)
        """
        points = np.asarray(points, dtype=float)
        if points.ndim == 1:  # one point
            return self.clearance(points[None], times=times, centres=centres)[0]
        if len(self.discs) == 0:
            return self.grid.clearance_at(points)
        if centres is None:
            centres = self.centres(times)
        columns = points.shape[-2]
        if centres.shape[0] != columns:  # the snapshot: the same centres for every column
            centres = np.broadcast_to(centres, (columns, len(self.discs), 2))
        flat = points if points.ndim == 3 else points.reshape(-1, columns, 2)  # (A, B, 2)
        distance = backend.get().clearance(flat, self.grid.clearance_table(), centres[..., 0],
                                           centres[..., 1], self.discs[:, 4])
        return distance if points.ndim == 3 else distance.reshape(points.shape[:-1])

    def segment_bound(self, start: np.ndarray, ends: np.ndarray, duration: float) -> np.ndarray:
        """A lower bound of the clearance along each straight segment from ``start`` to an
        end, driven within ``duration`` s, m.

        The static clearance is 1-Lipschitz, so along a segment of length L it stays at least
        ``(s0 + s1 - L) / 2``. Disc j moves at most ``|v_j| duration`` meanwhile, whatever
        its prediction: from its edge distances now (f0, f1 from the two ends) its distance
        stays at least ``(f0 + f1 - L) / 2 - |v_j| duration``. The minimum of the bounds.

        Parameters
        ----------
        start : ndarray of shape (2,)
        ends : ndarray of shape (K, 2)

        Returns
        -------
        bound : ndarray of shape (K,)
        """
        return backend.get().segment_bound(np.asarray(start, dtype=float),
                                           np.asarray(ends, dtype=float),
                                           self.grid.clearance_table(), self.discs,
                                           float(duration))
