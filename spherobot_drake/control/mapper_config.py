"""The β → α mapper's settings and the gain rules that come from the robot.

``AngleMapperConfig`` (the settings of ``angle_mapper.PendulumAngleMapper``) and the rules
that fill its automatic fields from a robot: the acceleration limit
(:func:`acceleration_limit_for`), its keyhole gain (:func:`keyhole_acceleration_gain_for`) and
the largest pointing-error gain for a rate gain (:func:`largest_error_gain`). The law they
configure, and why each setting is what it is, is in :mod:`~spherobot_drake.control.pointing`'s
docstring; :mod:`pointing` re-exports everything here.

Pure Python/numpy (no Drake). Units: gains [1/s], rates [rad/s], accelerations [rad/s²],
inertias [kg·m²], torques [N·m].
"""

import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from ..dynamics import STATE_SIZE, RobotModel, StateIndex, pfl_torque
from ..params import RobotParams
from ..validation import require_positive_finite

__all__ = ["AngleMapperConfig", "MAPPER_MODES", "ACCELERATION_BUDGET", "acceleration_limit_for",
           "resolved_config", "keyhole_acceleration_gain_for", "largest_error_gain"]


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
