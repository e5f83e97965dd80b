"""The compute backends (:mod:`mcdwa.backend`): the same primitives, the same bytes.

Each primitive is checked on every installed backend (the ``each_backend`` fixture) against
a value computed independently here (numpy's own cumsum, brute-force distances, the
formula written out); where numba is installed, every compiled primitive and whole
``Decision``s of every preset are moreover compared byte for byte with the numpy backend.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys

import numpy as np
import pytest

from mcdwa import PLANNER_NAMES, GridMap, backend, load_map, make_planner
from mcdwa.dwa.params import Params
from mcdwa.dwa.window import braking_slack, cumulative_sum, rollout
from mcdwa.geometry import polyline_distance, project_onto_polyline
from mcdwa.maps.bundled import resolve_map
from mcdwa.maps.obstacles import obstacle_states
from mcdwa.world import World

compiled = pytest.mark.skipif("numba" not in backend.available(),
                              reason="numba is not installed (pip install 'mcdwa[fast]')")


def both(compute):
    """(numba backend, numpy backend) results of ``compute()``."""
    with backend.use("numba"):
        fast = compute()
    with backend.use("numpy"):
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


# ------------------------------------------------------------------ the selector
def test_every_backend_has_every_primitive():
    for name in backend.available():
        with backend.use(name) as module:
            assert module.NAME == name == backend.name()
            assert all(callable(getattr(module, p)) for p in backend.PRIMITIVES)


def test_use_switches_back_on_leaving_the_block():
    before = backend.name()
    with backend.use("numpy"):
        assert backend.name() == "numpy"
    assert backend.name() == before


def test_unknown_backend_names_the_choices():
    with pytest.raises(ValueError, match="backend = 'cuda'.*numba, numpy"):
        backend.use("cuda")


def test_environment_variable_selects_numpy_even_where_numba_is_installed():
    code = ("import numpy as np; from mcdwa import backend, make_planner, GridMap;"
            "g = GridMap.from_array(np.zeros((40, 40), bool), 0.1);"
            "d = make_planner('mc-dwa').step([2, 2, 0, 0.2, 0], g, None, (3.5, 2.5));"
            "print(backend.name(), d.best)")
    env = {**os.environ, backend.ENV_VAR: "numpy"}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         check=True).stdout.split()
    assert out[0] == "numpy"
    with backend.use("numpy"):
        grid = GridMap.from_array(np.zeros((40, 40), bool), 0.1)
        expected = make_planner("mc-dwa").step([2, 2, 0, 0.2, 0], grid, None, (3.5, 2.5)).best
    assert int(out[1]) == expected


def test_a_bad_environment_variable_is_named_in_the_error():
    code = "from mcdwa import backend; backend.get()"
    env = {**os.environ, backend.ENV_VAR: "cuda"}
    result = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                            text=True)
    assert result.returncode != 0
    assert "backend = 'cuda': use one of numba, numpy (also through the MCDWA_BACKEND" \
        in result.stderr


def test_without_numba_the_numpy_backend_runs_alone():
    """A plain ``pip install mcdwa``: numba cannot be imported, the selector offers numpy."""
    code = ("import sys; sys.modules['numba'] = None\n"
            "import numpy as np; from mcdwa import backend, make_planner, GridMap\n"
            "g = GridMap.from_array(np.zeros((40, 40), bool), 0.1)\n"
            "d = make_planner('dwa').step([2, 2, 0, 0.2, 0], g, None, (3.5, 2.5))\n"
            "print(backend.available(), backend.name(), d.status)\n"
            "try:\n    backend.use('numba')\nexcept ValueError as e:\n    print(e)")
    env = {key: value for key, value in os.environ.items() if key != backend.ENV_VAR}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                         text=True, check=True).stdout.splitlines()
    assert out[0] == "('numpy',) numpy ok"
    assert "backend = 'numba' is not installed here; available: numpy" in out[1]


# --------------------------------------------------------- values, every backend
@pytest.mark.parametrize("ramp", [None, (0.5, 1.2)])
def test_rollout_follows_the_euler_recursion(each_backend, rng, ramp):
    state = np.array([1.3, -2.0, 0.7, 0.4, -0.3])
    controls = np.column_stack([rng.uniform(0, 1, 30), rng.uniform(-1.5, 1.5, 30)])
    out = rollout(state, controls, dt=0.1, steps=12, accel_limits=ramp)
    x, y, yaw = state[0], state[1], state[2]
    for i in range(12):  # the recursion written out, in float64 throughout
        if ramp is None:
            v, w = controls[:, 0], controls[:, 1]
        else:
            reach_v, reach_w = ramp[0] * 0.1 * (i + 1), ramp[1] * 0.1 * (i + 1)
            v = state[3] + np.clip(controls[:, 0] - state[3], -reach_v, reach_v)
            w = state[4] + np.clip(controls[:, 1] - state[4], -reach_w, reach_w)
        x, y, yaw = x + v * np.cos(yaw) * 0.1, y + v * np.sin(yaw) * 0.1, yaw + w * 0.1
        np.testing.assert_allclose(out[:, i + 1, 0], x, atol=1e-6)  # float32 headings
        np.testing.assert_allclose(out[:, i + 1, 1], y, atol=1e-6)
        np.testing.assert_allclose(out[:, i + 1, 2], yaw, atol=1e-12)
        np.testing.assert_array_equal(out[:, i + 1, 3], v)
    # point 1 is the float64 Euler step exactly (what the simulator executes)
    v1, w1 = out[:, 1, 3], out[:, 1, 4]
    assert np.array_equal(out[:, 1, 0], state[0] + v1 * math.cos(state[2]) * 0.1)
    assert np.array_equal(out[:, 1, 1], state[1] + v1 * math.sin(state[2]) * 0.1)
    assert np.array_equal(out[:, 1, 2], state[2] + w1 * 0.1)


def test_cumulative_sum_equals_numpy_cumsum_in_both_layouts(each_backend, rng):
    values = rng.normal(size=(200, 17))
    for array in (values, np.asfortranarray(values)):
        assert np.array_equal(cumulative_sum(array), np.cumsum(values, axis=1))


def test_clearance_equals_brute_force(each_backend, rng):
    blocked = rng.random((20, 15)) < 0.2
    grid = GridMap.from_array(blocked, 0.3, origin=(-1.0, 2.0, 0.0))
    x_min, y_min, x_max, y_max = grid.bounds
    points = np.stack([rng.uniform(x_min, x_max, (7, 9)), rng.uniform(y_min, y_max, (7, 9))],
                      axis=-1)
    rows, cols = np.nonzero(np.pad(blocked, 1, constant_values=True))
    lower_x = x_min + (cols - 1) * 0.3  # the squares of the blocked cells and of the frame
    lower_y = y_min + (rows - 1) * 0.3
    px, py = points[..., 0, None], points[..., 1, None]
    gap_x = np.maximum(np.maximum(lower_x - px, px - lower_x - 0.3), 0.0)
    gap_y = np.maximum(np.maximum(lower_y - py, py - lower_y - 0.3), 0.0)
    expected = np.sqrt(gap_x**2 + gap_y**2).min(axis=-1)
    np.testing.assert_allclose(grid.clearance_at(points), expected, atol=1e-12)


def test_world_disc_distance_is_the_formula(each_backend, open_grid):
    discs = np.array([[5.0, 5.0, 1.0, 0.0, 0.5], [7.0, 5.0, 0.0, -1.0, 0.2]])
    world = World(open_grid, discs)
    points = np.array([[[5.0, 6.0], [6.0, 6.0]], [[7.0, 4.0], [2.0, 2.0]]])  # (2, 2, 2)
    times = np.array([0.0, 1.0])
    # (6, 6) at t = 1: disc 0 is at (6, 5): 1 - 0.5; (7, 4) at t = 0: disc 1 at (7, 5): 1 - 0.2
    expected = np.array([[0.5, 0.5], [0.8, 3.0]])
    expected[1, 1] = min(np.hypot(4, 3) - 0.5, np.hypot(5, 2) - 0.2, 2.0)  # map edge at 2 m
    np.testing.assert_allclose(world.clearance(points, times=times), expected, atol=1e-12)
    np.testing.assert_allclose(world.clearance(points[0, 0]), 0.5, atol=1e-12)


def test_polyline_distance_and_projection_by_hand(each_backend):
    vertices = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0]])
    points = np.array([[[1.0, 1.0], [3.0, 1.0]], [[-1.0, 0.0], [2.5, 3.0]]])
    expected = np.array([[1.0, 1.0], [1.0, np.hypot(0.5, 1.0)]])
    np.testing.assert_allclose(polyline_distance(points, vertices), expected, atol=1e-12)
    distance, along = project_onto_polyline(points[0], vertices)
    np.testing.assert_allclose(distance, [1.0, 1.0])
    np.testing.assert_allclose(along, [1.0, 3.0])  # (1, 1) -> (1, 0); (3, 1) -> (2, 1)


def test_braking_slack_by_hand(each_backend):
    edge = np.array([[0.6, 0.5, 0.1, 0.0], [0.6, 0.6, 0.6, 0.6]])  # (2, N+1 = 4)
    lengths = np.full((2, 3), 0.05)
    params = Params()  # safety margin 0.2, a_max 0.4, dt 0.1
    slack = braking_slack(np.array([0.5, 0.5]), edge, params, lengths=lengths)
    need = 0.5 * 0.1 + 0.25 / 0.8
    # first conflict between points 1 (0.5) and 2 (0.1): 0.05 + (0.3 / 0.4) * 0.05; none in
    # the second: its length plus the free 0.6 - 0.2 around its end
    np.testing.assert_allclose(slack, [0.0875 - need, 0.15 + 0.4 - need])


def test_mppi_primitives_by_hand(each_backend):
    """MPPI's loops (backend primitives): values worked out by hand."""
    b = backend.get()
    # clamp_accelerations from v0 = 0, ω0 = 1 with 0.5 m/s² and 1 rad/s² at dt 0.2:
    # v: 0.1, 0.2, 0.15 (targets 1, 1, 0.15); ω: 0.8, 0.6, 0.8 (targets -5, 0.6, 2)
    v = np.array([[1.0, 1.0, 0.15]])
    w = np.array([[-5.0, 0.6, 2.0]])
    b.clamp_accelerations(np.array([0, 0, 0, 0.0, 1.0]), v, w, 0.2, (-0.5, 0.5, -1.0, 1.0))
    np.testing.assert_allclose(v, [[0.1, 0.2, 0.15]])
    np.testing.assert_allclose(w, [[0.8, 0.6, 0.8]])
    # sum_before_first: rows stop at their first True
    out = np.empty(3)
    stopped = b.sum_before_first(np.array([[1.0, 2.0, 4.0], [1.0, 2.0, 4.0], [8.0, 1.0, 1.0]]),
                                 np.array([[False, False, True], [False] * 3,
                                           [True, False, False]]), out)
    np.testing.assert_array_equal(out, [3.0, 7.0, 0.0])
    np.testing.assert_array_equal(stopped, [True, False, True])
    # path_align: path points 0, 1, 2, 3 m along x (valid but the third); a trajectory
    # 0.5 m beside it, points at x = 0, 1, 2, 3: each matches the path point at its
    # travelled distance 1, 2, 3 -> distances 0.5, (2 invalid), 0.5 -> mean 0.5; a second
    # trajectory going 1.2 m per step picks points 1, 2 (2.4 is nearer 2), 3 (3.6 -> last)
    path_x, path_y = np.arange(4.0), np.zeros(4)
    valid = np.array([True, True, False, True])
    px = np.array([[0.0, 1.0, 2.0, 3.0], [0.0, 1.2, 2.4, 3.6]])
    py = np.array([[0.5] * 4, [0.0] * 4])
    np.testing.assert_allclose(b.path_align(px, py, path_x, path_y, path_x, valid),
                               [0.5, (0.2 + 0.6) / 2])
    # savitzky_golay leaves a line but for its right end (index T-2's window is padded)
    line = np.arange(21.0)
    b.savitzky_golay(line, np.array([-4.0, -3.0, -2.0, -1.0]),
                     np.array([-21.0, 14.0, 39.0, 54.0, 59.0, 54.0, 39.0, 14.0, -21.0]) / 231)
    np.testing.assert_allclose(line[:16], np.arange(16.0), atol=1e-12)
    assert line[20] == 20.0


