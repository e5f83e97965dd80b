"""mcdwa: the Dynamic Window Approach and MC-DWA planner core (numpy + scipy only).

Quick use::

    import mcdwa
    grid = mcdwa.load_map("maps/dense_00.yaml")
    planner = mcdwa.make_planner("mc-dwa", v_max=1.5)
    episode = mcdwa.simulate(grid, grid.start, grid.goal, planner)
    print(episode.metrics)
"""

from .astar import NoPathError, astar, inflate
from .evaluate import Decision
from .grid import GridMap, MapError
from .mapio import load_map, load_scenario, save_map_yaml
from .obstacles import MovingObstacle, obstacle_states
from .params import ParameterError, Params, parameter_specs
from .planners import PLANNER_NAMES, PRESETS, Planner, make_planner
from .sim import Episode, simulate
from .terms import TERMS
from .window import CONSTRAINTS

__all__ = [
    "CONSTRAINTS", "PLANNER_NAMES", "PRESETS", "TERMS", "Decision", "Episode", "GridMap",
    "MapError", "MovingObstacle", "NoPathError", "ParameterError", "Params", "Planner", "astar",
    "inflate", "load_map", "load_scenario", "make_planner", "obstacle_states", "parameter_specs",
    "save_map_yaml", "simulate",
]
__version__ = "0.1.0"
