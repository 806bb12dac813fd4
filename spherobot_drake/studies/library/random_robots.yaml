# The seeded random robot family of the "Any robot" issue (13): radius 0.05-0.5 m, pendulum
# 20-70 % of the total mass, offset 0.3-0.8 of the radius, torque limits twice the holding
# torque at 0.5 rad (spherobot_drake.studies.families.random_robot), on the paper's circle.
name: random_robots
description: >-
  50 robots of the issue-13 random family on the paper's circle (60 s, error over
  t in [20, 60] s) with the default gains.
seed: 13
base:
  scenario: {name: circle, reference: circle, duration: 60}
monte_carlo:
  count: 50
  family: random_robots
metrics: [verdict, limiting_factor, rms_error, max_error, max_abs_alpha_p, time_at_tilt_limit,
          time_at_tau_D_limit,
          time_at_tau_P_limit, peak_tau_D, peak_tau_P, gimbal_lock_time, keyhole_passes]
window: [20, 60]
time_limit: 120
