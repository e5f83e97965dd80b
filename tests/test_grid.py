"""GridMap: exact clearance, edges, conversions and input validation."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mcdwa.maps.grid import GridMap, MapError

pytestmark = pytest.mark.usefixtures("each_backend")  # every installed compute backend


def hand_grid():
    """6 x 6 cells of 1 m with one blocked cell at row 2, col 3: the square [3, 4] x [2, 3]."""
    occ = np.zeros((6, 6), dtype=bool)
    occ[2, 3] = True
    return GridMap.from_array(occ, 1.0)


@pytest.mark.parametrize("point, expected", [
    ((2.5, 2.5), 0.5),                    # left of the square: 3 - 2.5
    ((3.5, 1.6), 0.4),                    # below it: 2 - 1.6
    ((2.7, 3.4), math.hypot(0.3, 0.4)),   # off its top-left corner (3, 3): 0.5
    ((4.2, 3.3), math.hypot(0.2, 0.3)),   # off its top-right corner (4, 3)
    ((3.5, 2.5), 0.0),                    # inside the blocked cell
])
def test_clearance_exact_point_to_square(point, expected):
    assert hand_grid().clearance_at(np.array(point)) == pytest.approx(expected, abs=1e-12)


def test_map_edge_counts_as_obstacle():
    grid = hand_grid()
    # (0.3, 4.5): 0.3 to the left edge x = 0, the blocked square is farther (hypot(2.7, 1.5))
    # (5.5, 5.8): 0.2 to the top edge y = 6
    got = grid.clearance_at(np.array([[0.3, 4.5], [5.5, 5.8]]))
    assert got == pytest.approx([0.3, 0.2], abs=1e-12)


def test_points_outside_the_map_get_zero():
    got = hand_grid().clearance_at(np.array([[-1.0, 3.0], [3.0, 7.5], [6.0, 1.0], [-2.0, -2.0]]))
    assert got.tolist() == [0.0, 0.0, 0.0, 0.0]


def test_clearance_keeps_batch_shape():
    points = np.full((4, 3, 2), 2.5)
    assert hand_grid().clearance_at(points).shape == (4, 3)


def test_unknown_and_high_occupancy_are_blocked():
    occ = np.array([[0, 49, 50], [-1, 100, 0]])
    grid = GridMap.from_array(occ, 1.0)
    # BLOCKED_AT = 50; -1 (unknown) is blocked too
    assert grid.blocked.tolist() == [[False, False, True], [True, True, False]]


def test_clearance_finds_the_cell_nearest_to_the_point_not_to_the_cell_centre():
    # 8 x 8 cells of 1 m, blocked squares A = [7, 8] x [4, 5] (row 4, col 7) and
    # B = [6, 7] x [2, 3] (row 2, col 6). The point (4.99, 4.99) lies in cell (4, 4), centre
    # (4.5, 4.5): B's centre is nearer (hypot(2, 2) = 2.83 < 3.0), but the point is nearer
    # to A: 7 - 4.99 = 2.01, against hypot(1.01, 1.99) = 2.2316 to B. Map edges are >= 3.01.
    occ = np.zeros((8, 8), dtype=bool)
    occ[4, 7] = occ[2, 6] = True
    grid = GridMap.from_array(occ, 1.0)
    point = np.array([4.99, 4.99])
    assert grid.clearance_at(point) == pytest.approx(2.01, abs=1e-9)
    # is_free reads the same function: a 2.1 m disc touches A, a 2.0 m one does not
    assert grid.is_free(point, radius=2.1).item() is False
    assert grid.is_free(point, radius=2.0).item() is True


def brute_force_clearance(grid, points):
    """min over every blocked square and the map edge, points outside the map 0 (m)."""
    res = grid.resolution
    x_min, y_min, x_max, y_max = grid.bounds
    px, py = points[:, 0], points[:, 1]
    inside = (px >= x_min) & (px <= x_max) & (py >= y_min) & (py <= y_max)
    edge = np.minimum.reduce([px - x_min, x_max - px, py - y_min, y_max - py])
    best = np.where(inside, edge, 0.0)
    rows, cols = np.nonzero(grid.blocked)
    if len(rows):
        corner_x = x_min + cols * res
        corner_y = y_min + rows * res
        dx = np.maximum(np.maximum(corner_x - px[:, None], px[:, None] - corner_x - res), 0.0)
        dy = np.maximum(np.maximum(corner_y - py[:, None], py[:, None] - corner_y - res), 0.0)
        best = np.minimum(best, np.hypot(dx, dy).min(axis=1))
    return best


@pytest.mark.parametrize("seed", range(6))
def test_clearance_equals_brute_force_on_random_grids(seed):
    rng = np.random.default_rng(seed)
    for resolution in (0.025, 0.05, 0.1, 0.37, 1.0, 1.5, 2.0):
        for density in (0.0, 0.03, 0.15, 0.4, 0.7):
            rows, cols = rng.integers(2, 25, 2)
            grid = GridMap.from_array(rng.random((rows, cols)) < density, resolution,
                                      origin=tuple(rng.uniform(-3.0, 3.0, 2)))
            x_min, y_min, x_max, y_max = grid.bounds
            points = np.column_stack([rng.uniform(x_min - resolution, x_max + resolution, 400),
                                      rng.uniform(y_min - resolution, y_max + resolution, 400)])
            # also points on cell edges and corners, where the nearest square changes
            lattice = rng.integers(0, 26, (100, 2)) * 0.5 * resolution
            points = np.concatenate([points, lattice + [x_min, y_min]])
            assert grid.clearance_at(points) == pytest.approx(
                brute_force_clearance(grid, points), abs=1e-9 * max(1.0, resolution))


def test_clearance_exact_where_the_cell_centre_lookup_is_not():
    # a wall far away and a single cell closer in diagonal: points near the cell
    # boundary, where a nearest-to-the-centre lookup picks the wrong square
    occ = np.zeros((40, 40), dtype=bool)
    occ[:, 0] = True
    occ[30, 25] = True
    grid = GridMap.from_array(occ, 1.5)
    rng = np.random.default_rng(7)
    points = rng.uniform(0.0, 60.0, (5000, 2))
    assert grid.clearance_at(points) == pytest.approx(brute_force_clearance(grid, points),
                                                      abs=1e-9)


def test_with_metadata_shares_the_clearance_tables():
    grid = hand_grid()
    grid.clearance_at(np.array([1.0, 1.0]))
    copy = grid.with_metadata(name="renamed")
    assert copy._clearance_tables is grid._clearance_tables
    assert copy.clearance_at(np.array([2.5, 2.5])) == pytest.approx(0.5)


def test_world_to_cell_and_back():
    grid = GridMap.from_array(np.zeros((4, 5), dtype=bool), 0.5, origin=(1.0, -2.0, 0.3))
    rows, cols = grid.world_to_cell(np.array([[1.0, -2.0], [1.74, -1.26], [0.9, -2.1]]))
    # col = floor((x - 1) / 0.5), row = floor((y + 2) / 0.5); unclipped outside the map
    assert cols.tolist() == [0, 1, -1]
    assert rows.tolist() == [0, 1, -1]
    centres = grid.cell_to_world(np.array([0, 3]), np.array([0, 4]))
    # centre = origin + (index + 0.5) * res
    assert centres == pytest.approx(np.array([[1.25, -1.75], [3.25, -0.25]]))
    assert grid.bounds == pytest.approx((1.0, -2.0, 3.5, 0.0))  # yaw 0.3 is not applied
    assert (grid.width, grid.height) == pytest.approx((2.5, 2.0))
    assert grid.in_bounds(np.array([[1.0, -2.0], [3.5, -1.0], [2.0, 0.0]])).tolist() == [
        True, False, False]


def test_from_array_bool_and_float():
    from_bool = GridMap.from_array(np.array([[True, False], [False, False]]), 1.0)
    assert from_bool.occupancy.tolist() == [[100, 0], [0, 0]]
    assert from_bool.occupancy.dtype == np.int8
    from_float = GridMap.from_array(np.array([[0.0, 50.0], [-1.0, 100.0]]), 1.0)
    assert from_float.occupancy.tolist() == [[0, 50], [-1, 100]]
    assert from_float.blocked.tolist() == [[False, True], [True, True]]
    assert from_float.origin == (0.0, 0.0, 0.0)
    two = GridMap.from_array(np.zeros((2, 2)), 1.0, origin=(1.0, 2.0))
    assert two.origin == (1.0, 2.0, 0.0)  # a 2-vector origin gets yaw 0


def test_is_free_uses_radius():
    grid = hand_grid()
    # clearance at (2.5, 2.5) is 0.5: a 0.4 m disc fits, a 0.5 m disc touches
    assert grid.is_free(np.array([[2.5, 2.5], [2.5, 2.5]]), radius=0.4).tolist() == [True, True]
    assert grid.is_free(np.array([2.5, 2.5]), radius=0.5).item() is False


@pytest.mark.parametrize("array", [np.zeros(5), np.zeros((1, 5)), np.zeros((2, 2, 2))])
def test_bad_shape(array):
    with pytest.raises(MapError, match="2-D"):
        GridMap.from_array(array, 1.0)


@pytest.mark.parametrize("resolution", [0.0, -1.0, 1e-5, 101.0, float("nan")])
def test_bad_resolution(resolution):
    with pytest.raises(MapError, match="resolution"):
        GridMap.from_array(np.zeros((2, 2)), resolution)


def test_nan_and_non_integer_floats():
    with pytest.raises(MapError, match="NaN"):
        GridMap.from_array(np.array([[0.0, np.nan], [0.0, 0.0]]), 1.0)
    with pytest.raises(MapError, match="integers"):
        GridMap.from_array(np.array([[0.0, 50.5], [0.0, 0.0]]), 1.0)


@pytest.mark.parametrize("value", [-2, 101, 255])
def test_values_out_of_range(value):
    with pytest.raises(MapError, match="-1..100"):
        GridMap.from_array(np.array([[0, value], [0, 0]]), 1.0)
    with pytest.raises(MapError, match="-1..100"):
        GridMap.from_array(np.array([[0.0, float(value)], [0.0, 0.0]]), 1.0)


def test_error_names_the_source():
    with pytest.raises(MapError, match="^corridor: "):
        GridMap.from_array(np.zeros((2, 2)), 0.0, name="corridor")


def test_bad_origin():
    with pytest.raises(MapError, match="origin"):
        GridMap.from_array(np.zeros((2, 2)), 1.0, origin=(0.0, np.inf, 0.0))


# --------------------------------------- the tables' candidate search, a row block at a time


@settings(max_examples=60, deadline=None, derandomize=True, database=None)
@given(seed=st.integers(0, 2**32 - 1), rows=st.integers(1, 70), cols=st.integers(1, 70),
       density=st.sampled_from([0.0, 0.02, 0.1, 0.3, 0.7]), maze=st.booleans(),
       block_pairs=st.sampled_from([1, 37, 1000, 1 << 20]))
def test_blocked_candidate_search_equals_the_whole_grid_search(seed, rows, cols, density, maze,
                                                                block_pairs):
    """Split into row blocks (issue 12: bounded memory), the candidate search gives exactly
    the arrays of the search over the whole grid at once (tests/reference_clearance.py, the
    code as it was), for blocks from one row to the whole map."""
    from mcdwa.maps.grid import _nearest_square_candidates
    from tests.reference_clearance import nearest_square_candidates_whole

    rng = np.random.default_rng(seed)
    blocked = rng.random((rows, cols)) < density
    if maze:  # zig-zag walls, the shape of the big mazes
        blocked[3::4] = True
        blocked[3::8, :2] = False
        blocked[7::8, -2:] = False
    framed = np.pad(blocked, 1, constant_values=True)
    expected = nearest_square_candidates_whole(framed)
    got = _nearest_square_candidates(framed, block_pairs=block_pairs)
    for new, old in zip(got, expected, strict=True):
        assert new.dtype == old.dtype and np.array_equal(new, old)
