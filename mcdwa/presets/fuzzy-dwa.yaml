# Fuzzy-DWA (the paper's [7]): classic terms, weights set each cycle by the fuzzy rule;
# aims at the carrot on the global path, like dwa.
name: fuzzy-dwa
description: "Fuzzy adaptive DWA: classic terms, weights set each cycle by fuzzy rules on obstacle distance, goal distance and heading error; aims at a carrot on the global path"
params: {}
terms:
  - {term: heading, weight: 2.0, options: {goal_source: path_lookahead}}
  - {term: clearance, weight: 0.2, options: {cap: 2.0, measure: free_arc}}
  - {term: velocity, weight: 0.2}
weight_rule: fuzzy
