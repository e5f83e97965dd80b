name: ros-dwa-tuned
description: 'ROS1 base_local_planner (move_base DWA, BARN settings): 0.75 path distance
  + 1.0 goal distance + 0.1 max obstacle cost, 6x20 samples, 2 s [tuned by mcdwa tune:
  trial 7, success 0.94, TS 231.2 (score 0.9284) on 50 maps x 1 seeds]'
params:
  v_samples: 6
  yaw_rate_samples: 20
  collision_horizon: full
  normalization: none
  goal_source: path_lookahead
terms:
- term: path_distance
  weight: 2.1600820741402047
  options:
    cell_size: 1.0
- term: goal_distance
  weight: 4.074144654166231
  options:
    cell_size: 1.0
- term: obstacle_cost
  weight: 8.626905220714901
  options:
    inflation_radius: 0.55
    cost_scaling_factor: 10.0
    aggregation: max
weight_rule: null
