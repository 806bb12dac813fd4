"""``M, f`` of the singularity-free form in closed form, on Python scalars (eq. 3–11).

This is the fast route the plant and the PFL block share (through ``dynamics._equations_at``).
It evaluates the same body-Jacobian sums as :func:`dynamics.assemble_equations` (which stays
the general route, used for the paper's γ-form), written out for the speeds
``ν = [ω_S (in I), α̇_D, α̇_P]`` so that the structure of the mechanism does the work:

* The spar's joint axis ``a₁ = x_S = x_D`` and the pendulum's ``a₂ = y_D = y_P`` are principal
  axes of the bodies they turn, so ``I_D a₁ = I_Dx a₁`` and ``I_P a₂ = I_Py a₂``.
* The shell's centre moves as ``ṗ = ω_S × (r e_z)`` (no slip, eq. 9), so the pendulum's centre
  of mass moves as ``v = ω_S × u + α̇_D a₁ × ρ + α̇_P a₂ × ρ`` with ``u = ρ + r e_z`` (from the
  contact point to that centre of mass) and ``ρ = −d z_P``.

Then, with ``I_B`` each body's inertia in I and ``h_B = I_B b_B + ω_B × I_B ω_B``
(``b_B`` the angular-acceleration bias, ``b_S = 0``, ``b_D = α̇_D ω_S × a₁``,
``b_P = b_D + α̇_P ω_D × a₂``) and ``L = m_P (b_v + g e_z)`` (``b_v`` the pendulum's
centre-of-mass acceleration bias)::

    M_ωω = Σ_B I_B + m₀ r² diag(1, 1, 0) + m_P (|u|² 1 − u uᵀ)
    M_ωD = (I_D + I_P) a₁ + m_P u × (a₁ × ρ)        M_ωP = I_P a₂ + m_P u × (a₂ × ρ)
    M_DD = a₁ᵀ(I_D + I_P) a₁ + m_P |a₁ × ρ|²         M_DP = m_P (a₁ × ρ)·(a₂ × ρ)
    M_PP = I_Py + m_P |a₂ × ρ|²
    f_ω = −(h_S + h_D + h_P) − u × L
    f_D = −a₁·(h_D + h_P) − (a₁ × ρ)·L − friction_D,   f_P = −a₂·h_P − (a₂ × ρ)·L − friction_P

(``m₀`` the shell and spar, whose centres of mass are at O; ``a₁ᵀ I_P a₂ = 0``). All
quantities in the inertial frame I, SI units. The arithmetic is on Python floats, or on Drake
``AutoDiffXd`` scalars (then numpy's ufuncs supply sin, cos, tanh), so the float path avoids
numpy's per-call cost on 3-vectors and the AutoDiff path is the same code.
"""

from __future__ import annotations

from typing import NamedTuple

from .rotations import rotation_rows
from .scalar import scalar_math, value_of

__all__ = ["reduced_equations", "joint_friction_scalar", "ActuatorReduction",
           "actuator_reduction"]


def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _combine(ka, a, kb, b):
    """``ka a + kb b`` for 3-vectors."""
    return (ka * a[0] + kb * b[0], ka * a[1] + kb * b[1], ka * a[2] + kb * b[2])


