"""Helpers for code that runs on floats and on Drake ``AutoDiffXd`` scalars alike (no Drake
import: the numerical core stays numpy and plain Python).

The dynamics core and the controller blocks are written once for both scalar types (the
float path for simulation, AutoDiffXd for ``Linearize``). Branches test values (``value_of``);
elementary functions come from ``scalar_math``: the ``math`` module for floats (far cheaper
than numpy's ufuncs on single numbers) and numpy's ufuncs otherwise, which call the
AutoDiffXd methods (``x.sin()``, ...).
"""

from __future__ import annotations

import math
import types
from typing import Any

import numpy as np

__all__ = ["value_of", "values_of", "scalar_math"]

#: ``math``'s names for numpy's ufuncs (these dispatch to AutoDiffXd's own methods).
_UFUNC_MATH = types.SimpleNamespace(sin=np.sin, cos=np.cos, tan=np.tan, sqrt=np.sqrt,
                                    tanh=np.tanh, exp=np.exp, asin=np.arcsin,
                                    acos=np.arccos, atan2=np.arctan2)


def value_of(x: Any) -> float:
    """The float value of a float or AutoDiffXd scalar."""
    if type(x) is float:
        return x
    return x.value() if hasattr(x, "value") else float(x)


def values_of(vector: Any) -> np.ndarray:
    """Float values of a float or AutoDiffXd vector (for finiteness checks)."""
    vector = np.asarray(vector)
    if vector.dtype != object:
        return vector
    return np.array([value_of(x) for x in vector.reshape(-1)])


def scalar_math(x: Any):
    """``math`` if ``x`` is a float, else numpy's ufuncs under ``math``'s names (``sin``,
    ``cos``, ``tan``, ``sqrt``, ``tanh``, ``exp``, ``asin``, ``acos``, ``atan2``), which
    work on AutoDiffXd."""
    return math if isinstance(x, float) else _UFUNC_MATH
