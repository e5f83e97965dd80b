"""Polygon footprints: the exact polygon-vs-cells margin, polygon-disc distance, and the
planner and simulator reading the same test (issue 18, "Footprint").

Hand cases use the padded BARN Jackal, a 0.62 x 0.53 m rectangle: inscribed radius
0.265 m, circumscribed hypot(0.31, 0.265) m. Every test runs on every installed backend.
"""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.spatial import ConvexHull

from mcdwa import backend, make_planner
from mcdwa.checks import StartGoalError, check_point
from mcdwa.dwa.evaluate import Cycle, first_period_clearance
from mcdwa.experiments.stepper import advance
from mcdwa.maps.grid import GridMap
from mcdwa.world import Footprint, World

HALF = (0.31, 0.265)  # the padded Jackal's half length and half width, m
RECTANGLE = [[-HALF[0], -HALF[1]], [-HALF[0], HALF[1]], [HALF[0], HALF[1]],
             [HALF[0], -HALF[1]]]
R = math.hypot(*HALF)  # circumscribed radius
SPAN = R - 0.265  # circumscribed - inscribed: the largest offset level


def _grid(cells: list[tuple[float, float]], *, size: float = 4.0,
          resolution: float = 0.05) -> GridMap:
    """A size x size m map centred on (0, 0) with the cells whose lower-left corners are
    given blocked."""
    count = int(round(size / resolution))
    occupancy = np.zeros((count, count), dtype=np.int8)
    origin = -size / 2
    for x, y in cells:
        col, row = int(round((x - origin) / resolution)), int(round((y - origin) / resolution))
        occupancy[row, col] = 100
    return GridMap(occupancy, resolution, origin=(origin, origin, 0.0))


def _margin(grid: GridMap, pose, footprint=None) -> float:
    footprint = Footprint.polygon(RECTANGLE) if footprint is None else footprint
    return float(World(grid).footprint_clearance(np.asarray(pose, dtype=float), footprint))


def test_footprint_radii_and_offsets_by_hand():
    footprint = Footprint.polygon(RECTANGLE)
    assert footprint.radius == pytest.approx(math.sqrt(0.31**2 + 0.265**2))
    assert footprint.inscribed == pytest.approx(0.265)
    np.testing.assert_allclose(footprint.offsets, [0.0] + [SPAN / 2**k for k in range(5, -1, -1)])
    # a rectangle's offset copy is the rectangle grown by the offset on every side
    grown = footprint.polygons[-1]
    np.testing.assert_allclose(np.abs(grown).max(axis=0), [0.31 + SPAN, 0.265 + SPAN])
    disc = Footprint.disc(0.3)
    assert disc.is_disc and disc.radius == disc.inscribed == 0.3
    with pytest.raises(ValueError, match="convex with"):
        Footprint.polygon([[1, 1], [2, 1], [2, 2]])  # (0, 0) outside
    with pytest.raises(ValueError, match="convex with"):  # a dent at (0.1, 0)
        Footprint.polygon([[-1, -1], [1, -1], [0.1, 0], [1, 1], [-1, 1]])


def test_rectangle_passes_a_gap_narrower_than_its_circumscribed_disc(each_backend):
    # walls x <= -0.3 and x >= 0.3 for |y| < 1: a 0.60 m gap; the robot is 0.53 m wide and
    # its circumscribed disc 0.816 m across
    walls = [(x, y) for y in np.arange(-1.0, 1.0, 0.05) for x in (-0.35, 0.30)]
    grid = _grid(walls)
    along = (0.0, 0.0, math.pi / 2)  # long axis along the gap: 0.035 m to either wall
    assert grid.clearance_at(np.zeros(2)) == pytest.approx(0.3)
    # free; the largest offset level within 0.035 m is SPAN / 8 = 0.01785 m (SPAN / 4 =
    # 0.0357 m would touch the walls)
    assert _margin(grid, along) == pytest.approx(SPAN / 8)
    # the disc around the rectangle does not fit
    assert _margin(grid, along, Footprint.disc(R)) == pytest.approx(0.3 - R)
    # across the gap the 0.62 m length hits both walls: c - R < 0
    assert _margin(grid, (0.0, 0.0, 0.0)) == pytest.approx(0.3 - R)
    # a rotated pose: 20 degrees off the gap's axis, the corners reach
    # 0.31 sin 20 + 0.265 cos 20 = 0.355 m > 0.3: in contact
    assert _margin(grid, (0.0, 0.0, math.pi / 2 + math.radians(20))) < 0
    # 3 degrees off: 0.31 sin 3 + 0.265 cos 3 = 0.2809 m < 0.3: free, 0.019 m to spare
    # (SPAN / 8 = 0.01785 fits, SPAN / 4 does not)
    assert _margin(grid, (0.0, 0.0, math.pi / 2 + math.radians(3))) == pytest.approx(SPAN / 8)


