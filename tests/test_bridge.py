"""Tune here, deploy there: Nav2 (DWB) and move_base parameter files in and out, against
Nav2's own bringup file and BARN's move_base configuration (skipped without ../shared)."""

from pathlib import Path

import numpy as np
import pytest
import yaml

from mcdwa import load_robot, make_planner
from mcdwa.bridge import (
    BridgeError,
    export_move_base,
    export_nav2,
    import_move_base,
    import_nav2,
    write_import,
)
from mcdwa.bridge.nav2 import import_nav2_text
from mcdwa.cli import main

FIXTURES = Path(__file__).resolve().parents[1] / ".." / "shared" / "fixtures"
DWB_FILE = FIXTURES / "nav2_params" / "nav2_params_dwb.yaml"
MPPI_FILE = FIXTURES / "nav2_params" / "nav2_params_mppi.yaml"
BARN_CONFIGS = FIXTURES / "barn" / "configs"
needs_nav2 = pytest.mark.skipif(not DWB_FILE.exists(), reason="../shared fixtures absent")
needs_barn = pytest.mark.skipif(not BARN_CONFIGS.exists(), reason="../shared fixtures absent")


def planner_of(result, folder):
    preset, _ = write_import(result, folder)
    return make_planner(str(preset))


def follow_path(tree):
    return tree["controller_server"]["ros__parameters"]["FollowPath"]


# ----------------------------------------------------------------------- import
@needs_nav2
def test_import_nav2_dwb_bringup(tmp_path):
    result = import_nav2(DWB_FILE)
    robot = result.robot
    # by hand from the file: controller_frequency 20, max_vel_x 0.26, max_vel_theta 1.0,
    # acc_lim_x 2.5, acc_lim_theta 3.2, local_costmap robot_radius 0.22
    assert (robot["dt"], robot["v_max"], robot["yaw_rate_max"], robot["yaw_rate_min"]) == (
        0.05, 0.26, 1.0, -1.0)
    assert (robot["accel_max"], robot["yaw_accel_max"], robot["robot_radius"]) == (2.5, 3.2, 0.22)
    terms = {t["term"]: t for t in result.preset["terms"]}
    assert {k: t["weight"] for k, t in terms.items()} == {
        "oscillation": 1.0, "obstacle_cost": 0.02, "goal_align": 24.0, "path_align": 32.0,
        "path_distance": 32.0, "goal_distance": 24.0}
    # the inflation layer's values (0.70, 3.0) and the costmap's 0.05 m cells
    assert terms["obstacle_cost"]["options"] == {"inflation_radius": 0.7,
                                                 "cost_scaling_factor": 3.0,
                                                 "aggregation": "last"}
    assert terms["path_align"]["options"]["forward_point_distance"] == 0.1
    assert terms["path_distance"]["options"]["cell_size"] == 0.05
    # sim_time 1.7, 20 x 20 samples; a 3 m local costmap: the local goal 1.5 m = 15 points
    assert result.preset["params"] == {"horizon": 1.7, "v_samples": 20, "yaw_rate_samples": 20,
                                       "normalization": "none", "collision_horizon": "full",
                                       "path_points": 15}
    # RotateToGoal is named, not dropped; the rest of the file is accounted for
    assert len(result.unmapped) == 1 and "RotateToGoal" in result.unmapped[0]
    assert any("debug_trajectory_details" in line for line in result.ignored)
    planner = planner_of(result, tmp_path)
    assert planner.params.v_max == 0.26 and planner.robot.name == "nav2-followpath-robot"
    shipped = make_planner("dwb", robot="turtlebot3")
    assert planner.weights == shipped.weights  # the shipped dwb preset is this file's DWB
    decision = planner.step([1.0, 1.0, 0.0, 0.0, 0.0], _open(), None, [3.0, 1.0])
    assert decision.status == "ok"


def _open():
    from mcdwa import GridMap
    return GridMap.from_array(np.zeros((40, 40), dtype=bool), 0.1)


@needs_nav2
def test_import_nav2_mppi_file_names_the_plugin():
    with pytest.raises(BridgeError, match=r"FollowPath.plugin: nav2_mppi_controller::"
                                          r"MPPIController is not mapped"):
        import_nav2(MPPI_FILE)