def test_cycle_reductions_by_hand(each_backend):
    """The per-cycle reductions (issue 18, speed) against values worked out by hand."""
    b = backend.get()
    # row_mean: 1..n averages to (n + 1) / 2, for runs below and above numpy's 8-wide block
    for n in (3, 8, 18, 21):
        values = np.tile(np.arange(1.0, n + 1), (4, 1))
        for layout in (values, np.asfortranarray(values)):
            np.testing.assert_allclose(b.row_mean(layout), np.full(4, (n + 1) / 2))
    # peak |v w|: rows (0.5, -2), (1, 1), (0.1, 3) -> 1.0 at index 0
    v = np.array([[0.5, 1.0, 0.1], [0.2, 0.2, 0.2]])
    w = np.array([[-2.0, 1.0, 3.0], [1.0, -1.0, 0.5]])
    np.testing.assert_allclose(b.peak_abs_product(v, w), [1.0, 0.2])
    # polyline max: the L from (0,0) to (2,0) to (2,2); points (1,1) -> 1, (3,1) -> 1,
    # (-1,0) -> 1, (2.5,3) -> hypot(0.5, 1)
    vertices = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0]])
    points = np.array([[[1.0, 1.0], [3.0, 1.0]], [[-1.0, 0.0], [2.5, 3.0]]])
    np.testing.assert_allclose(b.polyline_distance_max(points, vertices),
                               [1.0, np.hypot(0.5, 1.0)])
    # collision: point 1 always counts; point i >= 2 while arc to i-1 < l0 + v^2 / (2 a)
    clearance = np.array([[1.0, 0.5, -0.1, -0.3], [1.0, 0.5, -0.1, -0.3]])
    lengths = np.full((2, 3), 0.1)
    arc = np.cumsum(lengths, axis=1)  # 0.1, 0.2, 0.3
    v = np.array([0.0, 1.0])  # stopping 0.1 (point 2 does not count) and 0.1 + 1/0.8
    bound = np.array([0.4, 0.4])
    np.testing.assert_allclose(b.collision_nearest(clearance, lengths, arc, v, 0.4, False,
                                                   bound), [0.4, -0.3])
    np.testing.assert_allclose(b.collision_nearest(clearance, lengths, arc, v, 0.4, True,
                                                   bound), [-0.3, -0.3])
    # min-max over the reference candidates 0 and 1, floor 4 on the second row
    raw = np.array([[1.0, 3.0, 5.0], [1.0, 3.0, 5.0], [2.0, 2.0, 9.0]])
    reference = np.array([True, True, False])
    normalised, weighted, total = b.minmax_weigh(raw, reference, np.array([0.0, 4.0, 0.0]),
                                                 np.array([1.0, 2.0, 3.0]))
    np.testing.assert_allclose(normalised, [[0.0, 1.0, 2.0], [0.5, 1.0, 1.5], [0.0] * 3])
    np.testing.assert_allclose(weighted, [[0.0, 1.0, 2.0], [1.0, 2.0, 3.0], [0.0] * 3])
    np.testing.assert_allclose(total, [1.0, 3.0, 5.0])
    # first broken constraint (1-based, 0: none), best two admissible (ties: lower index)
    margins = np.array([[1.0, -1.0, 1.0, 0.0], [-1.0, -1.0, 1.0, -0.5]])
    np.testing.assert_array_equal(b.first_negative(margins), [2, 1, 0, 2])
    admissible = np.array([True, False, True, True])
    assert b.best_two(np.array([1.0, 9.0, 2.0, 2.0]), admissible) == (2, 3)
    assert b.best_two(np.array([1.0, 9.0, 2.0, 2.0]), np.array([0, 1, 0, 0], bool)) == (1, -1)
    assert b.best_two(np.zeros(4), np.zeros(4, bool)) == (-1, -1)
    # |wrap_angle|: 3π/2 -> π/2, -π -> π, 2π -> 0
    np.testing.assert_allclose(b.wrapped_abs(np.array([1.5 * np.pi, -np.pi, 2 * np.pi])),
                               [0.5 * np.pi, np.pi, 0.0], atol=1e-12)
    # nearest point: the first of two equally near
    path = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 0.0], [3.0, 0.0]])
    assert b.nearest_point(path, 1.2, 0.5) == 1
    assert b.nearest_point(path, 2.9, -1.0) == 3
    # V_kin on v in [0, 2] (span 2), w in [-1, 1] (span 2): v 0.5 -> 0.25, w 0.8 -> 0.1
    np.testing.assert_allclose(b.limit_margin(np.array([0.5, 2.5]), np.array([0.8, 0.0]),
                                              (0.0, 2.0, 2.0, -1.0, 1.0, 2.0), 0.0),
                               [0.1, -0.25])
    # V_dyn: budgets 0.05 m/s, 0.2 rad/s at 0.5 m/s², 2 rad/s²; from (1, 0): v 1.02 leaves
    # 0.03 / 0.5 = 0.06 s, w 0.1 leaves 0.1 / 2 = 0.05 s
    np.testing.assert_allclose(b.change_margin(np.array([1.02]), np.array([0.1]), (1.0, 0.0),
                                               (0.05, 0.2), (0.5, 2.0)), [0.05])
    # a polyline's turns: straight, straight, a right angle, a zero-length segment
    direction = np.array([0.0, 0.0, np.pi / 2, 0.0])
    moving = np.array([True, True, True, False])
    np.testing.assert_array_equal(b.polyline_turns(direction, moving, 1e-6),
                                  [True, False, True, True, True])


