# Nav2's default behaviour tree navigate_to_pose_w_replanning_and_recovery.xml and its plugins'
# defaults (nav2_behaviors spin.cpp / drive_on_heading.hpp / wait, SimpleProgressChecker,
# SimpleGoalChecker). See docs/DECISIONS.md "Navigator".
name: nav2
description: "Nav2 default tree: re-plan at 1 Hz, progress 0.5 m in 10 s, RoundRobin clear / Spin 1.57 / Wait 5 s / BackUp 0.30 m at 0.05 m/s, number_of_retries 6"
planner_frequency: 1.0         # RateController hz="1.0"
replan_on_blocked: true
controller_patience: 0.0       # controller_server failure_tolerance 0.0: fail at once
planner_patience: 0.0
context_clear: true            # RecoveryNode number_of_retries="1" with ClearEntireCostmap
goal:
  xy_tolerance: 0.25           # SimpleGoalChecker
  yaw_tolerance: 0.25
  latch: true                  # stateful: true
progress:
  required_movement_radius: 0.5   # SimpleProgressChecker
  movement_time_allowance: 10.0
recovery_mode: round_robin     # RoundRobin name="RecoveryActions"
max_recoveries: 6              # RecoveryNode number_of_retries="6" name="NavigateRecovery"
recoveries:
  - {kind: clear_costmap, name: ClearingActions}
  - {kind: spin, name: Spin, angle: 1.57, max_speed: 1.0, min_speed: 0.4, acceleration: 3.2, time_allowance: 10.0, simulate_ahead_time: 2.0}
  - {kind: wait, name: Wait, duration: 5.0}
  - {kind: backup, name: BackUp, distance: 0.30, speed: 0.05, time_allowance: 10.0, simulate_ahead_time: 2.0}
