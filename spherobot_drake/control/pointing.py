"""Singularity-robust pointing of the pendulum (the β → α stage through the keyhole).

Pure Python/numpy (no Drake): the numerical core of the ``"robust"`` mode of
``angle_mapper.PendulumAngleMapper``, on floats and AutoDiffXd alike.

Kinematics (shell frame S). The pendulum axis for actuator angles ``α = (αD, αP)`` is

    n(α) = Rx(αD) Ry(αP) e_z = (sin αP, −sin αD cos αP, cos αD cos αP)

(the mass hangs along ``−n``; eq. 26 with the virtual angle dropped). Its Jacobian has two
**orthogonal** columns,

    ∂n/∂αD = (0, −cos αD cos αP, −sin αD cos αP)      (length |cos αP|)
    ∂n/∂αP = (cos αP, sin αD sin αP, −cos αD sin αP)  (length 1),

so ``JᵀJ = diag(cos² αP, 1)``: the joint axes are the singular directions and
``σ = |cos αP|`` is the smallest singular value, zero at the keyhole ``αP = ±π/2``
(MODEL.md, "Gimbal lock of the mechanism").

Law (closed-loop inverse kinematics with damped least squares, second order). The mapper holds
``α_d`` and ``α̇_d`` as its own continuous state. With the target ``n_d = R_ISᵀ z_d`` (eq. 24–25)
and its rate for a fixed tilt ``ṅ_d = −R_ISᵀ (ω_S × z_d)``:

    w      = ṅ_d + K_e (n_d − n(α_d))                          (CLIK: feed-forward + error)
    α̇_ref  = ( c_D·w / (cos² αP + λ²),  c_P·w )               (DLS; c_D, c_P the columns)
    λ²     = λ0² (1 − (cos αP / σ0)²)²  for |cos αP| < σ0, else 0   (damping only near it)
    F      = ∂α̇_ref/∂α_d · α̇_d + ∂α̇_ref/∂R_IS · Ṙ_IS      (rate feed-forward, or 0)
    α̇_tgt  = clip(α̇_ref + F / K_v, ±rate_limit)
    α̈_d    = clip(K_v (α̇_tgt − α̇_d), ±(A_D(αP), A))
    A_D(αP) = A / (1/b + (1 − 1/b) cos² αP)     (b = keyhole_acceleration_gain)

The αD limit grows toward the keyhole because the inertia αD moves does: the spar and
pendulum's effective inertia about the spar axis is ``S_DD(αP) ≈ S_DD,⊥ + (S_DD(0) − S_DD,⊥)
cos² αP`` (the pendulum's mass swings round that axis at a radius ``d |cos αP|``; paper robot
0.0299 → 0.0028 kg·m², within 1e-4 of the exact PFL's S), so the same torque buys
``b = S_DD(0) / S_DD,⊥`` (10.7) times the acceleration there.

Away from the keyhole (``|cos αP| >= σ0``) this is the exact inverse, so ``n(α_d)`` follows
``n_d`` as the paper's eq. 27–28 would (without the feed-forward the error obeys
``ë + K_v ė + K_v K_e e = n̈_d`` to first order: critically damped or overdamped for
``K_v >= 4 K_e``; with it, the cascade below). Near it the αD rate is
damped: ``|c_D·w| / (σ² + λ²) <= |w| σ/(σ² + λ²)``, at most ``|w| / (2 λ0 sqrt(1 − ...))`` —
and clipped — so instead of slewing αD by π at ``ω⊥/σ`` the mechanism passes with αD nearly
still while αP passes ``π/2`` (the second joint solution ``(αD + π, π − αP)`` is reached
continuously: the azimuth–elevation mount's zenith pass), at the price of a pointing error
(angle between ``n(α_d)`` and ``n_d``) of about the miss distance of the pass, which the
``K_e`` term removes once ``σ`` grows again. ``α_d`` is a continuous state: no branch
selection and no 2π jumps are needed.

The rate feed-forward (``AngleMapperConfig.rate_feed_forward``, default on). ``α̇_d`` follows
``α̇_ref`` through the first-order lag ``K_v``; while ``α̇_ref`` moves, ``α̇_d`` trails it by
about ``(d/dt α̇_ref) / K_v``, and on a circle that lag is a pointing error which turns the
shell about its uncontrolled axis: with ``K_v`` 200 → 100 1/s the 60 s circle's largest
``|αP|`` grew from 1.12 to 1.45 rad (README, "Performance"). ``F`` is the part of
``d/dt α̇_ref`` known from the state: through ``α_d`` (``ṁ = c_D α̇D,d + c_P α̇P,d``, ``m =
n(α_d)``) and through the shell's rotation at the present ``ω_S`` (``ṅ_d`` as above and
``n̈_d = R_ISᵀ (ω_S × (ω_S × z_d))``), i.e. ``d/dt`` of both DLS rows of the law at a fixed
``z_d``, ``ω_S`` and damping ``λ0`` (the taper's own rate included). The rest — the
target's rate ``ż_d`` (stage 1's tilt rate) and ``ω̇_S`` (which depends on ``α̈`` and so on
``α̈_d``: an algebraic loop) — is left to ``K_v``. With ``F`` the rate error ``δ = α̇_ref −
α̇_d`` obeys ``δ̇ = −K_v δ + (ż_d, ω̇_S terms)``, and away from the keyhole the pointing error
``ė = −K_e e + J δ``: a cascade of the real poles ``−K_v`` and ``−K_e`` for any ratio
(:func:`largest_error_gain`), so ``K_v`` can come down to 60 1/s, where the loop's fastest
modes are stage 2's 50 1/s, without the lag (the circle's largest ``|αP|`` 0.93 rad,
RMS 2.0 mm, against 1.12 rad and 2.0 mm with ``K_v`` = 200 1/s and no feed-forward). An
``F`` enters as a lead on the rate target, ``α̈_d = K_v (α̇_ref + F/K_v − α̇_d)``, clipped to
the rate box like ``α̇_ref`` before: the box stays invariant and the law continuous; the
acceleration clip bounds ``α̈_d`` as before.

Damping that follows the speed (:func:`sweep_damping`). In the damped band the αD rate is at
most ``|w| / (2λ)`` (the DLS gain ``σ/(σ² + λ²)`` peaks at σ = λ), and it builds up while
σ sweeps over about λ at the target's rate ``|ṅ_d|``, i.e. within ``λ / |ṅ_d|``: the pass
asks ``α̈_D ≈ |ṅ_d|² / (2 λ²)``, which the keyhole's αD limit ``b A`` allows only for
``λ >= |ṅ_d| / sqrt(2 b A)``. So λ0 is at least that (and σ0 grows in proportion, at most
0.5): a slow robot or a slow pass keeps the defaults (paper robot, 5 N·m, b A = 1110 rad/s²:
λ0 = 0.03 up to |ṅ_d| = 1.4 rad/s, i.e. 0.28 m/s of rolling); a heavy robot rolling fast
gets a wider, stronger band (RT-G, b A = 106 rad/s², at 2 rad/s: λ0 = 0.14, σ0 = 0.37),
where with the fixed band αD ran into its acceleration limit and the pointing error grew to
0.9 rad after the pass.

Guarantees (for the state started inside the limits, e.g. from the plant's α̇):
    ``|α̈_P,d| <= A`` and ``|α̈_D,d| <= A_D(αP) <= b A`` always (a clip), i.e. about the same
    torque ``S_DD(αP) |α̈_D,d|`` at every αP;
    ``|α̇_d,i| <= rate_limit`` always: ``α̇_tgt`` is clipped to ±rate_limit and ``α̈_d`` has the
    sign of ``α̇_tgt − α̇_d``, so the box ``|α̇_d,i| <= rate_limit`` is invariant;
    the pointing error is *not* bounded a priori: it is an output to be logged (measured
    through keyhole passes in ``benchmarks/random_drives.py``).
"""

