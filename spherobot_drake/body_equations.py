"""The general body-Jacobian route of the equations of motion (pure numpy, no Drake), for any
choice of generalised speeds: the bodies' orientations (eq. 2), ``M`` and ``f`` assembled
from body Jacobians (Kane's / Lagrange's equations projected on the speeds, eq. 3–11; the
sums are written out in ``dynamics.py``'s module docstring) and a linear solve that works on
AutoDiffXd. The paper's γ-form (``paper_model.py``) uses this route; the plant and the PFL
block use the closed form of ``reduced_equations.py``, tested against it to 1e-13.

Split from ``dynamics.py``, which re-exports these names.
"""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from .reduced_equations import joint_friction_scalar
from .rotations import cross3, rot_x, rot_y, skew
from .scalar import value_of

if TYPE_CHECKING:
    from .dynamics import RobotModel

__all__ = ["BodyKinematics", "body_kinematics", "joint_friction", "assemble_equations",
           "solve_linear"]


class BodyKinematics(NamedTuple):
    """Orientations and axes of the three bodies, all expressed in the inertial frame I."""

    R_IS: np.ndarray       # shell
    R_ID: np.ndarray       # spar: R_IS Rx(αD)
    R_IP: np.ndarray       # pendulum: R_ID Ry(αP)  (eq. 2)
    spar_axis: np.ndarray  # x_S: the αD joint axis [unit]
    pendulum_axis: np.ndarray  # y_D: the αP joint axis [unit]
    pendulum_com: np.ndarray   # ρ = R_IP (0, 0, -d): centre O to the pendulum's COM [m]


def body_kinematics(model: RobotModel, R_IS: np.ndarray, alpha_D, alpha_P) -> BodyKinematics:
    """Orientations of shell, spar and pendulum from ``R_IS`` and the actuator angles (eq. 2)."""
    R_ID = R_IS @ rot_x(alpha_D)
    R_IP = R_ID @ rot_y(alpha_P)
    return BodyKinematics(R_IS, R_ID, R_IP, R_IS[:, 0], R_ID[:, 1],
                          -model.pendulum_offset * R_IP[:, 2])


def joint_friction(model: RobotModel, alpha_dot: np.ndarray) -> np.ndarray:
    """Friction torques [N·m] opposing the actuator rates: ``b α̇ + c tanh(α̇/ε)``."""
    return np.array(joint_friction_scalar(model, alpha_dot[0], alpha_dot[1]))


def _world_inertia(R: np.ndarray, principal: np.ndarray) -> np.ndarray:
    return (R * principal) @ R.T


