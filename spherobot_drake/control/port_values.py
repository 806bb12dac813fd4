"""A block's input values as Python scalars, checked finite once (the blocks' hot path).

The controller blocks compute on Python scalars (floats, or AutoDiffXd for ``Linearize``):
on the loop's 2- to 13-vectors numpy's per-call cost exceeds the arithmetic. Every block
checks its float inputs for NaN/±inf (``validation.check_finite``); here the check and the
conversion share one ``tolist()``.

Four blocks read the plant's 13-entry state in every derivative evaluation (task space,
mapper, stage 2 and the plant itself), each a copy from its own port ``Eval``:
:func:`shared_finite_scalars` converts and checks a float state once and serves the same
tuple to the next caller whose copy is bit for bit the same.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from ..scalar import values_of
from ..validation import check_finite

__all__ = ["finite_scalars", "shared_finite_scalars", "forget_shared_scalars", "scalars"]

_NDARRAY, _FLOAT64 = np.ndarray, np.dtype(np.float64)

#: ``(bytes, values)`` of :func:`shared_finite_scalars`' last float vector (one entry,
#: shared by every caller; a tuple, replaced whole: a reader never sees half an update).
_last_shared: tuple = (None, ())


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


def shared_finite_scalars(name: str, vector: Any, context: Any,
                          labels: Sequence[str] | None = None) -> tuple:
    """:func:`finite_scalars` as a tuple, from a one-entry cache shared by every caller when
    ``vector`` is a 1-D float64 array bit for bit (``tobytes()``) the same as the last such
    vector converted here: the values are a function of those bytes alone (dtype and length
    fixed), so no time, context or restored state can make them stale, and only finite
    values are kept (the same bytes pass the check again). A tuple: the callers share it and
    cannot modify it. Other vectors (AutoDiffXd) are converted and checked every time."""
    global _last_shared
    if type(vector) is _NDARRAY and vector.dtype is _FLOAT64 and vector.ndim == 1:
        key = vector.tobytes()
        last = _last_shared
        if key == last[0]:
            return last[1]
        values = tuple(finite_scalars(name, vector, context, labels))
        _last_shared = (key, values)
        return values
    return tuple(finite_scalars(name, vector, context, labels))


def forget_shared_scalars() -> None:
    """Empty :func:`shared_finite_scalars`' cache (the next call converts: a benchmark of
    its miss)."""
    global _last_shared
    _last_shared = (None, ())


def scalars(vector: Any) -> Any:
    """The entries of a numpy vector as a list of Python scalars; any other sequence (a
    list or tuple of scalars) as it is."""
    return vector.tolist() if type(vector) is np.ndarray else vector
