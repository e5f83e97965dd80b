# ROS1 base_local_planner (TrajectoryPlannerROS, dwa: true) as the BARN challenge runs
# move_base: cost = pdist_scale·path_distance + gdist_scale·goal_distance +
# occdist_scale·max costmap cost, metres (meter_scoring), lowest wins; sim_time 2.0 s,
# vx_samples 6, vtheta_samples 20; on this robot (Table I limits). costmap_2d's
# inflation defaults (cost_scaling_factor 10, inflation_radius 0.55 m).
name: ros-dwa
description: "ROS1 base_local_planner (move_base DWA, BARN settings): 0.75 path distance + 1.0 goal distance + 0.1 max obstacle cost, 6x20 samples, 2 s"
params:
  horizon: 2.0
  v_samples: 6
  yaw_rate_samples: 20
  normalization: none
  collision_horizon: full
terms:
  - {term: path_distance, weight: 0.75, options: {cell_size: 1.0}}
  - {term: goal_distance, weight: 1.0, options: {cell_size: 1.0, goal_source: path_lookahead}}
  - {term: obstacle_cost, weight: 0.1, options: {inflation_radius: 0.55, cost_scaling_factor: 10.0, aggregation: max}}
weight_rule: null