def test_corner_touches_a_cell_while_the_centre_is_beyond_the_inscribed_radius(each_backend):
    # one cell [0.30, 0.35] x [0.25, 0.30]: the corner (0.31, 0.265) is inside it
    grid = _grid([(0.30, 0.25)])
    centre = math.hypot(0.30, 0.25)  # 0.3905 m: > inscribed 0.265, < circumscribed 0.408
    assert grid.clearance_at(np.zeros(2)) == pytest.approx(centre)
    assert _margin(grid, (0.0, 0.0, 0.0)) == pytest.approx(centre - R)  # < 0: contact
    assert _margin(grid, (0.0, 0.0, math.pi)) == pytest.approx(centre - R)  # symmetric
    # turned by 90 degrees the corner is at (0.265, 0.31): the side x = 0.265 is 0.035 m
    # from the cell, free: SPAN / 8 fits, SPAN / 4 = 0.0357 m does not
    assert _margin(grid, (0.0, 0.0, math.pi / 2)) == pytest.approx(SPAN / 8)
    # moved back 0.01 m, the front x = 0.30 touches the cell's side: no overlap of positive
    # area, so free (as a disc touching a cell), closer than the smallest offset level
    assert 0 < _margin(grid, (-0.01, 0.0, 0.0)) < SPAN / 32
    # moved back 0.02 m, 0.01 m to spare: SPAN / 16 = 0.0089 m fits, SPAN / 8 does not
    assert _margin(grid, (-0.02, 0.0, 0.0)) == pytest.approx(SPAN / 16)


def test_map_edge_is_a_wall_for_the_polygon(each_backend):
    grid = _grid([], size=2.0)  # edges at +-1 m
    assert _margin(grid, (1.0 - 0.30, 0.0, 0.0)) < 0  # the front sticks out by 0.01 m
    assert _margin(grid, (1.0 - 0.30, 0.0, math.pi / 2)) > 0  # the side: 0.035 m inside
    assert _margin(grid, (1.0 - 0.20, 0.0, 0.0)) < 0  # centre within the inscribed radius


def test_polygon_disc_distance_by_hand(each_backend):
    grid = _grid([])
    footprint = Footprint.polygon(RECTANGLE)
    cases = [((0.5, 0.0, 0.1), 0.5 - 0.31 - 0.1),  # in front: 0.19 to the front edge
             ((0.31 + 0.03, 0.265 + 0.04, 0.01), 0.05 - 0.01),  # off the corner: 0.05
             ((0.0, 0.0, 0.1), -0.265 - 0.1),  # centre inside: -(0.265 to the side) - r
             ((0.2, 0.2, 0.02), -(0.265 - 0.2) - 0.02)]  # inside, 0.065 from the side
    for (x, y, r), expected in cases:
        world = World(grid, np.array([[x, y, 0.0, 0.0, r]]))
        assert float(world.footprint_clearance(np.zeros(3), footprint)) == pytest.approx(
            expected), (x, y, r)
        # the robot turned by 90 degrees about a disc straight ahead of it: 0.5 - 0.265 - r
    world = World(grid, np.array([[0.0, 0.5, 0.0, 0.0, 0.1]]))
    assert float(world.footprint_clearance(np.array([0.0, 0.0, math.pi / 2]), footprint)) == \
        pytest.approx(0.5 - 0.31 - 0.1)


