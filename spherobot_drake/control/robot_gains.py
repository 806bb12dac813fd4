"""Gains from the robot: the torque half of the gain rule (MODEL.md, "Gains, actuator limits
and latency"); the latency half is ``gains.gains_for_latency``.

Rule (documented in the README, "Gains from the robot"):

1. **Maximum tilt from the holding torque.** Holding the pendulum at tilt β costs
   ``m_P g d sin β`` (``feasibility.holding_torque``). The tilt limit is the largest β whose
   holding torque is ``holding_fraction`` (default ½) of the weaker motor's limit, no more than
   ``max_tilt_cap`` (0.5 rad, the paper robot's value) and ``β*`` of the 1-D relation
   (``feasibility.robot_envelope``).
2. **Stage-2 bandwidth from the torque left.** PFL (eq. 29–33) makes ``τ = S α̈ + h``; a step
   Δα of the actuator angles at ωn₂ (ζ₂ = 1) asks ``u(0) = ωn₂² Δα`` at first, so about
   ``S ωn₂² Δα`` of torque on top of holding. With the torque left,
   ``τ_left = τ_limit − m_P g d sin(max_tilt)``, and the largest diagonal entry of the actuators'
   effective inertia ``S`` at rest (``reduced_equations.ActuatorReduction``)::

       ωn₂,torque = sqrt(τ_left / (S_max Δα)),    Δα = design_step (default 0.25 rad),

   half the default tilt limit: the largest steps (a full-tilt start) saturate briefly, which
   the targets allow (time at a torque limit ≤ 1 % after the first 5 s).
3. **Latency and stage 1.** ``ControllerConfig.for_latency`` (the latency engineer's rule:
   crossover ``1/(2θ)``, stage 1 five times slower than stage 2, neither above the nominal
   50 and 2 rad/s) with ``ωn₂,torque`` as an extra bound on ωn₂. Without a latency, the same
   bounds with θ = 0: ``ωn₂ = min(50, ωn₂,torque)``, ``ωn₁ = min(2, ωn₂ / 5)``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..params import RobotParams

__all__ = ["RobotGains", "torque_limited_stage2_frequency", "actuator_inertia_at_rest",
           "DEFAULT_DESIGN_STEP", "DEFAULT_MAX_TILT_CAP"]

DEFAULT_DESIGN_STEP = 0.25
DEFAULT_MAX_TILT_CAP = 0.5


def actuator_inertia_at_rest(params: RobotParams) -> np.ndarray:
    """``S`` (2×2) [kg·m²]: the actuators' effective inertia at rest (upright shell, pendulum
    hanging), ``τ = S α̈ + h`` (eq. 29–32, ``reduced_equations.actuator_reduction``)."""
    from ..dynamics import RobotModel, mass_matrix_and_forces
    from ..reduced_equations import actuator_reduction
    state = np.zeros(13)
    state[2] = 1.0
    M, f = mass_matrix_and_forces(RobotModel(params), state)
    return np.array(actuator_reduction(np.asarray(M).tolist(), list(f)).S, dtype=float)


@dataclasses.dataclass(frozen=True)
class RobotGains:
    """The torque half of the rule for one robot (SI units).

    Fields:
        max_tilt: tilt limit [rad] (rule step 1); max_tilt_limited_by: what set it.
        holding_torque: ``m_P g d sin(max_tilt)`` [N·m].
        torque_left: weaker motor's limit minus the holding torque [N·m].
        actuator_inertia: largest diagonal entry of ``S`` at rest [kg·m²].
        stage2_frequency_bound: ``ωn₂,torque`` [rad/s] (rule step 2).
    """

    max_tilt: float
    max_tilt_limited_by: str
    holding_torque: float
    torque_left: float
    actuator_inertia: float
    stage2_frequency_bound: float


def torque_limited_stage2_frequency(params: RobotParams, *,
                                    design_step: float = DEFAULT_DESIGN_STEP,
                                    max_tilt_cap: float = DEFAULT_MAX_TILT_CAP,
                                    holding_fraction: float = 0.5) -> RobotGains:
    """Rule steps 1 and 2 (module docstring) for ``params``.

    Raises:
        ValueError: ``design_step`` or ``max_tilt_cap`` not in range (named).
    """
    from ..feasibility import FeasibilityConfig, holding_torque, robot_envelope
    if not (math.isfinite(design_step) and design_step > 0):
        raise ValueError(f"design_step = {design_step!r} is invalid; allowed: > 0 [rad]")
    if not (math.isfinite(max_tilt_cap) and 0 < max_tilt_cap <= 0.5 * math.pi):
        raise ValueError(f"max_tilt_cap = {max_tilt_cap!r} is invalid; allowed: "
                         "0 < max_tilt_cap <= pi/2 [rad]")
    envelope = robot_envelope(params, max_tilt_cap, FeasibilityConfig(holding_fraction))
    tilt = envelope.max_tilt
    hold = holding_torque(params, tilt)
    left = min(params.torque_limits) - hold
    inertia = float(np.max(np.diag(actuator_inertia_at_rest(params))))
    frequency = math.sqrt(left / (inertia * design_step))
    return RobotGains(max_tilt=tilt, max_tilt_limited_by=envelope.tilt_limited_by,
                      holding_torque=hold, torque_left=left, actuator_inertia=inertia,
                      stage2_frequency_bound=frequency)
