# Classic DWA: Fox, Burgard, Thrun 1997, G = α·heading + β·dist + γ·velocity.
name: dwa
description: "Classic DWA (Fox et al. 1997): heading, clearance, velocity"
params: {}
terms:
  - {term: heading, weight: 2.0}
  - {term: clearance, weight: 0.2, options: {cap: 2.0}}
  - {term: velocity, weight: 0.2}
weight_rule: null
