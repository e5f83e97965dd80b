"""Nav2 parameter files in and out: DWB (``dwb_core::DWBLocalPlanner``) controllers (MPPI:
:mod:`mcdwa.bridge.nav2_mppi`, dispatched from here by the plugin / the planner's family).

Import reads ``controller_server.ros__parameters.<controller>`` (the plugin, the
trajectory generator's samples and horizon, the kinematics, the critics with their
``<Critic>.scale`` and options), ``controller_frequency``, and the local costmap
(``local_costmap.local_costmap.ros__parameters``: resolution, rolling-window size,
``robot_radius`` or ``footprint`` + ``footprint_padding``, the inflation layer). It gives
a preset plus a robot profile, and names every value it cannot map
(:class:`~mcdwa.bridge.common.ImportResult`).

Export writes the same keys at the same nesting, as Nav2's bringup files use them
(``nav2_bringup/params/nav2_params.yaml``; the DWB keys are the same in Humble, Jazzy and
Kilted). Only presets made of terms with a faithful DWB critic are exported
(:data:`DWB_CRITICS`); MC-DWA, E-DWA and the classic DWA terms have none
(docs/DECISIONS.md, "Nav2 and move_base bridge").
"""

from __future__ import annotations

import os
from typing import Any

from mcdwa.bridge.common import (
    BridgeError,
    ImportResult,
    Tree,
    check_listed_critics,
    parse_tree,
    read_tree,
)
from mcdwa.bridge.nav2_mppi import DISTROS as MPPI_DISTROS
from mcdwa.bridge.nav2_mppi import export_mppi, import_mppi
from mcdwa.dwa.params import WEIGHT_RANGE, Params

DWB_PLUGIN = "dwb_core::DWBLocalPlanner"
MPPI_PLUGIN = "nav2_mppi_controller::MPPIController"
INFLATION_PLUGIN = "nav2_costmap_2d::InflationLayer"
DISTROS = MPPI_DISTROS  # humble, jazzy, kilted and rolling (DWB's keys are the same in all)
PATH_SPACING = 0.1  # m: the global path's point spacing on the bundled maps (A* resampling)
# Nav2's defaults where a file leaves a key out (dwb_critics, nav2_costmap_2d sources)
DEFAULT_FORWARD_POINT = 0.325  # m: PathAlign / GoalAlign forward_point_distance
DEFAULT_RESOLUTION = 0.05  # m: costmap resolution
DEFAULT_WINDOW = 5.0  # m: rolling local costmap width and height
DEFAULT_INFLATION = (0.55, 10.0)  # inflation_radius m, cost_scaling_factor 1/m
OSCILLATION_OPTIONS = {"oscillation_reset_dist": 0.05, "oscillation_reset_angle": 0.2,
                       "oscillation_reset_time": -1.0, "x_only_threshold": 0.05}

#: DWB critic -> our term (the faithful mappings); the options each reads are below.
DWB_CRITICS = {"Oscillation": "oscillation", "BaseObstacle": "obstacle_cost",
               "GoalAlign": "goal_align", "PathAlign": "path_align",
               "PathDist": "path_distance", "GoalDist": "goal_distance"}
TERM_CRITICS = {term: critic for critic, term in DWB_CRITICS.items()}
UNMAPPED_CRITICS = {
    "RotateToGoal": "rotates in place to a goal pose's yaw within the goal tolerance; the "
                    "tasks here end at a position, and no term does this",
}
# keys of the controller that are not part of the local planner's decision here
IGNORED_KEYS = {
    "plugin": "", "debug_trajectory_details": "visualisation",
    "publish_evaluation": "visualisation", "publish_global_plan": "visualisation",
    "publish_transformed_plan": "visualisation", "publish_local_plan": "visualisation",
    "publish_trajectories": "visualisation", "publish_cost_grid_pc": "visualisation",
    "marker_lifetime": "visualisation", "transform_tolerance": "TF timing",
    "xy_goal_tolerance": "the goal checker's (the navigator's)",
    "trans_stopped_velocity": "the goal checker's stopped test",
    "rot_stopped_velocity": "the goal checker's stopped test",
    "short_circuit_trajectory_evaluation": "speed only: a trajectory already worse than the "
                                           "best is not scored further",
    "stateful": "the goal checker's", "prune_plan": "plan pruning (the local path segment "
                                                    "is taken from the robot on)",
    "prune_distance": "plan pruning", "forward_prune_distance": "plan pruning",
    "linear_granularity": "trajectory point spacing (rollouts step at the control period)",
    "angular_granularity": "trajectory point spacing (rollouts step at the control period)",
    "time_granularity": "trajectory point spacing", "discretize_by_time": "trajectory point "
                                                                        "spacing",
    "include_last_point": "trajectory point spacing",
    "min_vel_y": "", "max_vel_y": "", "acc_lim_y": "", "decel_lim_y": "", "vy_samples": "",
    "min_speed_theta": "", "min_speed_xy": "", "max_speed_xy": "",
}


