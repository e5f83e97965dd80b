"""Near-linear shortcutting of long raw paths (issue 12, defect 2)."""

from __future__ import annotations

import importlib

import numpy as np
import pytest

from mcdwa.astar import PlanningBudgetError, plan_path
from mcdwa.geometry import path_length
from mcdwa.maps.grid import GridMap

astar_module = importlib.import_module("mcdwa.astar")  # the module (mcdwa.astar is also a function)


def zigzag_maze(size: int, wall_every: int = 4) -> np.ndarray:
    """Walls across every ``wall_every``-th row, each open by two cells at alternate ends."""
    occupancy = np.zeros((size, size), dtype=np.int16)
    for k, row in enumerate(range(wall_every, size - 1, wall_every)):
        occupancy[row, :] = 100
        occupancy[row, 1:3] = 0 if k % 2 else 100
        occupancy[row, -3:-1] = 100 if k % 2 else 0
    return occupancy


def maze_path(size: int, **kwargs):
    grid = GridMap(occupancy=zigzag_maze(size), resolution=0.05)
    far = (size - 2) * 0.05
    return grid, plan_path(grid, (0.1, 0.1), (far, far), **kwargs)


def test_long_paths_are_shortcut_by_galloping_and_stay_collision_free():
    grid, result = maze_path(160)
    assert len(result.raw_points) > astar_module._GALLOP_ABOVE
    walls = len(range(4, 159, 4))
    # a serpentine needs at most two corners per corridor, plus the two ends
    assert len(result.vertices) <= 2 * (walls + 1) + 2
    a, b = result.vertices[:-1], result.vertices[1:]
    stats = astar_module._segments_min_clearance(grid, a, b, grid.resolution)
    assert astar_module._is_clear(stats, 0.0).all()
    assert path_length(result.vertices) <= path_length(result.raw_points)
    assert result.vertices[0].tolist() == [0.1, 0.1]


@pytest.mark.parametrize("size", [160, 320])
def test_smoothing_work_grows_linearly_with_the_path(size):
    # a budget proportional to the raw path suffices at both sizes (the path grows 4x)
    grid, result = maze_path(size, smooth=False)
    budget = 60 * astar_module._SUBDIVIDE * len(result.raw_points)
    _, smoothed = maze_path(size, max_samples=budget)
    assert len(smoothed.vertices) < len(result.raw_points) / 50


def test_a_smoothing_budget_too_small_is_refused_naming_it():
    with pytest.raises(PlanningBudgetError, match="max_samples = 1000") as error:
        maze_path(160, max_samples=1000)
    assert error.value.limit == 1000
