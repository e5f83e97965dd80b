# Nav2 DWB (dwb_core::DWBLocalPlanner) with the critic set and scales of
# nav2_system_tests/src/system/nav2_system_params.yaml, on this robot (Table I limits):
# 20 x 20 samples, sim_time 1.7 s, raw costs x scales (no normalisation), lowest total
# wins, a trajectory touching an obstacle anywhere is illegal. Distances in cells of
# Nav2's 0.05 m local costmap; the local goal is where the plan leaves Nav2's default
# 3 m x 3 m rolling local costmap (1.5 m ahead). RotateToGoal never acts here (the
# tasks have no goal yaw); Oscillation rejects a command that flips v or ω back
# (scale 1, its score is 0, as in Nav2): docs/DECISIONS.md.
name: dwb
description: "Nav2 DWB's default critics (Oscillation, BaseObstacle, GoalAlign, PathAlign, PathDist, GoalDist) with Nav2's scales, 20x20 samples, 1.7 s"
params:
  horizon: 1.7
  v_samples: 20
  yaw_rate_samples: 20
  normalization: none
  path_points: 15
  collision_horizon: full
terms:
  - {term: oscillation, weight: 1.0, options: {oscillation_reset_dist: 0.05, oscillation_reset_angle: 0.2, oscillation_reset_time: -1.0, x_only_threshold: 0.05}}
  - {term: obstacle_cost, weight: 0.02, options: {inflation_radius: 0.55, cost_scaling_factor: 3.0, aggregation: last}}
  - {term: goal_align, weight: 24.0, options: {cell_size: 0.05, forward_point_distance: 0.1, goal_source: path_lookahead}}
  - {term: path_align, weight: 32.0, options: {cell_size: 0.05, forward_point_distance: 0.1, goal_source: path_lookahead}}
  - {term: path_distance, weight: 32.0, options: {cell_size: 0.05}}
  - {term: goal_distance, weight: 24.0, options: {cell_size: 0.05, goal_source: path_lookahead}}
weight_rule: null
