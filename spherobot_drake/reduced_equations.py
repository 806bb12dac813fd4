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
quantities in the inertial frame I, SI units. The code uses the bodies' orthonormal axes to
do fewer operations (each identity exact, so the result differs from the sums above only in
the last bits): the lever arms are ``a₁ × ρ = d cos α_P a₂`` and ``a₂ × ρ = −d x_P`` (so
``M_DP = 0`` and ``M_PP = I_Py + m_P d²``); each ``I_B = I_y 1 + (I_x − I_y) x xᵀ +
(I_z − I_y) z zᵀ`` needs two of the body's axes; and a body with two equal moments (a sphere,
a rod: every preset's shell, spar and pendulum) has the short ``h_B`` of
:func:`body_load`. ``tests/test_reduced_equations.py`` holds the result to the general
route to 1e-13 for symmetric and asymmetric bodies. The arithmetic is on Python floats, or on Drake
``AutoDiffXd`` scalars (then numpy's ufuncs supply sin, cos, tanh), so the float path avoids
numpy's per-call cost on 3-vectors and the AutoDiff path is the same code.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from .rotations import rotation_rows
from .scalar import scalar_math, value_of

__all__ = ["reduced_equations", "joint_friction_scalar", "body_load", "euler_load",
           "ActuatorReduction", "actuator_reduction"]


def body_load(moments, X, Y, Z, w0, w1, w2, bias=None):
    """``h = I b + ω × (I ω)`` [N·m] in I of a body with principal moments ``moments``
    [kg·m²] about its principal axes ``X, Y, Z`` (unit vectors in I), angular velocity
    ``ω = (w0, w1, w2)`` [rad/s] and angular-acceleration bias ``b = bias`` [rad/s²] (None:
    zero), both in I: the body's term of ``f`` in eq. 7.

    A body with two equal moments (a sphere, a rod, a disc) is symmetric about its third
    principal axis ``A``: ``I = I_across 1 + k A Aᵀ`` with ``k = I_axis − I_across``, so
    (``ω × ω = 0``) ``h = I_across b + k (A·b) A + k (A·ω) ω × A``, and a sphere (``k = 0``)
    has ``h = I_across b``. Any other body: Euler's equations (:func:`euler_load`)."""
    Ix, Iy, Iz = moments
    if Iy == Iz:
        k, I_across, A = Ix - Iy, Iy, X
    elif Ix == Iz:
        k, I_across, A = Iy - Ix, Ix, Y
    elif Ix == Iy:
        k, I_across, A = Iz - Ix, Ix, Z
    else:
        return euler_load(moments, X, Y, Z, w0, w1, w2, bias)
    # Written here, not in a function of its own: a Python call costs more than this.
    if k == 0.0:
        if bias is None:
            return 0.0, 0.0, 0.0
        b0, b1, b2 = bias
        return I_across * b0, I_across * b1, I_across * b2
    a0, a1, a2 = A
    spin = k * (a0 * w0 + a1 * w1 + a2 * w2)
    h0, h1, h2 = spin * (w1 * a2 - w2 * a1), spin * (w2 * a0 - w0 * a2), \
        spin * (w0 * a1 - w1 * a0)
    if bias is None:
        return h0, h1, h2
    b0, b1, b2 = bias
    along = k * (a0 * b0 + a1 * b1 + a2 * b2)
    return (h0 + (I_across * b0 + along * a0), h1 + (I_across * b1 + along * a1),
            h2 + (I_across * b2 + along * a2))


def euler_load(moments, X, Y, Z, w0, w1, w2, bias=None):
    """:func:`body_load` by Euler's equations in body components: ``h_x = I_x b_x +
    (I_z − I_y) ω_y ω_z`` and cyclically, then back to I."""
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
    ops = math if type(alpha_D) is float else scalar_math(alpha_D)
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
    # The joints' lever arms at the pendulum's centre of mass, from the right-handed axes
    # (s_x × d_y = d_z, d_y × p_z = p_x) and p_z = sP s_x + cP d_z:
    # a1 × ρ = d cP d_y and a2 × ρ = −d p_x (so (a1 × ρ)·(a2 × ρ) = 0).
    mPd = mP * d
    mPdd = mPd * d

    # --- mass matrix ---------------------------------------------------------------------
    # Σ_B I_B (in I) with each body's axes orthonormal (x xᵀ + y yᵀ + z zᵀ = 1), so that
    # I_B = I_y 1 + (I_x − I_y) x xᵀ + (I_z − I_y) z zᵀ needs two of its three axes:
    # shell I_Sy 1 + (I_Sx − I_Sy) s_x s_xᵀ + (I_Sz − I_Sy) s_z s_zᵀ,
    # spar I_Dz 1 + (I_Dx − I_Dz) s_x s_xᵀ + (I_Dy − I_Dz) d_y d_yᵀ,
    # pendulum I_Px 1 + (I_Py − I_Px) d_y d_yᵀ + (I_Pz − I_Px) p_z p_zᵀ (they share s_x, d_y).
    # Then the masses about the contact point: m₀ r² diag(1, 1, 0) + m_P (|u|² 1 − u uᵀ),
    # with u = −d p_z + r e_z: m_P (d² + r² − 2 d r p_z,z) 1 − m_P d² p_z p_zᵀ
    # + m_P d r (p_z e_zᵀ + e_z p_zᵀ) − m_P r² e_z e_zᵀ.
    a_x = (IS0 - IS1) + (ID0 - ID2)
    a_y = (ID1 - ID2) + (IP1 - IP0)
    a_sz, a_pz = IS2 - IS1, (IP2 - IP0) - mPdd
    Ax0, Ax1, Ax2 = a_x * sx0, a_x * sx1, a_x * sx2
    Ap0, Ap1, Ap2 = a_pz * pz0, a_pz * pz1, a_pz * pz2
    jr = mPd * r
    spin = (IS1 + ID2 + IP0) + mPdd  # the e_z e_zᵀ terms cancel on m_zz
    diagonal = spin + (m0 + mP) * r * r - 2.0 * jr * pz2
    m_xx = diagonal + Ax0 * sx0 + Ap0 * pz0
    m_yy = diagonal + Ax1 * sx1 + Ap1 * pz1
    m_zz = spin + Ax2 * sx2 + Ap2 * pz2
    m_xy = Ax0 * sx1 + Ap0 * pz1
    m_xz = Ax0 * sx2 + Ap0 * pz2 + jr * pz0
    m_yz = Ax1 * sx2 + Ap1 * pz2 + jr * pz1
    # The d_y and s_z dyads vanish for a spar symmetric about its joint axis with an isotropic
    # pendulum, and for an isotropic shell (every preset): added only when they do not.
    if a_y or a_sz:
        for a, c0, c1, c2 in ((a_y, dy0, dy1, dy2), (a_sz, sz0, sz1, sz2)):
            if a:
                k0, k1, k2 = a * c0, a * c1, a * c2
                m_xx, m_yy, m_zz = m_xx + k0 * c0, m_yy + k1 * c1, m_zz + k2 * c2
                m_xy, m_xz, m_yz = m_xy + k0 * c1, m_xz + k0 * c2, m_yz + k1 * c2
    # (I_D + I_P) a1 with I_D a1 = I_Dx a1 and a1 = cP x_P + sP z_P, plus m_P u × (a_i × ρ):
    # u × d_y = d p_x + r e_z × d_y and u × p_x = −d d_y + r e_z × p_x (u = −d p_z + r e_z).
    kx, kz, kr = cP * (IP0 + mPdd), IP2 * sP, mPd * cP * r
    wD0 = ID0 * sx0 + (kx * px0 + kz * pz0) - kr * dy1
    wD1 = ID0 * sx1 + (kx * px1 + kz * pz1) + kr * dy0
    wD2 = ID0 * sx2 + (kx * px2 + kz * pz2)
    m_PP = IP1 + mPdd
    wP0, wP1, wP2 = m_PP * dy0 + jr * px1, m_PP * dy1 - jr * px0, m_PP * dy2
    m_DD = ID0 + cP * kx + kz * sP  # a1ᵀ (I_D + I_P) a1 + m_P d² cP² (kz sP = I_Pz sP²)
    m_DP = 0.0 * cP  # zero, of the state's scalar type
    m_PP = m_PP + m_DP  # I_Py + m_P d², of the state's scalar type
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
    sx, dy, dz = (sx0, sx1, sx2), (dy0, dy1, dy2), (dz0, dz1, dz2)
    # The shell's load (b_S = 0) is zero for a spherical shell (every preset's): body_load's
    # k = 0 case without the call.
    hS0, hS1, hS2 = (0.0, 0.0, 0.0) if IS0 == IS1 == IS2 else body_load(
        IS, sx, (sy0, sy1, sy2), (sz0, sz1, sz2), wx, wy, wz)
    hD0, hD1, hD2 = body_load(ID, sx, dy, dz, oD0, oD1, oD2, (bD0, bD1, bD2))
    hP0, hP1, hP2 = body_load(IP, (px0, px1, px2), dy, (pz0, pz1, pz2), oP0, oP1, oP2,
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
         -(sx0 * hDP0 + sx1 * hDP1 + sx2 * hDP2) - d * cP * (dy0 * L0 + dy1 * L1 + dy2 * L2)
         - friction_D,
         -(dy0 * hP0 + dy1 * hP1 + dy2 * hP2) + d * (px0 * L0 + px1 * L1 + px2 * L2)
         - friction_P]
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
    (a, b, c, m03, m04), (_, d, e, m13, m14), (_, _, k, m23, m24), (_, _, _, m33, m34), \
        (_, _, _, _, m44) = M
    f0, f1, f2, f3, f4 = f
    # G = M₁₁⁻¹ by cofactors (M₁₁ symmetric).
    A, B, C = d * k - e * e, c * e - b * k, b * e - c * d
    D, E, F = a * k - c * c, b * c - a * e, a * d - b * b
    det = a * A + b * B + c * C
    if not (det if type(det) is float else value_of(det)) > 0.0:  # NaN fails too
        raise ValueError(f"mass matrix block M11 is not positive definite: det = "
                         f"{value_of(det)!r}")
    inverse = 1.0 / det  # one division: a float division costs more than a product
    A, B, C, D, E, F = A * inverse, B * inverse, C * inverse, D * inverse, E * inverse, \
        F * inverse
    # G = [[A, B, C], [B, D, E], [C, E, F]]; M₁₂ has columns (m03, m13, m23), (m04, m14, m24).
    g0, g1, g2 = A * f0 + B * f1 + C * f2, B * f0 + D * f1 + E * f2, C * f0 + E * f1 + F * f2
    k0D, k0P = A * m03 + B * m13 + C * m23, A * m04 + B * m14 + C * m24
    k1D, k1P = B * m03 + D * m13 + E * m23, B * m04 + D * m14 + E * m24
    k2D, k2P = C * m03 + E * m13 + F * m23, C * m04 + E * m14 + F * m24
    s_DD = m33 - (m03 * k0D + m13 * k1D + m23 * k2D)
    s_DP = m34 - (m03 * k0P + m13 * k1P + m23 * k2P)
    s_PP = m44 - (m04 * k0P + m14 * k1P + m24 * k2P)
    h = (m03 * g0 + m13 * g1 + m23 * g2 - f3, m04 * g0 + m14 * g1 + m24 * g2 - f4)
    det_S = s_DD * s_PP - s_DP * s_DP
    if not ((det_S if type(det_S) is float else value_of(det_S)) > 0.0
            and (s_DD if type(s_DD) is float else value_of(s_DD)) > 0.0):
        raise ValueError(f"effective actuator inertia S is not positive definite: det = "
                         f"{value_of(det_S)!r}")
    inverse = 1.0 / det_S
    off_diagonal = -s_DP * inverse
    g, K, S = (g0, g1, g2), ((k0D, k0P), (k1D, k1P), (k2D, k2P)), ((s_DD, s_DP), (s_DP, s_PP))
    S_inverse = ((s_PP * inverse, off_diagonal), (off_diagonal, s_DD * inverse))
    # tuple.__new__: the NamedTuple without its Python-level __new__ (a call less per
    # derivative evaluation).
    return tuple.__new__(ActuatorReduction, (g, K, S, S_inverse, h))
