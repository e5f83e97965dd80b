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


# ------------------------------------------------------------------------ MPPI
MPPI_MAPPED = {"plugin", "time_steps", "model_dt", "batch_size", "iteration_count",
               "temperature", "gamma", "vx_std", "wz_std", "vx_max", "vx_min", "wz_max",
               "ax_max", "ax_min", "az_max", "motion_model", "diff_drive.plugin", "critics"}


def flat_keys(tree, prefix=""):
    out = []
    for key, value in tree.items():
        if isinstance(value, dict) and value:
            out += flat_keys(value, f"{prefix}{key}.")
        else:
            out.append(f"{prefix}{key}")
    return out


@needs_nav2
def test_import_nav2_mppi_bringup(tmp_path):
    result = import_nav2(MPPI_FILE)
    preset = result.preset
    assert preset["family"] == "mppi"
    # by hand from the file: time_steps 56, model_dt 0.05, batch 2000, temperature 0.3,
    # gamma 0.015, vx_std 0.2, wz_std 0.4, iteration_count 1; PathHandler prune_distance 2.0
    assert preset["mppi"] == {"time_steps": 56, "model_dt": 0.05, "batch_size": 2000,
                              "iteration_count": 1, "temperature": 0.3, "gamma": 0.015,
                              "vx_std": 0.2, "wz_std": 0.4, "retry_attempt_limit": 1,
                              "prune_distance": 2.0}
    # vx -0.35..0.5, wz_max 1.9, ax_max 3.0 (ax_min -3.0), az_max 3.5; robot_radius 0.22;
    # horizon 56 x 0.05 s; the period 1 / controller_frequency 20 = model_dt
    assert preset["params"] == {"dt": 0.05, "horizon": 2.8, "v_min": -0.35, "v_max": 0.5,
                                "yaw_rate_min": -1.9, "yaw_rate_max": 1.9, "accel_max": 3.0,
                                "yaw_accel_max": 3.5, "robot_radius": 0.22,
                                "safety_margin": 0.0}
    terms = {t["term"]: t for t in preset["terms"]}
    assert {k: t["weight"] for k, t in terms.items()} == {
        "mppi_constraint": 4.0, "mppi_cost": 3.81, "mppi_goal": 5.0, "mppi_goal_angle": 3.0,
        "mppi_path_align": 14.0, "mppi_path_follow": 5.0, "mppi_path_angle": 2.0,
        "mppi_prefer_forward": 5.0}
    # the CostCritic's options and the local costmap's inflation layer (3.0, 0.70)
    assert terms["mppi_cost"]["options"] == {
        "cost_power": 1, "near_collision_cost": 253.0, "critical_cost": 300.0,
        "collision_cost": 1e6, "near_goal_distance": 1.0, "trajectory_point_step": 2,
        "inflation_radius": 0.7, "cost_scaling_factor": 3.0}
    assert terms["mppi_path_angle"]["options"] == {
        "cost_power": 1, "offset_from_furthest": 4, "threshold_to_consider": 0.5,
        "max_angle_to_furthest": 1.0, "mode": 0}
    # every key of the controller block is mapped, ignored with a reason, or not mapped
    follow = yaml.safe_load(MPPI_FILE.read_text())["controller_server"]["ros__parameters"][
        "FollowPath"]
    named = result.ignored + result.unmapped
    for key in flat_keys(follow):
        critic = key.split(".", 1)[0]
        if key in MPPI_MAPPED or critic in follow["critics"]:
            continue
        assert any(f"FollowPath.{key}:" in line for line in named), key
    # the trajectory validator has no counterpart: named (3 keys), so --strict refuses
    assert len(result.unmapped) == 3
    assert all("TrajectoryValidator" in line for line in result.unmapped)
    with pytest.raises(BridgeError, match="--strict: 3 value"):
        result.check_strict(str(MPPI_FILE))
    preset_path, robot_path = write_import(result, tmp_path)
    planner = make_planner(str(preset_path))
    assert planner.family == "mppi" and planner.settings.batch_size == 2000
    robot = load_robot(str(robot_path))
    assert (robot.params["v_min"], robot.params["v_max"], robot.params["robot_radius"]) == (
        -0.35, 0.5, 0.22)
    shipped = make_planner("mppi")  # the shipped preset is this file's MPPI
    assert [(u.term, u.weight) for u in planner.terms] == [
        (u.term, u.weight) for u in shipped.terms]
    assert planner.settings == shipped.settings


