"""Dynamic window, candidate sampling, rollouts and the V_safe braking slack.

The hard constraints built on these are in :mod:`mcdwa.dwa.constraints`.

State layout, everywhere: ``state = [x, y, yaw, v, yaw_rate]`` in
(m, m, rad, m/s, rad/s). A control is ``[v, yaw_rate]``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mcdwa import backend
from mcdwa.dwa.params import Params
from mcdwa.motion import UNICYCLE

_TOL = 1e-9


@dataclass(frozen=True)
class Window:
    """The sampled velocity box, (m/s, m/s, rad/s, rad/s).

    ``feasible`` is False when V_kin ∩ V_dyn is empty (for instance after v_max
    was lowered below the current speed); the box is then V_dyn alone and every
    sample is rejected as kinematic.
    """

    v_lo: float
    v_hi: float
    yaw_rate_lo: float
    yaw_rate_hi: float
    feasible: bool

    def to_dict(self) -> dict:
        return {"v": [self.v_lo, self.v_hi], "yaw_rate": [self.yaw_rate_lo, self.yaw_rate_hi],
                "feasible": self.feasible}


def reach_time(params: Params) -> float:
    """How long the candidates may take to reach their velocity, s.

    ``rollout_model="constant"`` (DWA, Eq. 2): one period Δt. ``"ramp"``
    (trajectory rollout): the whole horizon T, accelerating at the limits.
    """
    return params.horizon if params.rollout_model == "ramp" else params.dt


def dynamic_window(state: np.ndarray, params: Params) -> Window:
    """V_kin ∩ V_dyn (Eq. 1-2) around the current velocity ``state[3:5]``.

    V_dyn spans the velocities reachable within :func:`reach_time`.
    """
    v0, yaw_rate0 = float(state[3]), float(state[4])
    reach = reach_time(params)
    dv, dw = params.accel_max * reach, params.yaw_accel_max * reach
    v_lo, v_hi = max(params.v_min, v0 - dv), min(params.v_max, v0 + dv)
    w_lo, w_hi = max(params.yaw_rate_min, yaw_rate0 - dw), min(params.yaw_rate_max, yaw_rate0 + dw)
    feasible = v_lo <= v_hi + _TOL and w_lo <= w_hi + _TOL
    if not feasible:
        v_lo, v_hi, w_lo, w_hi = v0 - dv, v0 + dv, yaw_rate0 - dw, yaw_rate0 + dw
    return Window(v_lo, max(v_lo, v_hi), w_lo, max(w_lo, w_hi), feasible)


def sample_controls(window: Window, params: Params) -> np.ndarray:
    """Grid of ``v_samples x yaw_rate_samples`` controls over the window.

    Returns
    -------
    controls : ndarray of shape (K, 2)
        [v, yaw_rate]; v varies slowest. One sample on an axis takes its midpoint.
    """

    def axis(lo: float, hi: float, count: int) -> np.ndarray:
        if count == 1:
            return np.array([(lo + hi) / 2])
        # np.linspace(lo, hi, count) step for step (the same values), without its
        # dispatch overhead: arange * step + lo, the end point set exactly
        delta = float(hi) - float(lo)
        step = delta / (count - 1)
        values = np.arange(count, dtype=float)
        if step == 0:  # linspace's special case (a denormal step)
            values /= count - 1
            values *= delta
        else:
            values *= step
        values += lo
        values[-1] = hi
        return values

    v = axis(window.v_lo, window.v_hi, params.v_samples)
    yaw_rate = axis(window.yaw_rate_lo, window.yaw_rate_hi, params.yaw_rate_samples)
    grid = np.empty((len(v), len(yaw_rate), 2))
    grid[:, :, 0] = v[:, None]
    grid[:, :, 1] = yaw_rate[None, :]
    return grid.reshape(-1, 2)


def rollout(state: np.ndarray, controls: np.ndarray, *, dt: float, steps: int,
            accel_limits: tuple[float, float] | None = None) -> np.ndarray:
    """Forward-simulate every candidate for ``steps`` periods (:data:`mcdwa.motion.UNICYCLE`).

    Without ``accel_limits`` the control is held constant from the first period on (DWA:
    it lies in the dynamic window); with ``accel_limits = (a_max, yaw_accel_max)`` the
    velocities ramp from the current ones toward the control at those limits
    (:func:`control_sequence`). The motion model then integrates the sequences.

    Parameters
    ----------
    state : ndarray of shape (5,)
    controls : ndarray of shape (K, 2), target [v, yaw_rate]

    Returns
    -------
    rollouts : ndarray of shape (K, N+1, 5)
        Index 0 is the current state; columns [x, y, yaw, v, yaw_rate]. A view of
        a time-major (5, N+1, K) array (not C-contiguous; same values either way).
    """
    state = np.asarray(state, dtype=float)
    if accel_limits is None:
        sequence = control_sequence(state, controls, dt=dt, steps=steps)
        return UNICYCLE.propagate(state, sequence, dt, steps)
    out = np.empty((5, steps + 1, len(controls))).transpose(2, 1, 0)
    # the ramp is written where the rollouts hold their velocities: no copy
    sequence = control_sequence(state, controls, dt=dt, steps=steps,
                                accel_limits=accel_limits, out=out[:, 1:, 3:5])
    return UNICYCLE.propagate(state, sequence, dt, steps, out=out)


def control_sequence(state: np.ndarray, controls: np.ndarray, *, dt: float, steps: int,
                     accel_limits: tuple[float, float] | None = None,
                     out: np.ndarray | None = None) -> np.ndarray:
    """Each candidate's control as the sequence of velocities held in each period.

    Parameters
    ----------
    state : ndarray of shape (5,)
    controls : ndarray of shape (K, 2), target [v, yaw_rate]
    accel_limits : (a_max, yaw_accel_max), optional
        None: the control in every period (a read-only broadcast view); else the velocity
        ramping from ``state[3:5]`` toward the control at these limits.
    out : ndarray of shape (K, N, 2), optional
        Where to write the ramp (returned; its (K,) steps contiguous, as the rollouts');
        default a new time-major array. Not used without ``accel_limits``.

    Returns
    -------
    sequence : ndarray of shape (K, N, 2)
    """
    controls = np.asarray(controls, dtype=float)
    count = controls.shape[0]
    if accel_limits is None:
        return np.broadcast_to(controls[:, None, :], (count, steps, 2))
    if out is None:
        sequence = np.empty((2, steps, count)).transpose(2, 1, 0)  # time-major, as the rollouts
    elif out.shape != (count, steps, 2) or out.dtype != np.float64:
        raise ValueError(f"out must be a float array of shape ({count}, {steps}, 2), "
                         f"got {out.dtype} {out.shape}")
    else:
        sequence = out
    limits = (float(accel_limits[0]), float(accel_limits[1]))
    backend.get().ramp_sequence(np.asarray(state, dtype=float), controls, dt, limits,
                                sequence[:, :, 0], sequence[:, :, 1])
    return sequence


def cumulative_sum(values: np.ndarray, *, out: np.ndarray | None = None) -> np.ndarray:
    """``np.cumsum(values, axis=1)``, bit for bit, as one vectorised addition per step.

    ``np.cumsum`` along a short axis runs a separate loop per candidate; adding step
    after step (the same order of additions) is several times faster, most of all on
    the time-major arrays of :func:`rollout`, where each step is contiguous along K.

    Parameters
    ----------
    values : ndarray of shape (K, N)
    out : ndarray of shape (K, N), optional
        Where to write; default a new array with the memory layout of ``values``.

    Returns
    -------
    sums : ndarray of shape (K, N), ``sums[:, i] = values[:, 0] + ... + values[:, i]``
    """
    return backend.get().cumulative_sum(values, np.empty_like(values) if out is None else out)


def step_lengths(rollouts: np.ndarray, dt: float) -> np.ndarray:
    """Distance driven in each period of every rollout, ndarray of shape (K, N), m."""
    return np.abs(rollouts[:, 1:, 3]) * dt


def braking_slack(v: np.ndarray, edge_clearance: np.ndarray, params: Params, *,
                  lengths: np.ndarray | None = None, arc: np.ndarray | None = None) -> np.ndarray:
    """V_safe (Eq. 3) as a margin: free distance d_obs minus the distance needed to stop, m.

    ``braking_check="arc"`` (Fox 1997, default): d_obs is the arc length to the
    first point where the edge clearance drops below the safety margin
    (interpolated between rollout points); with no such point, the rollout's
    length plus the free distance left around its end point (a disc of that
    radius is obstacle-free). The distance needed is ``v·dt + v²/(2 a_max)``:
    the candidate is held for one period before braking can begin, which keeps
    the constraint recursively feasible (braking at the next cycle stays
    admissible). If the robot is already inside the margin, the threshold
    becomes its current edge clearance: it may move along or away, not closer.

    ``braking_check="min_clearance"`` (the paper's sentence read literally):
    d_obs is the minimum edge clearance along the rollout and the distance
    needed is ``v²/(2 a_max)``.

    Parameters
    ----------
    v : ndarray of shape (K,)
        The command held during the first period (the braking starts from it).
    edge_clearance : ndarray of shape (K, N+1)
    lengths : ndarray of shape (K, N), optional
        Distance driven in each period (:func:`step_lengths`); default |v|·dt throughout.
    arc : ndarray of shape (K, N), optional
        ``cumulative_sum(lengths)``, the distance to points 1..N, if already computed.

    Returns
    -------
    slack : ndarray of shape (K,), >= 0 where the candidate can stop in time
    """
    if params.braking_check == "min_clearance":
        return edge_clearance[:, 1:].min(axis=1) - v**2 / (2.0 * params.accel_max)
    steps = edge_clearance.shape[1] - 1
    if lengths is None:
        lengths = np.repeat((np.abs(v) * params.dt)[:, None], steps, axis=1)
    threshold = min(params.safety_margin, float(edge_clearance[0, 0]))
    if arc is None:
        arc = cumulative_sum(lengths)  # (K, N), distance to points 1..N
    return backend.get().braking_slack_arc(np.asarray(v, dtype=float), edge_clearance,
                                           lengths, arc, threshold, params.dt,
                                           params.accel_max)

