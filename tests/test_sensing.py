"""Sensing (mcdwa.sensing): ray casting, the costmap's marking and clearing, the planner on
the sensed costmap, contacts on the true map, bad settings refused."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mcdwa import GridMap, ParameterError, backend, make_planner
from mcdwa.cli import main
from mcdwa.experiments.sim import Simulation
from mcdwa.sensing import SensedCostmap, SensingConfig, get_sensing, sparse_clearance_table


def open_grid(rows: int, cols: int, blocked=(), resolution: float = 1.0) -> GridMap:
    array = np.zeros((rows, cols), dtype=bool)
    for r, c in blocked:
        array[r, c] = True
    return GridMap.from_array(array, resolution)


def cast(grid: GridMap, x: float, y: float, angles, hit: float, clear: float):
    angles = np.asarray(angles, dtype=float)
    return backend.get().raycast(grid.blocked, grid.origin[0], grid.origin[1], grid.resolution,
                                 x, y, np.cos(angles), np.sin(angles),
                                 np.full(len(angles), hit), np.full(len(angles), clear))


def forward(config: SensingConfig, **changes) -> SensingConfig:
    """One beam straight ahead."""
    fields = {**config.to_dict(), "beams": 1, **changes}
    return SensingConfig(**fields)


# ----------------------------------------------------------------------------- ray casting
def test_a_beam_stops_at_the_first_wall_cell(each_backend):
    # 10 x 10 cells of 1 m; wall cell (row 5, col 7); sensor at (2.5, 5.5), beam along +x:
    # it enters col 3 at t = 0.5, ..., col 7 at t = 4.5 and stops there
    grid = open_grid(10, 10, [(5, 7), (5, 8)])
    hit_range, hit_cell, passed = cast(grid, 2.5, 5.5, [0.0], hit=10.0, clear=10.0)
    assert hit_range[0] == pytest.approx(4.5)
    assert hit_cell[0] == 5 * 10 + 7
    assert passed[5, 2:8].all()  # its own cell, the free cells and the hit cell
    assert not passed[5, 8]  # behind the wall: not reached
    assert passed.sum() == 6


def test_a_diagonal_beam_enters_the_cells_it_crosses(each_backend):
    # from (0.5, 0.2) at 45°: x-lines at t·cos = 0.5, 1.5; y-lines at t·sin = 0.8, 1.8
    grid = open_grid(3, 3, [(2, 2)])
    hit_range, hit_cell, passed = cast(grid, 0.5, 0.2, [math.pi / 4], hit=10.0, clear=10.0)
    # cells in order: (0,0) own, (0,1) at x=1, (1,1) at y=1, (1,2) at x=2, (2,2) at y=2
    assert hit_cell[0] == 2 * 3 + 2
    assert hit_range[0] == pytest.approx(1.8 * math.sqrt(2))
    assert {tuple(rc) for rc in np.argwhere(passed)} == {(0, 0), (0, 1), (1, 1), (1, 2), (2, 2)}


def test_range_limits(each_backend):
    grid = open_grid(10, 10, [(5, 7)])
    # the wall is 4.5 m away: a 4 m hit limit misses it; a 3 m clear limit passes the cells
    # entered at t <= 3 (cols 3, 4, 5 at 0.5, 1.5, 2.5), not col 6 (3.5)
    hit_range, hit_cell, passed = cast(grid, 2.5, 5.5, [0.0], hit=4.0, clear=3.0)
    assert hit_range[0] == np.inf and hit_cell[0] == -1
    assert passed[5, 2:6].all() and not passed[5, 6:].any()


def test_the_map_edge_stops_a_beam_without_a_cell(each_backend):
    grid = open_grid(4, 4)
    hit_range, hit_cell, passed = cast(grid, 1.5, 1.5, [math.pi], hit=10.0, clear=10.0)
    assert hit_range[0] == pytest.approx(1.5)  # the map's left edge at x = 0
    assert hit_cell[0] == -1
    assert passed[1, :2].all() and passed.sum() == 2


@pytest.mark.skipif("numba" not in backend.available(), reason="numba is not installed")
def test_raycast_is_the_same_bytes_on_both_backends():
    rng = np.random.default_rng(5)
    for _ in range(40):
        rows, cols = rng.integers(3, 40, 2)
        blocked = rng.random((rows, cols)) < 0.15
        resolution = float(rng.choice([0.025, 0.1, 1.0]))
        x = rng.uniform(0.01, cols - 0.01) * resolution
        y = rng.uniform(0.01, rows - 0.01) * resolution
        angles = rng.uniform(-math.pi, math.pi, 30)
        angles[:4] = (0.0, math.pi / 2, math.pi, -math.pi / 2)
        cos, sin = np.cos(angles), np.sin(angles)
        cos[[1, 3]], sin[[0, 2]] = 0.0, 0.0
        limits = rng.uniform(0, 30 * resolution, (2, 30))
        results = []
        for name in ("numba", "numpy"):
            with backend.use(name) as module:
                results.append(module.raycast(blocked, 0.0, 0.0, resolution, x, y, cos, sin,
                                              limits[0], limits[1]))
        for fast, slow in zip(*results, strict=True):
            assert np.array_equal(fast, slow)


# --------------------------------------------------------------- marking and clearing
def corridor(wall_x: float, *, resolution: float = 0.1, blocked_cols=1) -> GridMap:
    """A 6 x 2 m free map with a wall cell (or a few) at x = wall_x, y in [0.9, 1.0)."""
    array = np.zeros((20, 60), dtype=bool)
    col = int(round(wall_x / resolution))
    array[9, col:col + blocked_cols] = True
    return GridMap.from_array(array, resolution)


def test_a_wall_cell_in_range_is_marked_and_the_cell_behind_it_is_not_seen():
    truth = corridor(2.0, blocked_cols=2)  # cells (9, 20) and (9, 21)
    costmap = SensedCostmap(truth, forward(SensingConfig(enabled=True)))
    assert costmap.update(np.array([0.05, 0.95, 0.0]))  # the beam along y = 0.95
    assert costmap.marked[9, 20] and costmap.marked.sum() == 1
    assert not costmap.seen[9, 21]  # behind the first cell
    assert costmap.seen[9, :21].all()
    sensed = costmap.grid()
    assert sensed.blocked[9, 20] and not sensed.blocked[9, 21]
    # unknown space is free (track_unknown_space false, BARN's setting)
    assert sensed.blocked.sum() == 1


def test_hits_beyond_obstacle_range_are_not_marked_and_clear_their_cell():
    # wall 2.7 m ahead: within raytrace_range 3.0, beyond obstacle_range 2.5
    truth = corridor(2.75)
    costmap = SensedCostmap(truth, forward(SensingConfig(enabled=True)))
    costmap.marked[9, 27] = True  # seen before from nearer
    costmap.update(np.array([0.05, 0.95, 0.0]))
    assert not costmap.marked.any()  # costmap_2d clears the end cell, then marks < 2.5 m
    assert costmap.seen[9, 27]
    far = SensedCostmap(corridor(3.5), forward(SensingConfig(enabled=True)))
    far.update(np.array([0.05, 0.95, 0.0]))
    assert not far.marked.any() and not far.seen[9, 31:].any()  # cleared up to 3.0 m only


def test_a_cell_that_became_free_is_cleared():
    costmap = SensedCostmap(corridor(2.0), forward(SensingConfig(enabled=True)))
    costmap.update(np.array([0.05, 0.95, 0.0]))
    assert costmap.marked[9, 20]
    version = costmap.version
    costmap.truth = corridor(2.4)  # the obstacle moved 0.4 m further
    assert costmap.update(np.array([0.05, 0.95, 0.0]))
    assert not costmap.marked[9, 20] and costmap.marked[9, 24]
    assert costmap.version == version + 1


def test_the_field_of_view_and_track_unknown_space():
    truth = corridor(0.3)  # cell (9, 3), 0.25 m ahead of x = 0.05 ... behind the robot below
    config = SensingConfig(enabled=True, beams=9, field_of_view=math.pi / 2)
    costmap = SensedCostmap(truth, config)
    costmap.update(np.array([1.05, 0.95, 0.0]))  # facing +x: the cell is behind, unseen
    assert not costmap.marked.any()
    costmap.update(np.array([1.05, 0.95, math.pi]))  # facing it
    assert costmap.marked[9, 3]
    tracking = SensedCostmap(truth, SensingConfig(enabled=True, track_unknown_space=True))
    tracking.update(np.array([1.05, 0.95, 0.0]))
    grid = tracking.grid()
    assert (grid.occupancy[~tracking.seen] == -1).all() and grid.blocked[~tracking.seen].all()


def test_moving_discs_block_beams_and_are_seen_only_within_range():
    truth = corridor(5.5)
    costmap = SensedCostmap(truth, SensingConfig(enabled=True))
    near = [1.05, 0.95, 0.0, 0.0, 0.2]  # 1 m ahead
    far = [1.05 + 3.0, 0.95, 0.0, 0.0, 0.2]  # hidden behind the near one, and 2.8 m off
    discs = np.array([near, far])
    costmap.update(np.array([0.05, 0.95, 0.0]), discs)
    assert costmap.visible(discs).tolist() == [near]
    assert not costmap.marked.any()  # discs are not marked, the planner gets them as discs
    assert not costmap.seen[9, 13:].any()  # the beams along y = 0.95 stop at the disc


def test_clear_costmap_forgets_outside_the_reset_square():
    costmap = SensedCostmap(corridor(1.0), SensingConfig(enabled=True))
    costmap.update(np.array([0.05, 0.95, 0.0]))
    assert costmap.marked[9, 10]
    costmap.clear_outside(np.array([0.05, 0.95]), 3.0)  # |dx| <= 1.5: kept
    assert costmap.marked[9, 10]
    costmap.clear_outside(np.array([0.05, 0.95]), 0.0)  # Nav2's clear entire costmap
    assert not costmap.marked.any() and not costmap.seen.any()


# -------------------------------------------------------- the sensed world's clearance
def test_sparse_table_gives_the_exact_clearance(each_backend):
    rng = np.random.default_rng(11)
    for _ in range(25):
        rows, cols = rng.integers(2, 50, 2)
        blocked = rng.random((rows, cols)) < rng.choice([0.0, 0.005, 0.03, 0.2])
        grid = GridMap.from_array(blocked, float(rng.choice([0.025, 0.1, 1.0])),
                                  origin=tuple(rng.uniform(-3, 3, 2)))
        table = sparse_clearance_table(grid, tile=int(rng.integers(1, 10)))
        x0, y0, x1, y1 = grid.bounds
        points = np.column_stack([rng.uniform(x0 - 0.3, x1 + 0.3, 2000),
                                  rng.uniform(y0 - 0.3, y1 + 0.3, 2000)])
        points[:20, 0], points[20:40, 1] = x1, y0  # on the edges
        exact = backend.get().static_clearance(points, grid.clearance_table())
        np.testing.assert_allclose(backend.get().static_clearance(points, table), exact,
                                   rtol=0, atol=1e-12)


@pytest.mark.skipif("numba" not in backend.available(), reason="numba is not installed")
def test_sparse_candidates_are_the_same_bytes_on_both_backends():
    # numpy finds each block's squares with a KD-tree, numba ring after ring of blocks
    rng = np.random.default_rng(3)
    for case in range(120):
        rows, cols = rng.integers(2, 60, 2)
        blocked = rng.random((rows, cols)) < rng.choice([0.0, 0.005, 0.03, 0.2, 0.6])
        origin = tuple(rng.uniform(-3, 3, 2)) if case % 2 else (0.0, 0.0)
        grid = GridMap.from_array(blocked, float(rng.choice([0.025, 0.1, 0.15, 1.0])),
                                  origin=origin)
        tile = int(rng.integers(1, 10))
        results = []
        for name in ("numba", "numpy"):
            with backend.use(name) as module:
                results.append(module.sparse_candidates(grid.blocked, grid.bounds,
                                                        grid.resolution, tile))
        for fast, slow in zip(*results, strict=True):
            assert fast.dtype == slow.dtype and np.array_equal(fast, slow)


# ------------------------------------------------------------------- the simulation
def wall_map() -> GridMap:
    """8 x 5 m at 0.1 m; a wall across x = 4.0 .. 4.2 with a gap at the top (y > 3.0)."""
    array = np.zeros((50, 80), dtype=bool)
    array[:30, 40:42] = True
    return GridMap.from_array(array, 0.1)


def test_the_first_path_is_planned_on_what_is_seen():
    grid = wall_map()
    planner = make_planner("dwa")
    start, goal = (1.0, 1.0, 0.0), (7.0, 1.0)
    blind = Simulation(grid, start, goal, planner, sensing="on")
    known = Simulation(grid, start, goal, planner)
    assert blind.costmap is not None and known.costmap is None
    # the wall is 3 m away, beyond obstacle_range: unknown, so free; the path goes through
    assert not blind.costmap.marked.any()
    assert blind.path[:, 1].max() < 1.2
    assert known.path[:, 1].max() > 3.0  # the true map's path goes round by the gap
    assert blind.planning_grid is blind.costmap.grid()
    assert known.planning_grid is grid


def test_the_navigator_replans_on_the_sensed_costmap():
    grid = wall_map()
    sim = Simulation(grid, (1.0, 1.0, 0.0), (7.0, 1.0), make_planner("dwa"), sensing="on",
                     navigator="move-base", max_steps=60)
    while not sim.done:
        sim.step()
    assert sim.costmap.marked[:30, 40].any()  # the wall's near face, seen from < 2.5 m
    assert not sim.costmap.marked[:, 41].any()  # its far face is hidden
    assert sim.navigator.record.replans > 0
    assert sim.path[:, 1].max() > 3.0  # the re-planned path goes round by the gap
    assert sim.episode().sensing["cells_marked"] == int(sim.costmap.marked.sum())


def test_the_simulator_collides_on_the_true_map():
    # a laser that marks nothing (obstacle_range 0.01 m): the planner drives into the wall it
    # cannot see; the contact check reads the true map and ends the episode
    array = np.zeros((20, 40), dtype=bool)
    array[:, 20:22] = True
    grid = GridMap.from_array(array, 0.1)
    planner = make_planner("dwa")
    start, goal = (0.5, 1.0, 0.0), (3.5, 1.0)
    blind = Simulation(grid, start, goal, planner, sensing={"obstacle_range": 0.01},
                       path=np.array([start[:2], goal]), max_steps=200)
    while not blind.done:
        blind.step()
    assert blind.reason == "collision"
    assert blind.state[0] < 2.0 - planner.params.robot_radius + 1e-9  # stopped at contact
    seeing = Simulation(grid, start, goal, planner, sensing="on",
                        path=np.array([start[:2], goal]), max_steps=200)
    while not seeing.done:
        seeing.step()
    assert seeing.reason != "collision"


def test_rewind_replays_the_scans():
    grid = wall_map()
    sim = Simulation(grid, (1.0, 1.0, 0.0), (7.0, 1.0), make_planner("dwa"), sensing="on",
                     max_steps=80)
    for _ in range(30):
        sim.step()
    marked, seen = sim.costmap.marked.copy(), sim.costmap.seen.copy()  # scans of states 0..29
    for _ in range(30):
        sim.step()
    assert not np.array_equal(sim.costmap.seen, seen)  # it saw more meanwhile
    sim.rewind(30)
    assert sim.costmap.updates == 30
    assert np.array_equal(sim.costmap.marked, marked) and np.array_equal(sim.costmap.seen, seen)


# -------------------------------------------------------------------- bad settings
@pytest.mark.parametrize(("changes", "field", "allowed"), [
    ({"obstacle_range": -1.0}, "sensing.obstacle_range", "[0.01, 100]"),
    ({"raytrace_range": float("nan")}, "sensing.raytrace_range", "[0.01, 100]"),
    ({"field_of_view": 7.0}, "sensing.field_of_view", "[0.001, 6.28319]"),
    ({"beams": 0}, "sensing.beams", "[1, 100000]"),
    ({"beams": 2.5}, "sensing.beams", "[1, 100000]"),
    ({"update_frequency": -5}, "sensing.update_frequency", "[0, 1000]"),
    ({"obstacle_range": "far"}, "sensing.obstacle_range", "[0.01, 100]"),
])
def test_bad_values_are_refused_naming_the_field_and_range(changes, field, allowed):
    with pytest.raises(ParameterError) as error:
        SensingConfig(enabled=True, **changes)
    assert field in str(error.value) and allowed in str(error.value)


def test_bad_switches_and_keys_are_refused():
    with pytest.raises(ParameterError, match="expected on or off"):
        get_sensing("maybe")
    with pytest.raises(ParameterError, match="unknown key 'range'"):
        get_sensing({"range": 2.0})
    with pytest.raises(ParameterError, match="sensing.track_unknown_space"):
        get_sensing({"track_unknown_space": "yes"})
    assert get_sensing(None, planner="move-base-dwa").enabled
    assert not get_sensing(None, planner="dwa").enabled
    assert get_sensing({"beams": 10}).enabled  # a mapping means on


def test_cli_refuses_a_bad_switch(capsys):
    with pytest.raises(SystemExit) as stop:
        main(["run", "--map", "dense_03", "--sensing", "maybe"])
    assert stop.value.code == 2
    assert "--sensing" in capsys.readouterr().err


# ------------------------------------------------------------------------ the viewer
def test_viewer_draws_the_true_map_faint_and_the_sensed_costmap_over_it(monkeypatch):
    pytest.importorskip("viser")
    from app.viewer.state import Playground
    from app.viewer.viewer import Viewer
    from tests.conftest import free_port

    viewer = Viewer(Playground("dense_03", "dwa", overrides={"v_samples": 5,
                                                               "yaw_rate_samples": 9}),
                    port=free_port(), threads=False)
    try:
        calls: dict[str, list] = {"map": [], "sensed": [], "scan": []}
        layers = viewer.layers
        for name, layer in (("map", "draw_map"), ("sensed", "draw_sensed"),
                            ("scan", "draw_scan")):
            original = getattr(layers, layer)

            def record(*args, _name=name, _original=original, **kwargs):
                calls[_name].append((args, kwargs))
                return _original(*args, **kwargs)
            monkeypatch.setattr(layers, layer, record)
        viewer.gui.sensing.value = "on"  # as a browser's dropdown would
        playground = viewer.playground
        assert playground.sensing == "on" and playground.main.costmap is not None
        for _ in range(5):
            playground.step()
        viewer.draw()
        assert calls["map"][-1][1]["faint"] is True
        sensed = calls["sensed"][-1][0][0]
        assert np.array_equal(sensed.blocked, playground.main.costmap.marked)
        assert calls["scan"][-1][0][0] is playground.main.costmap.last_scan
        viewer.gui.sensing.value = "off"
        viewer.draw()
        assert calls["map"][-1][1]["faint"] is False and calls["sensed"][-1][0][0] is None
    finally:
        viewer.stop()


# ------------------------------------------------------------------------- the bench
def test_bench_rows_record_the_sensing(tmp_path):
    from mcdwa.experiments.bench import make_tasks, run_map_task
    from mcdwa.maps.bundled import resolve_map

    path = resolve_map("dense_03")
    on, = make_tasks([path], ["dwa"], [0], max_steps=20, sensing="on")
    off, = make_tasks([path], ["dwa"], [0], max_steps=20)
    row_on, row_off = run_map_task(on).rows[0], run_map_task(off).rows[0]
    assert row_on["sensing"] == "on" and row_on["cells_seen"] > 0
    assert row_on["cells_marked"] >= 0
    assert row_off["sensing"] == "off" and row_off["cells_seen"] is None
    with pytest.raises(ParameterError, match="expected on or off"):
        make_tasks([path], ["dwa"], [0], sensing="sometimes")


def test_barn_protocol_senses_by_default(tmp_path):
    from mcdwa.experiments.barn import make_barn_tasks

    world = tmp_path / "world_4.world"
    world.write_text("<sdf/>")  # not read by make_barn_tasks
    assert make_barn_tasks([world], ["dwb"], 1)[0].task.sensing == "on"
    assert make_barn_tasks([world], ["dwb"], 1, sensing="off")[0].task.sensing == "off"
    assert get_sensing(None, planner="move-base-dwa").name == "on"