# ------------------------------------------------------------------------ import
def import_nav2(source: str | os.PathLike, *, controller: str = "FollowPath",
                name: str | None = None) -> ImportResult:
    """A preset and a robot profile from a Nav2 params file.

    Raises
    ------
    BridgeError
        Not YAML, no ``controller_server.ros__parameters.<controller>``, an unknown plugin,
        a wrong type or an out-of-range value (the message names the YAML path).
    """
    tree, label = read_tree(source)
    return import_nav2_tree(tree, label, controller=controller, name=name)


def import_nav2_text(text: str, *, source: str = "<string>", controller: str = "FollowPath",
                     name: str | None = None) -> ImportResult:
    return import_nav2_tree(parse_tree(text, source), source, controller=controller, name=name)


def import_nav2_tree(tree: Any, source: str, *, controller: str = "FollowPath",
                     name: str | None = None) -> ImportResult:
    if not isinstance(tree, dict):
        raise BridgeError(f"{source}: a Nav2 params file is a mapping with a "
                          f"controller_server, got {type(tree).__name__}")
    root = Tree(tree, "", source)
    server = root.child("controller_server").child("ros__parameters")
    plan = server.child(controller, required=False)
    if plan is None:
        controllers = [k for k, v in server.data.items()
                       if isinstance(v, dict) and "plugin" in v]
        raise BridgeError(f"{source}: no {server.where(controller)}; the controllers of this "
                          f"file: {', '.join(controllers) or 'none'} (--controller NAME)")
    plugin = plan.text("plugin")
    if plugin not in (DWB_PLUGIN, MPPI_PLUGIN):
        raise BridgeError(f"{source}: {plan.where('plugin')}: unknown plugin {plugin!r}; known: "
                          f"{DWB_PLUGIN}, {MPPI_PLUGIN}")
    costmap = _local_costmap(root)
    name = name or f"nav2-{controller.lower()}"
    if plugin == MPPI_PLUGIN:
        return import_mppi(root, server, plan, costmap, controller=controller, name=name,
                           source=source)
    result = ImportResult(preset={}, robot={})
    result.robot = _dwb_robot(server, plan, costmap, name, source, result)
    result.preset = {
        "name": name,
        "description": f"imported from {os.path.basename(source)} ({controller}, {DWB_PLUGIN})",
        "robot": f"{name}-robot.yaml",
        "params": {"horizon": plan.number("sim_time", 1.7, lo=0.3, hi=10.0),
                   "v_samples": int(plan.number("vx_samples", 20, lo=1, hi=200)),
                   "yaw_rate_samples": int(plan.number("vtheta_samples", 20, lo=1, hi=400)),
                   "normalization": "none", "collision_horizon": "full",
                   "path_points": _path_points(costmap)},
        "terms": _dwb_terms(plan, costmap, result),
        "weight_rule": None,
    }
    for key in plan.data:
        if "." in key or key in _READ_KEYS or key in plan.strings("critics"):
            continue
        why = IGNORED_KEYS.get(key)
        if why is None:
            result.unmapped.append(f"{plan.where(key)}: not a DWB key this bridge knows")
        elif why:
            result.ignored.append(f"{plan.where(key)}: {why}")
    return result


_READ_KEYS = {"plugin", "critics", "sim_time", "vx_samples", "vtheta_samples", "min_vel_x",
              "max_vel_x", "max_vel_theta", "acc_lim_x", "acc_lim_theta", "decel_lim_x",
              "decel_lim_theta", "min_vel_y", "max_vel_y", "acc_lim_y", "decel_lim_y",
              "vy_samples", "min_speed_xy", "max_speed_xy", "min_speed_theta",
              *OSCILLATION_OPTIONS}


