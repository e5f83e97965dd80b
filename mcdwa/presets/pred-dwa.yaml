# Pred-DWA (the paper's [8]): moving obstacles predicted at constant velocity; aims at
# the carrot on the global path, like dwa.
name: pred-dwa
description: "Predictive DWA: classic terms, moving obstacles predicted at constant velocity and checked at matched time steps; aims at a carrot on the global path"
params: {predict_obstacles: true}
terms:
  - {term: heading, weight: 2.0, options: {goal_source: path_lookahead}}
  - {term: clearance, weight: 0.2, options: {cap: 2.0, measure: free_arc}}
  - {term: velocity, weight: 0.2}
weight_rule: null