@needs_barn
def test_import_move_base_barn(tmp_path):
    result = import_move_base(BARN_CONFIGS)
    robot = result.robot
    # base_local_planner_params.yaml and move_base_params.yaml by hand
    assert (robot["dt"], robot["v_max"], robot["yaw_rate_min"], robot["yaw_rate_max"]) == (
        0.05, 0.5, -1.57, 1.57)
    assert (robot["accel_max"], robot["yaw_accel_max"], robot["v_min"]) == (10.0, 20.0, 0.0)
    assert robot["footprint"] == [[-0.21, -0.165], [-0.21, 0.165], [0.21, 0.165],
                                  [0.21, -0.165]]
    assert robot["footprint_padding"] == 0.1
    terms = {t["term"]: t for t in result.preset["terms"]}
    assert {k: t["weight"] for k, t in terms.items()} == {
        "path_distance": 0.75, "goal_distance": 1.0, "obstacle_cost": 0.1}
    # meter_scoring: metres; inflater_layer 0.30 m, costmap_2d's default scaling 10
    assert terms["path_distance"]["options"]["cell_size"] == 1.0
    assert terms["obstacle_cost"]["options"] == {"inflation_radius": 0.3,
                                                 "cost_scaling_factor": 10.0,
                                                 "aggregation": "max"}
    # sim_time 2, 6 x 20 samples, dwa: true; a 10 m local costmap: the local goal 5 m ahead
    assert result.preset["params"] == {"horizon": 2.0, "v_samples": 6, "yaw_rate_samples": 20,
                                       "normalization": "none", "collision_horizon": "full",
                                       "rollout_model": "constant", "path_points": 50}
    assert any("min_in_place_vel_theta" in line for line in result.unmapped)
    planner = planner_of(result, tmp_path)
    jackal = load_robot("jackal-barn")
    for key in ("dt", "v_min", "v_max", "yaw_rate_min", "yaw_rate_max", "accel_max",
                "yaw_accel_max", "robot_radius", "safety_margin"):
        assert getattr(planner.params, key) == pytest.approx(jackal.params[key]), key
    assert planner.robot.footprint == jackal.footprint


# ------------------------------------------------------------------- bad input
@pytest.mark.parametrize("text, message", [
    ("a: [1, 2", "not YAML"),
    ("- 1\n- 2\n", "a Nav2 params file is a mapping"),
    ("planner_server: {}\n", "no controller_server"),
    ("controller_server: {ros__parameters: {Other: {plugin: x}}}\n",
     "no controller_server.ros__parameters.FollowPath; the controllers of this file: Other"),
    ("controller_server: {ros__parameters: {FollowPath: {plugin: 'my::Planner'}}}\n",
     "FollowPath.plugin: unknown plugin 'my::Planner'"),
])
def test_bad_nav2_files_name_the_yaml_path(text, message):
    with pytest.raises(BridgeError, match=message.replace("(", r"\(").replace(")", r"\)")):
        import_nav2_text(text)


DWB_MINIMAL = """
controller_server:
  ros__parameters:
    FollowPath:
      plugin: dwb_core::DWBLocalPlanner
      max_vel_x: 0.5
      max_vel_theta: 1.0
      acc_lim_x: 1.0
      acc_lim_theta: 2.0
      critics: [BaseObstacle, PathDist]
      BaseObstacle.scale: {scale}
local_costmap: {{local_costmap: {{ros__parameters: {{robot_radius: 0.3}}}}}}
"""


@pytest.mark.parametrize("scale, message", [
    ("high", "controller_server.ros__parameters.FollowPath.BaseObstacle.scale: must be a "
             "number, got str 'high'"),
    ("-1.0", r"controller_server.ros__parameters.FollowPath.BaseObstacle.scale: -1.0 is outside "
             r"\[0.0, 100.0\]"),
    ("true", "BaseObstacle.scale: must be a number, got bool True"),
])
def test_wrong_type_and_range_name_the_yaml_path(scale, message):
    with pytest.raises(BridgeError, match=message):
        import_nav2_text(DWB_MINIMAL.format(scale=scale))


def test_an_unknown_critic_is_named_and_strict_refuses_it(tmp_path):
    text = DWB_MINIMAL.format(scale=0.5).replace("[BaseObstacle, PathDist]",
                                                 "[BaseObstacle, PathDist, Twirling]")
    result = import_nav2_text(text)
    assert any("Twirling: not implemented here" in line for line in result.unmapped)
    with pytest.raises(BridgeError, match="--strict: 1 value"):
        result.check_strict("x.yaml")
    source = tmp_path / "nav2.yaml"
    source.write_text(text)
    assert main(["import", "nav2", str(source), "--strict", "--out", str(tmp_path)]) == 2
    assert main(["import", "nav2", str(source), "--out", str(tmp_path)]) == 0
    assert (tmp_path / "nav2-followpath.yaml").exists()


# ------------------------------------------------------------------- export
@pytest.mark.parametrize("robot", ["turtlebot3", "jackal-barn", "table-i"])
def test_nav2_round_trip_import_of_export_is_the_preset(tmp_path, robot):
    planner = make_planner("dwb", robot=robot)
    tree, lost = export_nav2(planner)
    source = tmp_path / "exported.yaml"
    source.write_text(yaml.safe_dump(tree))
    back = planner_of(import_nav2(source), tmp_path)
    lost_fields = {line.split()[0] for line in lost}
    for key, value in planner.params.to_dict().items():
        if key not in lost_fields:
            assert getattr(back.params, key) == pytest.approx(value), key
    assert [(u.term, u.weight, dict(u.options)) for u in back.terms] == [
        (u.term, u.weight, dict(u.options)) for u in planner.terms]
    if planner.robot is not None and planner.robot.footprint is not None:
        assert back.robot.footprint == planner.robot.footprint


