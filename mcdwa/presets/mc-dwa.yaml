# MC-DWA (Tang & Pertsau), Eq. 17 with w_O = w_D = w_S = 1; w_S shared by its three
# sub-terms. The paper's open points read as a path follower: docs/DECISIONS.md.
name: mc-dwa
description: "MC-DWA: the paper's terms, window and weights, its open points read as a path follower (ramped rollouts, G_att measured along the global path, heading toward the path, rotation-invariant curvature, w_S shared by its three smoothness sub-terms)"
params:
  use_lateral_limit: true
  rollout_model: ramp
terms:
  - {term: dual_heading, weight: 1.0, options: {lambda_goal: 0.5, lambda_path: 0.5, goal_source: path_progress, path_heading: tangent}}
  - {term: goal_attraction, weight: 1.0, options: {alpha: 0.5, goal_source: path_progress}}
  - {term: path_adherence, weight: 1.0}
  - {term: curvature_variation, weight: 0.3333333333333333, options: {mode: rotation_invariant}}
  - {term: jerk_linear, weight: 0.3333333333333333, options: {series: command}}
  - {term: jerk_angular, weight: 0.3333333333333333, options: {series: command}}
weight_rule: null
