"""Progress and goal checking, as Nav2's controller server and move_base run them."""

from __future__ import annotations

import math

import numpy as np

from mcdwa.geometry import wrap_angle


class ProgressChecker:
    """Nav2's SimpleProgressChecker (and move_base's oscillation check, the same rule).

    The first pose checked is the baseline. Whenever the robot is more than
    ``required_movement_radius`` from the baseline, the baseline moves to the current
    pose and its time. Progress fails when the baseline is older than
    ``movement_time_allowance``. An allowance of 0 never fails (move_base's
    ``oscillation_timeout: 0``).

    Parameters
    ----------
    required_movement_radius : float, m
    movement_time_allowance : float, s
    """

    def __init__(self, required_movement_radius: float, movement_time_allowance: float) -> None:
        self.radius = float(required_movement_radius)
        self.allowance = float(movement_time_allowance)
        self.reset()

    def reset(self) -> None:
        """Forget the baseline (a new goal or path, or after a recovery)."""
        self.baseline: np.ndarray | None = None
        self.baseline_time = 0.0

    def check(self, position: np.ndarray, time: float) -> bool:
        """True while the robot is making progress.

        Parameters
        ----------
        position : ndarray of shape (2,), m
        time : float, s
        """
        position = np.asarray(position, dtype=float)[:2]
        if self.baseline is None or math.hypot(*(position - self.baseline)) > self.radius:
            self.baseline, self.baseline_time = position.copy(), float(time)
            return True
        return self.allowance <= 0 or time - self.baseline_time <= self.allowance + 1e-9


class GoalChecker:
    """Nav2's SimpleGoalChecker / base_local_planner's goal check, with the xy latch.

    Reached when the position is within ``xy_tolerance`` of the goal and, for a goal
    with a yaw, the heading within ``yaw_tolerance`` of it. With ``latch``
    (move_base's ``latch_xy_goal_tolerance``, Nav2's ``stateful``), once the position
    has been within the xy tolerance it stays "xy reached" while the robot turns to the
    goal yaw, even if turning moves it out again.

    Parameters
    ----------
    xy_tolerance : float, m
    yaw_tolerance : float or None, rad (None: xy only)
    latch : bool
    """

    def __init__(self, xy_tolerance: float, yaw_tolerance: float | None = None, *,
                 latch: bool = False) -> None:
        self.xy_tolerance = float(xy_tolerance)
        self.yaw_tolerance = None if yaw_tolerance is None else float(yaw_tolerance)
        self.latch = bool(latch)
        self.reset()

    def reset(self) -> None:
        self.xy_latched = False

    def xy_reached(self, position: np.ndarray, goal: np.ndarray) -> bool:
        """Within the xy tolerance now, or latched earlier."""
        inside = math.hypot(position[0] - goal[0], position[1] - goal[1]) <= self.xy_tolerance
        if inside and self.latch:
            self.xy_latched = True
        return inside or self.xy_latched

    def reached(self, state: np.ndarray, goal: np.ndarray,
                goal_yaw: float | None = None) -> bool:
        """The goal check of one cycle.

        Parameters
        ----------
        state : ndarray of shape (>= 3,), [x, y, yaw, ...]
        goal : ndarray of shape (2,)
        goal_yaw : float or None
            None (every bench goal): xy only.
        """
        if not self.xy_reached(state, goal):
            return False
        if goal_yaw is None or self.yaw_tolerance is None:
            return True
        return abs(float(wrap_angle(state[2] - goal_yaw))) <= self.yaw_tolerance