# ------------------------------------------------------------- against brute force
def _offset(polygon: np.ndarray, distance: float) -> np.ndarray:
    """Every edge of a counter-clockwise convex polygon moved outward by ``distance``."""
    edge = np.roll(polygon, -1, axis=0) - polygon
    normal = np.column_stack([edge[:, 1], -edge[:, 0]]) / np.hypot(*edge.T)[:, None]
    before = np.roll(normal, 1, axis=0)
    return polygon + distance * (before + normal) / (1 + np.sum(before * normal, 1))[:, None]


def _world_points(pose: np.ndarray, polygon: np.ndarray, spacing: float) -> np.ndarray:
    """Dense points of the posed polygon: a lattice clipped to it, and its outline."""
    low, high = polygon.min(axis=0), polygon.max(axis=0)
    xs = np.arange(low[0], high[0] + spacing, spacing)
    ys = np.arange(low[1], high[1] + spacing, spacing)
    points = np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2)
    edge = np.roll(polygon, -1, axis=0) - polygon
    cross = edge[None, :, 0] * (points[:, None, 1] - polygon[None, :, 1]) - \
        edge[None, :, 1] * (points[:, None, 0] - polygon[None, :, 0])
    points = points[(cross >= 0).all(axis=1)]
    t = np.linspace(0, 1, max(2, int(np.hypot(*edge.T).max() / spacing) + 1))
    outline = (polygon[:, None] + t[None, :, None] * edge[:, None]).reshape(-1, 2)
    points = np.vstack([points, outline])
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return pose[:2] + points @ np.array([[c, s], [-s, c]])


def _polygon_points(pose, polygon, spacing, grid) -> np.ndarray:
    """The clearance of the polygon's dense points, m."""
    return grid.clearance_at(_world_points(pose, polygon, spacing))


def _brute_force_hits(grid: GridMap, pose: np.ndarray, polygon: np.ndarray,
                      spacing: float) -> bool:
    """Any dense point of the posed polygon inside a blocked cell's interior or off the
    map."""
    world = _world_points(pose, polygon, spacing)
    x0, y0, x1, y1 = grid.bounds
    inside = (world[:, 0] > x0) & (world[:, 0] < x1) & (world[:, 1] > y0) & (world[:, 1] < y1)
    if not inside.all():
        return True
    cell = (world - np.array([x0, y0])) / grid.resolution
    interior = np.abs(cell - np.round(cell)).min(axis=1) > 1e-9  # not on a cell edge
    rows, cols = grid.world_to_cell(world)
    return bool((grid.blocked[rows, cols] & interior).any())


@st.composite
def _scenes(draw):
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    resolution = draw(st.sampled_from([0.025, 0.05, 0.1]))
    cells = int(round(3.0 / resolution))
    occupancy = (rng.random((cells, cells)) < draw(st.floats(0.0, 0.03))).astype(np.int8) * 100
    # a random convex polygon around (0, 0): the hull of points on a jittered circle
    count = draw(st.integers(3, 9))
    angle = np.linspace(0, 2 * np.pi, count, endpoint=False) + rng.uniform(-0.2, 0.2, count)
    radius = rng.uniform(0.15, 0.45, count)
    points = np.column_stack([radius * np.cos(angle), radius * np.sin(angle)])
    polygon = points[ConvexHull(points).vertices]
    poses = np.column_stack([rng.uniform(0.3, 2.7, 40), rng.uniform(0.3, 2.7, 40),
                             rng.uniform(-np.pi, np.pi, 40)])
    return GridMap(occupancy, resolution), polygon, poses


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scene=_scenes())
def test_margin_sign_equals_brute_force(scene):
    grid, polygon, poses = scene
    try:
        footprint = Footprint.polygon(polygon)
    except ValueError:  # (0, 0) not strictly inside the drawn hull: skip the draw
        return
    spacing = grid.resolution / 20
    margins = {}
    for name in backend.available():
        with backend.use(name):
            margins[name] = World(grid).footprint_clearance(poses, footprint)
    values = margins["numpy"]
    for other in margins.values():
        np.testing.assert_array_equal(other, values)  # the backends agree bit for bit
    vertices = footprint.vertices
    for pose, margin in zip(poses, values, strict=True):
        if _brute_force_hits(grid, pose, vertices, spacing):
            assert margin < 0, pose
        if margin < 0:  # within the sampling's tolerance, the oracle finds the contact
            assert _brute_force_hits(grid, pose, _offset(vertices, 2 * spacing), spacing), pose
        else:  # a lower bound of the distance: no point of the polygon is nearer
            assert _polygon_points(pose, vertices, spacing, grid).min() >= margin - 1e-9, pose


