"""A block's input values as Python scalars, checked finite once (the blocks' hot path).

The controller blocks compute on Python scalars (floats, or AutoDiffXd for ``Linearize``):
on the loop's 2- to 13-vectors numpy's per-call cost exceeds the arithmetic. Every block
checks its float inputs for NaN/±inf (``validation.check_finite``); here the check and the
conversion share one ``tolist()``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from ..scalar import values_of
from ..validation import check_finite

__all__ = ["finite_scalars", "scalars"]


def finite_scalars(name: str, vector: Any, context: Any,
                   labels: Sequence[str] | None = None) -> list:
    """``vector.tolist()`` (a numpy vector of floats or AutoDiffXd) after the check of
    ``validation.check_finite(name, ...)``: raises ``validation.NonFiniteSignalError`` naming
    ``name``, the time of ``context`` and the offending entries (``labels``) if a value is NaN
    or ±inf."""
    values = vector.tolist()
    try:  # float entries: one sum, finite unless an entry is not (or the sum overflows)
        if math.isfinite(sum(values)):
            return values
    except (TypeError, RuntimeError):  # AutoDiffXd (or symbolic) entries: their values
        pass
    check_finite(name, values_of(vector), context, labels)
    return values


def scalars(vector: Any) -> Any:
    """The entries of a numpy vector as a list of Python scalars; any other sequence (a
    list or tuple of scalars) as it is."""
    return vector.tolist() if type(vector) is np.ndarray else vector
