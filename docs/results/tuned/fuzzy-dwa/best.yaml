name: fuzzy-dwa-tuned
description: 'Fuzzy adaptive DWA: classic terms, weights set each cycle by fuzzy rules
  on obstacle distance, goal distance and heading error; aims at a carrot on the global
  path [tuned by mcdwa tune: trial 15, success 0.7, TS 224.1 (score 0.6888) on 50
  maps x 1 seeds]'
params:
  goal_source: path_lookahead
terms:
- term: heading
  weight: 2.777941396100407
- term: clearance
  weight: 1.8629345985824282
  options:
    cap: 2.2066113029833154
    measure: free_arc
- term: velocity
  weight: 0.35666949267599546
weight_rule: fuzzy
