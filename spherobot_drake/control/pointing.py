"""Singularity-robust pointing of the pendulum (the β → α stage through the keyhole).

Pure Python/numpy (no Drake): the numerical core of the ``"robust"`` mode of
``angle_mapper.PendulumAngleMapper``, on floats and AutoDiffXd alike. Its settings
(``AngleMapperConfig``) and the gain rules from the robot live in
:mod:`~spherobot_drake.control.mapper_config` and are re-exported here.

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

import math
from typing import Any, NamedTuple

from ..scalar import scalar_math, value_of
from .mapper_config import (
    ACCELERATION_BUDGET,
    MAPPER_MODES,
    AngleMapperConfig,
    acceleration_limit_for,
    keyhole_acceleration_gain_for,
    largest_error_gain,
    resolved_config,
)

__all__ = ["AngleMapperConfig", "MAPPER_MODES", "pendulum_axis_in_shell", "pointing_law",
           "PointingLaw", "acceleration_limit_for", "resolved_config", "ACCELERATION_BUDGET",
           "keyhole_acceleration_gain_for", "sweep_damping", "MAX_DAMPING_THRESHOLD",
           "largest_error_gain"]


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
    # The four products of the angles' sines and cosines, each used up to six times below
    # (computed once: the same operations, so the same values bit for bit).
    cDcP, sDcP, sDsP, cDsP = cD * cP, sD * cP, sD * sP, cD * sP
    m0, m1, m2 = sP, -sDcP, cDcP          # n(α_d)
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
    rate_D = (-cDcP * v1 - sDcP * v2) / denominator
    rate_P = cP * v0 + sDsP * v1 - cDsP * v2
    rate_now_D, rate_now_P = alpha_rate_desired
    if config.rate_feed_forward:
        # F = d/dt α̇_ref at a fixed target z_d and a fixed ω_S (their rates are unknown here):
        # n̈_d = R_ISᵀ (ω_S × (ω_S × z_d)), ṁ = c_D α̇D,d + c_P α̇P,d, v̇ = n̈_d + K_e (ṅ_d − ṁ).
        e0, e1, e2 = w1 * c2 - w2 * c1, w2 * c0 - w0 * c2, w0 * c1 - w1 * c0
        u0 = r00 * e0 + r10 * e1 + r20 * e2 - k * cP * rate_now_P + k * d0
        u1 = (r01 * e0 + r11 * e1 + r21 * e2
              + k * (d1 + cDcP * rate_now_D - sDsP * rate_now_P))
        u2 = (r02 * e0 + r12 * e1 + r22 * e2
              + k * (d2 + sDcP * rate_now_D + cDsP * rate_now_P))
        # ċ_D·v + c_D·v̇, the denominator's rate (the taper's included), ċ_P·v + c_P·v̇.
        cross = cDsP * v1 + sDsP * v2
        cos_rate = -sP * rate_now_P
        denominator_rate = 2.0 * cP * cos_rate
        if sigma < sigma0:
            denominator_rate = denominator_rate - (4.0 * damping * damping * taper * ratio
                                                   * cos_rate / sigma0)
        sDcP_v1, cDcP_v2 = sDcP * v1, cDcP * v2  # (each used twice)
        feed_D = (rate_now_D * (sDcP_v1 - cDcP_v2) + rate_now_P * cross
                  - cDcP * u1 - sDcP * u2 - rate_D * denominator_rate) / denominator
        feed_P = (rate_now_D * cross + rate_now_P * (-sP * v0 + sDcP_v1 - cDcP_v2)
                  + cP * u0 + sDsP * u1 - cDsP * u2)
        target_D, target_P = rate_D + feed_D / kv, rate_P + feed_P / kv
    else:
        target_D, target_P = rate_D, rate_P
    limit = config.rate_limit
    # Float targets (so float rates: a target is its rate plus the feed-forward, or the
    # rate) inside the box, the common case, need no clip: no call.
    if not (type(target_D) is float and type(target_P) is float
            and -limit <= rate_D <= limit and -limit <= rate_P <= limit
            and -limit <= target_D <= limit and -limit <= target_P <= limit):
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