import dataclasses
import math
from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np

from ..dynamics import STATE_SIZE, RobotModel, StateIndex, pfl_torque
from ..params import RobotParams
from ..scalar import scalar_math, value_of
from ..validation import require_positive_finite

__all__ = ["AngleMapperConfig", "MAPPER_MODES", "pendulum_axis_in_shell", "pointing_law",
           "PointingLaw", "acceleration_limit_for", "resolved_config", "ACCELERATION_BUDGET",
           "keyhole_acceleration_gain_for", "sweep_damping", "MAX_DAMPING_THRESHOLD",
           "largest_error_gain"]


#: Modes of the β → α stage: the singularity-robust law (default) and the paper's exact
#: extraction (eq. 27–28), kept for reproduction.
MAPPER_MODES = ("robust", "paper")

#: Share of the spare torque that the automatic acceleration limit may use [-] (the rest is
#: left to stage 2's feedback).
ACCELERATION_BUDGET = 0.8

#: Default floor on ``ρ = |cos αP,d|`` in the paper mode's rate formulas [-]
#: (``angle_mapper.GIMBAL_LOCK_GUARD``).
_PAPER_GUARD = 1e-3


# No `from __future__ import annotations` in this module: yaml_load_typed needs real types.
@dataclasses.dataclass
class AngleMapperConfig:
    """Settings of ``angle_mapper.PendulumAngleMapper`` (loadable with ``yaml_load_typed``).

    Fields:
        mode: ``"robust"`` (default: the law of this module, α_d held as a state) or
            ``"paper"`` (the exact, stateless extraction of eq. 27–28 with its rate formulas).
        error_gain: K_e [1/s], > 0: rate at which a pointing error is removed.
        rate_gain: K_v [1/s], > 0: bandwidth of α̇_d following α̇_ref; with the feed-forward
            the pointing loop is the cascade ``−K_v``, ``−K_e`` (keep ``K_v >= 2 K_e``),
            without it ``K_v >= 4 K_e`` keeps it critically damped or overdamped.
        damping_threshold: σ0 [-] in (0, 1): damping acts only where ``|cos αP,d| < σ0``.
        damping: λ0 [-], > 0: the largest damping (at ``cos αP,d = 0``).
        rate_limit: largest |α̇_d| per joint [rad/s], > 0.
        acceleration_limit: A, the largest |α̈_P,d| and |α̈_D,d| at αP = 0 [rad/s²], >= 0; 0
            (default) means "from the robot": :func:`acceleration_limit_for` (the torque left
            after holding the
            largest tilt, divided by the effective inertia).
        keyhole_acceleration_gain: b >= 1, how much larger the αD limit is at the keyhole
            (module docstring); 0 (default) means "from the robot"
            (:func:`keyhole_acceleration_gain_for`), 1 a constant limit.
        gimbal_lock_guard: paper mode only: floor on ``|cos αP,d|`` in its rate formulas [-],
            in (0, 1).
        rate_feed_forward: add ``F``, the part of ``d/dt α̇_ref`` known from the state, to
            ``α̈_d`` (module docstring, "The rate feed-forward"); False: the law without it
            (the defaults before session 7: K_v = 200 1/s, no feed-forward).

    Defaults: K_e = 15 1/s, K_v = 60 1/s and the rate feed-forward: the pointing loop's poles,
    measured with Drake's ``Linearize`` on the full loop (``spherobot analyze``), are about
    −25.5 ± 8.7j and −24.7 ± 12.3j 1/s (ζ >= 0.87), several times the stage-1 bandwidth of
    2 rad/s and below stage 2's −50 1/s, so the loop's fastest mode is stage 2's and an
    explicit integrator's step can be 2.5× the one K_v = 200 1/s allowed (README,
    "Performance"). Without the feed-forward (K_v = 200 1/s, the former default: real poles
    −27, −31, −88, −100 1/s) larger K_e with K_v/K_e smaller ran into stage 2's 50 rad/s
    (K_e = 25, K_v = 150: ζ = 0.30; K_e = 40, K_v = 200: unstable). σ0 = 0.08 (the last 4.6°
    before the keyhole) and λ0 = 0.03: a near miss wider than σ0 is followed exactly (αD slews,
    within the rate limit of 30 rad/s and the keyhole-scaled acceleration limit), a closer one
    is passed with αD nearly still and a pointing error of about the miss distance
    (benchmarks/random_drives.py and the README's keyhole table measure both). The acceleration
    limit and its keyhole gain come
    from the robot (:func:`resolved_config`).
    """

    mode: str = "robust"
    error_gain: float = 15.0
    rate_gain: float = 60.0
    damping_threshold: float = 0.08
    damping: float = 0.03
    rate_limit: float = 30.0
    acceleration_limit: float = 0.0
    keyhole_acceleration_gain: float = 0.0
    gimbal_lock_guard: float = _PAPER_GUARD
    rate_feed_forward: bool = True

    def validate(self) -> "AngleMapperConfig":
        """Raise ``ValueError`` naming the first invalid field; return ``self``."""
        if self.mode not in MAPPER_MODES:
            raise ValueError(f"AngleMapperConfig.mode = {self.mode!r} is invalid; allowed: "
                             f"one of {MAPPER_MODES}")
        for name in ("error_gain", "rate_gain", "damping", "rate_limit"):
            require_positive_finite(f"AngleMapperConfig.{name}", getattr(self, name))
        require_positive_finite("AngleMapperConfig.acceleration_limit",
                                self.acceleration_limit, allow_zero=True)
        gain = require_positive_finite("AngleMapperConfig.keyhole_acceleration_gain",
                                       self.keyhole_acceleration_gain, allow_zero=True)
        if 0.0 < gain < 1.0:
            raise ValueError(f"AngleMapperConfig.keyhole_acceleration_gain = {gain!r} is "
                             "invalid; allowed: 0 (from the robot) or >= 1")
        for name in ("damping_threshold", "gimbal_lock_guard"):
            value = require_positive_finite(f"AngleMapperConfig.{name}", getattr(self, name))
            if value >= 1.0:
                raise ValueError(f"AngleMapperConfig.{name} = {value!r} is invalid; "
                                 f"allowed: 0 < {name} < 1")
        return self


