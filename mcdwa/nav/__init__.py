"""Navigation around a local planner, as move_base and Nav2 run one: re-planning, goal and
progress checking, recovery behaviours (:mod:`mcdwa.nav.navigator`), as data presets
(:mod:`mcdwa.nav.config`)."""

from mcdwa.nav.checkers import GoalChecker, ProgressChecker
from mcdwa.nav.config import (
    NAVIGATORS,
    PLANNER_NAVIGATORS,
    NavigatorConfig,
    NavigatorError,
    RecoverySpec,
    get_navigator,
)
from mcdwa.nav.navigator import NavigationRecord, Navigator, RecoveryEvent

__all__ = ["NAVIGATORS", "PLANNER_NAVIGATORS", "GoalChecker", "NavigationRecord", "Navigator",
           "NavigatorConfig", "NavigatorError", "ProgressChecker", "RecoveryEvent",
           "RecoverySpec", "get_navigator"]
