"""Controllability of the linearised plant from the two torques, in the tangent space of the
orientation."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..dynamics import STATE_SIZE
from ..plant import STATE_NAMES
from ..rotations import skew
from .models import ControllabilityResult


# --------------------------------------------------------------------------------------
# Controllability
# --------------------------------------------------------------------------------------
def tangent_space_projection(quaternion: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """``(T, T⁺)`` with ``δx = T δz``, ``δz = T⁺ δx`` (13 → 12 coordinates).

    ``δz`` replaces ``δq`` (4) by a small rotation vector ``δθ`` (3) in the inertial frame:
    ``δq = ½ (0, δθ) ⊗ q``; ``T⁺`` drops the norm direction ``δq ∥ q``. The columns
    ``E = ½ [−vᵀ; w I − [v]×]`` of the quaternion block are orthogonal to ``q`` and of
    length ½, so ``T⁺ = 4 Eᵀ`` there.
    """
    w, v = float(quaternion[0]), np.asarray(quaternion[1:], float)
    E = 0.5 * np.vstack([-v[None, :], w * np.eye(3) - skew(v)])
    T = np.zeros((STATE_SIZE, STATE_SIZE - 1))
    T[0:2, 0:2] = np.eye(2)
    T[2:6, 2:5] = E
    T[6:, 5:] = np.eye(STATE_SIZE - 6)
    T_plus = np.zeros((STATE_SIZE - 1, STATE_SIZE))
    T_plus[0:2, 0:2] = np.eye(2)
    T_plus[2:5, 2:6] = 4.0 * E.T
    T_plus[5:, 6:] = np.eye(STATE_SIZE - 6)
    return T, T_plus


TANGENT_STATE_NAMES = ("x [m]", "y [m]", "theta_x [rad]", "theta_y [rad]", "theta_z [rad]",
                       *STATE_NAMES[6:])


def controllability(A: np.ndarray, B: np.ndarray, state_names: Sequence[str],
                    relative_tolerance: float = 1e-14) -> ControllabilityResult:
    """Rank of ``[B, AB, …, Aⁿ⁻¹B]`` by SVD, with A and B scaled to unit norm first.

    Scaling ``A → A/‖A‖`` (and ``B → B/‖B‖``) leaves the controllable subspace unchanged
    but keeps the columns ``(A/‖A‖)ᵏ B`` from growing like ``|λ|ᵏ`` (here ‖A‖ ≈ 1e2, n = 13:
    unscaled, the last columns would be ~1e26 times the first). Tolerance: singular values
    below ``relative_tolerance · σ_max`` count as zero; the AutoDiff Jacobians are exact to
    ~1e-13 relative, and the report shows the gap between the kept and dropped values.
    """
    n = A.shape[0]
    a = A / max(np.linalg.norm(A, 2), 1e-300)
    b = B / max(np.linalg.norm(B, 2), 1e-300)
    blocks, column = [], b
    for _ in range(n):
        blocks.append(column)
        column = a @ column
    matrix = np.hstack(blocks)
    U, s, _ = np.linalg.svd(matrix)
    tolerance = relative_tolerance * s[0]
    rank = int(np.sum(s > tolerance))
    null = U[:, rank:]
    labels = []
    for k in range(null.shape[1]):
        # Rotate the basis so each vector is as sparse as possible is not unique; label by
        # the largest entries.
        vector = np.abs(null[:, k])
        idx = [i for i in np.argsort(-vector) if vector[i] >= 0.2 * vector.max()]
        labels.append(" + ".join(f"{state_names[i].split(' ')[0]}({null[i, k]:+.2f})"
                                 for i in idx))
    return ControllabilityResult(rank, n, s, tolerance, null, labels, pbh_test(A, B))


def pbh_test(A: np.ndarray, B: np.ndarray) -> list[tuple[complex, float]]:
    """Popov–Belevitch–Hautus test: for each eigenvalue λ of A, the smallest singular value of
    ``[A − λI, B]`` divided by ``‖[A, B]‖`` (≈ 0: the mode at λ is uncontrollable).

    Better conditioned than the Krylov rank when eigenvalues are spread over decades; for a
    repeated λ only one number is given (it tests rank ``n`` of the stacked matrix).
    """
    n = A.shape[0]
    scale = np.linalg.norm(np.hstack([A, B]), 2)
    out = []
    for lam in np.linalg.eigvals(A):
        s = np.linalg.svd(np.hstack([A - lam * np.eye(n), B]), compute_uv=False)
        out.append((complex(lam), float(s[-1] / scale)))
    out.sort(key=lambda item: (item[0].real, item[0].imag))
    return out


def sparse_basis(null: np.ndarray) -> np.ndarray:
    """A basis of the span of ``null``'s columns in reduced row-echelon form, so that each
    uncontrollable direction reads as a few states (``describe_uncontrollable``)."""
    if null.shape[1] == 0:
        return null
    M = null.T.copy()
    rows, cols = M.shape
    r = 0
    for c in range(cols):
        if r == rows:
            break
        pivot = r + int(np.argmax(np.abs(M[r:, c])))
        if abs(M[pivot, c]) < 1e-9:
            continue
        M[[r, pivot]] = M[[pivot, r]]
        M[r] = M[r] / M[r, c]
        for i in range(rows):
            if i != r:
                M[i] = M[i] - M[i, c] * M[r]
        r += 1
    M[np.abs(M) < 1e-12] = 0.0
    return M.T


def describe_uncontrollable(result: ControllabilityResult, state_names: Sequence[str]
                            ) -> list[str]:
    """Readable uncontrollable directions: a row-echelon basis of the complement."""
    basis = sparse_basis(result.uncontrollable)
    lines = []
    for k in range(basis.shape[1]):
        v = basis[:, k]
        terms = [f"{v[i]:+.4g}*{state_names[i].split(' ')[0]}" for i in range(len(v))
                 if abs(v[i]) > 1e-9]
        lines.append(" ".join(terms))
    return lines

