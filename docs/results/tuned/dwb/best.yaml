name: dwb-tuned
description: 'Nav2 DWB''s default critics (BaseObstacle, GoalAlign, PathAlign, PathDist,
  GoalDist) with Nav2''s scales, 20x20 samples, 1.7 s [tuned by mcdwa tune: trial
  24, success 0.74, TS 423.9 (score 0.7188) on 50 maps x 1 seeds]'
params:
  horizon: 1.7
  yaw_rate_samples: 20
  collision_horizon: full
  normalization: none
  goal_source: path_lookahead
  path_points: 15
terms:
- term: obstacle_cost
  weight: 0.7702785179804121
  options:
    inflation_radius: 0.55
    cost_scaling_factor: 3.0
    aggregation: last
- term: goal_align
  weight: 0.19556495969748505
  options:
    cell_size: 0.05
    forward_point_distance: 0.1
- term: path_align
  weight: 0.3820067076193258
  options:
    cell_size: 0.05
    forward_point_distance: 0.1
- term: path_distance
  weight: 2.0979061580693865
  options:
    cell_size: 0.05
- term: goal_distance
  weight: 59.68866751990631
  options:
    cell_size: 0.05
weight_rule: null
