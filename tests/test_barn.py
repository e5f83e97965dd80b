"""BARN worlds and protocol: the loader, the reference path, the metric, the bench run.

Tests on real worlds read ``../shared/fixtures/barn`` (relative to the repository) and
skip without it; the rest build tiny SDF files by hand.
"""

import csv
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

import mcdwa
from mcdwa.cli import main
from mcdwa.dwa.robots import ROBOTS
from mcdwa.experiments.barn import (
    BARN_ROBOT,
    barn_metric,
    barn_status,
    moving_time,
    select_worlds,
)
from mcdwa.maps.barn import (
    BARN_GOAL,
    BARN_START,
    load_barn_world,
    path_coord_to_gazebo_coord,
    rasterise,
    read_cylinders,
)
from mcdwa.maps.grid import MapError

BARN = Path(__file__).resolve().parents[1] / ".." / "shared" / "fixtures" / "barn"
needs_barn = pytest.mark.skipif(not (BARN / "worlds").is_dir(),
                                reason="../shared/fixtures/barn is not there")


def sdf(models: str, state: str = "") -> str:
    """A minimal SDF world around the given <model> elements."""
    ground = ("<model name='ground_plane'><static>1</static><link name='link'>"
              "<collision name='collision'><geometry><plane><normal>0 0 1</normal>"
              "<size>100 100</size></plane></geometry></collision></link></model>")
    saved = f"<state world_name='default'>{state}</state>" if state else ""
    return f"<sdf version='1.6'><world name='default'>{ground}{models}{saved}</world></sdf>"


def cylinder(name: str, x: float, y: float, radius: float = 0.075, link_pose: str = "") -> str:
    return (f"<model name='{name}'><static>1</static><pose frame=''>{x} {y} 0 0 0 0</pose>"
            f"<link name='link'>{link_pose}<collision name='collision'><geometry><cylinder>"
            f"<radius>{radius}</radius><length>1</length></cylinder></geometry></collision>"
            "</link></model>")


# ------------------------------------------------------------------ rasterisation by hand
def test_rasterise_blocks_the_cells_a_disc_overlaps_by_hand():
    # One disc of radius 0.075 m at (0.1, 0.1) on 0.05 m cells from (0, 0) (the start and goal
    # at (0, 0) and (0.3, 0.3) fix the extent to 6 x 6 cells with margin 0). Per axis, the gap
    # from 0.1 to the cells [0, .05), [.05, .1), [.1, .15), [.15, .2), [.2, .25) is .05, 0, 0,
    # .05, .1: a cell is blocked iff gx² + gy² < 0.075² = 0.005625. Corner cells (.05, .05):
    # 0.005 < 0.005625, blocked; any gap of 0.1: 0.01, free. So cells 0..3 x 0..3.
    grid = rasterise(np.array([[0.1, 0.1, 0.075]]), 0.05, 0.0, start=(0.0, 0.0, 0.0),
                     goal=(0.3, 0.3))
    assert grid.shape == (6, 6) and grid.origin[:2] == (0.0, 0.0)
    expected = np.zeros((6, 6), dtype=bool)
    expected[0:4, 0:4] = True
    np.testing.assert_array_equal(grid.blocked, expected)


def test_rasterise_leaves_a_cell_the_disc_only_touches_free():
    # Radius 0.05 at (0.1, 0.1): the cells whose gap is 0.05 along one axis are touched at
    # one edge (gap² = 0.0025 = r², not < r²) and stay free; the diagonal ones (0.005) too.
    grid = rasterise(np.array([[0.1, 0.1, 0.05]]), 0.05, 0.0, start=(0.0, 0.0, 0.0),
                     goal=(0.3, 0.3))
    expected = np.zeros((6, 6), dtype=bool)
    expected[1:3, 1:3] = True
    np.testing.assert_array_equal(grid.blocked, expected)


