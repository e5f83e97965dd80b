# TurtleBot3 with Nav2's bringup defaults: nav2_bringup/params/nav2_params.yaml at the last
# version whose controller (controller_server.FollowPath) is DWB. Keys cited per line.
name: turtlebot3
description: TurtleBot3 with Nav2 bringup's DWB defaults (0.26 m/s, 1 rad/s, 20 Hz, 0.22 m disc)
reference: navigation2 nav2_bringup/params/nav2_params.yaml (DWB version), controller_server
  and local_costmap
dt: 0.05                # controller_server.controller_frequency: 20.0 (Hz)
v_min: 0.0              # FollowPath.min_vel_x: 0.0
v_max: 0.26             # FollowPath.max_vel_x: 0.26 (max_speed_xy: 0.26)
yaw_rate_min: -1.0      # DWB has no min_vel_theta: it samples -max_vel_theta..max_vel_theta
                        # (velocity_smoother.min_velocity[2]: -1.0)
yaw_rate_max: 1.0       # FollowPath.max_vel_theta: 1.0
accel_max: 2.5          # FollowPath.acc_lim_x: 2.5 (decel_lim_x: -2.5, the same magnitude)
yaw_accel_max: 3.2      # FollowPath.acc_lim_theta: 3.2 (decel_lim_theta: -3.2)
lateral_accel_max: 1.0  # no Nav2 key: Table I's value (never binds: 0.26 m/s x 1 rad/s)
robot_radius: 0.22      # local_costmap.robot_radius: 0.22 (global_costmap too)