def _local_costmap(root: Tree) -> Tree | None:
    local = root.child("local_costmap", required=False)
    local = local.child("local_costmap", required=False) if local is not None else None
    return local.child("ros__parameters", required=False) if local is not None else None


def _dwb_robot(server: Tree, plan: Tree, costmap: Tree | None, name: str, source: str,
               result: ImportResult) -> dict[str, Any]:
    frequency = server.number("controller_frequency", 20.0, lo=1.0, hi=100.0)
    v_max = plan.number("max_vel_x", lo=0.0, hi=5.0)
    speed_cap = plan.number("max_speed_xy", 0.0, lo=0.0, hi=5.0)
    if 0.0 < speed_cap < v_max:
        result.unmapped.append(f"{plan.where('max_speed_xy')}: {speed_cap} caps |v| below "
                               f"max_vel_x {v_max}; v_max is set to it")
        v_max = speed_cap
    w_max = plan.number("max_vel_theta", lo=0.0, hi=6.0)
    accel = plan.number("acc_lim_x", lo=0.01, hi=10.0)
    yaw_accel = plan.number("acc_lim_theta", lo=0.01, hi=20.0)
    for key, limit in (("decel_lim_x", accel), ("decel_lim_theta", yaw_accel)):
        if plan.has(key) and abs(plan.number(key, lo=-100.0, hi=100.0)) != limit:
            result.unmapped.append(f"{plan.where(key)}: braking differs from acceleration; "
                                   "here one limit serves both")
    for key in ("max_vel_y", "min_vel_y"):
        if plan.number(key, 0.0, lo=-5.0, hi=5.0) != 0.0:
            result.unmapped.append(f"{plan.where(key)}: a holonomic robot; the motion model "
                                   "here is a unicycle")
    for key in ("min_speed_xy", "min_speed_theta"):
        if plan.number(key, 0.0, lo=0.0, hi=5.0) > 0.0:
            result.unmapped.append(f"{plan.where(key)}: a minimum speed norm; not modelled")
    robot: dict[str, Any] = {
        "name": f"{name}-robot",
        "description": f"robot of {os.path.basename(source)} (controller_server, local_costmap)",
        "reference": os.path.basename(source),
        "dt": 1.0 / frequency,
        "v_min": plan.number("min_vel_x", 0.0, lo=-2.0, hi=5.0),
        "v_max": v_max, "yaw_rate_min": -w_max, "yaw_rate_max": w_max,
        "accel_max": accel, "yaw_accel_max": yaw_accel,
        "lateral_accel_max": Params().lateral_accel_max,
        "safety_margin": 0.0,
    }
    result.ignored.append("lateral_accel_max: no Nav2 key; Table I's value (Eq. 15 is off in "
                          "DWB presets)")
    if costmap is not None and costmap.has("footprint"):
        robot["footprint"] = costmap.footprint("footprint")
        robot["footprint_padding"] = costmap.number("footprint_padding", 0.01, lo=0.0, hi=1.0)
    elif costmap is not None and costmap.has("robot_radius"):
        robot["robot_radius"] = costmap.number("robot_radius", lo=0.01, hi=5.0)
    else:
        raise BridgeError(f"{source}: no local_costmap.local_costmap.ros__parameters."
                          "robot_radius or footprint: the robot's size")
    return robot


def _inflation(costmap: Tree | None) -> tuple[float, float]:
    if costmap is None:
        return DEFAULT_INFLATION
    for key, value in costmap.data.items():
        if isinstance(value, dict) and value.get("plugin") == INFLATION_PLUGIN:
            layer = costmap.child(key)
            return (layer.number("inflation_radius", DEFAULT_INFLATION[0], lo=0.0, hi=10.0),
                    layer.number("cost_scaling_factor", DEFAULT_INFLATION[1], lo=0.0, hi=100.0))
    return DEFAULT_INFLATION


def _resolution(costmap: Tree | None) -> float:
    if costmap is None:
        return DEFAULT_RESOLUTION
    return costmap.number("resolution", DEFAULT_RESOLUTION, lo=1e-3, hi=10.0)


