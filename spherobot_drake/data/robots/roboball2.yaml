# Robot preset: every parameter is {value, source}. SI units (m, kg, kg*m^2, s, rad, N*m).
name: roboball2
title: RoboBall-II class (Texas A&M)
description: >-
  A large pendulum robot with an inflatable shell. Public figures (issue 13): shell radius
  0.305-0.3175 m, pendulum 22.03 kg with its centre of mass 0.095 m from the axis, pipe
  assembly 16.54 kg. Everything else is estimated, as stated per number.
parameters:
  radius: {value: 0.3175, source: "RoboBall II public figure (upper end of 0.305-0.3175 m)"}
  shell_mass: {value: 4.0, source: "estimated: inflated fabric/rubber shell of 0.32 m radius, a few kg; not published"}
  shell_inertia: {value: [0.269, 0.269, 0.269], source: "estimated: thin shell 2/3 m r^2 with the estimated mass"}
  spar_mass: {value: 16.54, source: "RoboBall II public figure: pipe assembly 16.54 kg"}
  spar_inertia: {value: [0.0132, 0.556, 0.556], source: "estimated: pipe of length 2r (m L^2/12 across, 1/2 m (0.04 m)^2 along its axis)"}
  pendulum_mass: {value: 22.03, source: "RoboBall II public figure: pendulum 22.03 kg"}
  pendulum_offset: {value: 0.095, source: "RoboBall II public figure: pendulum centre of mass 0.095 m from the axis"}
  pendulum_inertia: {value: [0.147, 0.147, 0.147], source: "estimated: 22 kg as a 0.2 m cube (m s^2/6)"}
  gravity: {value: 9.81, source: "standard gravity"}
  spar_viscous: {value: 0.05, source: "estimated: geared drive, five times the paper robot's"}
  pendulum_viscous: {value: 0.05, source: "estimated: geared drive, five times the paper robot's"}
  spar_coulomb: {value: 0.0, source: "estimated: neglected (not published)"}
  pendulum_coulomb: {value: 0.0, source: "estimated: neglected (not published)"}
  coulomb_smoothing: {value: 0.01, source: "numerical regularisation (project default)"}
  spar_torque_limit: {value: 40.0, source: "estimated: 4x the holding torque at 0.5 rad (m_P g d sin 0.5 = 9.8 N*m); motor figures not published"}
  pendulum_torque_limit: {value: 40.0, source: "estimated: as the spar motor"}
  spar_max_speed: {value: 0.0, source: "not rated (not published)"}
  pendulum_max_speed: {value: 0.0, source: "not rated (not published)"}