@needs_nav2
def test_imported_mppi_fixture_runs_an_episode(tmp_path):
    from mcdwa import GridMap, simulate

    preset_path, _ = write_import(import_nav2(MPPI_FILE), tmp_path)
    planner = make_planner(str(preset_path), batch_size=300)  # fewer samples: a quick test
    grid = GridMap.from_array(np.zeros((200, 200), bool), 0.05, origin=(-5.0, -5.0, 0.0))
    episode = simulate(grid, [-2.0, 0.0, 0.0], [1.0, 0.0], planner, max_steps=400)
    assert episode.reason == "goal"


def _mppi_fields(planner):
    p = planner.params
    return {"dt": p.dt, "v_min": p.v_min, "v_max": p.v_max, "yaw_rate_min": p.yaw_rate_min,
            "yaw_rate_max": p.yaw_rate_max, "accel_max": p.accel_max,
            "yaw_accel_max": p.yaw_accel_max, "robot_radius": p.robot_radius}


@pytest.mark.parametrize("preset", ["mppi", "mppi-table-i"])
@pytest.mark.parametrize("distro", ["humble", "jazzy", "kilted", "rolling"])
def test_mppi_round_trip_import_of_export_is_the_preset(tmp_path, preset, distro):
    planner = make_planner(preset)
    tree, lost = export_nav2(planner, distro=distro)
    assert lost == ["safety_margin 0.2 m: no Nav2 key (the costmap's inflation is the margin)"]
    source = tmp_path / "exported.yaml"
    source.write_text(yaml.safe_dump(tree))
    result = import_nav2(source)
    assert result.unmapped == []
    back = planner_of(result, tmp_path)
    assert _mppi_fields(back) == pytest.approx(_mppi_fields(planner))
    assert back.settings == planner.settings
    assert back.terms == planner.terms


@needs_nav2
def test_mppi_export_of_import_keeps_every_mapped_value(tmp_path):
    original = yaml.safe_load(MPPI_FILE.read_text())
    planner = planner_of(import_nav2(MPPI_FILE), tmp_path)
    tree, _ = export_nav2(planner, distro="rolling")
    source, exported = follow_path(original), follow_path(tree)
    for key in MPPI_MAPPED - {"diff_drive.plugin"}:
        assert exported[key] == source[key], key
    assert exported["diff_drive"] == source["diff_drive"]
    for critic in source["critics"]:
        for key, value in source[critic].items():
            assert exported[critic][key] == value, (critic, key)
    server = tree["controller_server"]["ros__parameters"]
    assert server["PathHandler"]["prune_distance"] == 2.0
    assert server["controller_frequency"] == 20.0
    local = tree["local_costmap"]["local_costmap"]["ros__parameters"]
    original_local = original["local_costmap"]["local_costmap"]["ros__parameters"]
    for key in ("width", "height", "resolution", "robot_radius"):
        assert local[key] == original_local[key], key
    for key in ("inflation_radius", "cost_scaling_factor"):
        assert local["inflation_layer"][key] == original_local["inflation_layer"][key]


def _subset_structure(exported, reference, path=""):
    """Every exported key exists in the reference at the same nesting, its value of the
    reference's YAML type (int and float apart, as Nav2 declares them)."""
    for key, value in exported.items():
        where = f"{path}.{key}" if path else key
        assert key in reference, where
        expected = reference[key]
        if isinstance(expected, dict):
            assert isinstance(value, dict), where
            _subset_structure(value, expected, where)
        elif isinstance(expected, list):
            assert isinstance(value, list), where
        else:
            assert type(value) is type(expected), (where, value, expected)


@needs_nav2
@pytest.mark.parametrize("distro", ["humble", "jazzy", "kilted", "rolling"])
def test_mppi_export_has_the_bringup_files_structure(distro):
    reference = yaml.safe_load(MPPI_FILE.read_text())
    tree, _ = export_nav2(make_planner("mppi"), distro=distro)
    follow = follow_path(tree)
    if distro == "rolling":  # the fixture's own release: the same keys
        _subset_structure(tree, reference)
        assert follow["motion_model"] == "diff_drive"
        assert follow["diff_drive"] == {"plugin": "mppi::DiffDriveMotionModel"}
    else:  # up to Kilted: the model's name, and the controller prunes its plan itself
        assert follow["motion_model"] == "DiffDrive" and "diff_drive" not in follow
        assert follow.pop("prune_distance") == 2.0
        assert "PathHandler" not in tree["controller_server"]["ros__parameters"]
        _subset_structure(tree, reference)