# ------------------------------------------------------- planner, simulator, checks
def test_admitted_first_period_never_collides_in_the_simulator(each_backend):
    rng = np.random.default_rng(7)
    occupancy = (rng.random((160, 160)) < 0.002).astype(np.int8) * 100
    grid = GridMap(occupancy, 0.025)
    planner = make_planner("move-base-dwa")
    footprint = planner.footprint
    admitted = 0
    for _ in range(60):
        state = np.array([rng.uniform(0.5, 3.5), rng.uniform(0.5, 3.5), rng.uniform(-3, 3),
                          rng.uniform(0, 0.5), rng.uniform(-1.5, 1.5)])
        if World(grid).footprint_clearance(state[:3], footprint) < 0:
            continue
        decision = planner.step(state, grid, None, (2.0, 2.0))
        bound = first_period_clearance(decision.rollouts, grid, np.zeros((0, 5)),
                                       planner.params, footprint=footprint)
        for k in np.flatnonzero(bound > 0)[:30]:
            admitted += 1
            _, collided, _ = advance(grid, state, decision.rollouts[k, 1, 3:5],
                                     planner.params.dt, planner.params.robot_radius,
                                     np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0),
                                     footprint=footprint)
            assert not collided
        collision = decision.margins["collision"]
        np.testing.assert_array_equal(decision.constraints["collision"], collision >= 0)
    assert admitted > 100


def test_simulator_stops_a_polygon_at_its_last_free_pose(each_backend):
    grid = _grid([(0.45, y) for y in np.arange(-1.0, 1.0, 0.05)])  # a wall at x = 0.45
    footprint = Footprint.polygon(RECTANGLE)
    state = np.array([0.0, 0.0, 0.0, 0.0, 0.0])
    # 0.5 m/s for 1 s: the front (x + 0.31) reaches the wall at x = 0.14
    new, collided, swept = advance(grid, state, np.array([0.5, 0.0]), 1.0, R,
                                   np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0),
                                   footprint=footprint)
    assert collided
    assert new[0] <= 0.14 and new[0] > 0.14 - 0.25 * 0.05 - 1e-9
    assert _margin(grid, new[:3]) >= 0


def test_cycle_collision_margins_for_a_polygon(each_backend):
    walls = [(x, y) for y in np.arange(-2.0, 2.0, 0.05) for x in (-0.35, 0.30)]
    grid = _grid(walls)
    planner = make_planner("move-base-dwa", yaw_rate_samples=21)  # 0 rad/s is a sample
    state = np.array([0.0, -1.0, math.pi / 2, 0.3, 0.0])  # in the 0.6 m corridor, along it
    decision = planner.step(state, grid, None, (0.0, 1.5))
    straight = np.flatnonzero((np.abs(decision.controls[:, 1]) < 1e-9)
                              & (decision.controls[:, 0] > 0))
    assert len(straight) and decision.admissible[straight].all()  # the rectangle fits
    # as a disc of the circumscribed radius nothing fits
    disc = Cycle(state=state, goal=np.array([0.0, 1.5]), params=planner.params,
                 rollouts=decision.rollouts, grid=grid)
    assert (disc.edge_clearance[:, 0] < 0).all()


def test_start_check_reads_the_polygon_and_the_goal_its_inscribed_disc():
    grid = _grid([(0.30, 0.25)])
    footprint = Footprint.polygon(RECTANGLE)
    with pytest.raises(StartGoalError, match="footprint polygon overlaps"):
        check_point(grid, (0.0, 0.0, 0.0), "start", R, footprint=footprint)
    check_point(grid, (0.0, 0.0, math.pi / 2), "start", R, footprint=footprint)
    check_point(grid, (0.0, 0.0), "goal", R, footprint=footprint)  # 0.39 m > 0.265 m
    with pytest.raises(StartGoalError):
        check_point(grid, (0.0, 0.0), "goal", R)  # the disc would not fit