# ----------------------------------------------- numba and numpy: the same bytes
@compiled
@pytest.mark.parametrize("ramp", [None, (0.5, 1.2)])
def test_rollout_is_bit_identical(rng, ramp):
    state = np.array([1.3, -2.0, 0.7, 0.4, -0.3])
    controls = np.column_stack([rng.uniform(0, 1, 300), rng.uniform(-1.5, 1.5, 300)])
    fast, slow = both(lambda: rollout(state, controls, dt=0.1, steps=25, accel_limits=ramp))
    assert fast.strides == slow.strides  # the same time-major layout
    assert_same(fast, slow)


@compiled
def test_cumulative_sum_is_bit_identical_in_both_layouts(rng):
    values = rng.normal(size=(200, 17))
    for array in (values, np.asfortranarray(values)):
        assert_same(*both(lambda a=array: cumulative_sum(a)))


@compiled
@pytest.mark.parametrize("resolution", [0.05, 0.3, 1.5])
def test_clearance_is_bit_identical(rng, resolution):
    blocked = rng.random((60, 45)) < 0.15
    grid = GridMap.from_array(blocked, resolution, origin=(-1.0, 2.0, 0.0))
    x_min, y_min, x_max, y_max = grid.bounds
    points = np.stack([rng.uniform(x_min - 2, x_max + 2, (5, 31, 40)),
                       rng.uniform(y_min - 2, y_max + 2, (5, 31, 40))], axis=-1)
    time_major = np.ascontiguousarray(points[0].transpose(2, 1, 0)).transpose(2, 1, 0)
    for batch in (points, points[0], points[0, 0], points.transpose(2, 1, 0, 3)[:, :, 0],
                  time_major[:1], time_major[:, :1], time_major[3], points[0, :1, :1]):
        assert_same(*both(lambda b=batch: grid.clearance_at(b)))


