"""Shared fixtures: an obstacle-free map large enough that the map edge stays far away."""

import socket

import numpy as np
import pytest

from mcdwa import backend
from mcdwa.maps.grid import GridMap


@pytest.fixture(scope="session")
def open_grid() -> GridMap:
    """10 m x 10 m of free cells at 0.1 m; the centre (5, 5) is 5 m from every edge."""
    return GridMap.from_array(np.zeros((100, 100), dtype=bool), 0.1)


# The API's time limits (503 past them) bound a request's wall-clock time, which a loaded
# test machine stretches; tests of behaviour use apps with a generous limit
# (tests/test_api_v2.py tests the limit itself with a tiny one).
TEST_TIME_LIMITS = {"plan_time_limit_s": 300.0, "simulate_time_limit_s": 600.0}


def free_port() -> int:
    """A TCP port on 127.0.0.1 that was free a moment ago (for a test server)."""
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


@pytest.fixture(params=backend.available())
def each_backend(request):
    """Runs the test once per installed compute backend (numba and numpy where numba is
    installed, numpy alone otherwise), switched on for the test; yields its name."""
    with backend.use(request.param):
        yield request.param
