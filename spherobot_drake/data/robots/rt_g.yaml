# Robot preset: every parameter is {value, source}. SI units (m, kg, kg*m^2, s, rad, N*m).
name: rt_g
title: RT-G class (large pendulum robot, 0.40 m radius)
description: >-
  A large, heavy pendulum robot. Public figures: RT-G (arXiv:2511.01288, Table I) shell radius
  0.40 m, shell 27.6 kg, pendulum 73.4 kg; a public Rotunbot-type URDF
  (Foki-J/spherical-robot-pinocchio-simulation) puts the pendulum's centre of mass 0.27 m from
  the axis. The rest is estimated, as stated per number.
parameters:
  radius: {value: 0.40, source: "RT-G, arXiv:2511.01288 Table I"}
  shell_mass: {value: 27.6, source: "RT-G, arXiv:2511.01288 Table I"}
  shell_inertia: {value: [2.944, 2.944, 2.944], source: "estimated: thin shell 2/3 m r^2 with the published mass and radius"}
  spar_mass: {value: 10.0, source: "estimated: main shaft and bearings, not listed separately"}
  spar_inertia: {value: [0.0125, 0.533, 0.533], source: "estimated: shaft of length 2r (m L^2/12 across, 1/2 m (5 cm)^2 along)"}
  pendulum_mass: {value: 73.4, source: "RT-G, arXiv:2511.01288 Table I"}
  pendulum_offset: {value: 0.27, source: "Rotunbot-type URDF, Foki-J/spherical-robot-pinocchio-simulation"}
  pendulum_inertia: {value: [1.10, 1.10, 1.10], source: "estimated: 73.4 kg as a 0.3 m cube (m s^2/6)"}
  gravity: {value: 9.81, source: "standard gravity"}
  spar_viscous: {value: 0.5, source: "estimated: large geared drive"}
  pendulum_viscous: {value: 0.5, source: "estimated: large geared drive"}
  spar_coulomb: {value: 0.0, source: "estimated: neglected (not published)"}
  pendulum_coulomb: {value: 0.0, source: "estimated: neglected (not published)"}
  coulomb_smoothing: {value: 0.01, source: "numerical regularisation (project default)"}
  spar_torque_limit: {value: 200.0, source: "estimated: about 2x the holding torque at 0.5 rad (m_P g d sin 0.5 = 93 N*m); motor figures not used"}
  pendulum_torque_limit: {value: 200.0, source: "estimated: as the spar motor"}
  spar_max_speed: {value: 0.0, source: "not rated here"}
  pendulum_max_speed: {value: 0.0, source: "not rated here"}
