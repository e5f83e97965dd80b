# The BARN anchor: move_base + base_local_planner (TrajectoryPlannerROS, dwa: true) as the
# BARN challenge runs it (../shared/fixtures/barn/configs/), checked field by field against
# `mcdwa import move-base ../shared/fixtures/barn/configs/`:
# - robot: BARN's Jackal profile (limits of base_local_planner_params.yaml, controller_frequency
#   20, the padded 0.42 x 0.33 m footprint as a polygon; mcdwa/robots/jackal-barn.yaml);
# - scoring: ros-dwa's (pdist_scale 0.75, gdist_scale 1.0, occdist_scale 0.1, meter_scoring),
#   sim_time 2.0, vx_samples 6, vtheta_samples 20, full-horizon collision check;
# - obstacle cost: BARN's inflater_layer (inflation_radius 0.30, cost_scaling_factor 10:
#   costmap_2d's default, BARN sets none);
# - path_points 100: TrajectoryPlannerROS's local goal is the last global-plan point inside
#   the 10 x 10 m local costmap (transformGlobalPlan keeps the plan within half the window,
#   5 m; setLocalGoal takes its last point): 5 m of path at the 0.05 m spacing our A* gives on
#   BARN's 0.025 m grid, which is the local costmap's resolution base_local_planner re-samples
#   the plan at (MapGrid::adjustPlanResolution): the importer's window / 2 / resolution;
# - path_clearance 0.30: navfn plans through cells below INSCRIBED_INFLATED_OBSTACLE (the
#   inscribed radius is lethal, Planner.plan_path) and pays the inflation cost out to the
#   global costmap's inflation_radius, 0.30 m;
# - navigator `move-base` (mcdwa/nav/presets, PLANNER_NAVIGATORS).
name: move-base-dwa
description: "BARN's move_base DWA stack: ros-dwa scoring on BARN's Jackal (0.5 m/s, 1.57 rad/s, 20 Hz, padded 0.62 x 0.53 m footprint polygon), inflation 0.30 / 10, navigator move-base"
robot: jackal-barn
params:
  horizon: 2.0
  v_samples: 6
  yaw_rate_samples: 20
  normalization: none
  collision_horizon: full
  path_points: 100
  path_clearance: 0.30
terms:
  - {term: path_distance, weight: 0.75, options: {cell_size: 1.0}}
  - {term: goal_distance, weight: 1.0, options: {cell_size: 1.0, goal_source: path_lookahead}}
  - {term: obstacle_cost, weight: 0.1, options: {inflation_radius: 0.30, cost_scaling_factor: 10.0, aggregation: max}}
weight_rule: null