def test_polygon_robot_plans_with_its_inscribed_radius():
    planner = make_planner("move-base-dwa")
    assert planner.footprint.vertices is not None
    assert planner.path_clearance_radius() == pytest.approx(0.265)
    disc = make_planner("dwa")
    assert disc.footprint.is_disc
    assert disc.path_clearance_radius() == disc.params.robot_radius + disc.params.safety_margin


def test_viewer_draws_the_polygon_robot():
    pytest.importorskip("viser")
    from app.viewer.state import Playground
    from app.viewer.viewer import Viewer
    from tests.conftest import free_port

    viewer = Viewer(Playground("moving_00", "dwa", robot="jackal-barn",
                               overrides={"v_samples": 3, "yaw_rate_samples": 5}),
                    port=free_port(), threads=False)
    try:
        viewer.draw()
        handle = viewer.layers.robot_handles["/robots/main"]
        radius, _, _, shape = handle[1]
        assert radius == pytest.approx(R)
        # the padded rectangle, counter-clockwise
        assert sorted(shape) == sorted(map(tuple, Footprint.polygon(RECTANGLE).vertices.tolist()))
    finally:
        viewer.stop()


def _without_box_precheck(rows):
    """The same grid with a summed-area table that counts every cell of a rectangle as
    blocked: the box pre-check never answers, so the strips alone decide (the exact test
    as it was before the pre-check)."""
    r, c = np.indices(rows.area.shape)
    return rows._replace(area=(r * c).astype(np.int32))


def test_box_precheck_gives_the_exact_tests_answer_on_random_poses(each_backend):
    """footprint_margin with the bounding-box pre-check (and, in numba, the row skip) is
    bit for bit the margin of the strips alone (numpy's vectorised test, no pre-check), on
    random poses that reach every case: far, inscribed, in contact in the band, free in
    the band (then every bisection level), and off the map."""
    rng = np.random.default_rng(19)
    footprint = Footprint.polygon(RECTANGLE)
    from mcdwa.backend import numpy_impl
    cases = {"band": 0, "contact": 0, "free_band": 0}
    for trial in range(12):
        resolution = (0.025, 0.05, 0.1)[trial % 3]
        count = int(round(4.0 / resolution))
        occupancy = np.zeros((count, count), dtype=np.int8)
        # cylinders of 0.15 m and isolated cells, as a sensed BARN costmap has
        for _ in range(6 + trial):
            row, col = rng.integers(0, count, 2)
            size = max(1, int(round(0.15 / resolution))) if rng.random() < 0.7 else 1
            occupancy[row:row + size, col:col + size] = 100
        grid = GridMap(occupancy, resolution, origin=(-2.0, -2.0, 0.0))
        poses = np.column_stack([rng.uniform(-2.3, 2.3, 4000), rng.uniform(-2.3, 2.3, 4000),
                                 rng.uniform(-np.pi, np.pi, 4000)])
        x, y, yaw = poses.T
        centre = grid.clearance_at(poses[:, :2])
        rows = grid.occupancy_rows()
        args = (x, y, np.cos(yaw), np.sin(yaw), centre, footprint.polygons,
                footprint.offsets, footprint.inscribed, footprint.radius)
        margin = backend.get().footprint_margin(*args, rows)
        exact = numpy_impl.footprint_margin(*args, _without_box_precheck(rows))
        assert np.array_equal(margin, exact)
        band = (centre >= footprint.inscribed) & (centre < footprint.radius)
        cases["band"] += int(band.sum())
        cases["contact"] += int((band & (margin < 0)).sum())
        cases["free_band"] += int((band & (margin > 0)).sum())
        # each level's overlap answer, with and without the pre-check (numpy's own)
        for level in range(len(footprint.polygons)):
            polygons = np.broadcast_to(footprint.polygons[level], (len(x), 4, 2))
            assert np.array_equal(
                numpy_impl._overlaps(x, y, np.cos(yaw), np.sin(yaw), polygons, rows),
                numpy_impl._overlaps(x, y, np.cos(yaw), np.sin(yaw), polygons,
                                     _without_box_precheck(rows)))
    assert min(cases.values()) > 200, cases  # every case was reached often
