"""Gains from the robot: the torque half of the gain rule (MODEL.md, "Gains, actuator limits
and latency"); the latency half is ``gains.gains_for_latency``.

Rule (documented in the README, "Gains from the robot"):

0. **Nominal outer-loop gains at the robot's time scale** (:func:`similarity_scale`,
   :func:`nominal_outer_gains`). The nominal stage-1 bandwidth ωn₁ = 2 rad/s and the
   mapper's pointing gain K_e = 15 1/s are the paper robot's (r₀ = 0.2 m, g₀ = 9.81 m/s²).
   Both loops act through the robot's gravity-and-rolling dynamics: the 1-D relation
   (eq. 13–16), the inverse-response zero ``z² = m_P g d / (m_P r d − I_O)`` (step 4) and the
   rolling rate ``v / r`` at which the mechanism's posture, and with it every disturbance it
   causes, repeats. A robot scaled by λ in every length (masses by λ³, inertias by λ⁵,
   torques by λ⁴) under gravity g obeys the same equations in the time ``t sqrt(g / r)``
   (Froude similarity); its time scale is ``1/s`` of the paper robot's, with
   ``s = sqrt((g / g₀) (r₀ / r))``. The nominal gains are the paper's carried to a *faster*
   robot, never lowered::

       ωn₁,nominal = 2 max(1, s),    K_e,nominal = min(15 max(1, s), K_v / 2)

   (``pointing.largest_error_gain``: with the mapper's rate feed-forward its pointing loop
   is the cascade ``−K_v``, ``−K_e``, kept apart by ``K_v >= 2 K_e``; without it ``K_v / 4``
   keeps it critically damped or overdamped). Why one-sided: the nominal values are targets (a
   higher stage-1 bandwidth rejects the mechanism's disturbances better against the issue's
   absolute targets, 1 % of the speed, 2 cm); the limits are steps 2–4, which already come from
   each robot's physics and scale the same way (ωn₂,torque ∝ λ^−½, z ∝ λ^−½: for s >= 1
   the whole rule is covariant, a similar robot gets the paper robot's gains times s,
   tests/test_robot_gains.py). On a slower robot the paper's 2 rad/s stays the target and
   steps 2–4 lower it where its physics requires (RoboBall-II: z bound 1.79 rad/s; lowered to
   2 s = 1.59 by pure similarity its direction step was measured at 1.19 % of the command
   against 1 %, 0.99 % at 1.79). Stage 2 keeps its nominal 50 rad/s: with PFL the actuated
   angles obey α̈ = u, a double integrator with no time scale of the robot's; its bounds are
   the torque (step 2) and the latency (step 3). Measured: the desk toy (r = 0.05 m, s = 2:
   ωn₁ = 4, K_e = 30) on its direction step, the ripple at the rolling rate (2 rad/s) was
   2.1 % of the command with ωn₁ = 2, K_e = 15, 0.38 % with step 0 (fast modes ζ >= 0.766,
   ``Linearize``). The paper robot (s = 1) keeps ωn₁ = 2 and K_e = 15.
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
   50 rad/s and step 0's ωn₁) with ``ωn₂,torque`` as an extra bound on ωn₂. Without a
   latency, the same bounds with θ = 0: ``ωn₂ = min(50, ωn₂,torque)``,
   ``ωn₁ = min(ωn₁,nominal, ωn₂ / 5)``.
4. **Stage 1 and the tilt loop against the inverse response** (:func:`inverse_response_zero`,
   :func:`inverse_response_gains`). Moving the pendulum relative to the shell rolls the
   shell the other way first. In one dimension (pendulum at inertial tilt β, robot at x,
   the pendulum's side — the pendulum, plus the spar when rolling about the spar axis —
   with inertia ``I_O`` about the sphere centre O), Lagrange's equations with the motor
   torque eliminated give, linearised about rest (eq. 13–16 is its steady part)::

       (J + M r² − m_P r d) ẍ = r m_P g d β − r (m_P r d − I_O) β̈,

   i.e. ``a(s) = k (1 − s²/z²) β(s)`` with ``k`` the 1-D slope (``tilt.tilt_slope``) and

       z² = m_P g d / (m_P r d − I_O):

   a zero at ``+z`` (non-minimum phase) when ``I_O < m_P r d``. Stage 1 (eq. 19; velocity
   mode likewise) closes ``L(s) = (2ζ₁ωn₁ s + ωn₁²)/s² · (1 − s²/z²) · G(s)`` through the
   tilt loop ``G`` (mapper + stage 2). Above the tilt loop's bandwidth ``ω_t``
   (``G ≈ ω_t / s``) the velocity feedback sees the shell's reaction: ``L`` tends to the
   negative real plateau ``−2ζ₁ ωn₁ ω_t / z²`` — the stage-1 loop is unstable when that
   reaches 1 (large robots: z ≈ 5.5–6.5 rad/s at 0.4–0.5 m radius, ωn₁ = 2, ω_t = K_e = 15
   give 1.4–1.9: a limit cycle that saturates tilt and torque). The rule keeps a gain
   margin ``GM`` (2, 6 dB) and the cascade separation ``N`` (5) between ωn₁ and ω_t::

       2 ζ₁ ωn₁ ω_t <= z² / GM,   ω_t >= N ωn₁   =>   ωn₁ <= z / sqrt(2 ζ₁ N GM),

   and with the robust mapper (``ω_t = K_e``: the pointing loop ``K_v K_e / ((s + K_v)(s +
   K_e))`` with its rate feed-forward, the shell's rotation fed forward)
   ``K_e = min(K_e, z² / (2 ζ₁ ωn₁ GM))``; in the paper mapper mode (no mapper state) ``ω_t = 2
   ζ₂ ωn₂`` of stage 2's PD and only ωn₁ is lowered. Before that, K_e is bounded by the torque
   like ωn₂
   (:func:`torque_limited_error_gain`): the pointing loop corrects an error Δ at the rate
   ``K_e Δ`` and, to stop without overshoot within Δ, decelerates at ``(K_e Δ)² / (2Δ)``, which
   the mapper's acceleration limit ``A`` (``pointing.acceleration_limit_for``: the torque left
   after holding, over the effective inertia) must allow: ``K_e <= sqrt(2 A / Δ)``, Δ the
   design step (0.25 rad). Faster, the mapper runs into its own limit and rings (RT-G,
   A = 13.6 rad/s²: K_e <= 10.4 instead of 15). The paper robot (z = 11.4 rad/s along
   shell x) keeps ωn₁ = 2 and K_e = 15 (plateau 0.47, exact gain margin 2.06).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..params import RobotParams

__all__ = ["RobotGains", "REFERENCE_RADIUS", "REFERENCE_GRAVITY", "similarity_scale",
           "nominal_outer_gains", "torque_limited_stage2_frequency", "actuator_inertia_at_rest",
           "DEFAULT_DESIGN_STEP", "DEFAULT_MAX_TILT_CAP", "INVERSE_RESPONSE_GAIN_MARGIN",
           "TILT_LOOP_SEPARATION", "pendulum_side_inertia", "inverse_response_zero",
           "tilt_loop_bandwidth", "inverse_response_loop_gain", "inverse_response_gains",
           "stage1_loop_margin", "Stage1Margin", "torque_limited_error_gain",
           "mapper_gains"]

DEFAULT_DESIGN_STEP = 0.25
DEFAULT_MAX_TILT_CAP = 0.5
#: Gain margin [-] the rule keeps against the inverse response (step 4): 2, i.e. 6 dB.
INVERSE_RESPONSE_GAIN_MARGIN = 2.0
#: Ratio ω_t / ωn₁ [-] the rule keeps between the tilt loop and stage 1 (cascade, 3–10×).
TILT_LOOP_SEPARATION = 5.0


#: The reference design of step 0 (the paper robot): radius r₀ [m] and gravity g₀ [m/s²].
REFERENCE_RADIUS = 0.2
REFERENCE_GRAVITY = 9.81


def similarity_scale(params: RobotParams) -> float:
    """Step 0's ``s = sqrt((g / g₀) (r₀ / r))`` [-]: the factor by which a robot's time scale
    ``sqrt(r / g)`` is shorter than the paper robot's (r₀ = 0.2 m, g₀ = 9.81 m/s²)."""
    return math.sqrt((params.gravity / REFERENCE_GRAVITY) * (REFERENCE_RADIUS / params.radius))


