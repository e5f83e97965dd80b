# The paper's Table I robot: today's Params defaults, so a run with this profile is a run
# without one (tests/test_robots.py checks every field against Params()).
name: table-i
description: the MC-DWA paper's Table I robot (a 0.4 m disc, 2 m/s, 0.4 m/s²)
reference: MC-DWA paper, Table I
dt: 0.1                 # Δt, control period and rollout step, s
v_min: 0.0              # m/s
v_max: 2.0              # m/s
yaw_rate_min: -1.57     # rad/s
yaw_rate_max: 1.57      # rad/s
accel_max: 0.4          # m/s², also the braking deceleration
yaw_accel_max: 0.78     # rad/s²
lateral_accel_max: 1.0  # a_lat of Eq. 15, m/s²
robot_radius: 0.4       # m
safety_margin: 0.2      # safe margin, m
