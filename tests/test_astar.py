"""Tests for mcdwa.astar: optimality, backends, errors, inflation, smoothing."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from reference_astar import plan_path_astar

from mcdwa.astar import GlobalPath, NoPathError, astar, inflate, plan_path
from mcdwa.geometry import path_length
from mcdwa.maps.grid import GridMap

SQRT2 = math.sqrt(2.0)
MOVES = [(dr, dc) for dr in (-1, 0, 1) for dc in (-1, 0, 1) if dr or dc]
BACKENDS = (plan_path, plan_path_astar)  # scipy Dijkstra, reference A* (tests/)
BACKEND_IDS = ("dijkstra", "astar")


def centre(grid: GridMap, row: int, col: int) -> np.ndarray:
    return grid.cell_to_world(row, col)


def move_counts(cells: np.ndarray) -> tuple[int, int]:
    """(orthogonal, diagonal) moves of a cell path; a + b*sqrt(2) is unique for integers."""
    steps = np.abs(np.diff(cells, axis=0))
    return int(np.sum(steps.sum(axis=1) == 1)), int(np.sum((steps == 1).all(axis=1)))


def assert_valid_cell_path(passable: np.ndarray, cells: np.ndarray) -> None:
    """8-connected steps over traversable cells, never cutting a corner."""
    assert passable[cells[:, 0], cells[:, 1]].all()
    if len(cells) == 2 and (cells[0] == cells[1]).all():  # start and goal in one cell
        return
    for (r0, c0), (r1, c1) in zip(cells[:-1], cells[1:], strict=True):
        dr, dc = r1 - r0, c1 - c0
        assert max(abs(dr), abs(dc)) == 1
        if dr and dc:
            assert passable[r0 + dr, c0] and passable[r0, c0 + dc]


def reference_cost(passable: np.ndarray, source, target) -> float:
    """Octile shortest-path cost (cells) by plain Bellman-Ford relaxation; inf if unreachable."""
    height, width = passable.shape
    dist = np.full(passable.shape, np.inf)
    dist[source] = 0.0
    changed = True
    while changed:
        changed = False
        for r in range(height):
            for c in range(width):
                if not passable[r, c] or not np.isfinite(dist[r, c]):
                    continue
                for dr, dc in MOVES:
                    nr, nc = r + dr, c + dc
                    if not (0 <= nr < height and 0 <= nc < width) or not passable[nr, nc]:
                        continue
                    if dr and dc and not (passable[r + dr, c] and passable[r, c + dc]):
                        continue
                    new = dist[r, c] + (SQRT2 if dr and dc else 1.0)
                    if new < dist[nr, nc] - 1e-12:
                        dist[nr, nc] = new
                        changed = True
    return float(dist[target])


def sampled_min_clearance(grid: GridMap, points: np.ndarray, step: float) -> float:
    """Smallest clearance along a polyline, sampled every <= ``step`` metres."""
    samples = [points[-1:]]
    for a, b in zip(points[:-1], points[1:], strict=True):
        n = max(1, math.ceil(np.hypot(*(b - a)) / step))
        samples.append(a + np.linspace(0.0, 1.0, n, endpoint=False)[:, None] * (b - a))
    return float(grid.clearance_at(np.concatenate(samples)).min())


# -------------------------------------------------------------- optimal cost
def test_empty_grid_corner_to_corner_is_four_diagonals():
    grid = GridMap.from_array(np.zeros((5, 5), dtype=bool), 0.1)
    start, goal = centre(grid, 0, 0), centre(grid, 4, 4)
    result = plan_path(grid, start, goal, smooth=False)
    assert result.cost_m == pytest.approx(4 * SQRT2 * 0.1, abs=1e-12)
    assert move_counts(result.cells) == (0, 4)
    np.testing.assert_allclose(result.points, [[0.05 + 0.1 * k] * 2 for k in range(5)])
    assert path_length(result.points) == pytest.approx(0.4 * SQRT2)


def test_wall_with_gap_forces_counted_detour():
    # 7 x 7 at 1 m, wall in column 3 on rows 0..5, gap at row 6 (top).
    # (0,0) -> (6,2): 2 diagonals + 4 straight; (6,2) -> (6,3) -> (6,4): 2 straight
    # (the diagonal (5,2) -> (6,3) would cut the wall's corner); (6,4) -> (0,6): 2 + 4.
    occupancy = np.zeros((7, 7), dtype=bool)
    occupancy[0:6, 3] = True
    grid = GridMap.from_array(occupancy, 1.0)
    for plan in BACKENDS:
        result = plan(grid, (0.5, 0.5), (6.5, 0.5), smooth=False)
        assert move_counts(result.cells) == (10, 4)
        assert result.cost_m == pytest.approx(10 + 4 * SQRT2)
        assert [6, 3] in result.cells.tolist()
        assert_valid_cell_path(~occupancy, result.cells)


def test_corner_cutting_is_refused():
    # Blocked (row 0, col 1): the diagonal (0,0) -> (1,1) would touch its corner.
    occupancy = np.zeros((3, 3), dtype=bool)
    occupancy[0, 1] = True
    grid = GridMap.from_array(occupancy, 1.0)
    for plan in BACKENDS:
        result = plan(grid, (0.5, 0.5), (1.5, 1.5), smooth=False)
        assert result.cost_m == pytest.approx(2.0)  # not sqrt(2)
        assert result.cells.tolist() == [[0, 0], [1, 0], [1, 1]]
    # Smoothing must not cut it either: the shortcut passes through the corner (1, 1).
    smoothed = plan_path(grid, (0.5, 0.5), (1.5, 1.5))
    assert smoothed.length_m == pytest.approx(2.0)


@pytest.mark.parametrize("plan", BACKENDS, ids=BACKEND_IDS)
def test_diagonal_wall_without_gap_blocks(plan):
    occupancy = np.eye(3, dtype=bool)[::-1]  # cells (0,2), (1,1), (2,0): touch only at corners
    grid = GridMap.from_array(occupancy, 1.0)
    with pytest.raises(NoPathError, match="not connected"):
        plan(grid, (0.5, 0.5), (2.5, 2.5))


def test_cost_with_resolution_and_origin():
    # 3 right + 2 up on an empty grid: 2 diagonals + 1 straight, at 0.25 m, origin (-2, 3).
    grid = GridMap.from_array(np.zeros((4, 6), dtype=bool), 0.25, origin=(-2.0, 3.0, 0.7))
    start, goal = (-1.875, 3.125), (-1.125, 3.625)
    result = plan_path(grid, start, goal, smooth=False)
    assert result.cost_m == pytest.approx((1 + 2 * SQRT2) * 0.25)
    assert result.cells[0].tolist() == [0, 0] and result.cells[-1].tolist() == [2, 3]
    np.testing.assert_array_equal(result.points[0], start)
    np.testing.assert_array_equal(result.points[-1], goal)


def test_endpoints_off_centre_are_exact_and_cost_is_cellwise():
    grid = GridMap.from_array(np.zeros((5, 5), dtype=bool), 0.1)
    start, goal = np.array([0.01, 0.08]), np.array([0.42, 0.49])
    result = plan_path(grid, start, goal, smooth=False)
    assert result.cost_m == pytest.approx(0.4 * SQRT2)  # cells (0,0) -> (4,4)
    np.testing.assert_array_equal(result.raw_points[0], start)
    np.testing.assert_array_equal(result.raw_points[-1], goal)
    np.testing.assert_allclose(result.raw_points[1:-1], [[0.15, 0.15], [0.25, 0.25],
                                                         [0.35, 0.35]])


def test_start_and_goal_in_same_cell():
    grid = GridMap.from_array(np.zeros((4, 4), dtype=bool), 0.5)
    result = plan_path(grid, (0.6, 0.6), (0.9, 0.7))
    assert result.cost_m == 0.0
    np.testing.assert_array_equal(result.points, [[0.6, 0.6], [0.9, 0.7]])
    assert result.cells.tolist() == [[1, 1], [1, 1]]


def test_astar_returns_the_points_of_plan_path():
    grid = GridMap.from_array(np.zeros((6, 6), dtype=bool), 0.2)
    points = astar(grid, (0.1, 0.1, 1.57), (1.1, 0.5), clearance=0.1)
    result = plan_path(grid, (0.1, 0.1), (1.1, 0.5), clearance=0.1)
    assert isinstance(result, GlobalPath)
    np.testing.assert_array_equal(points, result.points)
    assert points.shape[1] == 2


# ----------------------------------------------------------- backends agree
def _random_case(rng, size, density):
    occupancy = rng.random(size) < density
    grid = GridMap.from_array(occupancy, 0.1)
    free = np.argwhere(~occupancy)
    a, b = free[rng.choice(len(free), 2, replace=False)]
    return grid, occupancy, tuple(a), tuple(b)


@pytest.mark.parametrize("seed", range(12))
def test_backends_agree_on_random_grids(seed):
    rng = np.random.default_rng(seed)
    grid, occupancy, a, b = _random_case(rng, (int(rng.integers(10, 40)), 30), 0.3)
    start, goal = centre(grid, *a), centre(grid, *b)
    outcomes = []
    for plan in BACKENDS:
        try:
            result = plan(grid, start, goal, smooth=False)
        except NoPathError:
            outcomes.append(None)
            continue
        assert_valid_cell_path(~occupancy, result.cells)
        assert result.cells[0].tolist() == list(a) and result.cells[-1].tolist() == list(b)
        outcomes.append((move_counts(result.cells), result.cost_m))
    assert outcomes[0] == outcomes[1]  # same counts, hence bit-identical cost


@settings(max_examples=60, deadline=None)
@given(occupancy=arrays(bool, st.tuples(st.integers(2, 7), st.integers(2, 7)),
                        elements=st.booleans()),
       data=st.data())
def test_both_backends_match_bellman_ford(occupancy, data):
    free = np.argwhere(~occupancy)
    if len(free) == 0:
        return
    a = tuple(free[data.draw(st.integers(0, len(free) - 1))])
    b = tuple(free[data.draw(st.integers(0, len(free) - 1))])
    grid = GridMap.from_array(occupancy, 1.0)
    expected = reference_cost(~occupancy, a, b)
    for plan in BACKENDS:
        if not np.isfinite(expected):
            with pytest.raises(NoPathError):
                plan(grid, centre(grid, *a), centre(grid, *b), smooth=False)
            continue
        result = plan(grid, centre(grid, *a), centre(grid, *b), smooth=False)
        assert result.cost_m == pytest.approx(expected, abs=1e-9)
        assert_valid_cell_path(~occupancy, result.cells)


# ------------------------------------------------------------------ errors
@pytest.fixture
def boxed() -> GridMap:
    """10 x 10 at 0.1 m: blocked (2, 2); goal cell (7, 7) walled in by a ring."""
    occupancy = np.zeros((10, 10), dtype=bool)
    occupancy[2, 2] = True
    occupancy[6:9, 6:9] = True
    occupancy[7, 7] = False
    return GridMap.from_array(occupancy, 0.1)


@pytest.mark.parametrize("plan", BACKENDS, ids=BACKEND_IDS)
def test_enclosed_goal(boxed, plan):
    with pytest.raises(NoPathError, match=r"goal \(0.75, 0.75\) with clearance 0 m.*not connected"):
        plan(boxed, (0.05, 0.05), (0.75, 0.75))


@pytest.mark.parametrize(("start", "goal", "pattern"), [
    ((0.25, 0.25), (0.95, 0.05), r"^start \(0.25, 0.25\) lies in blocked cell \(row 2, col 2\)"),
    ((0.05, 0.05), (0.21, 0.29), r"^goal \(0.21, 0.29\) lies in blocked cell \(row 2, col 2\)"),
    ((-0.01, 0.5), (0.05, 0.05), r"^start \(-0.01, 0.5\) is outside the map"),
    ((0.05, 0.05), (0.5, 1.0), r"^goal \(0.5, 1\) is outside the map"),  # upper edge excluded
    ((0.05, 0.05), (np.float64(3.0), 0.5), r"^goal \(3, 0.5\) is outside the map: x must be in "
                                           r"\[0, 1\) and y in \[0, 1\) m"),
])
def test_bad_endpoints_raise_no_path_error(boxed, start, goal, pattern):
    with pytest.raises(NoPathError, match=pattern):
        plan_path(boxed, start, goal)


def test_goal_in_inflated_zone(boxed):
    # Cell (2, 3) centre (0.35, 0.25) is 0.05 m from blocked cell (2, 2).
    with pytest.raises(NoPathError, match=r"^goal \(0.35, 0.25\) is in the inflated zone.*"
                                          r"\(row 2, col 3\) is 0.05 m .* clearance 0.1 m"):
        plan_path(boxed, (0.45, 0.55), (0.35, 0.25), clearance=0.1)


def test_no_path_error_is_a_value_error():
    assert issubclass(NoPathError, ValueError)


@pytest.mark.parametrize(("kwargs", "name"), [
    (dict(start=(np.nan, 0.5)), "start"),
    (dict(start=(0.5,)), "start"),
    (dict(start=(0.5, 0.5, 0.0, 1.0)), "start"),
    (dict(start="here"), "start"),
    (dict(start=[[0.5, 0.5]]), "start"),
    (dict(goal=(0.5, np.inf)), "goal"),
    (dict(goal=None), "goal"),
    (dict(clearance=-0.1), "clearance"),
    (dict(clearance=np.nan), "clearance"),
    (dict(clearance="wide"), "clearance"),
    (dict(spacing=0.0), "spacing"),
    (dict(spacing=-1.0), "spacing"),
    (dict(spacing=np.inf), "spacing"),
])
def test_bad_arguments_raise_value_error_naming_them(kwargs, name):
    grid = GridMap.from_array(np.zeros((10, 10), dtype=bool), 0.1)
    arguments = dict(start=(0.05, 0.05), goal=(0.95, 0.95)) | kwargs
    start, goal = arguments.pop("start"), arguments.pop("goal")
    with pytest.raises(ValueError, match=f"^{name} must") as info:
        plan_path(grid, start, goal, **arguments)
    assert not isinstance(info.value, NoPathError)


def test_pose_start_ignores_yaw():
    grid = GridMap.from_array(np.zeros((5, 5), dtype=bool), 0.1)
    result = plan_path(grid, (0.05, 0.05, np.nan), (0.45, 0.05))
    np.testing.assert_array_equal(result.points[0], [0.05, 0.05])


def test_grid_type_is_checked():
    with pytest.raises(TypeError, match="GridMap"):
        plan_path(np.zeros((5, 5)), (0.0, 0.0), (1.0, 1.0))


def test_inflate_validates_clearance():
    grid = GridMap.from_array(np.zeros((3, 3), dtype=bool), 1.0)
    with pytest.raises(ValueError, match="^clearance must"):
        inflate(grid, -1.0)


# --------------------------------------------------------------- inflation
@pytest.mark.parametrize(("resolution", "origin"), [(1.0, (0.0, 0.0)), (0.25, (-3.0, 2.0))])
def test_inflation_hand_example(resolution, origin):
    # 7 x 7, centre cell blocked. In cells: the border's centres are 0.5 from the map edge,
    # the 4-neighbours of the block 0.5 from it, its diagonal neighbours sqrt(0.5) = 0.707,
    # everything else >= 1.5. Inflation is strict: a centre exactly `clearance` away is free.
    occupancy = np.zeros((7, 7), dtype=bool)
    occupancy[3, 3] = True
    grid = GridMap.from_array(occupancy, resolution, origin=origin)
    border = np.ones((7, 7), dtype=bool)
    border[1:-1, 1:-1] = False
    plus = occupancy.copy()
    plus[[2, 4, 3, 3], [3, 3, 2, 4]] = True
    block = np.zeros((7, 7), dtype=bool)
    block[2:5, 2:5] = True

    np.testing.assert_array_equal(inflate(grid, 0.0), occupancy)
    np.testing.assert_array_equal(inflate(grid, 0.5 * resolution), occupancy)
    np.testing.assert_array_equal(inflate(grid, 0.6 * resolution), border | plus)
    np.testing.assert_array_equal(inflate(grid, 0.7 * resolution), border | plus)
    np.testing.assert_array_equal(inflate(grid, 0.71 * resolution), border | block)
    np.testing.assert_array_equal(inflate(grid, 1.5 * resolution), border | block)
    assert inflate(grid, 1.51 * resolution).all()  # rows/cols 1 and 5 are 1.5 from the edge


def test_clearance_is_respected_by_the_raw_path():
    # 13 x 13 at 1 m, wall on row 6 except a gap at columns 5..7 (3 cells wide).
    occupancy = np.zeros((13, 13), dtype=bool)
    occupancy[6, :] = True
    occupancy[6, 5:8] = False
    grid = GridMap.from_array(occupancy, 1.0)
    result = plan_path(grid, (2.5, 2.5), (10.5, 10.5), clearance=1.0, smooth=False)
    assert (grid.clearance_at(grid.cell_to_world(*result.cells.T)) >= 1.0).all()
    assert result.cells[:, 1][result.cells[:, 0] == 6].tolist() == [6]  # the gap's middle only
    # Only column 6 is free on rows 5..7 (e.g. (5, 5) is 0.707 from wall cell (6, 4)), and the
    # channel can only be entered from (4, 6) and left to (8, 6): a diagonal into (5, 6) would
    # cut the inflated (5, 5) or (5, 7). (2,2) -> (4,6): 2 diagonals + 2 straight;
    # (4,6) -> (8,6): 4 straight; (8,6) -> (10,10): 2 diagonals + 2 straight.
    assert move_counts(result.cells) == (8, 4)
    assert [4, 6] in result.cells.tolist() and [8, 6] in result.cells.tolist()
    with pytest.raises(NoPathError, match="not connected"):
        plan_path(grid, (2.5, 2.5), (10.5, 10.5), clearance=1.6)  # gap centre 1.5 from walls


# ----------------------------------------------------------- start escape
def test_start_inside_inflated_zone_escapes():
    # 10 x 10 at 0.1 m, wall in column 0; the robot starts 0.02 m from it.
    occupancy = np.zeros((10, 10), dtype=bool)
    occupancy[:, 0] = True
    grid = GridMap.from_array(occupancy, 0.1)
    start, goal = (0.12, 0.45), (0.65, 0.55)
    with pytest.raises(NoPathError, match=r"^start \(0.12, 0.45\) is in the inflated zone"):
        plan_path(grid, start, goal, clearance=0.25, start_escape=False)
    result = plan_path(grid, start, goal, clearance=0.25)
    np.testing.assert_array_equal(result.points[0], start)
    np.testing.assert_array_equal(result.points[-1], goal)
    inflated = inflate(grid, 0.25)
    in_zone = inflated[result.cells[:, 0], result.cells[:, 1]]
    # Free cells are rows 2..7, cols 3..7. From cell (4, 1) to (5, 6): 5 moves, 4 straight and
    # 1 diagonal; every move gains one column, so exactly the cells in columns 1 and 2 are
    # inflated.
    assert in_zone.tolist() == [True, True, False, False, False, False]
    assert result.cost_m == pytest.approx((4 + SQRT2) * 0.1)
    assert sampled_min_clearance(grid, result.points, 0.005) >= grid.clearance_at(start) - 1e-12


def test_start_pressed_into_a_narrow_slot_cannot_escape():
    # 1-cell-wide dead-end slot: every cell within reach is inflated.
    occupancy = np.ones((12, 12), dtype=bool)
    occupancy[1:11, 6:11] = False  # open room, x in [0.6, 1.1)
    occupancy[5, 1:6] = False  # slot y in [0.5, 0.6), x in [0.1, 0.6)
    grid = GridMap.from_array(occupancy, 0.1)
    with pytest.raises(NoPathError, match="start lies in the inflated zone"):
        plan_path(grid, (0.15, 0.55), (0.85, 0.55), clearance=0.2)


# --------------------------------------------------------------- smoothing
def test_straight_corridor_collapses_to_a_line():
    # 40 x 8 at 0.1 m, walls on rows 0 and 7; start and goal one row apart.
    occupancy = np.zeros((8, 40), dtype=bool)
    occupancy[[0, 7], :] = True
    grid = GridMap.from_array(occupancy, 0.1)
    start, goal = np.array([0.25, 0.35]), np.array([3.75, 0.45])
    result = plan_path(grid, start, goal, clearance=0.15)
    assert len(result.raw_points) == 36  # a staircase of 35 moves, one diagonal
    direction = (goal - start) / np.hypot(*(goal - start))
    offsets = (result.points - start) @ np.array([-direction[1], direction[0]])
    assert np.abs(offsets).max() < 1e-12
    steps = np.hypot(*np.diff(result.points, axis=0).T)
    total = np.hypot(3.5, 0.1)  # 3.50143 m -> 35 pieces of 0.1 m + 0.00143 m
    assert result.length_m == pytest.approx(total, abs=1e-12)
    assert len(result.points) == 37
    np.testing.assert_allclose(steps[:-1], 0.1, atol=1e-12)
    assert steps[-1] == pytest.approx(total - 3.5, abs=1e-12)


def test_empty_grid_smoothed_is_resampled_diagonal():
    grid = GridMap.from_array(np.zeros((5, 5), dtype=bool), 0.1)
    result = plan_path(grid, (0.05, 0.05), (0.45, 0.45))
    # length 0.4 sqrt(2) = 0.566 m -> 5 pieces of 0.1 m and one of 0.066 m
    assert len(result.points) == 7
    np.testing.assert_allclose(np.hypot(*np.diff(result.points, axis=0).T),
                               [0.1] * 5 + [0.4 * SQRT2 - 0.5], atol=1e-12)
    result = plan_path(grid, (0.05, 0.05), (0.45, 0.45), spacing=0.3)
    np.testing.assert_allclose(result.points[1], [0.05 + 0.3 / SQRT2] * 2)
    assert len(result.points) == 3


def test_default_spacing_is_at_least_5_cm():
    grid = GridMap.from_array(np.zeros((40, 40), dtype=bool), 0.01)
    result = plan_path(grid, (0.005, 0.005), (0.305, 0.005))
    np.testing.assert_allclose(np.hypot(*np.diff(result.points, axis=0).T), 0.05, atol=1e-12)


@pytest.mark.parametrize("seed", range(10))
def test_smoothing_is_shorter_exact_and_collision_free(seed):
    rng = np.random.default_rng(100 + seed)
    height, width = rng.integers(20, 60, size=2)
    resolution = float(rng.choice([0.05, 0.1, 0.2]))
    occupancy = rng.random((height, width)) < 0.03
    for _ in range(6):  # a few rectangular blocks
        r, c = rng.integers(0, height - 4), rng.integers(0, width - 4)
        occupancy[r:r + rng.integers(1, 8), c:c + rng.integers(1, 8)] = True
    grid = GridMap.from_array(occupancy, resolution)
    clearance = float(rng.choice([0.0, 0.5, 1.0, 1.5])) * resolution
    free = np.argwhere(~inflate(grid, clearance))
    for _ in range(5):
        a, b = free[rng.choice(len(free), 2, replace=False)]
        start, goal = centre(grid, *a), centre(grid, *b)
        try:
            result = plan_path(grid, start, goal, clearance=clearance)
        except NoPathError:
            continue
        raw_length = path_length(result.raw_points)
        assert result.length_m <= raw_length + 1e-9
        assert result.length_m >= np.hypot(*(goal - start)) - 1e-9
        np.testing.assert_array_equal(result.points[0], start)
        np.testing.assert_array_equal(result.points[-1], goal)
        spacing = max(resolution, 0.05)
        steps = np.hypot(*np.diff(result.points, axis=0).T)
        assert steps.max() <= spacing * 1.001 + 1e-12
        if len(steps) >= 10:
            assert np.mean(np.isclose(steps, spacing)) > 0.5
        # Checked at resolution / 4; between samples the 1-Lipschitz clearance can be
        # at most resolution / 8 lower (with clearance 0: graze a corner by that much).
        minimum = sampled_min_clearance(grid, result.points, resolution / 40)
        assert minimum >= clearance - resolution / 8
        assert grid.clearance_at(result.points).min() >= clearance - resolution / 8


def test_smoothing_around_a_block_hugs_its_corner():
    # 20 x 20 at 0.1 m, block on rows 5..14, cols 8..11 (x 0.8..1.2, y 0.5..1.5).
    occupancy = np.zeros((20, 20), dtype=bool)
    occupancy[5:15, 8:12] = True
    grid = GridMap.from_array(occupancy, 0.1)
    start, goal = np.array([0.35, 1.05]), np.array([1.65, 1.05])
    result = plan_path(grid, start, goal, clearance=0.2)
    raw = path_length(result.raw_points)
    # Lower bound: tangent lines round the block's top corners inflated by 0.2 m.
    # Lower bound: any path above the block crosses x = 0.8 and x = 1.2 at y >= 1.7 (minus the
    # sampling tolerance resolution / 8).
    y = 1.7 - 0.1 / 8
    assert path_length(np.array([start, [0.8, y], [1.2, y], goal])) < result.length_m < raw
    assert result.length_m < raw - 0.1
    assert sampled_min_clearance(grid, result.points, 0.001) >= 0.2 - 0.1 / 8


def test_smoothing_does_not_slip_between_touching_corners():
    # Blocked (1, 2) and (2, 1) touch at the point (2, 2). The straight line from start to goal
    # passes just below that point, through a 0.014 m sliver of cell (1, 2) that no sample at
    # resolution / 4 hits; the Lipschitz pair test must still refuse it.
    occupancy = np.zeros((4, 4), dtype=bool)
    occupancy[1, 2] = occupancy[2, 1] = True
    grid = GridMap.from_array(occupancy, 1.0)
    result = plan_path(grid, (0.3, 0.5), (3.5, 3.3))
    # Round the outside along row 0 / column 3 or column 0 / row 3: 6 straight moves.
    assert result.cost_m == 6.0
    assert sampled_min_clearance(grid, result.points, 1e-4) > 0.0
    assert result.length_m > np.hypot(3.2, 2.8) + 1.0
    assert result.length_m <= path_length(result.raw_points)


def test_smoothed_with_astar_backend():
    grid = GridMap.from_array(np.zeros((8, 8), dtype=bool), 0.1)
    a = plan_path_astar(grid, (0.05, 0.05), (0.75, 0.35))
    b = plan_path(grid, (0.05, 0.05), (0.75, 0.35))
    assert a.cost_m == b.cost_m
    assert a.length_m == pytest.approx(np.hypot(0.7, 0.3), abs=1e-12)


# ---------------------------------------------------------------- helpers
def test_path_length():
    assert path_length(np.array([[0.0, 0.0], [3.0, 4.0], [3.0, 5.0]])) == 6.0
    assert path_length(np.zeros((1, 2))) == 0.0
    assert path_length(np.zeros((0, 2))) == 0.0
    with pytest.raises(ValueError, match="shape"):
        path_length(np.zeros((3, 3)))
