name: mppi
description: >-
  Nav2's default controller (nav2_mppi_controller::MPPIController) with the bringup
  parameters of nav2_bringup/params/nav2_params.yaml: batch 2000, 56 steps of 0.05 s,
  temperature 0.3, gamma 0.015, the bringup critic list, on the bringup robot
  (vx -0.35..0.5 m/s, wz_max 1.9 rad/s, ax 3.0 m/s², az 3.5 rad/s², radius 0.22 m).
family: mppi
params: {dt: 0.05, horizon: 2.8, v_min: -0.35, v_max: 0.5, yaw_rate_min: -1.9,
         yaw_rate_max: 1.9, accel_max: 3.0, yaw_accel_max: 3.5, robot_radius: 0.22}
mppi: {batch_size: 2000, time_steps: 56, model_dt: 0.05, iteration_count: 1,
       temperature: 0.3, gamma: 0.015, vx_std: 0.2, wz_std: 0.4, prune_distance: 2.0}
terms:
  - {term: mppi_constraint, weight: 4.0, options: {cost_power: 1}}
  - {term: mppi_cost, weight: 3.81, options: {cost_power: 1, near_collision_cost: 253,
     critical_cost: 300.0, collision_cost: 1000000.0, near_goal_distance: 1.0,
     trajectory_point_step: 2, inflation_radius: 0.70, cost_scaling_factor: 3.0}}
  - {term: mppi_goal, weight: 5.0, options: {cost_power: 1, threshold_to_consider: 1.4}}
  - {term: mppi_goal_angle, weight: 3.0, options: {cost_power: 1, threshold_to_consider: 0.5}}
  - {term: mppi_path_align, weight: 14.0, options: {cost_power: 1, max_path_occupancy_ratio: 0.05,
     trajectory_point_step: 4, threshold_to_consider: 0.5, offset_from_furthest: 20}}
  - {term: mppi_path_follow, weight: 5.0, options: {cost_power: 1, offset_from_furthest: 5,
     threshold_to_consider: 1.4}}
  - {term: mppi_path_angle, weight: 2.0, options: {cost_power: 1, offset_from_furthest: 4,
     threshold_to_consider: 0.5, max_angle_to_furthest: 1.0, mode: 0}}
  - {term: mppi_prefer_forward, weight: 5.0, options: {cost_power: 1, threshold_to_consider: 0.5}}
