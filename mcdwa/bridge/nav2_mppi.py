"""Nav2 parameter files in and out: MPPI (``nav2_mppi_controller::MPPIController``).

Import reads ``controller_server.ros__parameters.<controller>`` (the optimizer's settings,
the velocity and acceleration limits, the motion model, the critics with their
``cost_weight`` / ``cost_power`` / options), ``controller_frequency``, the plan length
(``prune_distance``: the controller's own up to Kilted, the controller server's
``PathHandler`` after it) and the local costmap (``robot_radius`` or ``footprint``, the
inflation layer the Cost and Obstacles critics read). It gives an ``mppi``-family preset
plus a robot profile, and names every value it cannot map. A disc robot (``robot_radius``)
gives a self-contained preset (the robot's limits in its ``params``, as the shipped
:mod:`mcdwa.mppi` presets keep them); a ``footprint`` polygon gives a preset that names
its profile (``robot: <name>-robot.yaml``, the polygon and its padding), as DWB's does.

Export writes the keys, types and nesting of Nav2's own files for the chosen distro
(:data:`DISTROS`): in Humble, Jazzy and Kilted ``motion_model`` is the model's name
(``"DiffDrive"``) and ``prune_distance`` is the controller's; from the release after
Kilted (``rolling``, the bringup file of the fixtures) ``motion_model`` names a plugin
group (``motion_model: "diff_drive"`` + ``diff_drive.plugin: "mppi::DiffDriveMotionModel"``)
and the plan is pruned by ``controller_server.PathHandler`` (docs/DECISIONS.md, "Nav2 and
move_base bridge: MPPI").
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from typing import Any

from mcdwa.bridge.common import BridgeError, ImportResult, Tree, check_listed_critics
from mcdwa.dwa.params import WEIGHT_RANGE, ParameterError, Params
from mcdwa.dwa.registry import get_term

MPPI_PLUGIN = "nav2_mppi_controller::MPPIController"
INFLATION_PLUGIN = "nav2_costmap_2d::InflationLayer"
PATH_HANDLER_PLUGIN = "nav2_controller::FeasiblePathHandler"
#: the distros an export can target; ``rolling`` is the form after Kilted (main)
DISTROS = ("humble", "jazzy", "kilted", "rolling")
#: motion_model as the model's name (Optimizer::setMotionModel up to Kilted)
LEGACY_MODELS = {"DiffDrive": "diff", "Omni": "omni", "Ackermann": "ackermann"}
#: motion_model as a plugin group (after Kilted): the group's ``plugin`` value
PLUGIN_MODELS = {"mppi::DiffDriveMotionModel": "diff", "mppi::OmniMotionModel": "omni",
                 "mppi::AckermannMotionModel": "ackermann"}
DEFAULT_INFLATION = (0.55, 10.0)  # costmap_2d's inflation_radius m, cost_scaling_factor 1/m
DEFAULT_COSTMAP_SIDE = 3  # m: the bringup local costmap (an int, as Nav2 declares it)

#: Nav2 critic class -> our term key
CRITICS = {"ConstraintCritic": "mppi_constraint", "CostCritic": "mppi_cost",
           "ObstaclesCritic": "mppi_obstacles", "GoalCritic": "mppi_goal",
           "GoalAngleCritic": "mppi_goal_angle", "PathAlignCritic": "mppi_path_align",
           "PathFollowCritic": "mppi_path_follow", "PathAngleCritic": "mppi_path_angle",
           "PreferForwardCritic": "mppi_prefer_forward", "TwirlingCritic": "mppi_twirling"}
TERM_CRITICS = {term: critic for critic, term in CRITICS.items()}
#: our critic options that come from elsewhere in the file, not the critic's namespace
COSTMAP_OPTIONS = ("inflation_radius", "cost_scaling_factor")
DERIVED_OPTIONS = {"mppi_twirling": ("xy_goal_tolerance",)}  # the goal checker's
#: our options Nav2's README does not list (constants in its code): exported only when set
UNDOCUMENTED_OPTIONS = {"mppi_path_align": ("occupancy_check_min_distance",)}
#: Nav2 critic keys without an option here, and their value that changes nothing
NEUTRAL_CRITIC_KEYS = {"enabled": True, "consider_footprint": False,
                       "use_path_orientations": False, "symmetric_yaw_tolerance": False,
                       "inflation_layer_name": None}
#: the critics with ``consider_footprint`` (their collision check follows the robot here)
FOOTPRINT_CRITICS = ("CostCritic", "ObstaclesCritic")
#: the Nav2 type of each option (what the bringup file writes): int or float
INT_OPTIONS = {"cost_power", "near_collision_cost", "trajectory_point_step",
               "offset_from_furthest", "mode"}

#: our MPPISettings field -> Nav2 key (same names), with the Nav2 type
SETTINGS_KEYS = {"time_steps": int, "model_dt": float, "batch_size": int,
                 "iteration_count": int, "temperature": float, "gamma": float,
                 "vx_std": float, "wz_std": float, "retry_attempt_limit": int}
SETTINGS_LIMITS = {"time_steps": (2, 2000), "model_dt": (1e-4, 1.0),
                   "batch_size": (1, 100000), "iteration_count": (1, 100),
                   "temperature": (1e-9, 1e6), "gamma": (0.0, 1e6), "vx_std": (1e-9, 10.0),
                   "wz_std": (1e-9, 20.0), "retry_attempt_limit": (0, 10)}
#: keys of the controller that are not the local planner's decision here (and why)
IGNORED_KEYS = {
    "plugin": "", "visualize": "visualisation", "publish_optimal_trajectory": "visualisation",
    "publish_critics_stats": "visualisation", "critic_index_to_visualize": "visualisation",
    "TrajectoryVisualizer": "visualisation", "transform_tolerance": "TF timing",
    "max_robot_pose_search_dist": "plan handling (the local plan starts at the robot)",
    "enforce_path_inversion": "plan handling (the plans here have no cusps)",
    "inversion_xy_tolerance": "plan handling", "inversion_yaw_tolerance": "plan handling",
    "regenerate_noises": "noise is drawn afresh every cycle here (regenerate_noises: true)",
    "vy_std": "holonomic only (the diff-drive model samples no vy)",
    "vy_max": "holonomic only (the diff-drive model samples no vy)",
    "ay_max": "holonomic only (the diff-drive model samples no vy)",
    "ay_min": "holonomic only (the diff-drive model samples no vy)",
}
#: keys whose neutral value changes nothing; any other value is not mapped
NEUTRAL_KEYS = {"open_loop": (False, "the initial state from the last command, not odometry"),
                "model_delay_vx": (0.0, "actuation delay compensation"),
                "model_delay_vy": (0.0, "actuation delay compensation"),
                "model_delay_wz": (0.0, "actuation delay compensation")}


def flatten(data: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """A ROS parameter namespace with nested mappings as dotted keys (``CostCritic:
    {cost_weight: 3.81}`` and ``CostCritic.cost_weight: 3.81`` are the same parameter)."""
    out: dict[str, Any] = {}
    for key, value in data.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping) and value:
            out.update(flatten(value, f"{name}."))
        else:
            out[name] = value
    return out


def critic_class(name: str) -> str:
    """A critics-list entry without the ``mppi::critics::`` namespace (critic_manager
    prepends it when it is missing)."""
    return name.removeprefix("mppi::critics::")


# ------------------------------------------------------------------------ import
def import_mppi(root: Tree, server: Tree, plan: Tree, costmap: Tree | None, *, controller: str,
                name: str, source: str) -> ImportResult:
    """The MPPI controller block ``plan`` -> an mppi preset and a robot profile."""
    flat = Tree(flatten(plan.data), plan.path, plan.source)
    result = ImportResult(preset={}, robot={})
    read: set[str] = set()

    def number(key: str, default: float, lo: float, hi: float) -> float:
        read.add(key)
        return flat.number(key, default, lo=lo, hi=hi)

    frequency = server.number("controller_frequency", 20.0, lo=1.0, hi=1000.0)
    mppi: dict[str, Any] = {}
    defaults = {"time_steps": 56, "model_dt": 0.05, "batch_size": 1000, "iteration_count": 1,
                "temperature": 0.3, "gamma": 0.015, "vx_std": 0.2, "wz_std": 0.4,
                "retry_attempt_limit": 1}
    for key, kind in SETTINGS_KEYS.items():
        lo, hi = SETTINGS_LIMITS[key]
        value = number(key, defaults[key], lo, hi)
        if kind is int:
            if value != int(value):
                raise flat.error(key, f"must be an integer, got {value!r}")
            value = int(value)
        mppi[key] = value
    if abs(1.0 / frequency - mppi["model_dt"]) > 1e-6:
        raise BridgeError(f"{source}: {server.where('controller_frequency')}: {frequency} Hz "
                          f"is not 1 / {flat.where('model_dt')} = {1.0 / mppi['model_dt']:g} Hz "
                          "(Nav2's Optimizer::setOffset wants the period equal to model_dt)")
    mppi["prune_distance"] = _prune_distance(server, flat, read)
    _motion_model(flat, read, result)
    v_max = number("vx_max", 0.5, 0.0, 5.0)
    v_min = number("vx_min", -0.35, -5.0, 5.0)
    if v_min > v_max:
        raise flat.error("vx_min", f"{v_min} is above vx_max {v_max}")
    w_max = number("wz_max", 1.9, 0.0, 6.0)
    accel = number("ax_max", 3.0, 0.01, 20.0)
    brake = number("ax_min", -3.0, -20.0, 20.0)
    if abs(brake) != accel:
        result.unmapped.append(f"{flat.where('ax_min')}: braking {brake} differs from ax_max "
                               f"{accel}; here one limit serves both")
    yaw_accel = number("az_max", 3.5, 0.01, 40.0)
    robot: dict[str, Any] = {
        "name": f"{name}-robot",
        "description": f"robot of {os.path.basename(source)} (controller_server, local_costmap)",
        "reference": os.path.basename(source),
        "dt": 1.0 / frequency, "v_min": v_min, "v_max": v_max,
        "yaw_rate_min": -w_max, "yaw_rate_max": w_max,
        "accel_max": accel, "yaw_accel_max": yaw_accel,
        "lateral_accel_max": Params().lateral_accel_max, "safety_margin": 0.0,
    }
    result.ignored.append("lateral_accel_max: no Nav2 key; Table I's value (MPPI has no "
                          "lateral limit)")
    robot_radius = _robot_size(costmap, robot, source)
    result.robot = robot
    params = {"dt": mppi["model_dt"], "horizon": round(mppi["time_steps"] * mppi["model_dt"], 9),
              "v_min": v_min, "v_max": v_max, "yaw_rate_min": -w_max, "yaw_rate_max": w_max,
              "accel_max": accel, "yaw_accel_max": yaw_accel, "robot_radius": robot_radius,
              "safety_margin": 0.0}
    try:
        Params().replace(**params)
    except ParameterError as exc:
        raise BridgeError(f"{source}: {plan.path}: {exc}") from None
    polygon = "footprint" in robot
    terms = _critics(flat, costmap, read, result, polygon=polygon)
    result.preset = {
        "name": name,
        "description": f"imported from {os.path.basename(source)} ({controller}, "
                       f"{MPPI_PLUGIN})",
        "family": "mppi", "params": params, "mppi": mppi, "terms": terms,
    }
    if polygon:  # the footprint lives in the profile: the preset names it, as DWB's does
        result.preset = {"name": name, "description": result.preset["description"],
                         "family": "mppi", "robot": f"{name}-robot.yaml",
                         "params": {"dt": params["dt"], "horizon": params["horizon"]},
                         "mppi": mppi, "terms": terms}
    for key in flat.data:
        if key in read:
            continue
        head = key.split(".", 1)[0]
        why = IGNORED_KEYS.get(key, IGNORED_KEYS.get(head))
        if key in NEUTRAL_KEYS:
            neutral, what = NEUTRAL_KEYS[key]
            if flat.data[key] == neutral:
                result.ignored.append(f"{flat.where(key)}: {neutral!r}: {what} off")
            else:
                result.unmapped.append(f"{flat.where(key)}: {flat.data[key]!r}: {what}; "
                                       "not modelled")
        elif head == "TrajectoryValidator":
            result.unmapped.append(f"{flat.where(key)}: the optimal trajectory validator "
                                   "(a last collision check before the command); no "
                                   "counterpart (the optimizer's own fail check remains)")
        elif why is None:
            result.unmapped.append(f"{flat.where(key)}: not an MPPI key this bridge knows")
        elif why:
            result.ignored.append(f"{flat.where(key)}: {why}")
    return result


def _prune_distance(server: Tree, flat: Tree, read: set[str]) -> float:
    """The plan length ahead: ``<controller>.prune_distance`` (Humble..Kilted) or the
    controller server's path handler's (after Kilted); Nav2's default 1.5 m otherwise."""
    read.add("prune_distance")
    if flat.has("prune_distance"):
        return flat.number("prune_distance", lo=0.01, hi=100.0)
    handlers = server.data.get("path_handler_plugins")
    names = handlers if isinstance(handlers, list) else ["PathHandler"]
    for handler in names:
        node = server.child(str(handler), required=False) if isinstance(handler, str) else None
        if node is not None and node.has("prune_distance"):
            return node.number("prune_distance", lo=0.01, hi=100.0)
    return 1.5


