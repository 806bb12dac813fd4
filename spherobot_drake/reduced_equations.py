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


def _body_load(moments, X, Y, Z, w0, w1, w2, bias=None):
    """``h = I b + ω × (I ω)`` [N·m] in I, via the body's principal axes ``X, Y, Z`` (in I)
    (Euler's equations): in body components ``h_x = I_x b_x + (I_z − I_y) ω_y ω_z`` and
    cyclically."""
    x0, x1, x2 = X
    y0, y1, y2 = Y
    z0, z1, z2 = Z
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

    Written on scalar components (no 3-vector helpers): this runs at every derivative
    evaluation, and in CPython a call or a tuple per 3-vector operation costs more than the
    arithmetic. Vectors are named by their components ``<name>0..2`` (frame I).
    """
    _, _, qw, qx, qy, qz, alpha_D, alpha_P, wx, wy, wz, rate_D, rate_P = state
    ops = scalar_math(alpha_D)
    # The columns of R_IS (quaternion normalised) are the shell's axes in I: row i of R_IS
    # is (sx_i, sy_i, sz_i).
    (sx0, sy0, sz0), (sx1, sy1, sz1), (sx2, sy2, sz2) = rotation_rows((qw, qx, qy, qz))
    # R_ID = R_IS Rx(αD), R_IP = R_ID Ry(αP) (eq. 2): spar axes (sx, dy, dz), pendulum axes
    # (px, dy, pz).
    cD, sD, cP, sP = ops.cos(alpha_D), ops.sin(alpha_D), ops.cos(alpha_P), ops.sin(alpha_P)
    nsD, nsP = -sD, -sP
    dy0, dy1, dy2 = cD * sy0 + sD * sz0, cD * sy1 + sD * sz1, cD * sy2 + sD * sz2
    dz0, dz1, dz2 = nsD * sy0 + cD * sz0, nsD * sy1 + cD * sz1, nsD * sy2 + cD * sz2
    px0, px1, px2 = cP * sx0 + nsP * dz0, cP * sx1 + nsP * dz1, cP * sx2 + nsP * dz2
    pz0, pz1, pz2 = sP * sx0 + cP * dz0, sP * sx1 + cP * dz1, sP * sx2 + cP * dz2
    # Joint axes a1 = sx (spar), a2 = dy (pendulum).
    IS, ID, IP = model.shell_inertia_moments, model.spar_inertia_moments, \
        model.pendulum_inertia_moments
    IS0, IS1, IS2 = IS
    ID0, ID1, ID2 = ID
    IP0, IP1, IP2 = IP
    d, r, mP, m0 = model.pendulum_offset, model.radius, model.pendulum_mass, model.centre_mass

    nd = -d
    rho0, rho1, rho2 = nd * pz0, nd * pz1, nd * pz2          # ρ = −d z_P
    u0, u1, u2 = rho0, rho1, rho2 + r                         # u = ρ + r e_z
    e0, e1, e2 = sx1 * rho2 - sx2 * rho1, sx2 * rho0 - sx0 * rho2, sx0 * rho1 - sx1 * rho0
    g0, g1, g2 = dy1 * rho2 - dy2 * rho1, dy2 * rho0 - dy0 * rho2, dy0 * rho1 - dy1 * rho0
    # e = a1 × ρ, g = a2 × ρ.

    # --- mass matrix ---------------------------------------------------------------------
    # Σ_B Σ_k I_Bk c_k c_kᵀ over the axes c_k of the shell, spar and pendulum.
    xx = (0.0 + IS0 * sx0 * sx0 + IS1 * sy0 * sy0 + IS2 * sz0 * sz0 + ID0 * sx0 * sx0
          + ID1 * dy0 * dy0 + ID2 * dz0 * dz0 + IP0 * px0 * px0 + IP1 * dy0 * dy0
          + IP2 * pz0 * pz0)
    yy = (0.0 + IS0 * sx1 * sx1 + IS1 * sy1 * sy1 + IS2 * sz1 * sz1 + ID0 * sx1 * sx1
          + ID1 * dy1 * dy1 + ID2 * dz1 * dz1 + IP0 * px1 * px1 + IP1 * dy1 * dy1
          + IP2 * pz1 * pz1)
    zz = (0.0 + IS0 * sx2 * sx2 + IS1 * sy2 * sy2 + IS2 * sz2 * sz2 + ID0 * sx2 * sx2
          + ID1 * dy2 * dy2 + ID2 * dz2 * dz2 + IP0 * px2 * px2 + IP1 * dy2 * dy2
          + IP2 * pz2 * pz2)
    xy = (0.0 + IS0 * sx0 * sx1 + IS1 * sy0 * sy1 + IS2 * sz0 * sz1 + ID0 * sx0 * sx1
          + ID1 * dy0 * dy1 + ID2 * dz0 * dz1 + IP0 * px0 * px1 + IP1 * dy0 * dy1
          + IP2 * pz0 * pz1)
    xz = (0.0 + IS0 * sx0 * sx2 + IS1 * sy0 * sy2 + IS2 * sz0 * sz2 + ID0 * sx0 * sx2
          + ID1 * dy0 * dy2 + ID2 * dz0 * dz2 + IP0 * px0 * px2 + IP1 * dy0 * dy2
          + IP2 * pz0 * pz2)
    yz = (0.0 + IS0 * sx1 * sx2 + IS1 * sy1 * sy2 + IS2 * sz1 * sz2 + ID0 * sx1 * sx2
          + ID1 * dy1 * dy2 + ID2 * dz1 * dz2 + IP0 * px1 * px2 + IP1 * dy1 * dy2
          + IP2 * pz1 * pz2)
    uu = u0 * u0 + u1 * u1 + u2 * u2
    m_xx = xx + m0 * r * r + mP * (uu - u0 * u0)
    m_yy = yy + m0 * r * r + mP * (uu - u1 * u1)
    m_zz = zz + mP * (uu - u2 * u2)
    m_xy = xy - mP * u0 * u1
    m_xz = xz - mP * u0 * u2
    m_yz = yz - mP * u1 * u2
    # (I_D + I_P) a1 with I_D a1 = I_Dx a1 and a1 = cP x_P + sP z_P; then m_P u × (a_i × ρ).
    kx, kz = IP0 * cP, IP2 * sP
    wD0 = ID0 * sx0 + (kx * px0 + kz * pz0) + mP * (u1 * e2 - u2 * e1)
    wD1 = ID0 * sx1 + (kx * px1 + kz * pz1) + mP * (u2 * e0 - u0 * e2)
    wD2 = ID0 * sx2 + (kx * px2 + kz * pz2) + mP * (u0 * e1 - u1 * e0)
    wP0 = IP1 * dy0 + mP * (u1 * g2 - u2 * g1)
    wP1 = IP1 * dy1 + mP * (u2 * g0 - u0 * g2)
    wP2 = IP1 * dy2 + mP * (u0 * g1 - u1 * g0)
    m_DD = ID0 + IP0 * cP * cP + IP2 * sP * sP + mP * (e0 * e0 + e1 * e1 + e2 * e2)
    m_DP = mP * (e0 * g0 + e1 * g1 + e2 * g2)
    m_PP = IP1 + mP * (g0 * g0 + g1 * g1 + g2 * g2)
    M = [[m_xx, m_xy, m_xz, wD0, wP0],
         [m_xy, m_yy, m_yz, wD1, wP1],
         [m_xz, m_yz, m_zz, wD2, wP2],
         [wD0, wD1, wD2, m_DD, m_DP],
         [wP0, wP1, wP2, m_DP, m_PP]]

    # --- generalised forces --------------------------------------------------------------
    # ω_D = ω_S + α̇_D a1, ω_P = ω_D + α̇_P a2; b_D = α̇_D ω_S × a1, b_P = b_D + α̇_P ω_D × a2.
    oD0, oD1, oD2 = wx + rate_D * sx0, wy + rate_D * sx1, wz + rate_D * sx2
    oP0, oP1, oP2 = oD0 + rate_P * dy0, oD1 + rate_P * dy1, oD2 + rate_P * dy2
    bD0 = rate_D * (wy * sx2 - wz * sx1)
    bD1 = rate_D * (wz * sx0 - wx * sx2)
    bD2 = rate_D * (wx * sx1 - wy * sx0)
    bP0 = bD0 + rate_P * (oD1 * dy2 - oD2 * dy1)
    bP1 = bD1 + rate_P * (oD2 * dy0 - oD0 * dy2)
    bP2 = bD2 + rate_P * (oD0 * dy1 - oD1 * dy0)
    sx, sy, sz = (sx0, sx1, sx2), (sy0, sy1, sy2), (sz0, sz1, sz2)
    dy, dz = (dy0, dy1, dy2), (dz0, dz1, dz2)
    hS0, hS1, hS2 = _body_load(IS, sx, sy, sz, wx, wy, wz)
    hD0, hD1, hD2 = _body_load(ID, sx, dy, dz, oD0, oD1, oD2, (bD0, bD1, bD2))
    hP0, hP1, hP2 = _body_load(IP, (px0, px1, px2), dy, (pz0, pz1, pz2), oP0, oP1, oP2,
                               (bP0, bP1, bP2))
    # Pendulum centre of mass: a = J_v ν̇ + b_v, b_v = b_P × ρ + ω_P × (ω_P × ρ).
    c0, c1, c2 = oP1 * rho2 - oP2 * rho1, oP2 * rho0 - oP0 * rho2, oP0 * rho1 - oP1 * rho0
    bv0 = (bP1 * rho2 - bP2 * rho1) + (oP1 * c2 - oP2 * c1)
    bv1 = (bP2 * rho0 - bP0 * rho2) + (oP2 * c0 - oP0 * c2)
    bv2 = (bP0 * rho1 - bP1 * rho0) + (oP0 * c1 - oP1 * c0)
    if model.is_tilted:
        # Gravity tilted against the ground normal (terrain.py): g up_G instead of g e_z, and
        # the shell and spar's weight, applied at O, gets a lever r e_z about the contact point.
        gx, gy, gz = model.gravity_components
        L0, L1, L2 = mP * (bv0 + gx), mP * (bv1 + gy), mP * (bv2 + gz)
        uL0 = (u1 * L2 - u2 * L1) - m0 * r * gy
        uL1 = (u2 * L0 - u0 * L2) + m0 * r * gx
        uL2 = u0 * L1 - u1 * L0
    else:
        L0, L1, L2 = mP * bv0, mP * bv1, mP * (bv2 + model.gravity)
        uL0, uL1, uL2 = u1 * L2 - u2 * L1, u2 * L0 - u0 * L2, u0 * L1 - u1 * L0
    # L = m_P (b_v + g up), u × L its moment about the contact point.
    hDP0, hDP1, hDP2 = hD0 + hP0, hD1 + hP1, hD2 + hP2
    friction_D, friction_P = joint_friction_scalar(model, rate_D, rate_P, ops)
    f = [-(hS0 + hDP0) - uL0, -(hS1 + hDP1) - uL1, -(hS2 + hDP2) - uL2,
         -(sx0 * hDP0 + sx1 * hDP1 + sx2 * hDP2) - (e0 * L0 + e1 * L1 + e2 * L2) - friction_D,
         -(dy0 * hP0 + dy1 * hP1 + dy2 * hP2) - (g0 * L0 + g1 * L1 + g2 * L2) - friction_P]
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
    # tuple.__new__: the NamedTuple without its Python-level __new__ (a call less per
    # derivative evaluation).
    return tuple.__new__(ActuatorReduction, (g, K, S, S_inverse, h))
