# ROS1 move_base as the BARN challenge configures it (../shared/fixtures/barn/configs/
# move_base_params.yaml, base_local_planner_params.yaml); move_base.cpp's defaults where BARN
# sets nothing. See docs/DECISIONS.md "Navigator".
name: move-base
description: "ROS1 move_base (BARN's move_base_params): re-plan at 20 Hz, controller_patience 15 s, planner_patience 5 s, escape back-up at -0.5 m/s, default recoveries (conservative reset, clearing rotation, aggressive reset, clearing rotation)"
planner_frequency: 20.0        # move_base_params.yaml (move_base.cpp default 0.0)
replan_on_blocked: true
controller_patience: 15.0      # move_base_params.yaml (default 15.0)
planner_patience: 5.0          # move_base_params.yaml (default 5.0)
goal:
  xy_tolerance: 0.25           # TrajectoryPlannerROS xy_goal_tolerance
  yaw_tolerance: 0.157         # yaw_goal_tolerance
  latch: false                 # latch_xy_goal_tolerance
progress:                      # move_base's oscillation check
  required_movement_radius: 0.5   # oscillation_distance
  movement_time_allowance: 0.0    # oscillation_timeout (0: never)
escape:                        # base_local_planner's escape (trajectory_planner.cpp)
  speed: 0.5                   # |escape_vel| = 0.5
  reset_distance: 0.1          # escape_reset_dist
  reset_angle: 0.1             # escape_reset_theta
recovery_mode: sequence        # recovery_index_ advances; reset when the trigger clears
max_recoveries: null           # the list's length: all of them, then abort
recoveries:                    # loadDefaultRecoveryBehaviors (clearing_rotation_allowed true)
  - {kind: clear_costmap, name: conservative_reset, reset_distance: 3.0}
  # rotate_recovery reads acc_lim_th, max_rotational_vel, min_in_place_rotational_vel from
  # TrajectoryPlannerROS; BARN's file names them otherwise, so the defaults hold.
  - {kind: rotate, name: rotate_recovery, angle: 6.283185307179586, max_speed: 1.0, min_speed: 0.4, acceleration: 3.2, tolerance: 0.157}
  # circumscribed_radius * 4; move_base reads local_costmap/circumscribed_radius (default
  # 0.46, BARN sets none): 1.84 m
  - {kind: clear_costmap, name: aggressive_reset, reset_distance: 1.84}
  - {kind: rotate, name: rotate_recovery, angle: 6.283185307179586, max_speed: 1.0, min_speed: 0.4, acceleration: 3.2, tolerance: 0.157}