def test_mppi_bad_files_name_the_yaml_path():
    base = """
controller_server:
  ros__parameters:
    controller_frequency: {frequency}
    FollowPath:
      plugin: nav2_mppi_controller::MPPIController
      batch_size: {batch}
      motion_model: {model}
      critics: [CostCritic]
      CostCritic: {{cost_weight: {weight}}}
local_costmap: {{local_costmap: {{ros__parameters: {{robot_radius: 0.3}}}}}}
"""
    good = dict(frequency=20.0, batch=100, model="DiffDrive", weight=3.0)
    assert import_nav2_text(base.format(**good)).preset["mppi"]["batch_size"] == 100
    cases = [
        (dict(batch=0), r"FollowPath.batch_size: 0 is outside \[1, 100000\]"),
        (dict(weight="'x'"), "FollowPath.CostCritic.cost_weight: must be a number, got str"),
        (dict(frequency=10.0), "controller_frequency: 10.0 Hz is not 1 / "
                               "controller_server.ros__parameters.FollowPath.model_dt"),
        (dict(model="'omni'"), "FollowPath.motion_model: 'omni' is neither a model name"),
    ]
    for change, message in cases:
        with pytest.raises(BridgeError, match=message):
            import_nav2_text(base.format(**{**good, **change}))
    omni = import_nav2_text(base.format(**{**good, "model": "Omni"}))
    assert any("motion_model: 'Omni'" in line for line in omni.unmapped)


def test_cli_export_nav2_mppi_per_distro(capsys):
    assert main(["export", "nav2", "mppi", "--distro", "humble"]) == 0
    humble = yaml.safe_load(capsys.readouterr().out)
    assert follow_path(humble)["motion_model"] == "DiffDrive"
    assert main(["export", "nav2", "mppi", "--distro", "rolling"]) == 0
    rolling = yaml.safe_load(capsys.readouterr().out)
    assert follow_path(rolling)["diff_drive"]["plugin"] == "mppi::DiffDriveMotionModel"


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
    # sim_time 2, 6 x 20 samples, dwa: true; a 10 m local costmap at 0.05 m: the local goal
    # 5 m ahead = 5 / 0.05 = 100 plan points (base_local_planner re-samples the plan at the
    # local costmap's resolution); navfn pays the global costmap's inflation out to 0.30 m
    assert result.preset["params"] == {"horizon": 2.0, "v_samples": 6, "yaw_rate_samples": 20,
                                       "normalization": "none", "collision_horizon": "full",
                                       "rollout_model": "constant", "path_points": 100,
                                       "path_clearance": 0.3}
    assert any("min_in_place_vel_theta" in line for line in result.unmapped)
    planner = planner_of(result, tmp_path)
    jackal = load_robot("jackal-barn")
    for key in ("dt", "v_min", "v_max", "yaw_rate_min", "yaw_rate_max", "accel_max",
                "yaw_accel_max", "robot_radius", "safety_margin"):
        assert getattr(planner.params, key) == pytest.approx(jackal.params[key]), key
    assert planner.robot.footprint == jackal.footprint


@needs_barn
def test_the_imported_barn_configuration_is_the_move_base_dwa_preset(tmp_path):
    imported = planner_of(import_move_base(BARN_CONFIGS), tmp_path)
    preset = make_planner("move-base-dwa")
    for key, value in preset.params.to_dict().items():  # every Params field
        assert getattr(imported.params, key) == pytest.approx(value), key
    assert imported.terms == preset.terms  # term keys, weights and every option
    assert imported.weight_rule == preset.weight_rule
    assert imported.robot.footprint == preset.robot.footprint
    assert imported.robot.footprint_padding == preset.robot.footprint_padding