def assemble_equations(model: RobotModel, kin: BodyKinematics, omega_S, alpha_dot,
                       shell_jacobian: np.ndarray, shell_bias, centre_jacobian: np.ndarray,
                       centre_bias, alpha_columns: tuple[int, int]) -> tuple[np.ndarray,
                                                                             np.ndarray]:
    """Mass matrix ``M`` and generalised forces ``f`` (no actuation) for any speed choice.

    Args:
        kin: the bodies' orientations (:func:`body_kinematics`).
        omega_S: shell angular velocity in I [rad/s]; alpha_dot: (α̇_D, α̇_P) [rad/s].
        shell_jacobian, shell_bias: ``ω_S = J ν``, ``ω̇_S = J ν̇ + b`` (3×n, 3).
        centre_jacobian, centre_bias: the same for the sphere centre's velocity ``ṗ`` [m/s].
        alpha_columns: the indices of α̇_D and α̇_P in ν.

    Returns:
        ``(M, f)`` with ``M ν̇ = f + τ_generalised`` (eq. 7 with ``f = -(d + g)``, friction in f).
    """
    iD, iP = alpha_columns
    a1, a2, rho = kin.spar_axis, kin.pendulum_axis, kin.pendulum_com
    rate_D, rate_P = alpha_dot[0], alpha_dot[1]
    selector = _column_selector(np.shape(shell_jacobian)[1], iD, iP)  # rows e_iD, e_iP
    # The three rotating bodies stacked (shell, spar, pendulum), each one joint further out:
    # ω_B = ω_prev + α̇_j a_j,  J_B = J_prev + a_j e_jᵀ,  b_B = b_prev + α̇_j ω_prev × a_j.
    omega_D = omega_S + rate_D * a1
    omega_P = omega_D + rate_P * a2
    b_spar = shell_bias + rate_D * cross3(omega_S, a1)
    b_pend = b_spar + rate_P * cross3(omega_D, a2)
    J_spar = shell_jacobian + a1[:, None] * selector[0]
    J_pend = J_spar + a2[:, None] * selector[1]
    # Pendulum centre of mass: v = ṗ + ω_P × ρ, a = p̈ + ω̇_P × ρ + ω_P × (ω_P × ρ).
    Jv_pend = centre_jacobian - skew(rho) @ J_pend
    bv_pend = centre_bias - cross3(rho, b_pend) + cross3(omega_P, cross3(omega_P, rho))

    R = np.array([kin.R_IS, kin.R_ID, kin.R_IP])
    inertias = (R * model.principal_inertias) @ R.transpose(0, 2, 1)  # I_B in I, (3, 3, 3)
    omegas = np.array([omega_S, omega_D, omega_P])
    angular_jacobians = np.array([shell_jacobian, J_spar, J_pend])     # (3, 3, n)
    # Σ_B J_ωBᵀ I_B J_ωB and Σ_B J_ωBᵀ (I_B b_ωB + ω_B × I_B ω_B) as single products over
    # the stacked rows; likewise the two translating masses (centre O and pendulum).
    spin = (inertias @ np.array([shell_bias, b_spar, b_pend])[:, :, None])[:, :, 0]
    momenta = (inertias @ omegas[:, :, None])[:, :, 0]
    gyroscopic = np.array([cross3(omegas[i], momenta[i]) for i in range(3)])
    m0, mP, gravity = model.centre_mass, model.pendulum_mass, model.gravity_vector
    n = angular_jacobians.shape[2]
    jacobians = np.concatenate((centre_jacobian, Jv_pend, angular_jacobians.reshape(9, n)))
    weighted = np.concatenate((m0 * centre_jacobian, mP * Jv_pend,
                               (inertias @ angular_jacobians).reshape(9, n)))
    loads = np.concatenate((m0 * (centre_bias + gravity), mP * (bv_pend + gravity),
                            (spin + gyroscopic).reshape(9)))
    M = jacobians.T @ weighted
    f = -(jacobians.T @ loads) - selector.T @ joint_friction(model, alpha_dot)
    return M, f


@functools.lru_cache(maxsize=8)
def _column_selector(n: int, iD: int, iP: int) -> np.ndarray:
    """Rows ``e_iD, e_iP`` of the n×n identity (2×n, read-only)."""
    selector = np.eye(n)[[iD, iP]]
    selector.setflags(write=False)
    return selector


def solve_linear(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Solve ``A x = b`` for float or AutoDiffXd object arrays (partial pivoting)."""
    if A.dtype != object and np.asarray(b).dtype != object:
        return np.linalg.solve(A, b)
    A = np.array(A, dtype=object)
    x = np.array(b, dtype=object).reshape(len(b), -1)
    n = A.shape[0]
    for k in range(n):
        pivot = k + int(np.argmax([abs(value_of(A[i, k])) for i in range(k, n)]))
        if pivot != k:
            A[[k, pivot]] = A[[pivot, k]]
            x[[k, pivot]] = x[[pivot, k]]
        for i in range(k + 1, n):
            factor = A[i, k] / A[k, k]
            A[i, k:] = A[i, k:] - factor * A[k, k:]
            x[i] = x[i] - factor * x[k]
    for k in range(n - 1, -1, -1):
        x[k] = (x[k] - A[k, k + 1:] @ x[k + 1:]) / A[k, k]
    return x.reshape(np.shape(b))