def nominal_outer_gains(params: RobotParams, stage1_frequency: float, error_gain: float,
                        rate_gain: float, rate_feed_forward: bool = True
                        ) -> tuple[float, float]:
    """Step 0: ``(ωn₁, K_e)`` [rad/s, 1/s], the reference design's ``stage1_frequency`` and
    ``error_gain`` (the paper robot's 2 rad/s and 15 1/s) times ``max(1, s)``, ``s`` the
    :func:`similarity_scale`; ``K_e`` no more than ``pointing.largest_error_gain`` of the
    mapper's ``rate_gain`` K_v (K_v/2 with the rate feed-forward, K_v/4 without)."""
    from .pointing import largest_error_gain
    scale = max(1.0, similarity_scale(params))
    return stage1_frequency * scale, min(error_gain * scale,
                                         largest_error_gain(rate_gain, rate_feed_forward))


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
    from ..envelope import FeasibilityConfig, holding_torque, robot_envelope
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


def pendulum_side_inertia(params: RobotParams, axis: str) -> float:
    """``I_O`` [kg·m²]: inertia about the sphere centre O of what moves with the pendulum when
    the robot rolls along the shell's ``axis`` (the complement of ``tilt.rolling_inertia``):
    along y (rolling about the spar axis, shell x) the pendulum and the spar,
    ``I_P,x + I_D,x + m_P d²``; along x the pendulum alone, ``I_P,y + m_P d²``."""
    d, m = params.pendulum_offset, params.pendulum_mass
    if axis == "y":
        return params.pendulum_inertia[0] + params.spar_inertia[0] + m * d * d
    if axis == "x":
        return params.pendulum_inertia[1] + m * d * d
    raise ValueError(f"axis = {axis!r} is invalid; allowed: 'x' or 'y'")


