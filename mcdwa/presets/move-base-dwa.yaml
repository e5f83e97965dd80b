# The BARN anchor: move_base + base_local_planner (TrajectoryPlannerROS, dwa: true) as the
# BARN challenge runs it (../shared/fixtures/barn/configs/). ros-dwa's scoring (pdist 0.75,
# gdist 1.0, occdist 0.1, meter_scoring, 6 x 20 samples, sim_time 2.0), BARN's Jackal limits
# (base_local_planner_params.yaml, controller_frequency 20; the padded footprint's disc),
# BARN's costmap inflation (inflation_radius 0.30, cost_scaling_factor 10: costmap_2d's
# default, BARN sets none) and, as its navigator, `move-base` (mcdwa/nav/presets).
name: move-base-dwa
description: "BARN's move_base DWA stack: ros-dwa scoring, BARN's Jackal (0.5 m/s, 1.57 rad/s, 20 Hz, padded-footprint disc 0.408 m), inflation 0.30 / 10, navigator move-base"
params:
  horizon: 2.0
  v_samples: 6
  yaw_rate_samples: 20
  normalization: none
  collision_horizon: full
  v_max: 0.5
  v_min: 0.0
  yaw_rate_max: 1.57
  yaw_rate_min: -1.57
  accel_max: 10.0
  yaw_accel_max: 20.0
  dt: 0.05
  robot_radius: 0.4078
  safety_margin: 0.0
terms:
  - {term: path_distance, weight: 0.75, options: {cell_size: 1.0}}
  - {term: goal_distance, weight: 1.0, options: {cell_size: 1.0, goal_source: path_lookahead}}
  - {term: obstacle_cost, weight: 0.1, options: {inflation_radius: 0.30, cost_scaling_factor: 10.0, aggregation: max}}
weight_rule: null
