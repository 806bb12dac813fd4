# Which gains work: stage-1 (task space) x stage-2 (PFL) bandwidth on the paper's circle,
# seen through a sensor sampled every 10 ms with a 10 ms delay (the state predictor on, as
# simulate does by default). With the true state and a matched model the exact PFL tracks its
# reference with no error, so its bandwidth would not show.
name: gains
description: >-
  Paper robot, paper circle (60 s, error over t in [20, 60] s); stage-1 natural frequency
  (trajectory mode, zeta = 1) against the PFL loop's natural frequency (zeta = 1); the
  controllers see the state sampled every 10 ms with a 10 ms delay (state predictor on).
seed: 0
base:
  scenario: {name: circle, reference: circle, duration: 60}
  sensor: {sample_period: 0.01, delay: 0.01}
grid:
  controller.task_space.natural_frequency: [0.5, 1.0, 2.0, 3.0, 4.0]
  controller.pfl.natural_frequency: [10.0, 20.0, 30.0, 50.0, 80.0]
metrics: [rms_error, max_error, max_abs_alpha_p, time_at_tilt_limit, time_at_tau_P_limit,
          peak_tau_P, peak_tau_P_demanded]
window: [20, 60]
time_limit: 120