def _path_points(costmap: Tree | None) -> int:
    """The local goal is where the plan leaves the rolling local costmap: half its smaller
    side ahead, in global-path points."""
    width = height = DEFAULT_WINDOW
    if costmap is not None:
        width = costmap.number("width", DEFAULT_WINDOW, lo=0.5, hi=100.0)
        height = costmap.number("height", DEFAULT_WINDOW, lo=0.5, hi=100.0)
    return max(2, round(min(width, height) / 2 / PATH_SPACING))


def _dwb_terms(plan: Tree, costmap: Tree | None, result: ImportResult) -> list[dict]:
    lo, hi = WEIGHT_RANGE
    cell = _resolution(costmap)
    radius, scaling = _inflation(costmap)
    terms = []
    for critic in plan.strings("critics"):
        if critic in UNMAPPED_CRITICS or critic not in DWB_CRITICS:
            why = UNMAPPED_CRITICS.get(critic, "not implemented here")
            result.unmapped.append(f"{plan.where('critics')}: {critic}: {why}")
            continue
        weight = plan.number(f"{critic}.scale", 1.0, lo=lo, hi=hi)
        term = DWB_CRITICS[critic]
        if term == "oscillation":
            # searchAndGetParam: the critic's namespace first, then the controller's
            options = {key: plan.number(f"{critic}.{key}", plan.number(key, default, lo=-1.0,
                                                                      hi=3600.0),
                                        lo=-1.0, hi=3600.0)
                       for key, default in OSCILLATION_OPTIONS.items()}
        elif term == "obstacle_cost":
            summed = plan.flag(f"{critic}.sum_scores", False)
            options = {"inflation_radius": radius, "cost_scaling_factor": scaling,
                       "aggregation": "sum" if summed else "last"}
        elif term in ("goal_align", "path_align"):
            options = {"cell_size": cell, "goal_source": "path_lookahead",
                       "forward_point_distance": plan.number(
                           f"{critic}.forward_point_distance", DEFAULT_FORWARD_POINT,
                           lo=0.0, hi=5.0)}
        elif term == "goal_distance":
            options = {"cell_size": cell, "goal_source": "path_lookahead"}
        else:
            options = {"cell_size": cell}
        terms.append({"term": term, "weight": weight, "options": options})
        for key in plan.data:
            known = {"scale", "sum_scores", "forward_point_distance", *OSCILLATION_OPTIONS}
            if key.startswith(f"{critic}.") and key.split(".", 1)[1] not in known:
                result.unmapped.append(f"{plan.where(key)}: an option of {critic} not mapped")
    check_listed_critics(plan, DWB_CRITICS, plan.strings("critics"), terms=terms,
                         result=result, any_critic=True)
    return terms