def test_tiny_world_through_load_map(tmp_path):
    world = tmp_path / "world_7.world"
    world.write_text(sdf(cylinder("unit_cylinder_0", -2.25, 8.0)
                         + cylinder("unit_cylinder_1", -1.0, 6.0)))
    grid = mcdwa.load_map(world, resolution=0.05)
    assert grid.start == BARN_START and grid.goal == BARN_GOAL
    # cells of 0.05 m from x = -3.35: the one at [-2.20, -2.15) is 0.05 m from the centre
    # -2.25 (< 0.075: blocked), the one at [-2.15, -2.10) 0.10 m (free)
    rows, cols = grid.world_to_cell(np.array([[-2.25, 8.0], [-2.25 + 0.08, 8.0],
                                              [-2.25 + 0.12, 8.0], [-1.0, 6.0]]))
    assert grid.blocked[rows, cols].tolist() == [True, True, False, True]
    # extent: cylinders (x -2.325 .. -0.925), start and goal (y 3 .. 13) with the 1 m margin,
    # snapped outward to 0.05 m: x -3.325 -> -3.35, 0.075 -> 0.1; y 2 .. 14
    x_min, y_min, x_max, y_max = grid.bounds
    assert x_min == pytest.approx(-3.35) and x_max == pytest.approx(0.1)
    assert y_min == pytest.approx(2.0) and y_max == pytest.approx(14.0)


def test_state_pose_wins_and_link_pose_composes(tmp_path):
    # model at (1, 2) turned 90° with its link 0.5 m ahead (x) -> the link is at (1, 2.5);
    # the <state> moves the other model from (5, 5) to (6, 7)
    turned = ("<model name='a'><static>1</static><pose>1 2 0 0 0 1.5707963267948966</pose>"
              "<link name='link'><pose>0.5 0 0 0 0 0</pose><collision name='c'><geometry>"
              "<cylinder><radius>0.1</radius><length>1</length></cylinder></geometry>"
              "</collision></link></model>")
    state = "<model name='b'><pose frame=''>6 7 0 0 0 0</pose></model>"
    world = tmp_path / "w.world"
    world.write_text(sdf(turned + cylinder("b", 5, 5, 0.2), state))
    np.testing.assert_allclose(read_cylinders(world), [[1.0, 2.5, 0.1], [6.0, 7.0, 0.2]],
                               atol=1e-12)


# ------------------------------------------------------------------------- bad inputs
def test_bad_worlds_raise_map_errors_naming_the_file(tmp_path):
    with pytest.raises(MapError, match=r"world_999\.world: world file not found"):
        mcdwa.load_map(tmp_path / "world_999.world")
    text = tmp_path / "text.world"
    text.write_text("this is not XML")
    with pytest.raises(MapError, match=r"text\.world: not an SDF world \(XML parse error"):
        mcdwa.load_map(text)
    other = tmp_path / "other.world"
    other.write_text("<launch><node/></launch>")
    with pytest.raises(MapError, match=r"other\.world: not an SDF world \(the root element "
                                       r"is <launch>"):
        mcdwa.load_map(other)
    empty = tmp_path / "empty.world"
    empty.write_text(sdf(""))
    with pytest.raises(MapError, match=r"empty\.world: the world has no cylinder models"):
        mcdwa.load_map(empty)
    box = tmp_path / "box.world"
    box.write_text(sdf("<model name='wall'><link name='l'><collision name='c'><geometry><box>"
                       "<size>1 1 1</size></box></geometry></collision></link></model>"))
    with pytest.raises(MapError, match=r"box\.world: model 'wall' has a <box> collision"):
        mcdwa.load_map(box)
    ok = tmp_path / "ok.world"
    ok.write_text(sdf(cylinder("c", -2.25, 8.0)))
    with pytest.raises(MapError, match=r"ok\.world: resolution = 0\.0 m/cell is outside"):
        mcdwa.load_map(ok, resolution=0.0)


def test_bad_path_file_raises(tmp_path):
    world = tmp_path / "world_3.world"
    world.write_text(sdf(cylinder("c", -2.25, 8.0)))
    (tmp_path / "path_files").mkdir()
    np.save(tmp_path / "path_files" / "path_3.npy", np.arange(3))
    with pytest.raises(MapError, match=r"path_3\.npy: a BARN path file holds an \(M, 2\)"):
        load_barn_world(world)
    (tmp_path / "path_files" / "path_3.npy").unlink()
    assert load_barn_world(world).path_length is None  # no path file: no reference length


