"""MPPI's motion model: one function with the shared ``MotionModel.propagate`` signature.

``propagate(state, controls, dt, steps)`` integrates a control SEQUENCE per candidate
(unicycle, state [x, y, yaw, v, yaw_rate]); the lead can swap in the shared MotionModel
at merge. It follows Nav2's DiffDriveMotionModel (nav2_mppi_controller
``include/nav2_mppi_controller/motion_models.hpp``, ``MotionModel::predict``: each
velocity is the control clamped to one step of acceleration from the previous one) and
``Optimizer::integrateStateVelocities`` (``src/optimizer.cpp``: the yaw accumulates
ω·dt, and each position step uses the yaw *before* the step), which is also the
simulator's own step (``mcdwa.experiments.sim.advance``). One difference from Nav2's
indexing: here the first control acts during the first period (the simulator executes a
command at once), where Nav2's ``predict`` holds the measured speed for one model_dt.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mcdwa.backend import mppi as kernels


def propagate(state: np.ndarray, controls: np.ndarray, dt: float, steps: int, *,
              accel_limits: tuple[float, float, float, float] | None = None,
              driven: np.ndarray | None = None) -> np.ndarray:
    """Roll out K control sequences from ``state``.

    Parameters
    ----------
    state : ndarray of shape (5,)
        [x, y, yaw, v, yaw_rate] (m, m, rad, m/s, rad/s).
    controls : ndarray of shape (K, N, 2)
        Wanted [v, yaw_rate] of each period.
    dt : float
        Period, s.
    steps : int
        N, the periods to integrate (``controls.shape[1]``).
    accel_limits : (a_min, a_max, α_min, α_max), optional
        Linear (m/s²) and angular (rad/s²) acceleration bounds, a_min, α_min <= 0; each
        period's velocity is the control clamped to one period of acceleration from the
        previous period's velocity (the state's for the first). None: the controls as given.
    driven : ndarray of shape (K, N, 2), optional
        Filled with the velocities driven (``rollouts[:, 1:, 3:5]``, contiguous).

    Returns
    -------
    rollouts : ndarray of shape (K, N+1, 5)
        Point 0 is ``state``; point i+1 holds the pose after period i and, in columns 3:5,
        the (clamped) velocity driven during period i.
    """
    controls = np.asarray(controls, dtype=float)
    count, periods = controls.shape[0], int(steps)
    if controls.shape[1:] != (periods, 2):
        raise ValueError(f"controls must have shape (K, {periods}, 2), got {controls.shape}")
    rollouts = np.empty((count, periods + 1, 5))
    if kernels.PROPAGATE is not None:  # numba: one pass (libm trigonometry, else the same)
        a_min, a_max, alpha_min, alpha_max = accel_limits or (0.0, 0.0, 0.0, 0.0)
        kernels.PROPAGATE(np.asarray(state, float), np.ascontiguousarray(controls), float(dt),
                          np.array([a_min * dt, a_max * dt]),
                          np.array([alpha_min * dt, alpha_max * dt]), accel_limits is not None,
                          rollouts, np.empty((count, periods, 2)) if driven is None else driven)
        return rollouts
    rollouts[:, 0] = state
    velocity = rollouts[:, 1:, 3:5]
    if accel_limits is None:
        velocity[...] = controls
    else:
        a_min, a_max, alpha_min, alpha_max = accel_limits
        clamped = np.empty((count, periods, 2))
        kernels.CLAMP_VELOCITIES(float(state[3]), float(state[4]), controls,
                                 np.array([a_min * dt, a_max * dt]),
                                 np.array([alpha_min * dt, alpha_max * dt]), clamped)
        velocity[...] = clamped
    yaw = rollouts[:, 1:, 2]
    np.cumsum(velocity[:, :, 1] * dt, axis=1, out=yaw)
    yaw += state[2]
    heading = np.empty((count, periods))  # the yaw at the start of each period
    heading[:, 0] = state[2]
    heading[:, 1:] = yaw[:, :-1]
    distance = velocity[:, :, 0] * dt
    np.cumsum(distance * np.cos(heading), axis=1, out=rollouts[:, 1:, 0])
    np.cumsum(distance * np.sin(heading), axis=1, out=rollouts[:, 1:, 1])
    rollouts[:, 1:, 0] += state[0]
    rollouts[:, 1:, 1] += state[1]
    if driven is not None:
        driven[...] = velocity
    return rollouts


def as_sequence(sequence: Any, steps: int, name: str = "warm_start") -> np.ndarray:
    """A control sequence checked: finite, shape (steps, 2); ValueError naming ``name``."""
    array = np.asarray(sequence, dtype=float)
    if array.shape != (steps, 2) or not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be {steps} finite [v, yaw_rate] pairs, shape "
                         f"({steps}, 2); got shape {array.shape}")
    return array