@compiled
def test_world_clearance_is_bit_identical(rng):
    grid = GridMap.from_array(rng.random((60, 45)) < 0.1, 0.1)
    discs = np.column_stack([rng.uniform(0, 4, (3, 2)), rng.normal(size=(3, 2)),
                             rng.uniform(0.1, 0.5, 3)])
    world = World(grid, discs)
    points = rng.uniform(0, 4, (50, 21, 2))
    times = np.arange(21) * 0.1
    time_major = np.ascontiguousarray(points.transpose(1, 0, 2)).transpose(1, 0, 2)
    for batch in (points, time_major):
        assert_same(*both(lambda b=batch: world.clearance(b, times=times)))
        assert_same(*both(lambda b=batch: world.clearance(b)))
    assert_same(*both(lambda: world.segment_bound(points[0, 0], points[:, 1], 0.1)))


@compiled
def test_polyline_kernels_are_bit_identical(rng):
    vertices = np.cumsum(rng.normal(size=(7, 2)), axis=0)
    vertices[3] = vertices[2]  # a zero-length segment
    points = rng.normal(scale=3.0, size=(40, 12, 2))
    time_major = np.ascontiguousarray(points.transpose(1, 0, 2)).transpose(1, 0, 2)
    for batch in (points, time_major, points[0]):
        assert_same(*both(lambda b=batch: polyline_distance(b, vertices)))
    assert_same(*both(lambda: project_onto_polyline(points[:, 0], vertices)))


