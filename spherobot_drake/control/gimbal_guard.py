"""The potential-field term that keeps the mechanism away from gimbal lock (paper Sec. IV-B).

Gimbal lock is ``α_P = ±π/2``: the spar axis ``x_S`` lines up with the pendulum, which hangs
near the vertical, so it happens when the spar axis turns vertical (MODEL.md). With the
pendulum near the vertical, ``sin α_P ≈ s = x_S · e_z``, the spar axis' elevation. Rolling
changes it at (from ``ω_x = −ẏ/r``, ``ω_y = ẋ/r``)

    ds/dt = ((ω_S × x_S) · e_z) = −(v · x_S,h) / r,

where ``x_S,h`` is the horizontal part of the spar axis. So moving along ``sign(s) x_S,h``
brings the spar axis back toward the horizontal. The term adds to the desired acceleration

    a_guard = k · ψ(η) · sign(s) · x_S,h / |x_S,h|,   η = atan2(|s|, |x_S,h|),
    ψ(η) = max(0, η − η_on) / max(η_max − η, ε),   η_max = π/2 − margin, η_on = η_max − width,

a potential-field "force" that is zero away from the lock, grows without bound toward the
limit ``|η| = π/2 − margin``, and costs path error while it acts (the robot is pushed off its
path to roll the spar axis down). ``k`` [m/s²] is the gain; 0 disables the term.
"""

from __future__ import annotations

import numpy as np

from ..rotations import rotation_from_quaternion

__all__ = ["gimbal_guard_acceleration", "spar_elevation"]

_BARRIER_FLOOR = 1e-3  # [rad] floor of η_max − η: caps ψ at width / 1e-3


def spar_elevation(quaternion) -> tuple:
    """``(η, s, x_S,h)``: the spar axis' elevation [rad], its z component and its horizontal
    part (inertial frame) from the shell's quaternion."""
    R_IS = rotation_from_quaternion(quaternion)
    s = R_IS[2, 0]
    horizontal = R_IS[0:2, 0]
    length = np.sqrt(horizontal[0] * horizontal[0] + horizontal[1] * horizontal[1])
    return np.arctan2(abs(s), length), s, horizontal / (length if _v(length) > 1e-12 else 1.0)


def gimbal_guard_acceleration(quaternion, gain: float, margin: float, width: float):
    """``a_guard`` [m/s²] (inertial x–y) of the module docstring; zeros when inactive."""
    if gain == 0.0:
        return np.zeros(2)
    eta, s, direction = spar_elevation(quaternion)
    eta_max = np.pi / 2 - margin
    depth = eta - (eta_max - width)
    if _v(depth) <= 0.0:
        return np.zeros(2)
    gap = eta_max - eta
    psi = depth / (gap if _v(gap) > _BARRIER_FLOOR else _BARRIER_FLOOR)
    return (gain * psi * (1.0 if _v(s) >= 0.0 else -1.0)) * direction


def _v(x) -> float:
    return x.value() if hasattr(x, "value") else float(x)
