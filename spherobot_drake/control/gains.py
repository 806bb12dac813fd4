"""Gain design shared by every controller block: (ζ, ωn) -> PD / PI gains, and the
latency-aware bandwidth rule (:func:`gains_for_latency`)."""

from __future__ import annotations

import dataclasses
import math

from ..validation import require, require_positive_finite, to_float

__all__ = ["second_order_gains", "LatencyGains", "loop_latency",
           "crossover_per_natural_frequency", "gains_for_latency",
           "NOMINAL_STAGE2_FREQUENCY", "NOMINAL_STAGE1_FREQUENCY", "DEFAULT_SEPARATION"]


def second_order_gains(damping_ratio: float, natural_frequency: float) -> tuple[float, float]:
    """``(Kp, Kd) = (ωn², 2 ζ ωn)`` for ``ë + Kd ė + Kp e = 0`` (eq. 19 and eq. 33).

    Args:
        damping_ratio: ζ [-], > 0.
        natural_frequency: ωn [rad/s], > 0.

    The closed loop ``s² + Kd s + Kp`` then has poles ``−ζ ωn ± j ωn sqrt(1 − ζ²)``. The same
    formula gives ``(Ki, Kp)`` of a PI loop around an integrator (velocity control).
    """
    zeta = require_positive_finite("damping_ratio", damping_ratio)
    omega = require_positive_finite("natural_frequency", natural_frequency)
    return omega * omega, 2.0 * zeta * omega


#: Stage-2 natural frequency [rad/s] the rule never exceeds unless told otherwise (the default
#: ``PflConfig.natural_frequency``).
NOMINAL_STAGE2_FREQUENCY = 50.0
#: Stage-1 natural frequency [rad/s] the rule never exceeds unless told otherwise (the default
#: ``TaskSpaceConfig.natural_frequency``).
NOMINAL_STAGE1_FREQUENCY = 2.0
#: Default ratio ωn₂ / ωn₁ the rule keeps at least (cascades: inner loop 3–10× faster).
DEFAULT_SEPARATION = 5.0


@dataclasses.dataclass(frozen=True)
class LatencyGains:
    """What :func:`gains_for_latency` chose (SI units).

    Fields:
        latency: θ [s], the loop latency the bandwidth is bounded by (with a state
            predictor: what it leaves, half a sample period).
        crossover: ωc [rad/s], the stage-2 crossover the rule aims at, ``1/(2θ)``.
        stage2_natural_frequency: ωn₂ [rad/s] of the actuator-angle loop (eq. 33).
        stage1_natural_frequency: ωn₁ [rad/s] of the task-space loop (eq. 19).
        damping_ratio: ζ₂ [-] the crossover was computed for.
    """

    latency: float
    crossover: float
    stage2_natural_frequency: float
    stage1_natural_frequency: float
    damping_ratio: float


def loop_latency(sample_period: float, delay: float) -> float:
    """θ = delay + sample_period / 2 [s]: a sample-and-hold adds half a period of delay on
    average (the measurement handed on at time t is between ``delay`` and ``delay +
    sample_period`` old)."""
    period = require_positive_finite("sample_period", sample_period)
    return require_positive_finite("delay", delay, allow_zero=True) + 0.5 * period


def crossover_per_natural_frequency(damping_ratio: float) -> float:
    """ωc / ωn of the PD loop on a double integrator (``α̈ = u``, eq. 33), ``[-]``.

    ``|L(jω)| = |Kd jω + Kp| / ω² = 1`` with ``Kp = ωn²``, ``Kd = 2ζωn`` gives
    ``(ωc/ωn)² = 2ζ² + sqrt(4ζ⁴ + 1)``; for ζ = 1, ωc ≈ 2.058 ωn. The delay-free phase margin
    there is ``atan(2ζ ωc/ωn)`` (76.3° for ζ = 1).
    """
    zeta = require_positive_finite("damping_ratio", damping_ratio)
    return math.sqrt(2.0 * zeta ** 2 + math.sqrt(4.0 * zeta ** 4 + 1.0))


def gains_for_latency(sample_period: float, delay: float, *, predicted: bool = False,
                      damping_ratio: float = 1.0,
                      max_stage2_frequency: float = NOMINAL_STAGE2_FREQUENCY,
                      max_stage1_frequency: float = NOMINAL_STAGE1_FREQUENCY,
                      separation: float = DEFAULT_SEPARATION) -> LatencyGains:
    """Stage-2 and stage-1 bandwidths that a sampled, delayed state allows (SIMC rule).

    Rule (Skogestad 2003, "Simple analytic rules for model reduction and PID controller
    tuning", J. Process Control 13: the SIMC rule with τc = θ): aim the actuator loop's
    crossover at ``ωc = 1/(2θ)``, with ``θ = delay + sample_period/2`` (:func:`loop_latency`).
    The delay then costs ``ωc θ = 0.5 rad ≈ 29°`` of phase at crossover, leaving ≈ 47° of
    the PD loop's 76° (ζ = 1). The PD loop on ``α̈ = u`` crosses over at ``c(ζ) ωn``
    (:func:`crossover_per_natural_frequency`), so

        ωn₂ = min(max_stage2_frequency, 1 / (2 θ c(ζ))),
        ωn₁ = min(max_stage1_frequency, ωn₂ / separation),

    the task-space loop (eq. 19) kept ``separation`` times slower than the actuator loop
    (cascade time-scale separation, 3–10×).

    Args:
        sample_period: period of the state the controllers see [s], > 0.
        delay: age of the measurement when it is handed on [s], >= 0.
        predicted: a state predictor (``control/state_predictor.py``) compensates the delay
            with the model and the torques sent. Its correction is still refreshed once a
            sample and held, so the rule keeps the hold's latency: θ = sample_period/2.
        damping_ratio: ζ₂ [-] of stage 2, > 0.
        max_stage2_frequency: upper bound on ωn₂ [rad/s], > 0 (other bounds, e.g. the
            torque a robot's actuators have, enter here: pass their minimum).
        max_stage1_frequency: upper bound on ωn₁ [rad/s], > 0.
        separation: ωn₂ / ωn₁ kept at least [-], >= 1.

    Returns:
        :class:`LatencyGains`.

    Raises:
        ValueError: naming the argument and the allowed range.
    """
    theta = loop_latency(sample_period, delay)
    ratio = crossover_per_natural_frequency(damping_ratio)
    stage2_max = require_positive_finite("max_stage2_frequency", max_stage2_frequency)
    stage1_max = require_positive_finite("max_stage1_frequency", max_stage1_frequency)
    number = to_float(separation)
    require(number is not None and math.isfinite(number) and number >= 1.0, "separation",
            separation, "a finite number >= 1")
    if predicted:
        theta = 0.5 * float(sample_period)
    crossover = 1.0 / (2.0 * theta)
    stage2 = min(stage2_max, crossover / ratio)
    stage1 = min(stage1_max, stage2 / float(separation))
    return LatencyGains(latency=theta, crossover=crossover, stage2_natural_frequency=stage2,
                        stage1_natural_frequency=stage1, damping_ratio=float(damping_ratio))