# ------------------------------------------------------------------------ real worlds
@needs_barn
@pytest.mark.parametrize("index", [1, 4, 295])
def test_world_cylinders_are_the_sdf_models(index):
    path = BARN / "worlds" / f"world_{index}.world"
    text = path.read_text()
    body = text[:text.index("<state")]
    models = re.findall(r"<model name='(unit_cylinder_\d+)'>", body)
    world = load_barn_world(path)
    assert len(world.cylinders) == len(models) > 0
    np.testing.assert_array_equal(world.cylinders[:, 2], 0.075)
    # cylinder i's centre is the pose in the file
    first = re.search(r"<model name='unit_cylinder_0'>\s*<static>1</static>\s*"
                      r"<pose frame=''>(\S+) (\S+) ", body)
    np.testing.assert_allclose(world.cylinders[0, :2], [float(first[1]), float(first[2])])
    grid = world.grid
    rows, cols = grid.world_to_cell(world.cylinders[:, :2])
    assert grid.blocked[rows, cols].all()  # every centre's cell is blocked
    assert grid.resolution == 0.025
    # the start corridor: the padded Jackal disc fits at the start and at the goal
    radius = ROBOTS[BARN_ROBOT].circumscribed_radius
    assert grid.clearance_at(np.array(BARN_START[:2])) >= radius
    assert grid.clearance_at(np.array(BARN_GOAL)) >= radius


@needs_barn
def test_reference_path_length_by_hand():
    raw = np.load(BARN / "path_files" / "path_1.npy")
    # run.py: gazebo_x = x * 0.15 + (-0.075 - 30 * 0.15), gazebo_y = y * 0.15 + (0.075 + 5)
    points = [(-2.25, 3.0)] + [(x * 0.15 - 4.575, y * 0.15 + 5.075) for x, y in raw.tolist()]
    points.append((-2.25, 13.0))
    expected = sum(math.dist(a, b) for a, b in zip(points[:-1], points[1:], strict=True))
    world = load_barn_world(BARN / "worlds" / "world_1.world")
    assert world.path_length == pytest.approx(expected, rel=1e-12)
    # the first file point, (26, 0), is (-0.675, 5.075) m
    assert tuple(raw[0]) == (26, 0)
    np.testing.assert_allclose(path_coord_to_gazebo_coord(raw[:1]), [[-0.675, 5.075]])
    np.testing.assert_allclose(world.reference_path[:2], [[-2.25, 3.0], [-0.675, 5.075]])
    assert math.dist((-2.25, 3.0), (-0.675, 5.075)) == pytest.approx(math.hypot(1.575, 2.075))


# ------------------------------------------------------------------------- protocol
def test_barn_metric_by_hand():
    # L = 10 m -> OT = 5 s; the clip is [10, 40] s
    assert barn_metric(True, 30.0, 10.0) == pytest.approx(5 / 30)
    assert barn_metric(True, 4.0, 10.0) == pytest.approx(0.5)    # clipped up to 2 OT
    assert barn_metric(True, 100.0, 10.0) == pytest.approx(0.125)  # clipped down to 8 OT
    assert barn_metric(False, 30.0, 10.0) == 0.0
    np.testing.assert_allclose(barn_metric(np.array([True, False, True]),
                                           np.array([20.0, np.nan, 12.0]),
                                           np.array([10.0, 10.0, 8.0])),
                               [0.25, 0.0, 4 / 12])
    with pytest.raises(ValueError, match="path_length must be finite and > 0"):
        barn_metric(True, 10.0, 0.0)
    with pytest.raises(ValueError, match="actual_time of a success"):
        barn_metric(True, -1.0, 10.0)