def acceleration_limit_for(params: RobotParams, torque_limits: Sequence[float],
                           max_tilt: float, *, fraction: float = ACCELERATION_BUDGET) -> float:
    """The automatic ``acceleration_limit`` [rad/s²] for a robot and its torque limits.

    ``fraction · min_i (τ_max,i − m_P g d sin(max_tilt)) / S_ii``: the torque left after
    holding the pendulum at the largest tilt (MODEL.md, "Gains, actuator limits and
    latency"), over the effective inertia ``S`` of ``τ = S u + h`` at rest (the exact PFL's,
    ``dynamics.pfl_torque``). Paper robot, 5 N·m, max tilt 0.5 rad: S = diag(0.0299,
    0.0274) kg·m², about 103 rad/s².

    Raises ``ValueError`` if a torque limit cannot even hold the largest tilt.
    """
    model = RobotModel(params)
    rest = np.zeros(STATE_SIZE)
    rest[StateIndex.QUATERNION] = [1.0, 0.0, 0.0, 0.0]
    bias = pfl_torque(model, rest, np.zeros(2))
    holding = params.pendulum_mass * params.gravity * params.pendulum_offset * math.sin(
        max_tilt)
    limits = []
    for i, tau_max in enumerate(torque_limits):
        inertia = float(pfl_torque(model, rest, np.eye(2)[i])[i] - bias[i])
        spare = float(tau_max) - holding
        if spare <= 0.0:
            raise ValueError(f"torque limit {float(tau_max):g} N*m of actuator {'DP'[i]} cannot "
                             f"hold the largest tilt {max_tilt:g} rad (needs {holding:.3g} "
                             "N*m); allowed: a larger torque limit or a smaller max_tilt")
        limits.append(fraction * spare / inertia)
    return min(limits)


