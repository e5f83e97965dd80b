name: dwa-tuned
description: 'Classic DWA (Fox et al. 1997): heading, clearance (Fox''s free arc length),
  velocity; aims at a carrot 4 m ahead on the global path [tuned by mcdwa tune: trial
  8, success 0.7, TS 221.4 (score 0.6889) on 50 maps x 1 seeds]'
params:
  goal_source: path_lookahead
terms:
- term: heading
  weight: 0.36774346621052145
- term: clearance
  weight: 0.17538232373118048
  options:
    cap: 12.292309997908353
    measure: free_arc
- term: velocity
  weight: 0.06218230782016853
weight_rule: null