def test_move_base_path_points_follow_the_local_costmap_resolution(tmp_path):
    folder = tmp_path / "robot"
    folder.mkdir()
    (folder / "base_local_planner_params.yaml").write_text(
        "TrajectoryPlannerROS: {max_vel_x: 0.5}\n")
    (folder / "costmap_common_params.yaml").write_text("robot_radius: 0.2\n")
    for resolution, window, points in ((0.1, 8.0, 40), (0.025, 6.0, 120), (None, 4.0, 40)):
        extra = "" if resolution is None else f", resolution: {resolution}"
        (folder / "local_costmap_params.yaml").write_text(
            f"local_costmap: {{width: {window}, height: {window}{extra}}}\n")
        result = import_move_base(folder)
        assert result.preset["params"]["path_points"] == points  # window / 2 / resolution
        assert "path_clearance" not in result.preset["params"]  # no inflation layer
    planner = planner_of(result, tmp_path / "out")  # 40 points: a 4 m window at 0.05 m
    assert export_move_base(planner)[0]["local_costmap"] == {"width": 4.0, "height": 4.0,
                                                             "resolution": 0.05}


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
        if key in source["TrajectoryPlannerROS"]:
            assert value == source["TrajectoryPlannerROS"][key], key
    # v_min 0: min_vel_x left to base_local_planner (its default 0.1, the slowest sample)
    assert "min_vel_x" not in tree["TrajectoryPlannerROS"]


def test_cli_export_writes_nav2_yaml(tmp_path, capsys):
    out = tmp_path / "nav2.yaml"
    assert main(["export", "nav2", "dwb", "--robot", "turtlebot3", "--out", str(out)]) == 0
    tree = yaml.safe_load(out.read_text())
    assert follow_path(tree)["plugin"] == "dwb_core::DWBLocalPlanner"
    assert follow_path(tree)["max_vel_x"] == 0.26
    assert main(["export", "nav2", "mc-dwa"]) == 2
    assert "Nav2 has no plugin" in capsys.readouterr().err


@needs_nav2
def test_cli_export_into_a_bringup_file_replaces_the_controller_block(tmp_path):
    out = tmp_path / "nav2_params_tuned.yaml"
    assert main(["export", "nav2", "dwb", "--robot", "turtlebot3", "--distro", "jazzy",
                 "--into", str(MPPI_FILE), "--out", str(out)]) == 0
    merged, original = yaml.safe_load(out.read_text()), yaml.safe_load(MPPI_FILE.read_text())
    exported, _ = export_nav2(make_planner("dwb", robot="turtlebot3"), distro="jazzy")
    assert follow_path(merged) == follow_path(exported)  # whole: no MPPI key left in it
    assert merged["amcl"] == original["amcl"]  # the rest of the bringup file is kept
    server = merged["controller_server"]["ros__parameters"]
    assert server["progress_checker"] == original["controller_server"]["ros__parameters"][
        "progress_checker"]
    local = merged["local_costmap"]["local_costmap"]["ros__parameters"]
    assert local["voxel_layer"] == original["local_costmap"]["local_costmap"][
        "ros__parameters"]["voxel_layer"]
    assert local["plugins"] == ["voxel_layer", "inflation_layer"]  # the layers are kept
    assert local["width"] == exported["local_costmap"]["local_costmap"]["ros__parameters"][
        "width"]  # the export's keys replace the file's
    assert main(["export", "move-base", "ros-dwa", "--into", str(MPPI_FILE)]) == 2


@needs_nav2
def test_export_into_the_same_plugin_keeps_what_it_does_not_map(tmp_path):
    from mcdwa.bridge import merge_into

    original = yaml.safe_load(DWB_FILE.read_text())
    tuned = make_planner("dwb", robot="turtlebot3", obstacle_cost=0.5)
    tree, _ = export_nav2(tuned, distro="jazzy")
    merged = follow_path(merge_into(original, tree))
    source = follow_path(original)
    assert merged["BaseObstacle.scale"] == 0.5  # the tuned value
    # RotateToGoal (not mapped) keeps its place in the list and its options; the goal
    # checker's keys stay
    assert merged["critics"] == source["critics"]
    assert merged["RotateToGoal.scale"] == source["RotateToGoal.scale"] == 32.0
    assert merged["xy_goal_tolerance"] == source["xy_goal_tolerance"]
    assert merged["vx_samples"] == 20 and merged["max_vel_x"] == 0.26


