"""ROS1 move_base parameter files in and out: base_local_planner's ``TrajectoryPlannerROS``
(and ``DWAPlannerROS``'s shared keys), costmap_common, the local costmap and move_base.

The files are merged as move_base loads them (``move_base_DWA.launch`` in BARN's
jackal_helper: costmap_common into ``local_costmap``, then the local costmap's own file,
base_local_planner's and move_base's at the top level). Cost =
``pdist_scale·path_distance + gdist_scale·goal_distance + occdist_scale·max cost`` in
metres with ``meter_scoring`` (else cells), lowest wins: the ``ros-dwa`` shape.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from mcdwa.bridge.common import BridgeError, ImportResult, Tree, read_tree
from mcdwa.dwa.params import WEIGHT_RANGE, Params
from mcdwa.dwa.planners import Planner

PLANNERS = ("TrajectoryPlannerROS", "DWAPlannerROS")
INFLATION_TYPE = "costmap_2d::InflationLayer"
DEFAULT_INFLATION = (0.55, 10.0)  # costmap_2d's inflation_radius m, cost_scaling_factor 1/m
#: m, costmap_2d's default ``resolution``. base_local_planner's MapGrid re-samples the
#: global plan at the local costmap's resolution (``adjustPlanResolution(global_plan,
#: adjusted, costmap.getResolution())`` in setTargetCells / setLocalGoal), so the local
#: goal half a window ahead is ``window / 2 / resolution`` plan points: ``path_points``.
DEFAULT_RESOLUTION = 0.05
#: move_base keys the navigator reads (recoveries, re-planning); kept in ImportResult.ignored
NAVIGATOR_KEYS = ("controller_patience", "planner_frequency", "planner_patience",
                  "oscillation_timeout", "oscillation_distance", "recovery_behavior_enabled",
                  "clearing_rotation_allowed", "shutdown_costmaps", "max_planning_retries",
                  "conservative_reset_dist")
PLANNER_IGNORED = {
    "holonomic_robot": "", "controller_frequency": "", "sim_granularity":
        "trajectory point spacing (rollouts step at the control period)",
    "angular_sim_granularity": "trajectory point spacing", "publish_cost_grid_pc":
        "visualisation", "meter_scoring": "", "dwa": "",
    "yaw_goal_tolerance": "the navigator's goal checker",
    "xy_goal_tolerance": "the navigator's goal checker",
    "latch_xy_goal_tolerance": "the navigator's goal checker",
    "escape_vel": "the navigator's escape back-up", "escape_reset_dist": "the navigator's "
                                                                         "escape back-up",
    "escape_reset_theta": "the navigator's escape back-up",
    "heading_lookahead": "used only with heading_scoring", "heading_scoring_timestep":
        "used only with heading_scoring", "heading_scoring": "", "simple_attractor": "",
}


def _load(paths: list[Path]) -> tuple[dict[str, Any], str]:
    merged: dict[str, Any] = {}
    for path in paths:
        tree, name = read_tree(path)
        if tree is None:
            continue
        if not isinstance(tree, dict):
            raise BridgeError(f"{name}: a move_base params file is a mapping, got "
                              f"{type(tree).__name__}")
        if path.name.startswith("costmap_common"):  # move_base loads it into both costmaps
            merged.setdefault("local_costmap", {}).update(tree)
            merged.setdefault("global_costmap", {}).update(tree)
        else:
            for key, value in tree.items():
                if isinstance(value, dict) and isinstance(merged.get(key), dict):
                    merged[key].update(value)
                else:
                    merged[key] = value
    return merged, ", ".join(p.name for p in paths)


def import_move_base(sources: str | os.PathLike | list[str | os.PathLike], *,
                     name: str | None = None) -> ImportResult:
    """A preset and a robot profile from move_base's parameter files (a folder or files).

    Raises
    ------
    BridgeError
        Not YAML, no TrajectoryPlannerROS / DWAPlannerROS, a wrong type or an out-of-range
        value (the message names the file and the YAML path).
    """
    items = sources if isinstance(sources, list) else [sources]
    paths: list[Path] = []
    for item in map(Path, items):
        paths.extend(sorted(item.glob("*.yaml")) if item.is_dir() else [item])
    paths.sort(key=lambda p: not p.name.startswith("costmap_common"))  # common first
    if not paths:
        raise BridgeError(f"{', '.join(map(str, items))}: no .yaml parameter files")
    merged, source = _load(paths)
    root = Tree(merged, "", source)
    found = [key for key in PLANNERS if key in merged]
    if not found:
        raise BridgeError(f"{source}: no {' or '.join(PLANNERS)} (base_local_planner's "
                          "parameters)")
    plan = root.child(found[0])
    costmap = root.child("local_costmap", required=False)
    result = ImportResult(preset={}, robot={})
    name = name or "move-base"
    frequency = root.number("controller_frequency",
                            plan.number("controller_frequency", 20.0, lo=1.0, hi=100.0),
                            lo=1.0, hi=100.0)
    result.robot = {
        "name": f"{name}-robot", "reference": source,
        "description": f"robot of {source} ({found[0]}, costmap_common)",
        "dt": 1.0 / frequency,
        # min_vel_x is the slowest *forward* sample: the planner still stops (no valid
        # trajectory) and turns in place, which v_min > 0 would forbid here
        "v_min": 0.0,
        "v_max": plan.number("max_vel_x", 0.5, lo=0.0, hi=5.0),
        "yaw_rate_min": plan.number("min_vel_theta", -1.0, lo=-6.0, hi=0.0),
        "yaw_rate_max": plan.number("max_vel_theta", 1.0, lo=0.0, hi=6.0),
        "accel_max": plan.number("acc_lim_x", 2.5, lo=0.01, hi=10.0),
        "yaw_accel_max": plan.number("acc_lim_theta", 3.2, lo=0.01, hi=20.0),
        "lateral_accel_max": Params().lateral_accel_max, "safety_margin": 0.0,
    }
    result.ignored.append(f"{plan.where('min_vel_x')}: the slowest forward sample; v_min is 0 "
                          "(stopping and turning in place stay allowed)")
    if costmap is not None and costmap.has("footprint"):
        result.robot["footprint"] = costmap.footprint("footprint")
        result.robot["footprint_padding"] = costmap.number("footprint_padding", 0.01,
                                                           lo=0.0, hi=1.0)
    elif costmap is not None and costmap.has("robot_radius"):
        result.robot["robot_radius"] = costmap.number("robot_radius", lo=0.01, hi=5.0)
    else:
        raise BridgeError(f"{source}: no footprint or robot_radius (costmap_common)")
    if plan.flag("holonomic_robot", False):
        result.unmapped.append(f"{plan.where('holonomic_robot')}: the motion model is a "
                               "unicycle")
    for key, why in (("heading_scoring", "scores the heading to the path instead of the "
                                         "distance"),
                     ("simple_attractor", "a straight-line attractor instead of the path")):
        if plan.flag(key, False):
            result.unmapped.append(f"{plan.where(key)}: {why}; not implemented")
    if plan.has("min_in_place_vel_theta"):
        result.unmapped.append(f"{plan.where('min_in_place_vel_theta')}: in-place rotations "
                               "slower than this are not sampled; not modelled")
    if plan.has("oscillation_reset_dist"):
        result.unmapped.append(f"{plan.where('oscillation_reset_dist')}: TrajectoryPlanner's "
                               "own oscillation flags; not modelled")
    resolution = (costmap.number("resolution", DEFAULT_RESOLUTION, lo=1e-3, hi=10.0)
                  if costmap is not None else DEFAULT_RESOLUTION)
    cell = 1.0 if plan.flag("meter_scoring", False) else resolution
    radius, scaling = _inflation(costmap) or DEFAULT_INFLATION
    if costmap is not None:
        for key in ("obstacle_range", "raytrace_range"):
            if costmap.has(key):
                result.ignored.append(f"{costmap.where(key)}: the sensing model's")
    window = min(costmap.number("width", 10.0, lo=0.5, hi=100.0),
                 costmap.number("height", 10.0, lo=0.5, hi=100.0)) if costmap else 10.0
    lo, hi = WEIGHT_RANGE
    result.preset = {
        "name": name,
        "description": f"imported from {source} ({found[0]}, move_base)",
        "robot": f"{name}-robot.yaml",
        "params": {"horizon": plan.number("sim_time", 1.0, lo=0.3, hi=10.0),
                   "v_samples": int(plan.number("vx_samples", 3, lo=1, hi=200)),
                   "yaw_rate_samples": int(plan.number("vtheta_samples", 20, lo=1, hi=400)),
                   "normalization": "none", "collision_horizon": "full",
                   "rollout_model": "constant" if plan.flag("dwa", True) else "ramp",
                   "path_points": max(2, round(window / 2 / resolution))},
        "terms": [
            {"term": "path_distance", "weight": plan.number("pdist_scale", 0.6, lo=lo, hi=hi),
             "options": {"cell_size": cell}},
            {"term": "goal_distance", "weight": plan.number("gdist_scale", 0.8, lo=lo, hi=hi),
             "options": {"cell_size": cell, "goal_source": "path_lookahead"}},
            {"term": "obstacle_cost",
             "weight": plan.number("occdist_scale", 0.01, lo=lo, hi=hi),
             "options": {"inflation_radius": radius, "cost_scaling_factor": scaling,
                         "aggregation": "max"}},
        ],
        "weight_rule": None,
    }
    # navfn plans on the global costmap and pays its inflation cost out to its inflation
    # radius: the clearance our A* prefers (Planner.plan_path)
    planned = _inflation(root.child("global_costmap", required=False))
    if planned is not None:
        result.preset["params"]["path_clearance"] = planned[0]
    for key in NAVIGATOR_KEYS:
        if root.has(key):
            result.ignored.append(f"{key}: the navigator's (re-planning, recoveries)")
    read = {"acc_lim_x", "acc_lim_theta", "max_vel_x", "min_vel_x", "max_vel_theta",
            "min_vel_theta", "sim_time", "vx_samples", "vtheta_samples", "occdist_scale",
            "pdist_scale", "gdist_scale", "min_in_place_vel_theta", "oscillation_reset_dist"}
    for key in plan.data:
        if key in read:
            continue
        why = PLANNER_IGNORED.get(key)
        if why is None:
            result.unmapped.append(f"{plan.where(key)}: not a base_local_planner key this "
                                   "bridge knows")
        elif why:
            result.ignored.append(f"{plan.where(key)}: {why}")
    return result


def _inflation(costmap: Tree | None) -> tuple[float, float] | None:
    """(inflation_radius, cost_scaling_factor) of a costmap's InflationLayer plugin
    (costmap_2d's defaults for keys it does not set), or None without one."""
    if costmap is None:
        return None
    for layer in costmap.data.get("plugins") or []:
        if isinstance(layer, dict) and layer.get("type") == INFLATION_TYPE:
            radius, scaling = DEFAULT_INFLATION
            node = costmap.child(str(layer.get("name")), required=False)
            if node is not None:
                radius = node.number("inflation_radius", radius, lo=0.0, hi=10.0)
                scaling = node.number("cost_scaling_factor", scaling, lo=0.0, hi=100.0)
            return radius, scaling
    return None


def export_move_base(planner: Planner) -> tuple[dict[str, Any], list[str]]:
    """base_local_planner (TrajectoryPlannerROS) and costmap parameters for ``planner`` (a
    ros-dwa-shaped preset), and the values they lose.

    Raises
    ------
    BridgeError
        The planner is not base_local_planner's cost (terms other than path_distance,
        goal_distance and a max-aggregated obstacle_cost; normalised terms; Fox's horizon).
    """
    p = planner.params
    uses = {use.term: use for use in planner.terms}
    problems = []
    other = sorted(set(uses) - {"path_distance", "goal_distance", "obstacle_cost"})
    if other:
        problems.append(f"terms {', '.join(other)} have no base_local_planner counterpart")
    if "obstacle_cost" in uses and uses["obstacle_cost"].options["aggregation"] != "max":
        problems.append("obstacle_cost aggregation is not 'max' (base_local_planner scores "
                        "the largest cost)")
    if p.normalization != "none" or p.collision_horizon != "full":
        problems.append("normalised terms or Fox's collision horizon")
    cells = {use.options["cell_size"] for use in uses.values() if "cell_size" in use.options}
    if len(cells) > 1:
        problems.append(f"the distance terms use different cell sizes {sorted(cells)}")
    if problems:
        raise BridgeError(f"planner {planner.name}: move_base's base_local_planner cannot run "
                          "it: " + "; ".join(problems))
    lost = []
    if p.safety_margin:
        lost.append(f"safety_margin {p.safety_margin} m: no base_local_planner key")
    if p.v_min != 0.0:
        lost.append(f"v_min {p.v_min}: min_vel_x is the slowest forward sample there")
    weight = {key: float(uses[key].weight) if key in uses else 0.0
              for key in ("path_distance", "goal_distance", "obstacle_cost")}
    planner_params: dict[str, Any] = {
        "acc_lim_x": p.accel_max, "acc_lim_theta": p.yaw_accel_max,
        "max_vel_x": p.v_max,
        "max_vel_theta": p.yaw_rate_max, "min_vel_theta": p.yaw_rate_min,
        "holonomic_robot": False, "sim_time": p.horizon, "vx_samples": p.v_samples,
        "vtheta_samples": p.yaw_rate_samples, "controller_frequency": round(1.0 / p.dt, 6),
        "meter_scoring": cells == {1.0} or not cells,
        "occdist_scale": weight["obstacle_cost"], "pdist_scale": weight["path_distance"],
        "gdist_scale": weight["goal_distance"], "dwa": p.rollout_model == "constant",
    }
    if p.v_min > 0.0:  # else base_local_planner's default (0.1: the slowest forward sample)
        planner_params["min_vel_x"] = p.v_min
    if cells and cells != {1.0}:
        lost.append(f"cell_size {cells.pop()}: the costmap resolution must be set to it")
    common: dict[str, Any] = {}
    robot = planner.robot
    if robot is not None and robot.footprint is not None:
        common["footprint"] = [list(point) for point in robot.footprint]
        common["footprint_padding"] = robot.footprint_padding
    else:
        common["robot_radius"] = p.robot_radius
    if "obstacle_cost" in uses:
        options = uses["obstacle_cost"].options
        common["plugins"] = [{"name": "inflater_layer", "type": INFLATION_TYPE}]
        common["inflater_layer"] = {"inflation_radius": options["inflation_radius"]}
        if options["cost_scaling_factor"] != DEFAULT_INFLATION[1]:  # costmap_2d's default
            common["inflater_layer"]["cost_scaling_factor"] = options["cost_scaling_factor"]
        if p.path_clearance != options["inflation_radius"]:
            lost.append(f"path_clearance {p.path_clearance} m: the global costmap inflates "
                        f"as costmap_common's inflater_layer, {options['inflation_radius']} m")
    # the local goal half a window ahead: path_points plan points at the resolution
    window = round(2 * p.path_points * DEFAULT_RESOLUTION, 6)
    return {"TrajectoryPlannerROS": planner_params,
            "costmap_common_params": common,
            "local_costmap": {"width": window, "height": window,
                              "resolution": DEFAULT_RESOLUTION},
            "move_base": {"controller_frequency": round(1.0 / p.dt, 6)}}, lost
