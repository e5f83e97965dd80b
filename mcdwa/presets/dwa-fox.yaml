# Classic DWA aiming at the final goal, as Fox 1997 states it: no global plan. Kept for
# the teaching lessons, where its local minima (Fig. 2 of the paper) are the point.
name: dwa-fox
description: "Classic DWA (Fox et al. 1997) aiming at the final goal, without the global plan: shows the local minima of Fig. 2"
params: {}
terms:
  - {term: heading, weight: 2.0}
  - {term: clearance, weight: 0.2, options: {cap: 2.0, measure: free_arc}}
  - {term: velocity, weight: 0.2}
weight_rule: null
