"""Moving obstacles: discs patrolling back and forth between two points.

A :class:`MovingObstacle` moves at constant ``speed`` from ``start`` to ``end``
and back (ping-pong), so its position at any time is known in closed form and
an episode is reproducible. ``phase`` in [0, 1) is the fraction of one full
round trip already travelled at t = 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class MovingObstacle:
    """A disc obstacle patrolling between two points.

    Parameters
    ----------
    start, end : (x, y)
        Patrol end points, metres.
    speed : float
        Constant speed along the patrol, m/s (0 = standing still at ``start``).
    radius : float
        Disc radius, metres.
    phase : float
        Fraction of one round trip (start -> end -> start) done at t = 0, in [0, 1).
    """

    start: tuple[float, float]
    end: tuple[float, float]
    speed: float = 0.5
    radius: float = 0.3
    phase: float = 0.0

    def __post_init__(self) -> None:
        for name in ("start", "end"):
            value = tuple(float(v) for v in getattr(self, name))
            if len(value) != 2 or not all(np.isfinite(value)):
                raise ValueError(f"moving obstacle {name} must be finite (x, y), got {value!r}")
            object.__setattr__(self, name, value)
        if not (np.isfinite(self.speed) and 0.0 <= self.speed <= 10.0):
            raise ValueError(f"moving obstacle speed = {self.speed!r} m/s is outside [0, 10]")
        if not (np.isfinite(self.radius) and 0.01 <= self.radius <= 10.0):
            raise ValueError(f"moving obstacle radius = {self.radius!r} m is outside [0.01, 10]")
        if not (np.isfinite(self.phase) and 0.0 <= self.phase < 1.0):
            raise ValueError(f"moving obstacle phase = {self.phase!r} is outside [0, 1)")

    def to_dict(self) -> dict:
        return {"start": list(self.start), "end": list(self.end), "speed": self.speed,
                "radius": self.radius, "phase": self.phase}


def obstacle_states(obstacles: tuple[MovingObstacle, ...] | list[MovingObstacle],
                    t: float | np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Positions, velocities and radii of all obstacles at time(s) ``t``.

    Parameters
    ----------
    obstacles : sequence of J MovingObstacle
    t : float or ndarray of shape (T,)
        Seconds since the episode start.

    Returns
    -------
    positions : ndarray of shape (J, 2) or (J, T, 2), metres
    velocities : ndarray of shape (J, 2) or (J, T, 2), m/s
    radii : ndarray of shape (J,), metres
    """
    t_arr = np.atleast_1d(np.asarray(t, dtype=float))
    if not obstacles:
        shape = (0, 2) if np.ndim(t) == 0 else (0, t_arr.size, 2)
        return np.zeros(shape), np.zeros(shape), np.zeros(0)
    start = np.array([o.start for o in obstacles])  # (J, 2)
    end = np.array([o.end for o in obstacles])
    speed = np.array([o.speed for o in obstacles])
    phase = np.array([o.phase for o in obstacles])
    radii = np.array([o.radius for o in obstacles])
    delta = end - start
    length = np.hypot(delta[:, 0], delta[:, 1])  # (J,)
    moving = (length > 1e-9) & (speed > 0)
    safe_length = np.where(moving, length, 1.0)
    direction = delta / safe_length[:, None]
    period = 2.0 * safe_length
    # distance travelled along the round trip, folded into [0, 2L)
    travelled = np.mod(phase[:, None] * period[:, None] + speed[:, None] * t_arr[None, :],
                       period[:, None])  # (J, T)
    outbound = travelled < safe_length[:, None]
    along = np.where(outbound, travelled, period[:, None] - travelled)
    along = np.where(moving[:, None], along, 0.0)
    positions = start[:, None, :] + along[..., None] * direction[:, None, :]
    sign = np.where(outbound, 1.0, -1.0) * np.where(moving, speed, 0.0)[:, None]
    velocities = sign[..., None] * direction[:, None, :]
    if np.ndim(t) == 0:
        return positions[:, 0], velocities[:, 0], radii
    return positions, velocities, radii