def largest_error_gain(rate_gain: float, rate_feed_forward: bool = True) -> float:
    """The largest ``K_e`` [1/s] the gain rule pairs with ``K_v = rate_gain`` [1/s]: ``K_v/2``
    with the rate feed-forward (the pointing loop away from the keyhole is then the cascade
    of two first-order lags ``−K_v`` and ``−K_e``, real for any ratio; half keeps them apart),
    ``K_v/4`` without it (``ë + K_v ė + K_v K_e e = n̈_d``: critically damped at ``K_v = 4
    K_e``). Module docstring, "The rate feed-forward"."""
    return rate_gain / (2.0 if rate_feed_forward else 4.0)


def resolved_config(config: AngleMapperConfig, params: RobotParams,
                    torque_limits: Sequence[float], max_tilt: float) -> AngleMapperConfig:
    """``config`` with an automatic (zero) ``acceleration_limit`` replaced by
    :func:`acceleration_limit_for`; a copy, validated."""
    config = dataclasses.replace(config).validate()
    if config.acceleration_limit == 0.0:
        config.acceleration_limit = acceleration_limit_for(params, torque_limits, max_tilt)
    if config.keyhole_acceleration_gain == 0.0:
        config.keyhole_acceleration_gain = keyhole_acceleration_gain_for(params)
    return config