@compiled
def test_braking_slack_is_bit_identical(rng):
    edge = rng.uniform(-0.1, 1.0, (300, 21))
    edge[:, 0] = 0.6
    edge[::3] += 1.0  # some candidates without a conflict
    v = rng.uniform(-0.5, 1.0, 300)
    lengths = np.abs(rng.uniform(0.0, 0.1, (300, 20)))
    params = Params()
    fast, slow = both(lambda: braking_slack(v, edge, params, lengths=lengths))
    assert_same(fast, slow)
    assert np.any(fast < 0) and np.any(fast > 0)


@compiled
def test_mppi_primitives_are_bit_identical(rng):
    state = np.array([0.0, 0.0, 0.3, 0.4, -0.2])
    base = np.stack([rng.uniform(-1, 2, (300, 56)), rng.uniform(-2, 2, (300, 56))])

    def clamped():
        v, w = base[0].copy(), base[1].copy()
        backend.get().clamp_accelerations(state, v, w, 0.05, (-3.0, 3.0, -3.5, 3.5))
        return v, w

    assert_same(*both(clamped))
    values, stop = rng.uniform(0, 300, (300, 28)), rng.random((300, 28)) < 0.05

    def sums():
        out = np.empty(300)
        return out, backend.get().sum_before_first(values, stop, out)

    assert_same(*both(sums))
    path = np.cumsum(rng.uniform(0.0, 0.1, (80, 2)), axis=0)
    distances = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(path, axis=0).T))])
    valid = rng.random(80) < 0.9
    px = np.cumsum(rng.uniform(0, 0.3, (300, 14)), axis=1)
    py = np.cumsum(rng.uniform(0, 0.3, (300, 14)), axis=1)
    assert_same(*both(lambda: backend.get().path_align(px, py, path[:, 0].copy(),
                                                       path[:, 1].copy(), distances, valid)))
    taps = np.array([-21.0, 14.0, 39.0, 54.0, 59.0, 54.0, 39.0, 14.0, -21.0]) / 231

    def smoothed():
        sequence = base[0, 0].copy()
        backend.get().savitzky_golay(sequence, base[1, 0, :4].copy(), taps)
        return sequence

    assert_same(*both(smoothed))


