# Pred-DWA (the paper's [8]): moving obstacles predicted at constant velocity.
name: pred-dwa
description: "Predictive DWA: classic terms, moving obstacles predicted at constant velocity and checked at matched time steps"
params: {predict_obstacles: true}
terms:
  - {term: heading, weight: 2.0}
  - {term: clearance, weight: 0.2, options: {cap: 2.0}}
  - {term: velocity, weight: 0.2}
weight_rule: null
