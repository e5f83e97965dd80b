# MC-DWA with every formula read literally (Eq. 5-17, weight 1 on every sub-term).
name: mc-dwa-literal
description: "MC-DWA with every formula read literally: dual heading, goal attraction, path adherence, curvature variation and jerk terms (weight 1 each), constant-velocity rollouts, lateral limit"
params:
  use_lateral_limit: true
terms:
  - {term: dual_heading, weight: 1.0, options: {lambda_goal: 0.5, lambda_path: 0.5}}
  - {term: goal_attraction, weight: 1.0, options: {alpha: 0.5}}
  - {term: path_adherence, weight: 1.0}
  - {term: curvature_variation, weight: 1.0, options: {mode: y_only}}
  - {term: jerk_linear, weight: 1.0, options: {series: command}}
  - {term: jerk_angular, weight: 1.0, options: {series: command}}
weight_rule: null