@compiled
def test_cycle_reductions_are_bit_identical(rng):
    """The fused per-cycle primitives give numpy's bytes: numpy's pairwise mean (blocks of
    8, runs up to and past 128), every layout, ties and constant rows."""
    for width in (*range(1, 30), 127, 128, 129, 300):
        values = np.abs(rng.normal(size=(60, width))) * 10.0 ** rng.integers(-4, 4, (60, 1))
        time_major = np.ascontiguousarray(values.T).T
        for layout in (values, time_major):
            assert_same(*both(lambda a=layout: backend.get().row_mean(a)))
    a, b = rng.normal(size=(2, 300, 20))
    time_major = [np.ascontiguousarray(x.T).T for x in (a, b)]
    for pair in ((a, b), time_major):
        assert_same(*both(lambda p=pair: backend.get().peak_abs_product(*p)))
    vertices = np.cumsum(rng.normal(size=(7, 2)), axis=0)
    vertices[3] = vertices[2]
    points = rng.normal(scale=3.0, size=(300, 20, 2))
    for batch in (points, np.ascontiguousarray(points.transpose(2, 1, 0)).transpose(2, 1, 0)):
        assert_same(*both(lambda p=batch: backend.get().polyline_distance_max(p, vertices)))
    clearance = rng.uniform(-0.2, 1.0, (300, 21))
    lengths = rng.uniform(0.0, 0.1, (300, 20))
    arc, v, bound = np.cumsum(lengths, axis=1), rng.uniform(-0.5, 1.2, 300), \
        rng.uniform(-0.1, 1.0, 300)
    for full in (False, True):
        assert_same(*both(lambda f=full: backend.get().collision_nearest(
            clearance, lengths, arc, v, 0.5, f, bound)))
    raw = rng.normal(size=(6, 800)) * 10.0 ** rng.integers(-3, 4, (6, 1))
    raw[1], raw[2] = 3.0, 1.0 + 1e-14 * raw[2]  # a constant row, a negligible spread
    floors, weights = rng.uniform(0, 2, 6) * (rng.random(6) < 0.5), rng.uniform(0, 2, 6)
    for reference in (rng.random(800) < 0.3, np.ones(800, dtype=bool)):
        assert_same(*both(lambda r=reference: backend.get().minmax_weigh(raw, r, floors,
                                                                         weights)))
    margins = rng.normal(size=(6, 800)) + 1.5
    assert_same(*both(lambda: backend.get().first_negative(margins)))
    total = np.round(rng.normal(size=800), 1)  # many ties
    for admissible in (rng.random(800) < 0.3, np.zeros(800, bool), np.eye(1, 800, 5, bool)[0]):
        assert_same(*both(lambda m=admissible: backend.get().best_two(total, m)))
    angles = np.concatenate([rng.normal(size=2000) * 10.0 ** rng.integers(-3, 9, 2000),
                             [0.0, -0.0, np.pi, -np.pi, 2 * np.pi, 1e300, 5e-324]])
    assert_same(*both(lambda: backend.get().wrapped_abs(angles)))
    v, w = rng.uniform(-0.5, 2.5, 800), rng.uniform(-2.0, 2.0, 800)
    v[:3] = [0.0, 2.0, -0.0]
    assert_same(*both(lambda: backend.get().limit_margin(v, w, (0.0, 2.0, 2.0, -1.5, 1.5, 3.0),
                                                         1e-9)))
    assert_same(*both(lambda: backend.get().change_margin(v, w, (1.0, 0.1), (0.05, 0.08),
                                                          (0.5, 0.8))))
    step = rng.normal(size=(60, 2))
    step[::4] = step[1::4]  # straight runs
    step[5] = 0.0
    direction = np.arctan2(step[:, 1], step[:, 0])
    moving = np.hypot(step[:, 0], step[:, 1]) > 1e-12
    assert_same(*both(lambda: backend.get().polyline_turns(direction, moving, 1e-6)))
    path = rng.normal(size=(361, 2))
    path[7] = path[6]
    for x, y in (*rng.normal(size=(20, 2)), path[6]):
        assert_same(*both(lambda p=(x, y): backend.get().nearest_point(path, *p)))


