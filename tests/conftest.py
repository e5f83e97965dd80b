"""Shared fixtures: an obstacle-free map large enough that the map edge stays far away."""

import numpy as np
import pytest

from mcdwa.maps.grid import GridMap


@pytest.fixture(scope="session")
def open_grid() -> GridMap:
    """10 m x 10 m of free cells at 0.1 m; the centre (5, 5) is 5 m from every edge."""
    return GridMap.from_array(np.zeros((100, 100), dtype=bool), 0.1)
