"""The robot's motion model: one integration for the planner's rollouts and the simulator.

Modelled on Nav2 MPPI's ``motion_models.hpp``: a model turns a whole control sequence per
candidate into the velocities the robot holds (MPPI's ``predict``: with ``accel_limits``
each velocity is the control clamped to one period of acceleration from the one before,
as MPPI samples need; without, the ideal unicycle holds what it is commanded, the dynamic
window having already bounded DWA's commands) and integrates them into poses. DWA's
rollouts, MPPI's samples and the simulator all integrate here. The simulator executes one
period of the same model (``steps=1``), so its step is bit for bit the rollouts' point 1,
the segment the planner's collision check proves clear.

State layout, everywhere: ``[x, y, yaw, v, yaw_rate]`` in (m, m, rad, m/s, rad/s); a
control is ``[v, yaw_rate]``.
"""

from __future__ import annotations

import numpy as np

from mcdwa import backend


class MotionModel:
    """A motion model: :meth:`propagate` a state under control sequences.

    Subclasses set :attr:`holonomic` and implement :meth:`propagate`.
    """

    name = "abstract"
    holonomic = False

    def propagate(self, state: np.ndarray, controls: np.ndarray, dt: float,
                  steps: int, *,
                  accel_limits: tuple[float, float, float, float] | None = None,
                  out: np.ndarray | None = None) -> np.ndarray:
        """Poses after each period of every control sequence.

        Parameters
        ----------
        state : ndarray of shape (5,)
        controls : ndarray of shape (K, N, 2)
            [v, yaw_rate] commanded in each of the N = ``steps`` periods of Δt = ``dt`` s.
        accel_limits : (a_min, a_max, α_min, α_max), optional
            m/s², rad/s² (a_min, α_min <= 0): each period's velocity is the command
            clamped to one period of acceleration from the previous period's (the
            state's for the first), in order (Nav2 MPPI's ``predict``). None: the
            commands are held as given.
        out : ndarray of shape (K, N+1, 5), optional
            Where to write the rollouts (returned). ``controls`` may be its own
            ``out[:, 1:, 3:5]`` (the sequence written in place): then it is not copied.

        Returns
        -------
        rollouts : ndarray of shape (K, N+1, 5)
            Index 0 is ``state``; point i+1 the state after period i, its columns 3:5 the
            velocity held during that period.
        """
        raise NotImplementedError


class Unicycle(MotionModel):
    """The differential-drive unicycle, integrated by Euler steps.

    ``x[i+1] = x[i] + v[i] cos(yaw[i]) dt``, ``y[i+1] = y[i] + v[i] sin(yaw[i]) dt``,
    ``yaw[i+1] = yaw[i] + yaw_rate[i] dt``: within a period the robot moves on the straight
    segment from point i to point i+1. The first period's cos / sin are float64; later
    periods' are evaluated in float32 (:func:`mcdwa.backend.numpy_impl.unicycle`).
    """

    name = "unicycle"

    def propagate(self, state: np.ndarray, controls: np.ndarray, dt: float,
                  steps: int, *,
                  accel_limits: tuple[float, float, float, float] | None = None,
                  out: np.ndarray | None = None) -> np.ndarray:
        """See :meth:`MotionModel.propagate`.

        The result is a view of a time-major (5, N+1, K) array (not C-contiguous; same
        values either way): each (K,) step of a column is contiguous, so every per-step
        operation on the rollouts runs over all K candidates in one inner loop.

        Raises
        ------
        ValueError
            ``controls`` not of shape (K, ``steps``, 2), or ``steps`` < 1.
        """
        state = np.asarray(state, dtype=float)
        controls = np.asarray(controls, dtype=float)
        if steps < 1 or controls.ndim != 3 or controls.shape[1:] != (steps, 2):
            raise ValueError(f"controls must have shape (K, steps={steps}, 2) with steps >= 1, "
                             f"got {controls.shape}")
        count = controls.shape[0]
        if out is None:
            out = np.empty((5, steps + 1, count)).transpose(2, 1, 0)
        elif out.shape != (count, steps + 1, 5) or out.dtype != np.float64:
            raise ValueError(f"out must be a float array of shape ({count}, {steps + 1}, 5), "
                             f"got {out.dtype} {out.shape}")
        out[:, 0] = state
        x, y, yaw, v, yaw_rate = (out[:, 1:, column] for column in range(5))  # (K, N) views
        held = out[:, 1:, 3:5]
        if (controls.strides != held.strides or controls.__array_interface__["data"][0]
                != held.__array_interface__["data"][0]):  # else: already in place
            v[...] = controls[:, :, 0]
            yaw_rate[...] = controls[:, :, 1]
        if accel_limits is not None:
            backend.get().clamp_accelerations(state, v, yaw_rate, float(dt),
                                              tuple(map(float, accel_limits)))
        backend.get().unicycle(state, v, yaw_rate, float(dt), x, y, yaw)
        return out


UNICYCLE = Unicycle()  # the default model (stateless, shared)