@compiled
@pytest.mark.parametrize("name", PLANNER_NAMES)
def test_planner_decisions_are_bit_identical(name):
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
        fast, slow = both(lambda s=state, h=history: planner.step(
            s, grid, path, grid.goal, obstacles=obstacles, history=h))
        assert (fast.best, fast.runner_up, fast.status) == (slow.best, slow.runner_up,
                                                            slow.status)
        assert_same(fast.command, slow.command)
        assert_same(fast.rollouts, slow.rollouts)
        assert_same(fast.total, slow.total)
        for key in fast.raw:
            assert_same(fast.raw[key], slow.raw[key])
        for key in fast.constraints:
            assert_same(fast.constraints[key], slow.constraints[key])


# ------------------------------------ A*'s line of sight and grid graph (issue 19, speed)
def _farthest_clear_reference(grid, start, ends, needed, step, coarse):
    """The last end whose segment passes astar's sampled test (fine, and coarse first when
    asked), from astar's own statistics: the definition farthest_clear implements."""
    import importlib
    astar = importlib.import_module("mcdwa.astar")
    fine = astar._is_clear(astar._segments_min_clearance(grid, start, ends, step), needed)
    if coarse:
        fine &= astar._is_clear(astar._segments_min_clearance(grid, start, ends, step, 1),
                                needed)
    passed = np.flatnonzero(fine)
    return int(passed[-1]) if len(passed) else -1


