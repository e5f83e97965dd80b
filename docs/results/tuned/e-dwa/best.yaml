name: e-dwa-tuned
description: 'Energy-efficient DWA: classic terms plus the energy per metre driven
  from a power model; aims at a carrot on the global path [tuned by mcdwa tune: trial
  0, success 0.7, TS 231.7 (score 0.6884) on 50 maps x 1 seeds]'
params:
  goal_source: path_lookahead
terms:
- term: heading
  weight: 2.0
- term: clearance
  weight: 0.2
  options:
    cap: 2.0
    measure: free_arc
- term: velocity
  weight: 0.2
- term: energy
  weight: 0.1
  options:
    mass: 20.0
    rolling_coeff: 0.03
    turn_coeff: 5.0
    per: metre
weight_rule: null
