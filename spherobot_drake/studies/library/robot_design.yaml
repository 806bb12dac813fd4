# Which pendulum a robot should have: pendulum mass x offset (radius 0.2 m) on the paper's
# circle, default gains and 5 N*m motors.
name: robot_design
description: >-
  Paper robot with the pendulum's mass and its offset from the centre varied: the
  feasibility check's verdict on the paper circle and the simulated outcome (60 s, error over
  t in [20, 60] s), default gains and 5 N*m motors.
seed: 0
base:
  scenario: {name: circle, reference: circle, duration: 60}
grid:
  robot.pendulum_mass: [0.5, 1.0, 2.0, 3.0, 4.0]
  robot.pendulum_offset: [0.04, 0.08, 0.12, 0.16]
metrics: [verdict, limiting_factor, rms_error, max_error, max_abs_alpha_p, time_at_tilt_limit,
          time_at_tau_D_limit,
          time_at_tau_P_limit, peak_tau_D, peak_tau_P]
window: [20, 60]
time_limit: 120
