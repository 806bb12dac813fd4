"""Desired pendulum tilt -> desired actuator angles and rates (eq. 20–28), on Python scalars.

The paper's exact extraction (``PendulumAngleMapper``'s ``"paper"`` mode, ``angle_mapper.py``).

``R_IP,d = Rz(β2) Rx(β1)`` (eq. 20) is the pendulum attitude wanted in the inertial frame.
Seen from the shell it is ``R = R_ISᵀ R_IP,d`` (eq. 24–25), written ``Rx(αD) Ry(αP) Rz(αv)``
(eq. 26) with a virtual angle ``αv`` about the pendulum's own axis that does not matter. Only
the third column ``n = R e_z = R_ISᵀ z_d`` (the pendulum axis seen from the shell) enters:

    n = (sin αP, −sin αD cos αP, cos αD cos αP),
    αD,d = atan2(−n_y, n_z),   αP,d = atan2(n_x, sqrt(n_y² + n_z²))      (eq. 27–28)

(the printed eq. 28 uses the first row, ``sqrt(R11² + R12²)``, which equals ``ρ`` here).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..rotations import nearest_branch, rot_x, rot_z
from ..scalar import scalar_math, value_of
from .pointing import AngleMapperConfig
from .port_values import scalars

__all__ = ["actuator_angles_for_tilt", "actuator_angles_for_axis", "pendulum_axis_desired",
           "pendulum_axis_from_tilt_vector", "GIMBAL_LOCK_GUARD", "axis_from_tilt",
           "angles_for_axis_rows"]

#: Default floor on ``ρ = sqrt(n_y² + n_z²) = |cos αP|`` in the paper mode's rates [-]. Below it
#: (within 0.057° of the gimbal lock ``αP = ±π/2``) ``α̇D,d = (n_y ṅ_z − n_z ṅ_y)/(ρ·guard)``
#: instead of ``/ρ²``, so ``|α̇D,d| <= |ṅ| / guard`` stays finite (continuous at ρ = guard).
GIMBAL_LOCK_GUARD = AngleMapperConfig.gimbal_lock_guard

#: ``ρ`` below which the mechanism counts as exactly at the gimbal lock [-] (round-off level):
#: αD is then undefined and ``αD,d`` holds the present αD.
_LOCKED = 1e-12

_E_Z = np.array([0.0, 0.0, 1.0])


def pendulum_axis_desired(beta1: Any, beta2: Any) -> np.ndarray:
    """``z_d = Rz(β2) Rx(β1) e_z`` = ``(sin β2 sin β1, −cos β2 sin β1, cos β1)``, frame I."""
    return rot_z(beta2) @ (rot_x(beta1) @ _E_Z)


def pendulum_axis_from_tilt_vector(tilt: Any) -> np.ndarray:
    """``z_d`` of a tilt vector ``t = β1 (−sin β2, cos β2)`` (``tilt.tilt_vector``), frame I:
    ``(−t_x sin β1/β1, −t_y sin β1/β1, cos β1)`` with ``β1 = |t|``; equal to
    :func:`pendulum_axis_desired` and smooth through ``t = 0`` (series there)."""
    return np.array(axis_from_tilt(tilt[0], tilt[1]))


def axis_from_tilt(t_x: Any, t_y: Any) -> tuple:
    """:func:`pendulum_axis_from_tilt_vector` of ``t = (t_x, t_y)`` as a tuple of scalars."""
    squared = t_x * t_x + t_y * t_y
    if value_of(squared) < 1e-8:
        sinc = 1.0 - squared / 6.0 + squared * squared / 120.0
        cosine = 1.0 - squared / 2.0 + squared * squared / 24.0
    else:
        ops = scalar_math(squared)
        beta1 = ops.sqrt(squared)
        sinc, cosine = ops.sin(beta1) / beta1, ops.cos(beta1)
    return (-t_x * sinc, -t_y * sinc, cosine)


def actuator_angles_for_tilt(R_IS: np.ndarray, omega_S: np.ndarray, beta1: Any, beta2: Any,
                             alpha_now: np.ndarray,
                             guard: float = GIMBAL_LOCK_GUARD) -> tuple[np.ndarray, np.ndarray]:
    """:func:`actuator_angles_for_axis` for the polar tilt ``(β1, β2)`` [rad] (eq. 20)."""
    return actuator_angles_for_axis(R_IS, omega_S, pendulum_axis_desired(beta1, beta2),
                                    alpha_now, guard)


def actuator_angles_for_axis(R_IS: np.ndarray, omega_S: np.ndarray, z_d: np.ndarray,
                             alpha_now: np.ndarray,
                             guard: float = GIMBAL_LOCK_GUARD) -> tuple[np.ndarray, np.ndarray]:
    """Desired actuator angles and rates for a desired tilt (eq. 20–28).

    Args:
        R_IS: shell orientation (shell -> inertial), 3×3.
        omega_S: shell angular velocity [rad/s], expressed in I.
        z_d: desired pendulum axis ``R_IP,d e_z`` in I (eq. 20; unit vector).
        alpha_now: present ``(αD, αP)`` [rad], continuous (not wrapped).
        guard: floor on ``ρ = sqrt(n_y² + n_z²)`` in the rates (see ``GIMBAL_LOCK_GUARD``).

    Returns:
        ``(alpha_d, alpha_rate_d)``: ``(αD,d, αP,d)`` [rad], each moved to the ``2πk`` branch
        nearest ``alpha_now`` (continuous-rotation joints), and their rates [rad/s] with the
        tilt held fixed: ``ṅ = −R_ISᵀ (ω_S × z_d)``,
        ``α̇D = (n_y ṅ_z − n_z ṅ_y) / ρ²``, ``α̇P = ṅ_x ρ − n_x ρ̇`` (``n_x² + ρ² = 1``),
        ``ρ̇ = (n_y ṅ_y + n_z ṅ_z) / ρ``; for ``ρ < guard`` one factor ρ of ``ρ²`` is replaced
        by ``guard`` (see ``GIMBAL_LOCK_GUARD``). At the gimbal lock itself (``ρ < 1e-12``)
        αD is undefined and ``αD,d`` holds the present αD.
    """
    return angles_for_axis_rows(scalars(R_IS), scalars(omega_S), scalars(z_d),
                            scalars(alpha_now), guard)


def angles_for_axis_rows(R_IS, omega_S, z_d, alpha_now, guard: float):
    """:func:`actuator_angles_for_axis` on Python scalars (``R_IS`` as rows)."""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R_IS
    z0, z1, z2 = z_d
    w0, w1, w2 = omega_S
    # n = R_ISᵀ z_d and ṅ = −R_ISᵀ (ω_S × z_d).
    n0, n1, n2 = (r00 * z0 + r10 * z1 + r20 * z2, r01 * z0 + r11 * z1 + r21 * z2,
                  r02 * z0 + r12 * z1 + r22 * z2)
    c0, c1, c2 = w1 * z2 - w2 * z1, w2 * z0 - w0 * z2, w0 * z1 - w1 * z0
    d0 = -(r00 * c0 + r10 * c1 + r20 * c2)
    d1 = -(r01 * c0 + r11 * c1 + r21 * c2)
    d2 = -(r02 * c0 + r12 * c1 + r22 * c2)
    rho_squared = n1 * n1 + n2 * n2
    ops = scalar_math(rho_squared)
    rho_value = math.sqrt(value_of(rho_squared))
    if rho_value < _LOCKED:
        alpha_D = alpha_now[0] + 0.0 * n1
        rho = 0.0 * n1
        rho_value = 0.0
    else:
        alpha_D = nearest_branch(ops.atan2(-n1, n2), alpha_now[0])
        rho = ops.sqrt(rho_squared)
    alpha_P = nearest_branch(ops.atan2(n0, rho), alpha_now[1])
    cross = n1 * d2 - n2 * d1   # ~ ρ |ṅ|
    if rho_value >= guard:
        rate_D = cross / rho_squared
        rho_dot = (n1 * d1 + n2 * d2) / rho
    elif rho_value > 0.0:
        # Near the gimbal lock: one ρ in the denominator floored at `guard`, so
        # |α̇D| <= |ṅ| / guard; ρ̇ (a projection of ṅ, bounded by |ṅ|) stays exact.
        rate_D = cross / (rho * guard)
        rho_dot = (n1 * d1 + n2 * d2) / rho
    else:
        rate_D = 0.0 * cross
        rho_dot = 0.0 * cross
    rate_P = d0 * rho - n0 * rho_dot
    return np.array([alpha_D, alpha_P]), np.array([rate_D, rate_P])