def _motion_model(flat: Tree, read: set[str], result: ImportResult) -> None:
    """``motion_model``: "DiffDrive" (up to Kilted) or a plugin group name whose
    ``<group>.plugin`` is mppi::DiffDriveMotionModel (after Kilted). Both are this unicycle;
    Omni and Ackermann are named as not mapped."""
    read.add("motion_model")
    model = flat.text("motion_model", "DiffDrive")
    kind = LEGACY_MODELS.get(model)
    where = flat.where("motion_model")
    if kind is None:
        plugin_key = f"{model}.plugin"
        if not flat.has(plugin_key):
            raise BridgeError(f"{flat.source}: {where}: {model!r} is neither a model name "
                              f"({', '.join(LEGACY_MODELS)}) nor a plugin group with a "
                              f"{flat.where(plugin_key)}")
        plugin = flat.text(plugin_key)
        read.add(plugin_key)
        kind = PLUGIN_MODELS.get(plugin)
        if kind is None:
            raise flat.error(plugin_key, f"unknown motion model plugin {plugin!r}; known: "
                                         f"{', '.join(PLUGIN_MODELS)}")
        for key in flat.data:
            if key.startswith(f"{model}.") and key != plugin_key:
                read.add(key)
                result.unmapped.append(f"{flat.where(key)}: a motion model option; not "
                                       "modelled")
    if kind != "diff":
        result.unmapped.append(f"{where}: {model!r}: the motion model here is a "
                               "differential-drive unicycle")
    for key in list(flat.data):
        if key.startswith("AckermannConstraints."):
            read.add(key)
            result.unmapped.append(f"{flat.where(key)}: Ackermann's turning radius; not "
                                   "modelled")