def _spar_axis_inertia(model: RobotModel, alpha_P: float) -> float:
    """``S_DD`` [kg·m²] of the exact PFL at rest with the pendulum hanging at ``α_P``."""
    half = 0.5 * alpha_P
    state = np.zeros(STATE_SIZE)
    state[StateIndex.QUATERNION] = [math.cos(half), 0.0, -math.sin(half), 0.0]  # Ry(−αP)
    state[StateIndex.ALPHA_P] = alpha_P
    bias = pfl_torque(model, state, np.zeros(2))
    return float(pfl_torque(model, state, np.array([1.0, 0.0]))[0] - bias[0])


def keyhole_acceleration_gain_for(params: RobotParams) -> float:
    """``b = S_DD(0) / S_DD(π/2)``: the effective inertia about the spar axis with the pendulum
    across it over that with the pendulum along it (module docstring; paper robot 10.7)."""
    model = RobotModel(params)
    return max(1.0, _spar_axis_inertia(model, 0.0) / _spar_axis_inertia(model, 0.5 * math.pi))


class PointingLaw(NamedTuple):
    """One evaluation of :func:`pointing_law` (Python scalars, float or AutoDiffXd).

    Fields: alpha_acceleration (α̈_D,d, α̈_P,d) [rad/s²]; alpha_rate_reference α̇_ref [rad/s]
    (clipped); alpha_rate_target: the rate α̈_d drives α̇_d to, ``clip(α̇_ref + F/K_v)``
    [rad/s] (α̇_ref without the feed-forward);
    pointing_error: angle between ``n(α_d)`` and ``n_d`` [rad] (float); singular_value:
    ``|cos αP,d|`` [-] (float).
    """

    alpha_acceleration: tuple
    alpha_rate_reference: tuple
    alpha_rate_target: tuple
    pointing_error: float
    singular_value: float


def pendulum_axis_in_shell(alpha_D: Any, alpha_P: Any) -> tuple:
    """``n(α) = (sin αP, −sin αD cos αP, cos αD cos αP)``: the pendulum axis in S (eq. 26)."""
    ops = scalar_math(alpha_D + alpha_P)
    sD, cD, sP, cP = ops.sin(alpha_D), ops.cos(alpha_D), ops.sin(alpha_P), ops.cos(alpha_P)
    return (sP, -sD * cP, cD * cP)