@needs_barn
def test_cli_export_move_base_into_the_robots_folder_keeps_its_layers(tmp_path):
    preset, _ = write_import(import_move_base(BARN_CONFIGS), tmp_path / "imported")
    out = tmp_path / "params"
    assert main(["export", "move-base", str(preset), "--into", str(BARN_CONFIGS),
                 "--out", str(out)]) == 0
    for name in ("base_local_planner_params.yaml", "costmap_common_params.yaml",
                 "local_costmap_params.yaml", "move_base_params.yaml"):
        # BARN's files imported, exported and merged back: every file is the original
        original = yaml.safe_load((BARN_CONFIGS / name).read_text())
        merged = yaml.safe_load((out / name).read_text())
        assert merged == original, name


def test_mppi_on_a_polygon_robot_exports_consider_footprint():
    tree, _ = export_nav2(make_planner("mppi", robot="jackal-barn"), distro="jazzy")
    cost = follow_path(tree)["CostCritic"]
    assert cost["consider_footprint"] is True  # its critics check the footprint
    costmap = tree["local_costmap"]["local_costmap"]["ros__parameters"]
    assert costmap["footprint_padding"] == 0.1 and "robot_radius" not in costmap
    assert follow_path(tree)["vx_max"] == 0.5 and follow_path(tree)["wz_max"] == 1.57
    disc, _ = export_nav2(make_planner("mppi"), distro="jazzy")
    assert follow_path(disc)["CostCritic"]["consider_footprint"] is False


# ----------------------------------------------- MPPI with a footprint polygon (issue 20)
POLYGON_MPPI = """
controller_server:
  ros__parameters:
    controller_frequency: 20.0
    FollowPath:
      plugin: nav2_mppi_controller::MPPIController
      vx_max: 0.6
      vx_min: 0.0
      wz_max: 1.2
      critics: [CostCritic, GoalCritic]
      CostCritic: {{cost_weight: 3.81, consider_footprint: {consider}}}
      GoalCritic: {{cost_weight: 5.0}}
local_costmap:
  local_costmap:
    ros__parameters:
      footprint: "[[0.3, 0.2], [0.3, -0.2], [-0.3, -0.2], [-0.3, 0.2]]"
      footprint_padding: 0.05
"""


def test_mppi_import_keeps_a_footprint_polygon(tmp_path, monkeypatch):
    result = import_nav2_text(POLYGON_MPPI.format(consider="true"))
    assert result.unmapped == []
    assert any("CostCritic.consider_footprint: true: the footprint polygon is checked" in line
               for line in result.ignored)
    assert result.robot["footprint"] == [[0.3, 0.2], [0.3, -0.2], [-0.3, -0.2], [-0.3, 0.2]]
    assert result.robot["footprint_padding"] == 0.05
    assert result.preset["robot"] == "nav2-followpath-robot.yaml"  # written beside it
    monkeypatch.chdir(tmp_path.parent)  # the robot file is found beside the preset
    planner = planner_of(result, tmp_path)
    footprint = planner.footprint
    assert not footprint.is_disc
    # padded by hand: 0.3 + 0.05 by 0.2 + 0.05; inscribed 0.25, circumscribed hypot(.35, .25)
    np.testing.assert_allclose(np.sort(np.abs(footprint.vertices), axis=0),
                               [[0.35, 0.25]] * 4)
    assert footprint.inscribed == pytest.approx(0.25)
    assert footprint.radius == pytest.approx(np.hypot(0.35, 0.25))
    assert (planner.params.v_max, planner.params.yaw_rate_max, planner.params.dt) == (
        0.6, 1.2, 0.05)
    # export writes it back: the polygon, its padding, CostCritic checking the footprint
    tree, lost = export_nav2(planner, distro="jazzy")
    costmap = tree["local_costmap"]["local_costmap"]["ros__parameters"]
    assert yaml.safe_load(costmap["footprint"]) == result.robot["footprint"]
    assert costmap["footprint_padding"] == 0.05 and "robot_radius" not in costmap
    assert follow_path(tree)["CostCritic"]["consider_footprint"] is True
    # and import(export) is the same planner (a fixed point of the round trip)
    source = tmp_path / "exported.yaml"
    source.write_text(yaml.safe_dump(tree))
    again = planner_of(import_nav2(source), tmp_path / "again")
    assert again.params == planner.params and again.settings == planner.settings
    assert again.terms == planner.terms
    np.testing.assert_array_equal(again.footprint.vertices, footprint.vertices)
    assert export_nav2(again, distro="jazzy")[0] == tree


