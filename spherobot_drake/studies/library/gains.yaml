# Which gains work: stage-1 (task space) x stage-2 (PFL) bandwidth on the paper's circle,
# with the PFL block's model 20 % heavy (controller.model_scale 1.2). With a matched model the
# exact PFL has no error to correct and its bandwidth does not show: run with model_scale 1.0
# (or a 10 ms sampled, 10 ms delayed sensor and the state predictor) the RMS agreed to 1e-13
# across 10-80 rad/s.
name: gains
description: >-
  Paper robot, paper circle (60 s, error over t in [20, 60] s), PFL model 20 % heavy;
  stage-1 natural frequency (trajectory mode, zeta = 1) against the PFL loop's natural
  frequency (zeta = 1).
seed: 0
base:
  scenario: {name: circle, reference: circle, duration: 60}
  controller: {model_scale: 1.2}
grid:
  controller.task_space.natural_frequency: [0.5, 1.0, 2.0, 3.0, 4.0]
  controller.pfl.natural_frequency: [10.0, 20.0, 30.0, 50.0, 80.0]
metrics: [rms_error, max_error, max_abs_alpha_p, time_at_tilt_limit, time_at_tau_P_limit,
          peak_tau_P, peak_tau_P_demanded]
window: [20, 60]
time_limit: 120
