"""The paper's γ-form of the dynamics (eq. 1, 7–11), and conversions to the plant's state.

``γ = [x, y, φ, θ, ψ, α_D, α_P]`` (eq. 1): position of the sphere centre in I [m], XYZ Euler
angles of the shell, ``R_IS = Rx(φ) Ry(θ) Rz(ψ)`` (eq. 21), and the actuator angles [rad].

The equations ``f = H(γ) γ̈ + d(γ, γ̇) + g(γ) + A(γ)ᵀ λ`` (eq. 7) with the Pfaffian no-slip
constraint ``A(γ) γ̇ = 0`` (eq. 8–10) are solved as the saddle-point system of eq. 11. The
Euler angles make this singular at ``cos θ = 0`` (MODEL.md, "Known weakness"); the plant
integrates the singularity-free form of ``dynamics.py`` and this module serves as an
independent check wherever ``cos θ`` is not small.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .dynamics import (
    RobotModel,
    StateIndex,
    as_model,
    assemble_equations,
    body_kinematics,
    planar_velocity,
    solve_linear,
)
from .params import RobotParams
from .rotations import (
    cross3,
    euler_xyz_from_rotation,
    quaternion_from_rotation,
    rotation_from_euler_xyz,
    rotation_from_quaternion,
    rotation_rows,
)

__all__ = ["PaperTerms", "paper_terms", "paper_accelerations", "gamma_from_state",
           "state_from_gamma", "euler_rate_matrix", "SINGULARITY_TOLERANCE"]

#: ``|cos θ|`` below which the γ-form refuses to evaluate (its Euler-rate matrix is singular).
SINGULARITY_TOLERANCE = 1e-6


class PaperTerms(NamedTuple):
    """Terms of eq. 7–11 at one ``(γ, γ̇)``; SI units, all in the γ coordinates."""

    H: np.ndarray                 # 7×7 mass matrix
    bias: np.ndarray              # d + g: Coriolis, centripetal, friction and gravity (7)
    A: np.ndarray                 # 2×7 Pfaffian constraint matrix, A γ̇ = 0
    A_dot_gamma_dot: np.ndarray   # Ȧ γ̇ (2)


def euler_rate_matrix(phi, theta) -> tuple[np.ndarray, np.ndarray]:
    """Columns ``(u1, u2, u3)`` with ``ω_S = φ̇ u1 + θ̇ u2 + ψ̇ u3`` (ω_S in I), as a 3×3 matrix.

    ``u1 = e_x``, ``u2 = Rx(φ) e_y``, ``u3 = Rx(φ) Ry(θ) e_z``; its determinant is ``cos θ``.
    """
    cphi, sphi, cth, sth = np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta)
    return np.array([[1.0, 0.0, sth], [0.0, cphi, -sphi * cth], [0.0, sphi, cphi * cth]])


def _check_regular(theta) -> None:
    cos_theta = float(np.cos(theta.value() if hasattr(theta, "value") else theta))
    if abs(cos_theta) < SINGULARITY_TOLERANCE:
        raise ValueError(
            f"the paper's Euler-angle coordinates are singular here: cos(theta) = {cos_theta:.3g}"
            f" (theta = {float(np.arccos(0.0) - np.arcsin(cos_theta)):.6f} rad); allowed: "
            f"|cos(theta)| >= {SINGULARITY_TOLERANCE}. Use the plant's quaternion state instead.")


def paper_terms(params: RobotParams | RobotModel, gamma, gamma_dot) -> PaperTerms:
    """``H, d + g, A, Ȧγ̇`` of eq. 7–11 at ``(γ, γ̇)`` [SI]. Raises near ``cos θ = 0``."""
    model = as_model(params)
    gamma, gamma_dot = np.asarray(gamma), np.asarray(gamma_dot)
    phi, theta, psi, alpha_D, alpha_P = gamma[2], gamma[3], gamma[4], gamma[5], gamma[6]
    _check_regular(theta)
    phi_dot, theta_dot, psi_dot = gamma_dot[2], gamma_dot[3], gamma_dot[4]
    E = euler_rate_matrix(phi, theta)
    u1, u2, u3 = E[:, 0], E[:, 1], E[:, 2]
    omega_S = E @ gamma_dot[2:5]
    # ω̇_S = E η̈ + Ė η̇: u2 turns at φ̇ e_x, u3 at φ̇ e_x + θ̇ u2.
    turning = phi_dot * u1
    shell_bias = theta_dot * cross3(turning, u2) + psi_dot * cross3(turning + theta_dot * u2, u3)
    dtype = np.result_type(E, gamma_dot)
    shell_jacobian = np.zeros((3, 7), dtype=dtype)
    shell_jacobian[:, 2:5] = E
    centre_jacobian = np.zeros((3, 7))
    centre_jacobian[0, 0] = centre_jacobian[1, 1] = 1.0
    kin = body_kinematics(model, rotation_from_euler_xyz(phi, theta, psi), alpha_D, alpha_P)
    H, f = assemble_equations(model, kin, omega_S, gamma_dot[5:7], shell_jacobian, shell_bias,
                              centre_jacobian, np.zeros(3), (5, 6))
    r = model.radius
    # Rows: ẋ − r ω_y = 0 and ẏ + r ω_x = 0 (eq. 9).
    A = np.zeros((2, 7), dtype=dtype)
    A[0, 0] = 1.0
    A[1, 1] = 1.0
    A[0, 2:5] = -r * E[1]
    A[1, 2:5] = r * E[0]
    A_dot_gamma_dot = np.array([-r * shell_bias[1], r * shell_bias[0]])
    return PaperTerms(H, -f, A, A_dot_gamma_dot)


def paper_accelerations(params: RobotParams | RobotModel, gamma, gamma_dot, tau) -> np.ndarray:
    """``γ̈`` from the saddle-point system of eq. 11 [SI].

    ``[[H, Aᵀ], [A, 0]] [γ̈; λ] = [f − d − g; −Ȧ γ̇]`` with ``f = [0, 0, 0, 0, 0, τ_D, τ_P]``
    [N·m]. Raises ``ValueError`` where ``|cos θ| < SINGULARITY_TOLERANCE``.
    """
    terms = paper_terms(params, gamma, gamma_dot)
    forces = -terms.bias
    forces[5] = forces[5] + tau[0]
    forces[6] = forces[6] + tau[1]
    dtype = np.result_type(terms.H, terms.A)
    saddle = np.zeros((9, 9), dtype=dtype)
    saddle[:7, :7] = terms.H
    saddle[:7, 7:] = terms.A.T
    saddle[7:, :7] = terms.A
    return solve_linear(saddle, np.concatenate([forces, -terms.A_dot_gamma_dot]))[:7]


def gamma_from_state(params: RobotParams | RobotModel, state) -> tuple[np.ndarray, np.ndarray]:
    """The paper's ``(γ, γ̇)`` from the plant's 13-element state, or ``(N, 7)`` arrays of them
    from an ``(N, 13)`` array of float states (a run's logged samples; the same operations
    per sample, vectorised over them: results bit for bit those of the rows one by one).

    Euler angles come from the orientation (``φ, ψ ∈ (−π, π]``, ``θ ∈ [−π/2, π/2]``). The Euler
    rates are singular at ``cos θ = 0``; there ``|cos θ|`` is floored at 1e-9 so the output stays
    finite (and huge): use the state's ω_S for anything quantitative.
    """
    model = as_model(params)
    state = np.asarray(state)
    floor = 1e-9
    if state.ndim == 2:
        # Rotation rows per sample (Python scalars), then every entry a column of samples.
        rows = np.array([rotation_rows(q) for q in state[:, StateIndex.QUATERNION].tolist()],
                        dtype=float).reshape(len(state), 3, 3)
        R_IS = np.moveaxis(rows, 0, -1)
        columns = state.T
    else:
        R_IS = rotation_from_quaternion(state[StateIndex.QUATERNION])
        columns = state
    phi, theta, psi = euler_xyz_from_rotation(R_IS)
    wx, wy, wz = columns[StateIndex.OMEGA]
    cphi, sphi = np.cos(phi), np.sin(phi)
    cth = np.cos(theta)
    if state.ndim == 2:
        cth = np.where(np.abs(cth) < floor, floor, cth)
    elif abs(cth.value() if hasattr(cth, "value") else float(cth)) < floor:
        cth = floor
    theta_dot = cphi * wy + sphi * wz
    psi_dot = (-sphi * wy + cphi * wz) / cth
    phi_dot = wx - psi_dot * np.sin(theta)
    xy_dot = planar_velocity(model, columns[StateIndex.OMEGA])
    gamma = np.array([columns[0], columns[1], phi, theta, psi, columns[6], columns[7]])
    gamma_dot = np.array([xy_dot[0], xy_dot[1], phi_dot, theta_dot, psi_dot, columns[11],
                          columns[12]])
    return (gamma.T, gamma_dot.T) if state.ndim == 2 else (gamma, gamma_dot)


def state_from_gamma(params: RobotParams | RobotModel, gamma, gamma_dot,
                     tolerance: float = 1e-9) -> np.ndarray:
    """The plant's state from the paper's ``(γ, γ̇)`` (float).

    Raises ``ValueError`` if ``(ẋ, ẏ)`` violate the rolling constraint ``ẋ = r ω_y``,
    ``ẏ = −r ω_x`` by more than ``tolerance·(1 + |ṗ|)`` [m/s], or if an entry is not finite.
    """
    model = as_model(params)
    gamma = np.asarray(gamma, dtype=float).reshape(-1)
    gamma_dot = np.asarray(gamma_dot, dtype=float).reshape(-1)
    for name, vector in (("gamma", gamma), ("gamma_dot", gamma_dot)):
        if vector.shape != (7,):
            raise ValueError(f"{name} must have 7 entries [x, y, phi, theta, psi, alpha_D, "
                             f"alpha_P]; got shape {vector.shape}")
        if not np.all(np.isfinite(vector)):
            raise ValueError(f"{name} must be finite; got {vector.tolist()}")
    phi, theta, psi = gamma[2:5]
    omega = euler_rate_matrix(phi, theta) @ gamma_dot[2:5]
    rolling = planar_velocity(model, omega)
    violation = np.abs(gamma_dot[:2] - rolling)
    allowed = tolerance * (1.0 + np.linalg.norm(rolling))
    if np.any(violation > allowed):
        raise ValueError(
            f"gamma_dot[0:2] = ({gamma_dot[0]:.6g}, {gamma_dot[1]:.6g}) m/s violates the rolling "
            f"constraint (eq. 9): the Euler rates give x_dot = r*omega_y = {rolling[0]:.6g}, "
            f"y_dot = -r*omega_x = {rolling[1]:.6g} m/s (allowed mismatch {allowed:.1e} m/s)")
    state = np.empty(13)
    state[0:2] = gamma[0:2]
    state[StateIndex.QUATERNION] = quaternion_from_rotation(rotation_from_euler_xyz(phi, theta,
                                                                                     psi))
    state[StateIndex.ALPHA] = gamma[5:7]
    state[StateIndex.OMEGA] = omega
    state[StateIndex.ALPHA_DOT] = gamma_dot[5:7]
    return state

