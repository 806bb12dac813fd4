# Robot preset: every parameter is {value, source}. SI units (m, kg, kg*m^2, s, rad, N*m).
name: paper
title: The paper's robot (the project's defaults)
description: >-
  The paper gives no parameter table (MODEL.md); these are the project's own defaults,
  unchanged, for the paper's scenarios (direction step, 2 m circle at 0.05 Hz).
parameters:
  radius: {value: 0.2, source: "project default (the paper gives no table; MODEL.md)"}
  shell_mass: {value: 1.5, source: "project default"}
  shell_inertia: {value: [0.04, 0.04, 0.04], source: "project default (thin shell 2/3 m r^2 = 0.04)"}
  spar_mass: {value: 0.5, source: "project default"}
  spar_inertia: {value: [0.002, 0.004, 0.004], source: "project default"}
  pendulum_mass: {value: 2.0, source: "project default"}
  pendulum_offset: {value: 0.12, source: "project default"}
  pendulum_inertia: {value: [0.001, 0.001, 0.001], source: "project default"}
  gravity: {value: 9.81, source: "standard gravity"}
  spar_viscous: {value: 0.01, source: "project default"}
  pendulum_viscous: {value: 0.01, source: "project default"}
  spar_coulomb: {value: 0.0, source: "project default"}
  pendulum_coulomb: {value: 0.0, source: "project default"}
  coulomb_smoothing: {value: 0.01, source: "project default (numerical regularisation)"}
  spar_torque_limit: {value: 5.0, source: "project default (the stage-2 limit used so far)"}
  pendulum_torque_limit: {value: 5.0, source: "project default (the stage-2 limit used so far)"}
  spar_max_speed: {value: 0.0, source: "not rated (0)"}
  pendulum_max_speed: {value: 0.0, source: "not rated (0)"}
