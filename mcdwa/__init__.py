"""mcdwa: the Dynamic Window Approach and MC-DWA planner core (numpy + scipy only).

Quick use::

    import mcdwa
    grid = mcdwa.load_map("maps/train/dense_00.yaml")
    planner = mcdwa.make_planner("mc-dwa", v_max=1.5)      # or a preset file: "my.yaml"
    episode = mcdwa.simulate(grid, grid.start, grid.goal, planner)
    print(episode.metrics)

Subpackages: :mod:`mcdwa.dwa` (parameters, window, terms, registry, evaluation,
presets, planners), :mod:`mcdwa.maps` (grid, formats, suite, bundled maps),
:mod:`mcdwa.experiments` (simulation, metrics, bench, report), plus
:mod:`mcdwa.astar` and :mod:`mcdwa.geometry`.
"""

from mcdwa.astar import NoPathError, astar, inflate
from mcdwa.dwa.constraints import (
    CONSTRAINTS,
    Constraint,
    ConstraintError,
    register_constraint,
    unregister_constraint,
)
from mcdwa.dwa.evaluate import Cycle, CycleContext, Decision
from mcdwa.dwa.params import ParameterError, Params
from mcdwa.dwa.planners import PLANNER_NAMES, Controller, Planner, make_planner, planner_names
from mcdwa.dwa.presets import (
    PRESETS,
    Preset,
    PresetError,
    TermUse,
    load_preset,
    register_preset,
    register_weight_rule,
    save_preset,
)
from mcdwa.dwa.registry import (
    TERMS,
    BaseTerm,
    Option,
    Term,
    TermError,
    load_plugins,
    parameter_specs,
    register_term,
    unregister_term,
)
from mcdwa.dwa.robots import ROBOTS, RobotError, RobotProfile, load_robot, robot_names
from mcdwa.dwa.space import PARAMETERS, ParameterSpace
from mcdwa.experiments.sim import Episode, Simulation, simulate
from mcdwa.maps.formats import load_map, load_scenario, save_map_yaml
from mcdwa.maps.grid import GridMap, MapError
from mcdwa.maps.obstacles import MovingObstacle, obstacle_states

__all__ = [
    "CONSTRAINTS", "PARAMETERS", "PLANNER_NAMES", "PRESETS", "ROBOTS", "TERMS", "BaseTerm",
    "Constraint", "ConstraintError", "Controller", "Cycle", "CycleContext", "Decision",
    "Episode", "GridMap", "MapError", "MovingObstacle", "NoPathError", "Option",
    "ParameterError", "ParameterSpace", "Params", "Planner", "Preset", "PresetError",
    "RobotError", "RobotProfile", "Simulation", "Term", "TermError", "TermUse", "astar",
    "inflate", "load_map", "load_plugins", "load_preset", "load_robot", "load_scenario",
    "make_planner", "obstacle_states", "parameter_specs", "planner_names", "register_constraint",
    "register_preset", "register_term", "register_weight_rule", "robot_names", "save_map_yaml",
    "save_preset", "simulate", "unregister_constraint", "unregister_term",
]
__version__ = "0.1.0"

import mcdwa.mppi  # noqa: E402,F401  (registers Nav2 MPPI's critics as mppi_* terms)

load_plugins()  # terms of installed packages (entry point group "mcdwa.terms")