def inverse_response_zero(params: RobotParams) -> float:
    """``z`` [rad/s] (module docstring, step 4): the right-half-plane zero of the rolling
    acceleration's response to the pendulum's inertial tilt, ``z² = m_P g d / (m_P r d −
    I_O)``, the smaller over the two shell axes; ``inf`` when ``I_O >= m_P r d`` on both (no
    inverse response)."""
    m, d, r, g = params.pendulum_mass, params.pendulum_offset, params.radius, params.gravity
    zeros = []
    for axis in ("x", "y"):
        lever = m * r * d - pendulum_side_inertia(params, axis)
        zeros.append(math.sqrt(m * g * d / lever) if lever > 0.0 else math.inf)
    return min(zeros)


def _stage2_frequency(controller) -> tuple[float, float]:
    """(ζ₂, ωn₂) of the stage 2 in use."""
    block = controller.pfl if controller.stage2 == "pfl" else controller.servo
    return block.damping_ratio, block.natural_frequency


def mapper_gains(controller) -> tuple[float, float]:
    """``(K_e, K_v)`` [1/s] the robust mapper will use: the config's, or where one is automatic
    (0) what ``pointing`` resolves it to from stage 2's ωn₂ (``pointing.mapper_gains_for``,
    issue 12; the former defaults 15 and 200 where that does not exist)."""
    from . import pointing
    k_e = float(controller.angle_mapper.error_gain)
    k_v = float(controller.angle_mapper.rate_gain)
    if k_e > 0.0 and k_v > 0.0:
        return k_e, k_v
    resolve = getattr(pointing, "mapper_gains_for", None)
    auto_e, auto_v = resolve(_stage2_frequency(controller)[1]) if resolve else (15.0, 200.0)
    return (k_e if k_e > 0.0 else auto_e), (k_v if k_v > 0.0 else auto_v)


def tilt_loop_bandwidth(controller) -> float:
    """``ω_t`` [rad/s]: the tilt loop's high-frequency gain, ``G(s) ≈ ω_t / s`` (step 4):
    ``K_e`` with the robust mapper, ``2 ζ₂ ωn₂`` of stage 2's PD in the paper mapper mode.
    ``controller``: a ``scenarios.ControllerConfig``."""
    if controller.angle_mapper.mode == "robust":
        return mapper_gains(controller)[0]
    zeta2, omega2 = _stage2_frequency(controller)
    return 2.0 * zeta2 * omega2


def inverse_response_loop_gain(params: RobotParams, controller) -> float:
    """``2 ζ₁ ωn₁ ω_t / z²`` [-]: the plateau of the stage-1 loop above the tilt loop's
    bandwidth (step 4; >= 1: unstable). 0 when the robot has no inverse response."""
    zero = inverse_response_zero(params)
    task = controller.task_space
    return (2.0 * task.damping_ratio * task.natural_frequency * tilt_loop_bandwidth(controller)
            / (zero * zero))


def torque_limited_error_gain(params: RobotParams, controller, *,
                              design_step: float = DEFAULT_DESIGN_STEP) -> float:
    """``sqrt(2 A / Δ)`` [1/s] (step 4): the largest mapper ``K_e`` whose correction of an
    error ``Δ = design_step`` [rad] the mapper's acceleration limit ``A`` [rad/s²] can stop
    without overshoot; ``A`` is the controller's ``angle_mapper.acceleration_limit``, or when
    that is automatic (0) ``pointing.acceleration_limit_for`` with the robot's torque limits
    and the controller's max tilt."""
    from .pointing import acceleration_limit_for
    limit = float(controller.angle_mapper.acceleration_limit)
    if limit <= 0.0:
        limit = acceleration_limit_for(params, params.torque_limits,
                                       controller.task_space.max_tilt)
    return math.sqrt(2.0 * limit / design_step)