def _robot_size(costmap: Tree | None, robot: dict[str, Any], source: str) -> float:
    from mcdwa.dwa.robots import RobotError, load_robot

    if costmap is not None and costmap.has("footprint"):
        robot["footprint"] = costmap.footprint("footprint")
        robot["footprint_padding"] = costmap.number("footprint_padding", 0.01, lo=0.0, hi=1.0)
    elif costmap is not None and costmap.has("robot_radius"):
        robot["robot_radius"] = costmap.number("robot_radius", lo=0.01, hi=5.0)
    else:
        raise BridgeError(f"{source}: no local_costmap.local_costmap.ros__parameters."
                          "robot_radius or footprint: the robot's size")
    try:
        return float(load_robot(dict(robot)).params["robot_radius"])
    except RobotError as exc:
        raise BridgeError(f"{source}: local_costmap: {exc}") from None


def _consider_footprint(flat: Tree, key: str, polygon: bool, result: ImportResult) -> None:
    """CostCritic / ObstaclesCritic ``consider_footprint``: here the check follows the robot
    (a polygon profile is checked as its footprint, a disc by its centre), so the value is
    what this planner does when it matches the robot and named as not modelled otherwise."""
    value = flat.flag(key, False)
    where = flat.where(key)
    if polygon and value:
        result.ignored.append(f"{where}: true: the footprint polygon is checked (what this "
                              "planner does for a polygon robot)")
    elif polygon:
        result.unmapped.append(f"{where}: false with a footprint polygon: Nav2 checks the "
                               "centre's cost only; here a polygon robot is always checked "
                               "as its footprint")
    else:  # a disc: the centre against the inscribed cost is its footprint check
        result.ignored.append(f"{where}: {value!r}: a disc robot (robot_radius), checked by "
                              "its centre, which is its footprint check (what this planner "
                              "does)")


