# Classic DWA (Fox, Burgard, Thrun 1997), G = α·heading + β·dist + γ·velocity, given the
# global plan the way deployed DWA planners use one: heading and goal aim at a carrot on
# the A* path (the last point of P_local, 4 m ahead). Its own one-period window.
name: dwa
description: "Classic DWA (Fox et al. 1997): heading, clearance (Fox's free arc length), velocity; aims at a carrot 4 m ahead on the global path"
params: {}
terms:
  - {term: heading, weight: 2.0, options: {goal_source: path_lookahead}}
  - {term: clearance, weight: 0.2, options: {cap: 2.0, measure: free_arc}}
  - {term: velocity, weight: 0.2}
weight_rule: null
