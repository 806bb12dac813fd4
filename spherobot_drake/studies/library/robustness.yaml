# Robustness of the paper robot on the paper's circle (60 s, error over t in [20, 60] s):
# PFL model mismatch of +-20 % (every mass and inertia of the controller's model scaled),
# sensor noise on every measured quantity and a measurement delay of 0, 5 or 10 ms.
name: robustness
description: >-
  Paper robot, paper circle (2 m, 0.05 Hz, 60 s); the PFL block's model scaled by U(0.8, 1.2);
  sensor sampled every 5 ms with uniform random noise levels and a delay of 0, 5 or 10 ms.
seed: 2026
base:
  scenario: {name: circle, reference: circle, duration: 60}
  sensor: {sample_period: 0.005}
monte_carlo:
  count: 200
  draws:
    controller.model_scale: {uniform: [0.8, 1.2]}
    sensor.position_noise: {uniform: [0.0, 0.004]}
    sensor.orientation_noise: {uniform: [0.0, 0.01]}
    sensor.shell_rate_noise: {uniform: [0.0, 0.02]}
    sensor.actuator_angle_noise: {uniform: [0.0, 0.004]}
    sensor.actuator_rate_noise: {uniform: [0.0, 0.02]}
    sensor.delay: {choice: [0.0, 0.005, 0.01]}
metrics: [rms_error, max_error, max_abs_alpha_p, time_at_tilt_limit, time_at_tau_D_limit,
          time_at_tau_P_limit, peak_tau_D, peak_tau_P, gimbal_lock_time, keyhole_passes]
window: [20, 60]
time_limit: 120