def _inflation(costmap: Tree | None) -> tuple[float, float]:
    if costmap is None:
        return DEFAULT_INFLATION
    found = DEFAULT_INFLATION
    for key, value in costmap.data.items():  # the last inflation layer, as CostCritic
        if isinstance(value, dict) and value.get("plugin") == INFLATION_PLUGIN:
            layer = costmap.child(key)
            found = (layer.number("inflation_radius", DEFAULT_INFLATION[0], lo=0.0, hi=20.0),
                     layer.number("cost_scaling_factor", DEFAULT_INFLATION[1], lo=0.01,
                                  hi=100.0))
    return found


def _critics(flat: Tree, costmap: Tree | None, read: set[str],
             result: ImportResult, *, polygon: bool = False) -> list[dict[str, Any]]:
    lo, hi = WEIGHT_RANGE
    read.add("critics")
    listed = [critic_class(c) for c in flat.strings("critics")]
    radius, scaling = _inflation(costmap)
    terms = []
    for critic in listed:
        for key in flat.data:
            if key.startswith(f"{critic}."):
                read.add(key)
        if critic not in CRITICS:
            result.unmapped.append(f"{flat.where('critics')}: {critic}: not implemented here")
            continue
        if flat.flag(f"{critic}.enabled", True) is False:
            result.ignored.append(f"{flat.where(critic + '.enabled')}: false: the critic is "
                                  "off (left out)")
            continue
        term = get_term(CRITICS[critic])
        if critic == "ObstaclesCritic":  # no cost_weight in Nav2: the term weight is 1
            weight = 1.0
            if flat.has(f"{critic}.cost_weight"):
                result.unmapped.append(f"{flat.where(critic + '.cost_weight')}: "
                                       "ObstaclesCritic has no cost_weight (its weights are "
                                       "critical_weight and repulsion_weight)")
        else:
            weight = flat.number(f"{critic}.cost_weight", term.default_weight, lo=lo, hi=hi)
        names = {option.name for option in term.options}
        options: dict[str, Any] = {}
        for key in [k for k in flat.data if k.startswith(f"{critic}.")]:
            option = key.split(".", 1)[1]
            if option in ("cost_weight", "enabled"):
                continue
            if option in names and option not in COSTMAP_OPTIONS \
                    and option not in DERIVED_OPTIONS.get(term.key, ()):
                value = flat.data[key]
                if isinstance(value, bool) or not isinstance(value, int | float):
                    raise flat.error(key, f"must be a number, got {type(value).__name__} "
                                          f"{value!r}")
                options[option] = value
            elif option == "consider_footprint" and critic in FOOTPRINT_CRITICS:
                _consider_footprint(flat, key, polygon, result)
            elif option in NEUTRAL_CRITIC_KEYS:
                neutral = NEUTRAL_CRITIC_KEYS[option]
                if neutral is None or flat.data[key] == neutral:
                    result.ignored.append(f"{flat.where(key)}: {flat.data[key]!r} (what "
                                          "this planner does)")
                else:
                    result.unmapped.append(f"{flat.where(key)}: {flat.data[key]!r}: not "
                                           "modelled")
            else:
                result.unmapped.append(f"{flat.where(key)}: an option of {critic} not mapped")
        if set(COSTMAP_OPTIONS) <= names:
            options.update(inflation_radius=radius, cost_scaling_factor=scaling)
        try:
            checked = term.check_options(options)
        except ParameterError as exc:
            raise BridgeError(f"{flat.source}: {flat.where(critic)}: {exc}") from None
        terms.append({"term": term.key, "weight": weight,
                      "options": {k: checked[k] for k in options}})
    read |= check_listed_critics(flat, CRITICS, listed, terms=terms, result=result)
    return terms


