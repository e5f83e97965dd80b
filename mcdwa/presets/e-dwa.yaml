# E-DWA (the paper's [6], text not available): classic terms plus an energy term, the
# energy per metre driven (per second, standing still always won), weight 0.1 chosen on
# the train split (docs/DECISIONS.md); aims at the carrot on the global path, like dwa.
name: e-dwa
description: "Energy-efficient DWA: classic terms plus the energy per metre driven from a power model; aims at a carrot on the global path"
params: {}
terms:
  - {term: heading, weight: 2.0, options: {goal_source: path_lookahead}}
  - {term: clearance, weight: 0.2, options: {cap: 2.0, measure: free_arc}}
  - {term: velocity, weight: 0.2}
  - {term: energy, weight: 0.1, options: {mass: 20.0, rolling_coeff: 0.03, turn_coeff: 5.0, per: metre}}
weight_rule: null
