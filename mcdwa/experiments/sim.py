"""Episode simulation, re-exported from where it lives (kept for existing imports).

- :mod:`mcdwa.experiments.episode`: the record (:class:`Episode`, :class:`History`) and its
  metrics;
- :mod:`mcdwa.experiments.stepper`: executing a period (:func:`advance`), the end
  conditions, :class:`Simulation` and :func:`simulate`;
- :mod:`mcdwa.checks`: start / goal / position and ``max_steps`` checks (the REST API uses
  them too).
"""

from mcdwa.checks import (
    MAX_EPISODE_STEPS,
    StartGoalError,
    check_max_steps,
    check_point,
    check_position,
)
from mcdwa.experiments.episode import RUNNING, Episode, History, episode_metrics
from mcdwa.experiments.stepper import (
    GOAL_TOLERANCE,
    STUCK_DISTANCE,
    STUCK_STEPS,
    Simulation,
    _first_contact,
    _seeded_obstacles,
    advance,
    episode_end,
    simulate,
)

__all__ = ["GOAL_TOLERANCE", "MAX_EPISODE_STEPS", "RUNNING", "STUCK_DISTANCE", "STUCK_STEPS",
           "Episode", "History", "Simulation", "StartGoalError", "_first_contact",
           "_seeded_obstacles", "advance", "check_max_steps", "check_point", "check_position",
           "episode_end", "episode_metrics", "simulate"]
