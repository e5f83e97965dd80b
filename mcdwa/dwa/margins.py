"""By how much one candidate satisfies or breaks each hard constraint.

:func:`mcdwa.dwa.window.constraint_masks` keeps only booleans for the whole
batch; this recomputes the underlying quantities for one candidate of a frozen
cycle (the playground's "why was this one rejected?"). A positive margin is
room to spare, a negative one the amount by which the constraint is broken.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mcdwa.dwa.evaluate import Decision, edge_clearance
from mcdwa.dwa.params import Params
from mcdwa.dwa.window import braking_slack, reach_time, step_lengths
from mcdwa.maps.grid import GridMap


def constraint_margins(decision: Decision, index: int, *, state: np.ndarray, grid: GridMap,
                       obstacles: np.ndarray, params: Params) -> dict[str, dict[str, Any]]:
    """Each constraint's margin for candidate ``index`` of ``decision``.

    Parameters
    ----------
    decision : Decision
    index : int
        Candidate index in [0, K).
    state : ndarray of shape (5,), the cycle's robot state
    grid : GridMap
    obstacles : ndarray of shape (J, 5), the cycle's moving obstacles
    params : Params, the cycle's parameters

    Returns
    -------
    dict of constraint name -> {"satisfied": bool, "margin": float, "unit": str, "what": str}
        kinematic / dynamic: the smaller of the speed and yaw-rate margins to the limits
        (m/s or rad/s, named in ``what``); lateral: a_lat minus the largest |v·ω| along the
        rollout (m/s², margin inf when the limit is off); collision: the smallest edge
        clearance at the rollout points a contact counts at (those the robot reaches before it
        could stop) and along the first period's segment, as
        :func:`mcdwa.dwa.window.constraint_masks` judges (m); braking: the V_safe slack of
        :func:`mcdwa.dwa.window.braking_slack` (m). ``satisfied`` is the decision's own mask.

    Raises
    ------
    ValueError
        ``index`` outside [0, K).
    """
    count = len(decision.controls)
    if not 0 <= int(index) < count:
        raise ValueError(f"candidate index {index} is outside [0, {count})")
    index = int(index)
    v, yaw_rate = (float(x) for x in decision.controls[index])
    v0, yaw_rate0 = float(state[3]), float(state[4])
    reach = reach_time(params)
    rollout = decision.rollouts[index:index + 1]
    out: dict[str, dict[str, Any]] = {}

    def put(name: str, margin: float, unit: str, what: str) -> None:
        out[name] = {"satisfied": bool(decision.constraints[name][index]),
                     "margin": float(margin), "unit": unit, "what": what}

    speed = min(v - params.v_min, params.v_max - v)
    turn = min(yaw_rate - params.yaw_rate_min, params.yaw_rate_max - yaw_rate)
    put("kinematic", *((speed, "m/s", "speed within [v_min, v_max]") if speed <= turn
                       else (turn, "rad/s", "yaw rate within [yaw_rate_min, yaw_rate_max]")))
    speed = params.accel_max * reach - abs(v - v0)
    turn = params.yaw_accel_max * reach - abs(yaw_rate - yaw_rate0)
    put("dynamic", *((speed, "m/s", "speed change reachable in the window time")
                     if speed <= turn else
                     (turn, "rad/s", "yaw-rate change reachable in the window time")))
    if params.use_lateral_limit:
        centripetal = float(np.abs(rollout[0, 1:, 3] * rollout[0, 1:, 4]).max())
        put("lateral", params.lateral_accel_max - centripetal, "m/s²",
            f"lateral_accel_max minus the largest |v·ω| = {centripetal:.3g} m/s²")
    else:
        put("lateral", np.inf, "m/s²", "use_lateral_limit is off")
    clearance = edge_clearance(rollout, grid, np.asarray(obstacles, float).reshape(-1, 5),
                               params)  # (1, N+1)
    lengths = step_lengths(rollout, params.dt)  # (1, N)
    arc = np.cumsum(lengths[0])  # distance to points 1..N
    command_v = float(rollout[0, 1, 3])
    stopping = lengths[0, 0] + command_v**2 / (2.0 * params.accel_max)
    reached = np.concatenate([[True], arc[:-1] < stopping])  # the contacts that count
    segment = (clearance[0, 0] + clearance[0, 1] - lengths[0, 0]) / 2.0  # first period
    put("collision", min(float(clearance[0, 1:][reached].min()), float(segment)), "m",
        "smallest edge clearance where a contact counts (before the robot could stop, and "
        "along the first period's segment)")
    slack = braking_slack(rollout[:, 1, 3].astype(float), clearance, params, lengths=lengths)
    put("braking", float(slack[0]), "m", "free distance minus the distance needed to stop")
    return out