# ------------------------------------------------------------------------ export
def export_nav2(planner: Any, *, controller: str = "FollowPath",
                distro: str = "humble") -> tuple[dict[str, Any], list[str]]:
    """A Nav2 params fragment for ``planner`` (a DWB-shaped preset, or an MPPI planner:
    :func:`mcdwa.bridge.nav2_mppi.export_mppi`) and the values it loses.

    Returns
    -------
    tree : dict
        ``controller_server`` (the plugin, kinematics, samples, horizon, critics with their
        scales and options, ``controller_frequency``) and ``local_costmap`` (resolution,
        window, robot size, inflation layer).
    lost : list of str
        Values with no Nav2 key (``safety_margin``, an asymmetric yaw-rate range, ...).

    Raises
    ------
    BridgeError
        A distro not in :data:`DISTROS`, or a planner Nav2 has no plugin for (a term with no
        DWB critic, normalised terms, Fox's collision horizon).
    """
    if distro not in DISTROS:
        raise BridgeError(f"--distro {distro!r}: expected one of {', '.join(DISTROS)}")
    if getattr(planner, "family", "dwa") == "mppi":
        return export_mppi(planner, controller=controller, distro=distro)
    p = planner.params
    other = [use.term for use in planner.terms if use.term not in TERM_CRITICS]
    problems = ([f"terms {', '.join(other)} have no faithful DWB critic"] if other else [])
    if p.normalization != "none":
        problems.append(f"normalization {p.normalization!r} (DWB sums raw scaled costs)")
    if p.collision_horizon != "full":
        problems.append("collision_horizon 'stopping' (DWB rejects any contact on the "
                        "trajectory)")
    if planner.weight_rule is not None:
        problems.append(f"weight rule {planner.weight_rule!r}")
    if problems:
        raise BridgeError(f"planner {planner.name}: Nav2 has no plugin for it: "
                          + "; ".join(problems) + ". Only DWB-shaped presets (dwb and its "
                          "tuned variants) and MPPI presets export to Nav2; see "
                          "docs/DECISIONS.md")
    lost = []
    if p.yaw_rate_min != -p.yaw_rate_max:
        lost.append(f"yaw_rate_min {p.yaw_rate_min}: DWB samples ±max_vel_theta")
    if p.safety_margin:
        lost.append(f"safety_margin {p.safety_margin} m: no Nav2 key (DWB checks the "
                    "footprint itself)")
    if p.use_lateral_limit:
        lost.append("use_lateral_limit: DWB has no lateral-acceleration limit")
    follow: dict[str, Any] = {
        "plugin": DWB_PLUGIN,
        "min_vel_x": p.v_min, "min_vel_y": 0.0, "max_vel_x": p.v_max, "max_vel_y": 0.0,
        "max_vel_theta": p.yaw_rate_max, "min_speed_xy": 0.0, "max_speed_xy": p.v_max,
        "min_speed_theta": 0.0,
        "acc_lim_x": p.accel_max, "acc_lim_y": 0.0, "acc_lim_theta": p.yaw_accel_max,
        "decel_lim_x": -p.accel_max, "decel_lim_y": 0.0, "decel_lim_theta": -p.yaw_accel_max,
        "vx_samples": p.v_samples, "vy_samples": 1, "vtheta_samples": p.yaw_rate_samples,
        "sim_time": p.horizon,
        "critics": [TERM_CRITICS[use.term] for use in planner.terms],
    }
    cell, inflation = DEFAULT_RESOLUTION, None
    for use in planner.terms:
        critic, options = TERM_CRITICS[use.term], use.options
        follow[f"{critic}.scale"] = float(use.weight)
        if use.term == "oscillation":
            follow.update({f"{critic}.{key}": float(options[key]) for key, default
                           in OSCILLATION_OPTIONS.items() if options[key] != default})
        elif use.term == "obstacle_cost":
            if options["aggregation"] == "max":
                raise BridgeError(f"planner {planner.name}: obstacle_cost aggregation 'max' "
                                  "is base_local_planner's; DWB's BaseObstacle takes the last "
                                  "pose or the sum (export move-base instead)")
            if options["aggregation"] == "sum":
                follow[f"{critic}.sum_scores"] = True
            inflation = (options["inflation_radius"], options["cost_scaling_factor"])
        if use.term in ("goal_align", "path_align"):
            follow[f"{critic}.forward_point_distance"] = float(options["forward_point_distance"])
        if "cell_size" in options:
            cell = options["cell_size"]
        if options.get("goal_source", "path_lookahead") != "path_lookahead" \
                and use.term != "oscillation":
            lost.append(f"{use.term}.goal_source {options['goal_source']!r}: DWB aims at the "
                        "plan's last pose in the local costmap")
    exact = 2 * p.path_points * PATH_SPACING  # m: the local goal is half the window ahead
    window = max(1, round(exact))  # Nav2 declares the costmap's width and height as ints
    if abs(window - exact) > 1e-9:
        lost.append(f"path_points {p.path_points}: the local costmap is {window} m wide (an "
                    f"integer), so the local goal is {window / 2} m ahead, not {exact / 2} m")
    costmap: dict[str, Any] = {"width": window, "height": window, "resolution": cell,
                               "plugins": ["inflation_layer"],
                               "inflation_layer": {"plugin": INFLATION_PLUGIN,
                                                   "inflation_radius": (inflation or
                                                                        DEFAULT_INFLATION)[0],
                                                   "cost_scaling_factor": (inflation or
                                                                           DEFAULT_INFLATION)[1]}}
    robot = planner.robot
    if robot is not None and robot.footprint is not None:
        costmap["footprint"] = str([list(point) for point in robot.footprint])
        costmap["footprint_padding"] = robot.footprint_padding
    else:
        costmap["robot_radius"] = p.robot_radius
    tree = {"controller_server": {"ros__parameters": {
        "controller_frequency": round(1.0 / p.dt, 6), controller: follow}},
        "local_costmap": {"local_costmap": {"ros__parameters": costmap}}}
    return tree, lost