# ------------------------------------------------------------------------ export
def export_mppi(planner: Any, *, controller: str = "FollowPath",
                distro: str = "jazzy") -> tuple[dict[str, Any], list[str]]:
    """A Nav2 params fragment for an MPPI planner (:class:`mcdwa.mppi.MPPIPlanner`) and the
    values it loses.

    Returns
    -------
    tree : dict
        ``controller_server`` (``controller_frequency``, the controller block with the
        plugin, the optimizer's settings, limits, the motion model in the distro's form, the
        critics; after Kilted also ``PathHandler``) and ``local_costmap`` (window,
        resolution, robot size, inflation layer).
    lost : list of str
        Values with no Nav2 key (``safety_margin``, an asymmetric yaw-rate range, the noise
        seed, ...).
    """
    if distro not in DISTROS:
        raise BridgeError(f"--distro {distro!r}: expected one of {', '.join(DISTROS)}")
    p, s = planner.params, planner.settings
    lost = []
    if p.yaw_rate_min != -p.yaw_rate_max:
        lost.append(f"yaw_rate_min {p.yaw_rate_min}: Nav2's MPPI bounds ω by ±wz_max")
    if p.safety_margin:
        lost.append(f"safety_margin {p.safety_margin} m: no Nav2 key (the costmap's "
                    "inflation is the margin)")
    from mcdwa.mppi.optimizer import MPPISettings

    defaults = MPPISettings()
    for key in ("seed", "path_resolution", "clamp_raw_controls"):
        if getattr(s, key) != getattr(defaults, key):
            lost.append(f"{key} {getattr(s, key)!r}: no Nav2 key")
    follow: dict[str, Any] = {"plugin": MPPI_PLUGIN}
    for key, kind in SETTINGS_KEYS.items():
        if key != "retry_attempt_limit" or s.retry_attempt_limit != defaults.retry_attempt_limit:
            follow[key] = kind(getattr(s, key))
    follow.update({  # no vy_* / ay_*: the diff-drive model does not read them
        "ax_max": float(p.accel_max), "ax_min": -float(p.accel_max),
        "az_max": float(p.yaw_accel_max),
        "vx_max": float(p.v_max), "vx_min": float(p.v_min), "wz_max": float(p.yaw_rate_max),
    })
    if distro == "rolling":
        follow["motion_model"] = "diff_drive"
        follow["diff_drive"] = {"plugin": "mppi::DiffDriveMotionModel"}
    else:
        follow["motion_model"] = "DiffDrive"
        follow["prune_distance"] = float(s.prune_distance)
    follow["critics"] = [TERM_CRITICS[use.term] for use in planner.terms]
    inflation = None
    for use in planner.terms:
        critic = TERM_CRITICS[use.term]
        block: dict[str, Any] = {"enabled": True}
        options = dict(use.options)
        block["cost_power"] = int(options.pop("cost_power", 1))
        if critic != "ObstaclesCritic":
            block["cost_weight"] = float(use.weight)
        elif use.weight != 1.0:
            lost.append(f"{use.term} weight {use.weight}: ObstaclesCritic has no cost_weight "
                        "(scale critical_weight and repulsion_weight instead)")
        if "inflation_radius" in options:
            pair = (options.pop("inflation_radius"), options.pop("cost_scaling_factor"))
            if inflation is not None and pair != inflation:
                lost.append(f"{use.term} inflation {pair}: one inflation layer serves every "
                            f"critic; the costmap keeps {inflation}")
            inflation = inflation or pair
        for key in DERIVED_OPTIONS.get(use.term, ()):
            options.pop(key, None)
        term = get_term(use.term)
        for key in UNDOCUMENTED_OPTIONS.get(use.term, ()):
            if options.get(key) == term.option(key).default:
                options.pop(key)
        if critic in ("CostCritic", "ObstaclesCritic"):  # a polygon robot is checked as one
            block["consider_footprint"] = not planner.footprint.is_disc
        for key, value in options.items():
            block[key] = int(value) if key in INT_OPTIONS else float(value)
        if critic == "PathAlignCritic":
            block["use_path_orientations"] = False
        follow[critic] = block
    server: dict[str, Any] = {"controller_frequency": round(1.0 / p.dt, 6)}
    if distro == "rolling":
        server["path_handler_plugins"] = ["PathHandler"]
        server["PathHandler"] = {"plugin": PATH_HANDLER_PLUGIN,
                                 "prune_distance": float(s.prune_distance)}
    server[controller] = follow
    radius, scaling = inflation or DEFAULT_INFLATION
    side = max(DEFAULT_COSTMAP_SIDE, math.ceil(s.prune_distance))  # bringup: 3 m, 2 m plan
    costmap: dict[str, Any] = {"width": side, "height": side, "resolution": 0.05,
                               "plugins": ["inflation_layer"],
                               "inflation_layer": {"plugin": INFLATION_PLUGIN,
                                                   "cost_scaling_factor": float(scaling),
                                                   "inflation_radius": float(radius)}}
    robot = getattr(planner, "robot", None)
    if robot is not None and getattr(robot, "footprint", None) is not None:
        costmap["footprint"] = str([list(point) for point in robot.footprint])
        costmap["footprint_padding"] = robot.footprint_padding
    else:
        costmap["robot_radius"] = float(p.robot_radius)
    return {"controller_server": {"ros__parameters": server},
            "local_costmap": {"local_costmap": {"ros__parameters": costmap}}}, lost
