"""mcdwa: the Dynamic Window Approach and MC-DWA planner core (numpy + scipy only).

Quick use::

    import mcdwa
    grid = mcdwa.load_map("maps/dense_00.yaml")
    planner = mcdwa.make_planner("mc-dwa", v_max=1.5)
    episode = mcdwa.simulate(grid, grid.start, grid.goal, planner)
    print(episode.metrics)
"""

from mcdwa.astar import NoPathError, astar, inflate
from mcdwa.dwa.evaluate import Decision
from mcdwa.dwa.params import ParameterError, Params, parameter_specs
from mcdwa.dwa.planners import PLANNER_NAMES, PRESETS, Planner, make_planner
from mcdwa.dwa.terms import TERMS
from mcdwa.dwa.window import CONSTRAINTS
from mcdwa.experiments.sim import Episode, simulate
from mcdwa.maps.formats import load_map, load_scenario, save_map_yaml
from mcdwa.maps.grid import GridMap, MapError
from mcdwa.maps.obstacles import MovingObstacle, obstacle_states

__all__ = [
    "CONSTRAINTS", "PLANNER_NAMES", "PRESETS", "TERMS", "Decision", "Episode", "GridMap",
    "MapError", "MovingObstacle", "NoPathError", "ParameterError", "Params", "Planner", "astar",
    "inflate", "load_map", "load_scenario", "make_planner", "obstacle_states", "parameter_specs",
    "save_map_yaml", "simulate",
]
__version__ = "0.1.0"