def test_status_time_and_robot():
    assert [barn_status(r) for r in ("goal", "collision", "stuck", "max_steps", "no_path")] == [
        "succeeded", "collided", "timeout", "timeout", "no_path"]
    positions = np.array([[0, 0], [0.05, 0], [0.1, 0], [0.2, 0]], dtype=float)
    assert moving_time(positions, 0.05) == pytest.approx(0.1)  # first 0.1 m away: step 2
    # the protocol's robot is the jackal-barn profile: padded footprint 0.62 x 0.53 m,
    # hypot(0.31, 0.265) = sqrt(0.166325)
    jackal = ROBOTS[BARN_ROBOT]
    assert jackal.circumscribed_radius == pytest.approx(0.4078296, abs=1e-7)
    assert jackal.inscribed_radius == pytest.approx(0.265)
    assert jackal.params["v_max"] == 0.5 and jackal.params["dt"] == 0.05
    assert jackal.params["accel_max"] == 10.0 and jackal.params["yaw_accel_max"] == 20.0


def test_select_worlds_by_split(tmp_path):
    paths = [tmp_path / f"world_{i}.world" for i in (6, 4, 1, 10, 7)]
    assert [p.name for p in select_worlds(paths, "barn-train")] == ["world_1.world",
                                                                    "world_7.world"]
    assert [p.name for p in select_worlds(paths, "barn-val")] == ["world_4.world",
                                                                  "world_10.world"]
    assert [p.name for p in select_worlds(paths, "barn-test")] == ["world_6.world"]
    assert len(select_worlds(paths, None)) == 5
    with pytest.raises(ValueError, match="expected one of barn-train"):
        select_worlds(paths, "test")
    with pytest.raises(ValueError, match="not one: .*dense_00.yaml"):
        select_worlds([Path("maps/dense_00.yaml")], None)


@needs_barn
def test_bench_protocol_barn_two_worlds(tmp_path):
    out = tmp_path / "out"
    argv = ["bench", "--protocol", "barn", "--maps", str(BARN / "worlds" / "world_4.world"),
            "--maps", str(BARN / "worlds" / "world_10.world"), "--planners", "dwb",
            "--runs", "1", "--workers", "1", "--out", str(out), "--quiet"]
    assert main(argv) == 0
    with (out / "barn_episodes.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert [(r["world"], r["planner"], r["run"]) for r in rows] == [
        ("world_4", "dwb", "0"), ("world_10", "dwb", "0")]
    for row in rows:
        assert (float(row["start_x"]), float(row["start_y"])) == BARN_START[:2]
        length = float(row["barn_path_length"])
        assert float(row["barn_optimal_time"]) == pytest.approx(length / 2)
        if row["barn_status"] == "succeeded":
            time = float(row["barn_time"])
            assert 0 < time <= 100
            assert float(row["barn_metric"]) == pytest.approx(
                (length / 2) / min(max(time, length), 4 * length))
        else:
            assert float(row["barn_metric"]) == 0.0
    summary = json.loads((out / "summary.json").read_text())
    barn = summary["barn"]["dwb"]
    assert barn["n"] == 2
    assert barn["metric"] == pytest.approx(np.mean([float(r["barn_metric"]) for r in rows]))
    assert barn["success"] == pytest.approx(
        sum(r["barn_status"] == "succeeded" for r in rows) / 2)
    assert summary["settings"]["robot"] == "jackal-barn"  # the protocol's default robot
    assert "### BARN protocol" in (out / "summary.md").read_text()


def test_bench_protocol_barn_refuses_what_it_fixes(tmp_path):
    assert main(["bench", "--protocol", "barn", "--planners", "dwb"]) == 2  # no --maps
    world = tmp_path / "world_4.world"
    world.write_text(sdf(cylinder("c", -2.25, 8.0)))
    assert main(["bench", "--protocol", "barn", "--maps", str(world), "--seeds", "3",
                 "--out", str(tmp_path / "o")]) == 2
    assert main(["bench", "--runs", "2", "--maps", str(world), "--out",
                 str(tmp_path / "o")]) == 2