def _add(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


def _scale(k, a):
    return (k * a[0], k * a[1], k * a[2])


def _inertia_sum(bodies) -> tuple:
    """``Σ_B Σ_k I_Bk c_k c_kᵀ`` as its six entries (xx, yy, zz, xy, xz, yz), for ``bodies``
    given as (principal moments, unit axes in I) pairs."""
    xx = yy = zz = xy = xz = yz = 0.0
    for moments, axes in bodies:
        for moment, (cx, cy, cz) in zip(moments, axes):
            mx, my = moment * cx, moment * cy
            xx, yy, zz = xx + mx * cx, yy + my * cy, zz + moment * cz * cz
            xy, xz, yz = xy + mx * cy, xz + mx * cz, yz + my * cz
    return xx, yy, zz, xy, xz, yz


def _body_load(moments, axes, omega, bias=None):
    """``h = I b + ω × (I ω)`` [N·m] in I, via the body's principal axes (Euler's equations):
    in body components ``h_x = I_x b_x + (I_z − I_y) ω_y ω_z`` and cyclically."""
    (x0, x1, x2), (y0, y1, y2), (z0, z1, z2) = axes
    w0, w1, w2 = omega
    wx, wy, wz = x0 * w0 + x1 * w1 + x2 * w2, y0 * w0 + y1 * w1 + y2 * w2, \
        z0 * w0 + z1 * w1 + z2 * w2
    Ix, Iy, Iz = moments
    hx, hy, hz = (Iz - Iy) * wy * wz, (Ix - Iz) * wz * wx, (Iy - Ix) * wx * wy
    if bias is not None:
        b0, b1, b2 = bias
        hx = hx + Ix * (x0 * b0 + x1 * b1 + x2 * b2)
        hy = hy + Iy * (y0 * b0 + y1 * b1 + y2 * b2)
        hz = hz + Iz * (z0 * b0 + z1 * b1 + z2 * b2)
    return (hx * x0 + hy * y0 + hz * z0, hx * x1 + hy * y1 + hz * z1,
            hx * x2 + hy * y2 + hz * z2)


def reduced_equations(model, state: list) -> tuple[list[list], list]:
    """``(M, f)`` with ``M ν̇ = f + [0, 0, 0, τ_D, τ_P]`` for the 13-entry state as a list.

    ``model`` is a :class:`dynamics.RobotModel`; ``state`` a list of floats or AutoDiffXd
    scalars (``dynamics.StateIndex`` order). Returns ``M`` as 5 rows of 5 [kg·m², kg·m for
    mixed entries] and ``f`` as 5 entries [N·m]: gravity, Coriolis/centripetal and joint
    friction generalised forces (eq. 7 with ``f = −(d + g)``).
    """
    _, _, qw, qx, qy, qz, alpha_D, alpha_P, wx, wy, wz, rate_D, rate_P = state
    ops = scalar_math(alpha_D)
    # The columns of R_IS (quaternion normalised) are the shell's axes in I.
    shell_x, shell_y, shell_z = zip(*rotation_rows((qw, qx, qy, qz)))
    # R_ID = R_IS Rx(αD), R_IP = R_ID Ry(αP) (eq. 2).
    cD, sD, cP, sP = ops.cos(alpha_D), ops.sin(alpha_D), ops.cos(alpha_P), ops.sin(alpha_P)
    spar_y = _combine(cD, shell_y, sD, shell_z)
    spar_z = _combine(-sD, shell_y, cD, shell_z)
    pendulum_x = _combine(cP, shell_x, -sP, spar_z)
    pendulum_z = _combine(sP, shell_x, cP, spar_z)
    a1, a2 = shell_x, spar_y
    shell_axes = (shell_x, shell_y, shell_z)
    spar_axes = (shell_x, spar_y, spar_z)
    pendulum_axes = (pendulum_x, spar_y, pendulum_z)
    IS, ID, IP = model.shell_inertia_moments, model.spar_inertia_moments, \
        model.pendulum_inertia_moments
    d, r, mP, m0 = model.pendulum_offset, model.radius, model.pendulum_mass, model.centre_mass

    rho = _scale(-d, pendulum_z)
    u = (rho[0], rho[1], rho[2] + r)
    a1_rho, a2_rho = _cross(a1, rho), _cross(a2, rho)

    # --- mass matrix ---------------------------------------------------------------------
    inertia = _inertia_sum(((IS, shell_axes), (ID, spar_axes), (IP, pendulum_axes)))
    uu = _dot(u, u)
    m_xx = inertia[0] + m0 * r * r + mP * (uu - u[0] * u[0])
    m_yy = inertia[1] + m0 * r * r + mP * (uu - u[1] * u[1])
    m_zz = inertia[2] + mP * (uu - u[2] * u[2])
    m_xy = inertia[3] - mP * u[0] * u[1]
    m_xz = inertia[4] - mP * u[0] * u[2]
    m_yz = inertia[5] - mP * u[1] * u[2]
    # (I_D + I_P) a1 with I_D a1 = I_Dx a1 and a1 = cP x_P + sP z_P.
    pend_a1 = _combine(IP[0] * cP, pendulum_x, IP[2] * sP, pendulum_z)
    m_wD = _add(_combine(ID[0], a1, 1.0, pend_a1), _scale(mP, _cross(u, a1_rho)))
    m_wP = _combine(IP[1], a2, mP, _cross(u, a2_rho))
    m_DD = ID[0] + IP[0] * cP * cP + IP[2] * sP * sP + mP * _dot(a1_rho, a1_rho)
    m_DP = mP * _dot(a1_rho, a2_rho)
    m_PP = IP[1] + mP * _dot(a2_rho, a2_rho)
    M = [[m_xx, m_xy, m_xz, m_wD[0], m_wP[0]],
         [m_xy, m_yy, m_yz, m_wD[1], m_wP[1]],
         [m_xz, m_yz, m_zz, m_wD[2], m_wP[2]],
         [m_wD[0], m_wD[1], m_wD[2], m_DD, m_DP],
         [m_wP[0], m_wP[1], m_wP[2], m_DP, m_PP]]

    # --- generalised forces --------------------------------------------------------------
    omega_S = (wx, wy, wz)
    omega_D = _combine(1.0, omega_S, rate_D, a1)
    omega_P = _combine(1.0, omega_D, rate_P, a2)
    bias_D = _scale(rate_D, _cross(omega_S, a1))
    bias_P = _combine(1.0, bias_D, rate_P, _cross(omega_D, a2))
    h_S = _body_load(IS, shell_axes, omega_S)
    h_D = _body_load(ID, spar_axes, omega_D, bias_D)
    h_P = _body_load(IP, pendulum_axes, omega_P, bias_P)
    # Pendulum centre of mass: a = J_v ν̇ + b_v, b_v = b_P × ρ + ω_P × (ω_P × ρ).
    bias_v = _add(_cross(bias_P, rho), _cross(omega_P, _cross(omega_P, rho)))
    if model.is_tilted:
        # Gravity tilted against the ground normal (terrain.py): g up_G instead of g e_z, and
        # the shell and spar's weight, applied at O, gets a lever r e_z about the contact point.
        gx, gy, gz = model.gravity_components
        load = (mP * (bias_v[0] + gx), mP * (bias_v[1] + gy), mP * (bias_v[2] + gz))
        u_load = _cross(u, load)
        u_load = (u_load[0] - m0 * r * gy, u_load[1] + m0 * r * gx, u_load[2])
    else:
        load = (mP * bias_v[0], mP * bias_v[1], mP * (bias_v[2] + model.gravity))
        u_load = _cross(u, load)
    h_DP = _add(h_D, h_P)
    friction_D, friction_P = joint_friction_scalar(model, rate_D, rate_P, ops)
    f = [-(h_S[0] + h_DP[0]) - u_load[0], -(h_S[1] + h_DP[1]) - u_load[1],
         -(h_S[2] + h_DP[2]) - u_load[2],
         -_dot(a1, h_DP) - _dot(a1_rho, load) - friction_D,
         -_dot(a2, h_P) - _dot(a2_rho, load) - friction_P]
    return M, f


def joint_friction_scalar(model, rate_D, rate_P, ops=None):
    """Friction torques ``b α̇ + c tanh(α̇/ε)`` [N·m] opposing the actuator rates [rad/s]."""
    ops = ops if ops is not None else scalar_math(rate_D)
    viscous_D, viscous_P = model.viscous_coefficients
    friction_D, friction_P = viscous_D * rate_D, viscous_P * rate_P
    if model.has_coulomb:
        coulomb_D, coulomb_P = model.coulomb_coefficients
        eps = model.coulomb_smoothing
        friction_D = friction_D + coulomb_D * ops.tanh(rate_D / eps)
        friction_P = friction_P + coulomb_P * ops.tanh(rate_P / eps)
    return friction_D, friction_P


class ActuatorReduction(NamedTuple):
    """``M, f`` reduced onto the actuated speeds (the collocated form behind PFL, eq. 29–32).

    With ``M = [[M₁₁, M₁₂], [M₂₁, M₂₂]]`` split after the three shell rates and
    ``G = M₁₁⁻¹``: ``g = G f₁``, ``K = G M₁₂``, the actuators' effective inertia
    ``S = M₂₂ − M₂₁ K`` (2×2, positive definite) and bias ``h = M₂₁ g − f₂``. Then for any
    torque ``τ``::

        τ = S α̈ + h,    ω̇_S = g − K α̈,

    which is both the PFL law (``τ`` for a wanted ``α̈ = u``) and the forward dynamics
    (``α̈ = S⁻¹ (τ − h)``). Entries are Python scalars (rows for matrices).
    """

    g: tuple
    K: tuple
    S: tuple
    S_inverse: tuple
    h: tuple


def actuator_reduction(M: list, f: list) -> ActuatorReduction:
    """:class:`ActuatorReduction` of ``M ν̇ = f + [0; τ]`` (closed-form 3×3 and 2×2 inverses).

    Raises ``ValueError`` if ``M₁₁`` or ``S`` is not positive definite (a mass matrix always
    is; this catches corrupted input).
    """
    (a, b, c, m03, m04), (_, d, e, m13, m14), (_, _, k, m23, m24) = M[0], M[1], M[2]
    # G = M₁₁⁻¹ by cofactors (M₁₁ symmetric).
    A, B, C = d * k - e * e, c * e - b * k, b * e - c * d
    D, E, F = a * k - c * c, b * c - a * e, a * d - b * b
    det = a * A + b * B + c * C
    if not value_of(det) > 0.0:
        raise ValueError(f"mass matrix block M11 is not positive definite: det = "
                         f"{value_of(det)!r}")
    A, B, C, D, E, F = A / det, B / det, C / det, D / det, E / det, F / det
    # G = [[A, B, C], [B, D, E], [C, E, F]]; M₁₂ has columns (m03, m13, m23), (m04, m14, m24).
    f0, f1, f2 = f[0], f[1], f[2]
    g = (A * f0 + B * f1 + C * f2, B * f0 + D * f1 + E * f2, C * f0 + E * f1 + F * f2)
    K = ((A * m03 + B * m13 + C * m23, A * m04 + B * m14 + C * m24),
         (B * m03 + D * m13 + E * m23, B * m04 + D * m14 + E * m24),
         (C * m03 + E * m13 + F * m23, C * m04 + E * m14 + F * m24))
    (k0D, k0P), (k1D, k1P), (k2D, k2P) = K
    s_DD = M[3][3] - (m03 * k0D + m13 * k1D + m23 * k2D)
    s_DP = M[3][4] - (m03 * k0P + m13 * k1P + m23 * k2P)
    s_PP = M[4][4] - (m04 * k0P + m14 * k1P + m24 * k2P)
    S = ((s_DD, s_DP), (s_DP, s_PP))
    h = (m03 * g[0] + m13 * g[1] + m23 * g[2] - f[3], m04 * g[0] + m14 * g[1] + m24 * g[2] - f[4])
    det_S = s_DD * s_PP - s_DP * s_DP
    if not (value_of(det_S) > 0.0 and value_of(s_DD) > 0.0):
        raise ValueError(f"effective actuator inertia S is not positive definite: det = "
                         f"{value_of(det_S)!r}")
    S_inverse = ((s_PP / det_S, -s_DP / det_S), (-s_DP / det_S, s_DD / det_S))
    return ActuatorReduction(g, K, S, S_inverse, h)