@pytest.mark.parametrize("coarse", [False, True])
def test_farthest_clear_is_the_last_segment_passing_astars_test(each_backend, rng, coarse):
    answers = set()
    for trial in range(40):
        grid = GridMap.from_array(rng.random((40, 30)) < 0.04 * (trial % 4),
                                  (0.025, 0.1, 0.5)[trial % 3], origin=(-1.0, 2.0, 0.0))
        x_min, y_min, x_max, y_max = grid.bounds
        start = np.array([rng.uniform(x_min, x_max), rng.uniform(y_min, y_max)])
        ends = np.column_stack([rng.uniform(x_min - 0.5, x_max + 0.5, 12),
                                rng.uniform(y_min - 0.5, y_max + 0.5, 12)])
        needed = rng.uniform(0.0, 2.0 * grid.resolution, 12)
        step = grid.resolution
        found = backend.get().farthest_clear(start, ends, needed, step, 4, coarse,
                                             grid.clearance_table())
        assert found == _farthest_clear_reference(grid, start, ends, needed, step, coarse)
        answers.add(found >= 0)
    assert answers == {True, False}  # both outcomes were reached


@compiled
def test_grid_graph_is_bit_identical(rng):
    for trial in range(30):
        passable = rng.random(tuple(rng.integers(1, 40, 2))) < rng.random()
        cost = None if trial % 2 else 1.0 + 4.0 * rng.random(passable.size)
        fast, slow = both(lambda p=passable, c=cost: backend.get().grid_graph(p, c))
        for a, b in zip(fast, slow, strict=True):
            assert a.dtype == b.dtype
        assert_same(fast, slow)


def test_grid_graph_by_hand(each_backend):
    """A 2 x 2 grid with (1, 1) blocked: (0, 0)-(1, 0) and (0, 0)-(0, 1) edges, no
    diagonal (it would cut the corner of the blocked cell)."""
    passable = np.array([[True, True], [True, False]])
    data, indices, indptr = backend.get().grid_graph(passable, None)
    np.testing.assert_array_equal(indptr, [0, 2, 3, 4, 4])
    np.testing.assert_array_equal(indices, [1, 2, 0, 0])
    np.testing.assert_array_equal(data, [1.0, 1.0, 1.0, 1.0])
    cost = np.array([1.0, 3.0, 5.0, 7.0])
    data, _, _ = backend.get().grid_graph(np.ones((2, 2), bool), cost)
    # from cell 0: to 1 (1 x (1 + 3) / 2), to 2 (1 x 3), to 3 (sqrt 2 x 4)
    np.testing.assert_allclose(data[:3], [2.0, 3.0, 4.0 * math.sqrt(2.0)])