def pointing_law(R_IS, omega_S, z_d, alpha_desired, alpha_rate_desired,
                 config: AngleMapperConfig) -> PointingLaw:
    """The law of the module docstring.

    Args:
        R_IS: shell orientation as 3 rows (shell → inertial).
        omega_S: shell angular velocity [rad/s], frame I.
        z_d: desired pendulum axis in I (unit; eq. 20).
        alpha_desired, alpha_rate_desired: the mapper's state ``α_d`` [rad], ``α̇_d`` [rad/s].
        config: a validated :class:`AngleMapperConfig`.
    """
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R_IS
    z0, z1, z2 = z_d
    w0, w1, w2 = omega_S
    # n_d = R_ISᵀ z_d and ṅ_d = −R_ISᵀ (ω_S × z_d).
    n0 = r00 * z0 + r10 * z1 + r20 * z2
    n1 = r01 * z0 + r11 * z1 + r21 * z2
    n2 = r02 * z0 + r12 * z1 + r22 * z2
    c0, c1, c2 = w1 * z2 - w2 * z1, w2 * z0 - w0 * z2, w0 * z1 - w1 * z0
    d0 = -(r00 * c0 + r10 * c1 + r20 * c2)
    d1 = -(r01 * c0 + r11 * c1 + r21 * c2)
    d2 = -(r02 * c0 + r12 * c1 + r22 * c2)
    alpha_D, alpha_P = alpha_desired
    # math for floats (no call to pick it), else scalar_math's ufuncs (AutoDiffXd).
    ops = (math if type(alpha_D) is float and type(alpha_P) is float
           else scalar_math(alpha_D + alpha_P))
    sD, cD, sP, cP = ops.sin(alpha_D), ops.cos(alpha_D), ops.sin(alpha_P), ops.cos(alpha_P)
    m0, m1, m2 = sP, -sD * cP, cD * cP          # n(α_d)
    k = config.error_gain
    v0, v1, v2 = d0 + k * (n0 - m0), d1 + k * (n1 - m1), d2 + k * (n2 - m2)
    kv, a_limit = config.rate_gain, config.acceleration_limit
    if a_limit <= 0.0 or config.keyhole_acceleration_gain < 1.0:
        raise ValueError("pointing_law needs a config with its automatic limits resolved "
                         "(pointing.resolved_config)")
    # Values for the branches: `type(x) is float` first (the float path), no call.
    sigma = abs(cP if type(cP) is float else value_of(cP))
    sweep_squared = d0 * d0 + d1 * d1 + d2 * d2
    damping, sigma0 = sweep_damping(math.sqrt(
        sweep_squared if type(sweep_squared) is float else value_of(sweep_squared)), config)
    if sigma < sigma0:
        ratio = cP / sigma0
        taper = 1.0 - ratio * ratio
        damping_squared = damping * damping * taper * taper
    else:
        damping_squared = 0.0
    denominator = cP * cP + damping_squared
    rate_D = (-cD * cP * v1 - sD * cP * v2) / denominator
    rate_P = cP * v0 + sD * sP * v1 - cD * sP * v2
    rate_now_D, rate_now_P = alpha_rate_desired
    if config.rate_feed_forward:
        # F = d/dt α̇_ref at a fixed target z_d and a fixed ω_S (their rates are unknown here):
        # n̈_d = R_ISᵀ (ω_S × (ω_S × z_d)), ṁ = c_D α̇D,d + c_P α̇P,d, v̇ = n̈_d + K_e (ṅ_d − ṁ).
        e0, e1, e2 = w1 * c2 - w2 * c1, w2 * c0 - w0 * c2, w0 * c1 - w1 * c0
        u0 = r00 * e0 + r10 * e1 + r20 * e2 - k * cP * rate_now_P + k * d0
        u1 = (r01 * e0 + r11 * e1 + r21 * e2
              + k * (d1 + cD * cP * rate_now_D - sD * sP * rate_now_P))
        u2 = (r02 * e0 + r12 * e1 + r22 * e2
              + k * (d2 + sD * cP * rate_now_D + cD * sP * rate_now_P))
        # ċ_D·v + c_D·v̇, the denominator's rate (the taper's included), ċ_P·v + c_P·v̇.
        cross = cD * sP * v1 + sD * sP * v2
        cos_rate = -sP * rate_now_P
        denominator_rate = 2.0 * cP * cos_rate
        if sigma < sigma0:
            denominator_rate = denominator_rate - (4.0 * damping * damping * taper * ratio
                                                   * cos_rate / sigma0)
        feed_D = (rate_now_D * (sD * cP * v1 - cD * cP * v2) + rate_now_P * cross
                  - cD * cP * u1 - sD * cP * u2 - rate_D * denominator_rate) / denominator
        feed_P = (rate_now_D * cross + rate_now_P * (-sP * v0 + sD * cP * v1 - cD * cP * v2)
                  + cP * u0 + sD * sP * u1 - cD * sP * u2)
        target_D, target_P = rate_D + feed_D / kv, rate_P + feed_P / kv
    else:
        target_D, target_P = rate_D, rate_P
    limit = config.rate_limit
    rate_D, rate_P = _clip_pair(rate_D, rate_P, limit, limit)
    target_D, target_P = _clip_pair(target_D, target_P, limit, limit)
    inverse_gain = 1.0 / config.keyhole_acceleration_gain
    cos_squared = sigma * sigma
    a_limit_D = a_limit / (inverse_gain + (1.0 - inverse_gain) * cos_squared)
    accel = _clip_pair(kv * (target_D - rate_now_D), kv * (target_P - rate_now_P), a_limit_D,
                       a_limit)
    cross_squared = ((m1 * n2 - m2 * n1) ** 2 + (m2 * n0 - m0 * n2) ** 2
                     + (m0 * n1 - m1 * n0) ** 2)
    dot = m0 * n0 + m1 * n1 + m2 * n2
    if type(dot) is not float:
        cross_squared, dot = value_of(cross_squared), value_of(dot)
    error = math.atan2(math.sqrt(cross_squared), dot)
    # tuple.__new__: the NamedTuple without its Python-level __new__ (a call less).
    return tuple.__new__(PointingLaw, (accel, (rate_D, rate_P), (target_D, target_P),
                                       error, sigma))


