name: mc-dwa-tuned
description: 'MC-DWA: the paper''s terms, window and weights, its open points read
  as a path follower (ramped rollouts, G_att measured along the global path, heading
  toward the path, rotation-invariant curvature, w_S shared by its three smoothness
  sub-terms) [tuned by mcdwa tune: trial 27, success 0.92, TS 222.2 (score 0.9089)
  on 50 maps x 1 seeds]'
params:
  rollout_model: ramp
  use_lateral_limit: true
  goal_source: path_progress
  path_heading: tangent
terms:
- term: dual_heading
  weight: 0.1233300396941661
  options:
    lambda_goal: 0.39828860772598335
    lambda_path: 0.15811604725137943
- term: goal_attraction
  weight: 9.082891956225165
  options:
    alpha: 0.7553441358375826
- term: path_adherence
  weight: 0.012947510383033168
- term: curvature_variation
  weight: 0.7729612783841349
  options:
    mode: rotation_invariant
- term: jerk_linear
  weight: 0.047547344112079955
  options:
    series: command
- term: jerk_angular
  weight: 0.2625056260793866
  options:
    series: command
weight_rule: null
