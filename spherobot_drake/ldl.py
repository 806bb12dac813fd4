"""``LDLᵀ`` factorisation of a small symmetric positive-definite matrix, on Python scalars.

The mass matrix ``M`` (5×5) is factored once per state and the factor serves both the plant
(``ν̇ = M⁻¹ (f + [0; τ])``) and the PFL law (``ω̇_S = M₁₁⁻¹ (f₁ − M₁₂ u)``): the leading
``k×k`` block of ``L`` and ``D`` is the factor of the leading ``k×k`` block of ``M``. No
pivoting is needed for a positive-definite matrix; the arithmetic works on floats and on
Drake ``AutoDiffXd`` scalars alike.
"""

from __future__ import annotations

from typing import Any, NamedTuple

from .scalar import value_of

__all__ = ["LdlFactor", "ldl_factor", "ldl_solve"]


class LdlFactor(NamedTuple):
    """``M = L D Lᵀ``: ``lower`` holds the rows of the unit lower-triangular ``L`` (below the
    diagonal only), ``diagonal`` the entries of ``D``."""

    lower: list[list[Any]]
    diagonal: list[Any]



def ldl_factor(matrix: list[list[Any]]) -> LdlFactor:
    """Factor the symmetric positive-definite ``matrix`` (rows; only the lower triangle is read).

    Raises ``ValueError`` if a pivot is not positive (the matrix is not positive definite).
    """
    n = len(matrix)
    lower: list[list[Any]] = [[] for _ in range(n)]
    diagonal: list[Any] = []
    for j in range(n):
        row_j = lower[j]
        pivot = matrix[j][j]
        for k in range(j):
            pivot = pivot - row_j[k] * row_j[k] * diagonal[k]
        if not value_of(pivot) > 0.0:
            raise ValueError(f"matrix is not positive definite: pivot {j} = {value_of(pivot)!r}")
        diagonal.append(pivot)
        for i in range(j + 1, n):
            row_i = lower[i]
            entry = matrix[i][j]
            for k in range(j):
                entry = entry - row_i[k] * row_j[k] * diagonal[k]
            row_i.append(entry / pivot)
    return LdlFactor(lower, diagonal)


def ldl_solve(factor: LdlFactor, rhs: list[Any], size: int | None = None) -> list[Any]:
    """Solve ``M x = rhs`` for the leading ``size×size`` block of ``M`` (all of it by default).

    ``rhs`` has ``size`` entries; returns ``x`` as a list.
    """
    lower, diagonal = factor
    n = len(diagonal) if size is None else size
    y = list(rhs[:n])
    for i in range(1, n):
        row = lower[i]
        entry = y[i]
        for k in range(i):
            entry = entry - row[k] * y[k]
        y[i] = entry
    for i in range(n):
        y[i] = y[i] / diagonal[i]
    for i in range(n - 2, -1, -1):
        entry = y[i]
        for k in range(i + 1, n):
            entry = entry - lower[k][i] * y[k]
        y[i] = entry
    return y
