"""Helpers for code that runs on floats and on Drake ``AutoDiffXd`` scalars alike.

The dynamics core and the controller blocks are written once for both scalar types (the
float path for simulation, AutoDiffXd for ``Linearize``). Branches test values (``value_of``);
elementary functions come from ``scalar_math``: the ``math`` module for floats (far cheaper
than numpy's ufuncs on single numbers) and ``pydrake.math`` otherwise.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pydrake.math as drake_math
from pydrake.autodiffutils import ExtractValue

__all__ = ["value_of", "values_of", "scalar_math"]


def value_of(x: Any) -> float:
    """The float value of a float or AutoDiffXd scalar."""
    if type(x) is float:
        return x
    return x.value() if hasattr(x, "value") else float(x)


def values_of(vector: Any) -> np.ndarray:
    """Float values of a float or AutoDiffXd vector (for finiteness checks)."""
    vector = np.asarray(vector)
    return ExtractValue(vector).reshape(-1) if vector.dtype == object else vector


def scalar_math(x: Any):
    """``math`` if ``x`` is a float, else ``pydrake.math`` (sin, cos, tan, asin, acos, atan2,
    sqrt, tanh, exp, ... for AutoDiffXd as well as floats)."""
    return math if isinstance(x, float) else drake_math
