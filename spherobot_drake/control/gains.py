"""Gain design shared by every controller block: (ζ, ωn) -> PD / PI gains."""

from __future__ import annotations

import math

__all__ = ["second_order_gains", "require_positive_finite"]


def require_positive_finite(name: str, value: float, *, allow_zero: bool = False) -> float:
    """``float(value)``, or ``ValueError`` naming ``name`` if it is not finite and > 0 (>= 0)."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} = {value!r} is invalid; allowed: a finite number") from None
    ok = math.isfinite(number) and (number >= 0.0 if allow_zero else number > 0.0)
    if not ok:
        raise ValueError(f"{name} = {value!r} is invalid; allowed: a finite number "
                         f"{'>= 0' if allow_zero else '> 0'}")
    return number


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
