# Robot preset: every parameter is {value, source}. SI units (m, kg, kg*m^2, s, rad, N*m).
name: desk_toy
title: Desk-toy sized pendulum robot (5 cm radius)
description: >-
  A hobby-scale robot of 5 cm radius with micro gear motors. No particular product: every
  number is estimated from the size, as stated per number.
parameters:
  radius: {value: 0.05, source: "estimated: desk-toy size asked for in issue 13 (about 5 cm)"}
  shell_mass: {value: 0.057, source: "estimated: 1.5 mm polycarbonate shell, 4 pi r^2 t rho (rho 1200 kg/m^3)"}
  shell_inertia: {value: [9.4e-5, 9.4e-5, 9.4e-5], source: "estimated: thin shell 2/3 m r^2"}
  spar_mass: {value: 0.02, source: "estimated: 4 mm steel axle and brackets"}
  spar_inertia: {value: [2.0e-7, 1.7e-5, 1.7e-5], source: "estimated: rod of length 2r (m L^2/12 across, 1/2 m (4 mm)^2 along)"}
  pendulum_mass: {value: 0.15, source: "estimated: two N20 gear motors, a 1S battery and a board"}
  pendulum_offset: {value: 0.025, source: "estimated: half the radius"}
  pendulum_inertia: {value: [2.25e-5, 2.25e-5, 2.25e-5], source: "estimated: 0.15 kg as a 3 cm cube (m s^2/6)"}
  gravity: {value: 9.81, source: "standard gravity"}
  spar_viscous: {value: 1.0e-4, source: "estimated: small gearbox, scaled down with the torque"}
  pendulum_viscous: {value: 1.0e-4, source: "estimated: small gearbox, scaled down with the torque"}
  spar_coulomb: {value: 0.0, source: "estimated: neglected"}
  pendulum_coulomb: {value: 0.0, source: "estimated: neglected"}
  coulomb_smoothing: {value: 0.01, source: "numerical regularisation (project default)"}
  spar_torque_limit: {value: 0.05, source: "estimated: N20 1:100 gear motor (about 0.1 N*m stall), half of stall for continuous use"}
  pendulum_torque_limit: {value: 0.05, source: "estimated: as the spar motor"}
  spar_max_speed: {value: 31.0, source: "estimated: N20 1:100 no-load speed, about 300 rpm"}
  pendulum_max_speed: {value: 31.0, source: "estimated: as the spar motor"}