@needs_nav2
def test_nav2_export_of_import_keeps_every_mapped_value():
    original = yaml.safe_load(DWB_FILE.read_text())
    imported = import_nav2(DWB_FILE)
    preset = imported.preset
    robot = load_robot(imported.robot)
    from mcdwa.dwa.presets import Preset
    planner = make_planner(Preset.from_dict({**preset, "robot": None}), robot=robot)
    tree, _ = export_nav2(planner)
    source, exported = follow_path(original), follow_path(tree)
    for key in ("max_vel_x", "min_vel_x", "max_vel_theta", "acc_lim_x", "acc_lim_theta",
                "decel_lim_x", "decel_lim_theta", "vx_samples", "vtheta_samples", "sim_time",
                "BaseObstacle.scale", "PathAlign.scale", "PathAlign.forward_point_distance",
                "GoalAlign.scale", "GoalAlign.forward_point_distance", "PathDist.scale",
                "GoalDist.scale"):
        assert exported[key] == source[key], key
    assert exported["critics"] == [c for c in source["critics"] if c != "RotateToGoal"]
    local = tree["local_costmap"]["local_costmap"]["ros__parameters"]
    original_local = original["local_costmap"]["local_costmap"]["ros__parameters"]
    for key in ("width", "height", "resolution", "robot_radius"):
        assert local[key] == original_local[key], key
    for key in ("inflation_radius", "cost_scaling_factor"):
        assert local["inflation_layer"][key] == original_local["inflation_layer"][key]


def _same_structure(exported, reference, path=""):
    """Every exported key exists in Nav2's bringup file at the same nesting with a value of
    the same type, or is a critic's scale (declared by every DWB critic)."""
    for key, value in exported.items():
        where = f"{path}.{key}" if path else key
        if key not in reference:
            critic = key.split(".", 1)[0]
            assert key.endswith(".scale") and critic in reference.get("critics", []), where
            continue
        expected = reference[key]
        if isinstance(expected, dict):
            assert isinstance(value, dict), where
            _same_structure(value, expected, where)
        elif isinstance(expected, list):
            assert isinstance(value, list), where
        else:
            assert type(value) is type(expected), (where, value, expected)


@needs_nav2
@pytest.mark.parametrize("distro", ["humble", "jazzy", "kilted"])
def test_nav2_export_has_the_bringup_files_structure(distro):
    tree, _ = export_nav2(make_planner("dwb", robot="turtlebot3"), distro=distro)
    _same_structure(tree, yaml.safe_load(DWB_FILE.read_text()))


def test_exports_refuse_what_the_target_cannot_run():
    with pytest.raises(BridgeError, match="planner mc-dwa: Nav2 has no plugin for it: terms "
                                          "dual_heading"):
        export_nav2(make_planner("mc-dwa"))
    with pytest.raises(BridgeError, match="aggregation 'max' is base_local_planner's"):
        export_nav2(make_planner("ros-dwa"))
    with pytest.raises(BridgeError, match="--distro 'foxy'"):
        export_nav2(make_planner("dwb"), distro="foxy")
    with pytest.raises(BridgeError, match="terms heading, clearance, velocity|terms clearance"):
        export_move_base(make_planner("dwa"))


@needs_barn
def test_move_base_round_trip_and_export_of_import(tmp_path):
    from mcdwa.bridge import write_move_base

    planner = planner_of(import_move_base(BARN_CONFIGS), tmp_path / "imported")
    tree, lost = export_move_base(planner)
    assert lost == []
    written = write_move_base(tree, tmp_path / "exported")
    back = planner_of(import_move_base([str(p) for p in written]), tmp_path / "back")
    assert back.params == planner.params
    assert back.terms == planner.terms
    source = yaml.safe_load((BARN_CONFIGS / "base_local_planner_params.yaml").read_text())
    for key, value in tree["TrajectoryPlannerROS"].items():
        if key in source["TrajectoryPlannerROS"] and key != "min_vel_x":
            assert value == source["TrajectoryPlannerROS"][key], key
    assert tree["TrajectoryPlannerROS"]["min_vel_x"] == 0.0  # the slowest sample: see docs


def test_cli_export_writes_nav2_yaml(tmp_path, capsys):
    out = tmp_path / "nav2.yaml"
    assert main(["export", "nav2", "dwb", "--robot", "turtlebot3", "--out", str(out)]) == 0
    tree = yaml.safe_load(out.read_text())
    assert follow_path(tree)["plugin"] == "dwb_core::DWBLocalPlanner"
    assert follow_path(tree)["max_vel_x"] == 0.26
    assert main(["export", "nav2", "mc-dwa"]) == 2
    assert "Nav2 has no plugin" in capsys.readouterr().err
