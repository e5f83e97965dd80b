"""The compiled kernels (numba, ``mcdwa[fast]``) give bit-identical values to the numpy code.

Each test computes the same thing twice, with the kernels and with ``kernels.AVAILABLE``
switched off (the pure-numpy fallback a plain install runs), and compares the bytes.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("numba")

from mcdwa import PLANNER_NAMES, GridMap, kernels, load_map, make_planner  # noqa: E402
from mcdwa.dwa.params import Params  # noqa: E402
from mcdwa.dwa.window import braking_slack, cumulative_sum, rollout  # noqa: E402
from mcdwa.geometry import polyline_distance, project_onto_polyline  # noqa: E402
from mcdwa.maps.bundled import resolve_map  # noqa: E402
from mcdwa.maps.obstacles import obstacle_states  # noqa: E402


def both(monkeypatch, compute):
    """(with kernels, without kernels) results of ``compute()``."""
    fast = compute()
    with monkeypatch.context() as patch:
        patch.setattr(kernels, "AVAILABLE", False)
        slow = compute()
    return fast, slow


def assert_same(fast, slow):
    for a, b in zip(np.atleast_1d(fast) if not isinstance(fast, tuple) else fast,
                    np.atleast_1d(slow) if not isinstance(slow, tuple) else slow, strict=True):
        assert np.asarray(a).shape == np.asarray(b).shape
        assert np.array_equal(a, b), np.max(np.abs(np.asarray(a) - np.asarray(b)))


@pytest.fixture(scope="module")
def rng():
    return np.random.default_rng(7)


@pytest.mark.parametrize("ramp", [None, (0.5, 1.2)])
def test_rollout_is_bit_identical(monkeypatch, rng, ramp):
    state = np.array([1.3, -2.0, 0.7, 0.4, -0.3])
    controls = np.column_stack([rng.uniform(0, 1, 300), rng.uniform(-1.5, 1.5, 300)])
    fast, slow = both(monkeypatch, lambda: rollout(state, controls, dt=0.1, steps=25,
                                                  accel_limits=ramp))
    assert fast.strides == slow.strides  # the same time-major layout
    assert_same(fast, slow)


def test_cumulative_sum_is_bit_identical_in_both_layouts(monkeypatch, rng):
    values = rng.normal(size=(200, 17))
    for array in (values, np.asfortranarray(values)):
        fast, slow = both(monkeypatch, lambda a=array: cumulative_sum(a))
        assert_same(fast, slow)
        assert np.array_equal(fast, np.cumsum(values, axis=1))


@pytest.mark.parametrize("resolution", [0.05, 0.3, 1.5])
def test_clearance_is_bit_identical(monkeypatch, rng, resolution):
    blocked = rng.random((60, 45)) < 0.15
    grid = GridMap.from_array(blocked, resolution, origin=(-1.0, 2.0, 0.0))
    x_min, y_min, x_max, y_max = grid.bounds
    points = np.stack([rng.uniform(x_min - 2, x_max + 2, (5, 31, 40)),
                       rng.uniform(y_min - 2, y_max + 2, (5, 31, 40))], axis=-1)
    time_major = np.ascontiguousarray(points[0].transpose(2, 1, 0)).transpose(2, 1, 0)
    for batch in (points, points[0], points[0, 0], points.transpose(2, 1, 0, 3)[:, :, 0],
                  time_major[:1], time_major[:, :1], time_major[3], points[0, :1, :1]):
        fast, slow = both(monkeypatch, lambda b=batch: grid.clearance_at(b))
        assert_same(fast, slow)


def test_polyline_kernels_are_bit_identical(monkeypatch, rng):
    vertices = np.cumsum(rng.normal(size=(7, 2)), axis=0)
    vertices[3] = vertices[2]  # a zero-length segment
    points = rng.normal(scale=3.0, size=(40, 12, 2))
    time_major = np.ascontiguousarray(points.transpose(1, 0, 2)).transpose(1, 0, 2)
    for batch in (points, time_major):
        assert_same(*both(monkeypatch, lambda b=batch: polyline_distance(b, vertices)))
    assert_same(*both(monkeypatch, lambda: project_onto_polyline(points[:, 0], vertices)))


def test_braking_slack_is_bit_identical(monkeypatch, rng):
    edge = rng.uniform(-0.1, 1.0, (300, 21))
    edge[:, 0] = 0.6
    edge[::3] += 1.0  # some candidates without a conflict
    v = rng.uniform(-0.5, 1.0, 300)
    lengths = np.abs(rng.uniform(0.0, 0.1, (300, 20)))
    params = Params()
    fast, slow = both(monkeypatch, lambda: braking_slack(v, edge, params, lengths=lengths))
    assert_same(fast, slow)
    assert np.any(fast < 0) and np.any(fast > 0)


@pytest.mark.parametrize("name", PLANNER_NAMES)
def test_planner_decisions_are_bit_identical(monkeypatch, name):
    """Every term, mask, total and the command, on a map with moving obstacles."""
    grid = load_map(resolve_map("moving_01"))
    planner = make_planner(name)
    path = planner.plan_path(grid, grid.start, grid.goal)
    positions, velocities, radii = obstacle_states(grid.moving_obstacles, 1.5)
    obstacles = np.column_stack([positions, velocities, radii])
    assert len(obstacles)
    rng = np.random.default_rng(3)
    for _ in range(4):
        index = rng.integers(0, len(path) - 1)
        state = np.array([*path[index], rng.uniform(-np.pi, np.pi), rng.uniform(0, 0.8),
                          rng.uniform(-0.5, 0.5)])
        history = rng.uniform(-0.3, 0.8, (3, 2))
        fast, slow = both(monkeypatch, lambda s=state, h=history: planner.step(
            s, grid, path, grid.goal, obstacles=obstacles, history=h))
        assert (fast.best, fast.runner_up, fast.status) == (slow.best, slow.runner_up,
                                                            slow.status)
        assert_same(fast.command, slow.command)
        assert_same(fast.total, slow.total)
        for key in fast.raw:
            assert_same(fast.raw[key], slow.raw[key])
        for key in fast.constraints:
            assert_same(fast.constraints[key], slow.constraints[key])
