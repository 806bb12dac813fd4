"""A one-entry memo for float inputs: reuse the last result when the inputs repeat exactly.

Within one integrator stage, several Drake blocks evaluate the same function at the same
inputs (the plant and the PFL block both need ``M, f`` at the plant state; the angle mapper's
two outputs come from one computation). :class:`LastCallMemo` keeps the last result, keyed on
the exact bytes of float64 arrays. It never serves a result for different inputs: any input
that is not a float64 array (e.g. an AutoDiffXd object array) bypasses it.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

__all__ = ["LastCallMemo", "float_key"]

_FLOAT64 = np.dtype(np.float64)


def float_key(*arrays) -> bytes | None:
    """Exact key of float64 arrays (their bytes), or None if any is not a float64 array."""
    key = b""
    for array in arrays:
        if type(array) is not np.ndarray or array.dtype != _FLOAT64:
            return None
        key += array.tobytes()
    return key


class LastCallMemo:
    """Remember ``function(*arrays)`` for the last float64 inputs (bit-exact match only)."""

    __slots__ = ("function", "_key", "_value", "hits", "misses")

    def __init__(self, function: Callable[..., Any]) -> None:
        self.function = function
        self._key: bytes | None = None
        self._value: Any = None
        self.hits = 0
        self.misses = 0

    def __call__(self, *arrays) -> Any:
        key = float_key(*arrays)
        if key is not None and key == self._key:
            self.hits += 1
            return self._value
        self.misses += 1
        value = self.function(*arrays)
        if key is not None:
            self._key, self._value = key, value
        return value

    def clear(self) -> None:
        self._key, self._value = None, None
