# Named scenarios (spherobot_drake.scenarios.named_scenario). Each entry is a Scenario (SI
# units; missing keys keep the Scenario defaults). Loaded by the project's one YAML loader.

scenarios:
  # The paper's Fig. 4: from rest, a step command of 0.15 m/s in x and in y.
  direction:
    name: direction
    reference: velocity
    velocity: [0.15, 0.15]
    duration: 20.0

  # The paper's Figs. 5-7: a 2 m circle at 0.05 Hz through the origin (centre (-2, 0) m),
  # counter-clockwise, starting at rest at the origin heading along +y (far from gimbal lock).
  circle:
    name: circle
    reference: circle
    circle: {radius: 2.0, frequency: 0.05, centre: [-2.0, 0.0], phase: 0.0}
    duration: 60.0

  # The mechanism's worst case (MODEL.md): 0.15 m/s along the shell's x axis; the spar axis turns
  # vertical after r*pi/2 = 0.31 m and alpha_P reaches +-pi/2.
  gimbal_lock:
    name: gimbal_lock
    reference: velocity
    velocity: [0.15, 0.0]
    duration: 10.0