def test_runs_move_the_start_reproducibly(tmp_path):
    # one cylinder off to the side: every run reaches the goal; run 0 starts at BARN's
    # start, run 1 within ±0.1 m and ±0.1 rad of it, the same on a rerun
    from mcdwa.experiments.barn import make_barn_tasks, run_barn_task

    world = tmp_path / "world_4.world"
    world.write_text(sdf(cylinder("c", -0.5, 8.0)))
    (tmp_path / "path_files").mkdir()
    np.save(tmp_path / "path_files" / "path_4.npy", np.array([[15, 0], [15, 29]]))
    task = make_barn_tasks([world], ["dwb"], 2, resolution=0.05)[0]
    assert task.task.seeds == (0, 1)
    first, second = run_barn_task(task).rows, run_barn_task(task).rows
    starts = [(r["start_x"], r["start_y"], r["start_yaw"]) for r in first]
    assert starts == [(r["start_x"], r["start_y"], r["start_yaw"]) for r in second]
    assert starts[0] == BARN_START
    assert starts[1] != BARN_START
    np.testing.assert_array_less(np.abs(np.subtract(starts[1], BARN_START)), 0.1 + 1e-12)
    # path: start, (15·0.15 − 4.575, 5.075) = (−2.325, 5.075), (−2.325, 9.425), goal
    expected = (math.dist((-2.25, 3.0), (-2.325, 5.075)) + 4.35
                + math.dist((-2.325, 9.425), (-2.25, 13.0)))
    for row in first:
        assert row["barn_path_length"] == pytest.approx(expected)
        assert row["barn_status"] == "succeeded"


def test_the_protocol_runs_each_stack_under_its_navigator():
    # a protocol-level choice: under BARN each deployed stack gets its navigator, the other
    # splits keep every preset's own (mppi and dwb: none), an explicit --navigator wins
    from mcdwa.experiments.barn import barn_navigator
    from mcdwa.experiments.bench import build_planner, planner_navigator

    expected = {"mppi": "nav2", "mppi-table-i": "nav2", "dwb": "nav2",
                "move-base-dwa": "move-base", "ros-dwa": "move-base", "mc-dwa": "none",
                "dwa": "none", "dwa-fox": "none"}
    for name, navigator in expected.items():
        assert barn_navigator(None, name).name == navigator, name
        assert barn_navigator("none", name).name == "none", name
        assert barn_navigator("move-base", name).name == "move-base", name
        built = build_planner(name, {}, robot=BARN_ROBOT)
        assert barn_navigator(None, built).name == navigator, name
    for name in ("mppi", "mppi-table-i", "dwb", "ros-dwa", "mc-dwa"):
        assert planner_navigator(None, name).name == "none", name  # other splits unchanged
    assert planner_navigator(None, "move-base-dwa").name == "move-base"
    # the navigator's goal tolerances are run.py's business under the protocol
    assert barn_navigator(None, "mppi").goal_xy_tolerance is None


def test_mppi_on_barn_re_plans_under_nav2_and_the_csv_says_so(tmp_path):
    from mcdwa.experiments.barn import make_barn_tasks, run_barn_task, write_barn_csv

    world = tmp_path / "world_4.world"
    world.write_text(sdf(cylinder("c", -0.5, 8.0)))
    (tmp_path / "path_files").mkdir()
    np.save(tmp_path / "path_files" / "path_4.npy", np.array([[15, 0], [15, 29]]))
    small = {"batch_size": 16, "time_steps": 24}  # a cheap MPPI: the navigator is the point
    rows = run_barn_task(make_barn_tasks([world], ["mppi"], 1, resolution=0.05,
                                         overrides=small)[0]).rows
    assert [(r["planner"], r["navigator"]) for r in rows] == [("mppi", "nav2")]
    # Nav2's tree re-plans at 1 Hz on what the laser saw: more than one plan in the episode
    assert rows[0]["reason"] == "goal" and rows[0]["replans"] >= 10
    write_barn_csv(rows, tmp_path / "barn_episodes.csv")
    with (tmp_path / "barn_episodes.csv").open() as handle:
        assert [r["navigator"] for r in csv.DictReader(handle)] == ["nav2"]
    explicit = run_barn_task(make_barn_tasks([world], ["mppi"], 1, resolution=0.05,
                                             overrides=small, navigator="none")[0]).rows
    assert [(r["navigator"], r["replans"]) for r in explicit] == [("none", 0)]
