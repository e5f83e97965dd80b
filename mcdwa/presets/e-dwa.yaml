# E-DWA (the paper's [6], text not available): classic terms plus an energy term.
name: e-dwa
description: "Energy-efficient DWA: classic terms plus an energy term from a power model"
params: {}
terms:
  - {term: heading, weight: 2.0}
  - {term: clearance, weight: 0.2, options: {cap: 2.0}}
  - {term: velocity, weight: 0.2}
  - {term: energy, weight: 0.3, options: {mass: 20.0, rolling_coeff: 0.03, turn_coeff: 5.0}}
weight_rule: null
