name: pred-dwa-tuned
description: 'Predictive DWA: classic terms, moving obstacles predicted at constant
  velocity and checked at matched time steps; aims at a carrot on the global path
  [tuned by mcdwa tune: trial 16, success 0.72, TS 223.8 (score 0.7088) on 50 maps
  x 1 seeds]'
params:
  predict_obstacles: true
  goal_source: path_lookahead
terms:
- term: heading
  weight: 4.383706251623959
- term: clearance
  weight: 0.0510307970799204
  options:
    cap: 0.2285533382937492
    measure: free_arc
- term: velocity
  weight: 0.4222137626888636
weight_rule: null