#: Upper bound on the sweep-scaled damping threshold σ0 [-] (:func:`sweep_damping`): the
#: damped band never reaches beyond |cos αP| = 0.5 (30° from the keyhole).
MAX_DAMPING_THRESHOLD = 0.5


def sweep_damping(sweep_rate: float, config: AngleMapperConfig) -> tuple[float, float]:
    """``(λ0, σ0)`` at the target's sweep rate ``|ṅ_d|`` [rad/s] (module docstring, "Damping
    that follows the speed"): ``λ0 = max(config.damping, |ṅ_d| / sqrt(2 b A))``, σ0 scaled
    with it (``σ0 λ0 / config.damping``, at most :data:`MAX_DAMPING_THRESHOLD`)."""
    floor = sweep_rate / math.sqrt(2.0 * config.acceleration_limit
                                   * config.keyhole_acceleration_gain)
    # max() and min() written out (the same results, NaN included; a builtin call each).
    smallest = config.damping
    damping = floor if floor > smallest else smallest
    threshold = config.damping_threshold * damping / smallest
    return damping, (threshold if threshold < MAX_DAMPING_THRESHOLD else MAX_DAMPING_THRESHOLD)


def _clip(x: Any, limit: float) -> Any:
    """``x`` clipped to ``±limit`` (the clipped value with zero derivatives)."""
    value = x if type(x) is float else value_of(x)
    if value > limit:
        return 0.0 * x + limit
    if value < -limit:
        return 0.0 * x - limit
    return x


def _clip_pair(x: Any, y: Any, limit_x: float, limit_y: float) -> tuple:
    """``(_clip(x, limit_x), _clip(y, limit_y))`` in one call (floats inside their limits,
    the common case, without a further call)."""
    if type(x) is float and type(y) is float and (
            -limit_x <= x <= limit_x and -limit_y <= y <= limit_y):
        return x, y
    return _clip(x, limit_x), _clip(y, limit_y)
