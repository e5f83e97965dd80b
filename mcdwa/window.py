"""Dynamic window, candidate sampling, rollouts and the hard constraints.

State layout, everywhere: ``state = [x, y, yaw, v, yaw_rate]`` in
(m, m, rad, m/s, rad/s). A control is ``[v, yaw_rate]``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .params import Params

# Hard constraints in the order a rejection is attributed (the first that fails).
CONSTRAINTS = ("kinematic", "dynamic", "lateral", "braking", "collision")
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


def dynamic_window(state: np.ndarray, params: Params) -> Window:
    """V_kin ∩ V_dyn (Eq. 1-2) around the current velocity ``state[3:5]``."""
    v0, yaw_rate0 = float(state[3]), float(state[4])
    dv, dw = params.accel_max * params.dt, params.yaw_accel_max * params.dt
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
        return np.array([(lo + hi) / 2]) if count == 1 else np.linspace(lo, hi, count)

    v = axis(window.v_lo, window.v_hi, params.v_samples)
    yaw_rate = axis(window.yaw_rate_lo, window.yaw_rate_hi, params.yaw_rate_samples)
    vv, ww = np.meshgrid(v, yaw_rate, indexing="ij")
    return np.stack([vv.ravel(), ww.ravel()], axis=1)


def rollout(state: np.ndarray, controls: np.ndarray, *, dt: float, steps: int) -> np.ndarray:
    """Forward-simulate every control held constant for ``steps`` periods (unicycle, Euler).

    ``x[i+1] = x[i] + v cos(yaw[i]) dt``, ``y[i+1] = y[i] + v sin(yaw[i]) dt``,
    ``yaw[i+1] = yaw[i] + yaw_rate dt``; the commanded velocity is reached in
    the first period (it lies in the dynamic window).

    Parameters
    ----------
    state : ndarray of shape (5,)
    controls : ndarray of shape (K, 2)

    Returns
    -------
    rollouts : ndarray of shape (K, N+1, 5)
        Index 0 is the current state; columns [x, y, yaw, v, yaw_rate].
    """
    state = np.asarray(state, dtype=float)
    controls = np.asarray(controls, dtype=float)
    count = controls.shape[0]
    v, yaw_rate = controls[:, :1], controls[:, 1:]  # (K, 1)
    step_index = np.arange(steps + 1)[None, :]  # (1, N+1)
    yaw = state[2] + yaw_rate * dt * step_index  # (K, N+1)
    # float32 trigonometry is ~5x faster; its 1e-7 error moves a 20-step rollout by < 1 µm
    heading = yaw[:, :-1].astype(np.float32)
    dx = v * dt * np.cos(heading)
    dy = v * dt * np.sin(heading)
    out = np.empty((count, steps + 1, 5))
    out[:, 0, 0], out[:, 0, 1] = state[0], state[1]
    out[:, 1:, 0] = state[0] + np.cumsum(dx, axis=1)
    out[:, 1:, 1] = state[1] + np.cumsum(dy, axis=1)
    out[:, :, 2] = yaw
    out[:, 0, 3:5] = state[3:5]
    out[:, 1:, 3] = v
    out[:, 1:, 4] = yaw_rate
    return out


def constraint_masks(controls: np.ndarray, rollouts: np.ndarray, edge_clearance: np.ndarray,
                     state: np.ndarray, params: Params) -> dict[str, np.ndarray]:
    """Every hard constraint as a (K,) boolean mask, True = satisfied.

    - kinematic: V_kin (Eq. 1), the robot's velocity limits.
    - dynamic: V_dyn (Eq. 2), reachable within one period.
    - lateral: V_lat (Eq. 15), |v·ω| ≤ a_lat; all True unless ``use_lateral_limit``.
    - braking: V_safe (Eq. 3), v²/(2 a_max) ≤ d_obs (see :func:`braking_distance_available`).
    - collision: the robot disc stays clear of every obstacle at rollout points 1..N.

    Parameters
    ----------
    controls : ndarray of shape (K, 2)
    rollouts : ndarray of shape (K, N+1, 5)
    edge_clearance : ndarray of shape (K, N+1)
        Distance from the robot's edge to the nearest obstacle at each rollout point, m.
    """
    v, yaw_rate = controls[:, 0], controls[:, 1]
    v0, yaw_rate0 = float(state[3]), float(state[4])
    kinematic = ((v >= params.v_min - _TOL) & (v <= params.v_max + _TOL)
                 & (yaw_rate >= params.yaw_rate_min - _TOL)
                 & (yaw_rate <= params.yaw_rate_max + _TOL))
    dynamic = ((np.abs(v - v0) <= params.accel_max * params.dt + _TOL)
               & (np.abs(yaw_rate - yaw_rate0) <= params.yaw_accel_max * params.dt + _TOL))
    if params.use_lateral_limit:
        lateral = np.abs(v * yaw_rate) <= params.lateral_accel_max + _TOL
    else:
        lateral = np.ones_like(kinematic)
    braking_needed = v**2 / (2.0 * params.accel_max)
    braking = braking_needed <= braking_distance_available(v, edge_clearance, params) + _TOL
    collision = edge_clearance[:, 1:].min(axis=1) > 0.0
    return {"kinematic": kinematic, "dynamic": dynamic, "lateral": lateral,
            "braking": braking, "collision": collision}


def braking_distance_available(v: np.ndarray, edge_clearance: np.ndarray,
                               params: Params) -> np.ndarray:
    """d_obs of Eq. 3 for each candidate, metres.

    ``braking_check="arc"`` (Fox 1997, default): the arc length travelled until
    the first rollout point whose edge clearance falls below ``safety_margin``;
    with no such point, the rollout's length plus the free distance left around
    its end point (edge clearance - margin), since a disc that large is free.
    ``braking_check="min_clearance"`` (the paper's words read literally): the
    minimum edge clearance along the rollout.

    Parameters
    ----------
    v : ndarray of shape (K,)
    edge_clearance : ndarray of shape (K, N+1)

    Returns
    -------
    d_obs : ndarray of shape (K,)
    """
    ahead = edge_clearance[:, 1:]  # points 1..N
    if params.braking_check == "min_clearance":
        return ahead.min(axis=1)
    steps = ahead.shape[1]
    conflict = ahead < params.safety_margin
    has_conflict = conflict.any(axis=1)
    first = np.argmax(conflict, axis=1) + 1  # rollout index of the first conflict point
    step_length = np.abs(v) * params.dt
    free_end = steps * step_length + np.maximum(ahead[:, -1] - params.safety_margin, 0.0)
    return np.where(has_conflict, first * step_length, free_end)


def braking_command(state: np.ndarray, params: Params) -> np.ndarray:
    """The fallback when no candidate is admissible: decelerate both velocities toward 0
    as fast as the limits allow. Returns ndarray of shape (2,)."""
    v0, yaw_rate0 = float(state[3]), float(state[4])
    v = np.sign(v0) * max(abs(v0) - params.accel_max * params.dt, 0.0)
    yaw_rate = np.sign(yaw_rate0) * max(abs(yaw_rate0) - params.yaw_accel_max * params.dt, 0.0)
    return np.array([v, yaw_rate])