def inverse_response_gains(params: RobotParams, controller, *,
                           gain_margin: float = INVERSE_RESPONSE_GAIN_MARGIN,
                           separation: float = TILT_LOOP_SEPARATION) -> tuple[float, float]:
    """Rule step 4: ``(ωn₁, K_e)`` [rad/s, 1/s] for ``controller`` (a
    ``scenarios.ControllerConfig``), neither above its own values. Robust mapper:
    ``K_e <= torque_limited_error_gain``, ``ωn₁ <= min(K_e / N, z / sqrt(2 ζ₁ N GM))``, then
    ``K_e <= z² / (2 ζ₁ ωn₁ GM)``; paper
    mapper: ``ωn₁ <= z² / (2 ζ₁ ω_t GM)`` with ``ω_t = 2 ζ₂ ωn₂``."""
    task = controller.task_space
    zeta1, omega1 = task.damping_ratio, task.natural_frequency
    k_e = mapper_gains(controller)[0]
    if controller.angle_mapper.mode == "robust":
        k_e = min(k_e, torque_limited_error_gain(params, controller))
        omega1 = min(omega1, k_e / separation)
    zero = inverse_response_zero(params)
    if not math.isfinite(zero):
        return omega1, k_e
    squared = zero * zero
    if controller.angle_mapper.mode == "robust":
        omega1 = min(omega1, k_e / separation,
                     zero / math.sqrt(2.0 * zeta1 * separation * gain_margin))
        k_e = min(k_e, squared / (2.0 * zeta1 * omega1 * gain_margin))
        return omega1, k_e
    omega1 = min(omega1, squared / (2.0 * zeta1 * tilt_loop_bandwidth(controller)
                                    * gain_margin))
    return omega1, k_e


@dataclasses.dataclass(frozen=True)
class Stage1Margin:
    """The linear stage-1 loop of step 4, exactly (SI units).

    Fields:
        stable: every closed-loop pole in the open left half-plane.
        gain_margin: ``1 / |L(jω₁₈₀)|`` at the phase crossovers, the smallest [-] (inf if the
            phase never crosses −180°).
        plateau: :func:`inverse_response_loop_gain` [-].
        zero: ``z`` [rad/s].
    """

    stable: bool
    gain_margin: float
    plateau: float
    zero: float


def stage1_loop_margin(params: RobotParams, controller) -> Stage1Margin:
    """Poles and gain margin of ``L(s) = (2ζ₁ωn₁ s + ωn₁²)/s² · (1 − s²/z²) · G(s)`` (step 4),
    ``G = K_v K_e / ((s + K_v)(s + K_e))`` (robust mapper with the rate feed-forward, whose
    ``∂α̇_ref/∂α_d · α̇_d = −K_e α̇_d`` term adds ``K_e s``; ``pointing`` docstring),
    ``K_v K_e / (s² + K_v s + K_v K_e)`` without it, or stage 2's PD loop
    ``(2ζ₂ωn₂ s + ωn₂²) / (s² + 2ζ₂ωn₂ s + ωn₂²)`` (paper mapper)."""
    zero = inverse_response_zero(params)
    task = controller.task_space
    controller_num = np.array([2.0 * task.damping_ratio * task.natural_frequency,
                               task.natural_frequency ** 2])
    zero_poly = np.array([-1.0 / zero ** 2, 0.0, 1.0]) if math.isfinite(zero) else np.ones(1)
    if controller.angle_mapper.mode == "robust":
        k_e, k_v = mapper_gains(controller)
        damping = k_v + (k_e if controller.angle_mapper.rate_feed_forward else 0.0)
        g_num, g_den = np.array([k_v * k_e]), np.array([1.0, damping, k_v * k_e])
    else:
        zeta2, omega2 = _stage2_frequency(controller)
        g_num = np.array([2.0 * zeta2 * omega2, omega2 ** 2])
        g_den = np.array([1.0, 2.0 * zeta2 * omega2, omega2 ** 2])
    numerator = np.polymul(np.polymul(controller_num, zero_poly), g_num)
    denominator = np.polymul(np.array([1.0, 0.0, 0.0]), g_den)
    poles = np.roots(np.polyadd(denominator, numerator))
    frequencies = np.logspace(-3, 4, 20001)
    s = 1j * frequencies
    loop = np.polyval(numerator, s) / np.polyval(denominator, s)
    phase = np.unwrap(np.angle(loop))
    crossings = np.nonzero(np.diff(np.sign(phase + math.pi)))[0]
    margin = min((1.0 / abs(loop[i]) for i in crossings), default=math.inf)
    return Stage1Margin(stable=bool(np.all(poles.real < 0.0)), gain_margin=float(margin),
                        plateau=inverse_response_loop_gain(params, controller)
                        if math.isfinite(zero) else 0.0, zero=zero)