def test_mppi_import_names_a_centre_check_of_a_polygon_robot():
    result = import_nav2_text(POLYGON_MPPI.format(consider="false"))
    assert any("consider_footprint: false with a footprint polygon" in line
               for line in result.unmapped)
    with pytest.raises(BridgeError, match="consider_footprint"):
        result.check_strict("polygon.yaml")


@pytest.mark.parametrize("distro", ["humble", "rolling"])
def test_mppi_on_jackal_round_trips_through_nav2(tmp_path, distro):
    planner = make_planner("mppi", robot="jackal-barn")
    tree, lost = export_nav2(planner, distro=distro)
    assert lost == []
    source = tmp_path / "exported.yaml"
    source.write_text(yaml.safe_dump(tree))
    result = import_nav2(source)
    assert result.unmapped == []
    back = planner_of(result, tmp_path)
    assert back.params == planner.params and back.settings == planner.settings
    assert back.terms == planner.terms
    assert back.robot.footprint == load_robot("jackal-barn").footprint
    assert back.robot.footprint_padding == 0.1
    np.testing.assert_array_equal(back.footprint.vertices, planner.footprint.vertices)


# ------------------------------------- critics not in the list, none mapped: one helper
def test_both_importers_share_the_critics_list_check():
    from mcdwa.bridge.common import ImportResult, Tree, check_listed_critics

    dwb = """
controller_server:
  ros__parameters:
    FollowPath:
      plugin: dwb_core::DWBLocalPlanner
      max_vel_x: 0.5
      max_vel_theta: 1.0
      acc_lim_x: 2.5
      acc_lim_theta: 3.2
      critics: [{critics}]
      PathDist.scale: 32.0
      BaseObstacle.scale: 0.02
      Custom.gain: 2.0
local_costmap: {{local_costmap: {{ros__parameters: {{robot_radius: 0.3}}}}}}
"""
    result = import_nav2_text(dwb.format(critics="PathDist"))
    assert [line for line in result.ignored if "not in the critics list" in line] == [
        "controller_server.ros__parameters.FollowPath.BaseObstacle.scale: BaseObstacle is "
        "not in the critics list",
        "controller_server.ros__parameters.FollowPath.Custom.gain: Custom is not in the "
        "critics list"]  # DWB: any Name.option key is a critic's
    with pytest.raises(BridgeError, match=r"FollowPath.critics: none of the critics maps to "
                                          r"a term; mapped: Oscillation, BaseObstacle"):
        import_nav2_text(dwb.format(critics="RotateToGoal"))
    mppi = """
controller_server:
  ros__parameters:
    FollowPath:
      plugin: nav2_mppi_controller::MPPIController
      critics: [{critics}]
      GoalCritic: {{cost_weight: 5.0}}
      TwirlingCritic: {{cost_weight: 10.0}}
      TrajectoryVisualizer: {{trajectory_step: 5}}
local_costmap: {{local_costmap: {{ros__parameters: {{robot_radius: 0.3}}}}}}
"""
    result = import_nav2_text(mppi.format(critics="GoalCritic"))
    assert [line for line in result.ignored if "not in the critics list" in line] == [
        "controller_server.ros__parameters.FollowPath.TwirlingCritic.cost_weight: "
        "TwirlingCritic is not in the critics list"]  # MPPI: only a critic's keys
    assert any("TrajectoryVisualizer.trajectory_step: visualisation" in line
               for line in result.ignored)
    with pytest.raises(BridgeError, match=r"FollowPath.critics: none of the critics maps to "
                                          r"a term; mapped: ConstraintCritic, CostCritic"):
        import_nav2_text(mppi.format(critics="RotateCritic"))
    # the helper itself: what it names, what it returns as read
    flat = Tree({"A.x": 1, "B.y": 2, "C.z": 3, "plain": 4}, "block", "file.yaml")
    out = ImportResult(preset={}, robot={})
    assert check_listed_critics(flat, ["A", "B"], ["A"], terms=[{}], result=out) == {"B.y"}
    assert out.ignored == ["block.B.y: B is not in the critics list"]
    assert check_listed_critics(flat, ["A", "B"], ["A"], terms=[{}], result=out,
                                any_critic=True) == {"B.y", "C.z"}
    with pytest.raises(BridgeError, match="file.yaml: block.critics: none of the critics "
                                          "maps to a term; mapped: A, B"):
        check_listed_critics(flat, ["A", "B"], ["A"], terms=[], result=out)
