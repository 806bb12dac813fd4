"""Checks of values and signals, once (numpy and plain Python, no Drake).

Two kinds of check live here:

* **Configuration values** (parameters, gains, scenario fields, block arguments): a bad value
  is a ``ValueError`` whose message names the field, the value and what is allowed, in one
  form: ``"<name> = <value> is invalid; allowed: <what>"`` (:func:`require`,
  :func:`require_finite`, :func:`require_positive_finite`, :func:`require_finite_vector`;
  :func:`require_positive_fields` for the fields of a configuration dataclass).
  Booleans and strings are not numbers here (``True`` is not a radius, ``"0.2"`` not a mass).
* **Signals** inside a running diagram: every block checks its float inputs with
  :func:`check_finite`, which raises :class:`NonFiniteSignalError` naming the signal, the
  time and the offending entries (with units, from ``signals``). It is the one exception type
  for a NaN or ±inf anywhere in the loop, so ``simulate`` stops the run and reports it the same
  way wherever it appears.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from .signals import STATE

__all__ = ["NonFiniteSignalError", "NonFiniteStateError", "all_finite", "check_finite",
           "non_finite_entries", "require", "to_float", "require_finite",
           "require_positive_finite", "require_positive_fields", "require_finite_vector",
           "require_plant_state"]


class NonFiniteSignalError(RuntimeError, ValueError):
    """A block met a NaN or ±inf in a signal (the plant's state or actuation, or a
    controller's input); the simulation cannot go on.

    The message is ``"non-finite <signal> at t = <time> s: <entry> = <value>, ..."``. It is a
    ``RuntimeError`` (the run failed) and a ``ValueError`` (a bad value reached a block), so
    code that caught either before the types were unified keeps working.
    """


#: The name the plant's error had before every block raised the same type.
NonFiniteStateError = NonFiniteSignalError


def all_finite(values: np.ndarray) -> bool:
    """Whether a float array holds no NaN or ±inf (fast for the short vectors of the loop)."""
    # A sum of finite floats is finite unless it overflows; only then look at each entry.
    return math.isfinite(sum(values.tolist())) or bool(np.isfinite(values).all())


def non_finite_entries(values: np.ndarray, labels: Sequence[str] | None = None) -> str:
    """``"<label> = <value>, ..."`` for the non-finite entries of a float vector (``[i]``
    when no labels are given)."""
    values = np.asarray(values, dtype=float).reshape(-1)
    bad = np.flatnonzero(~np.isfinite(values))
    return ", ".join((labels[i] if labels else f"[{i}]") + f" = {values[i]}" for i in bad)


def check_finite(name: str, values: np.ndarray, time: Any,
                 labels: Sequence[str] | None = None) -> None:
    """Raise :class:`NonFiniteSignalError` if a float vector holds NaN or ±inf.

    Args:
        name: what the vector is (``"actuation"``, ``"reference input"``, ...).
        values: the vector; object arrays (AutoDiffXd) are not checked: pass
            ``scalar.values_of(...)`` to check their values.
        time: the context's time [s], for the message; or the context itself, whose time
            is then read only for the message (a block's check costs no call into Drake).
        labels: the entries' names with units (``signals.<SIGNAL>.labels``).
    """
    try:  # the loop's float vectors: one sum, finite unless an entry is not (or it overflows)
        if math.isfinite(sum(values.tolist())):
            return
    except Exception:  # noqa: BLE001 (a list, or AutoDiffXd/symbolic entries: checked below)
        pass
    values = np.asarray(values)
    if values.dtype == object or all_finite(values):
        return
    if hasattr(time, "get_time"):
        time = time.get_time()
    if hasattr(time, "value"):  # an AutoDiffXd time
        time = time.value()
    raise NonFiniteSignalError(f"non-finite {name} at t = {time:.6g} s: "
                               f"{non_finite_entries(values, labels)}")


def require(ok: bool, name: str, value: Any, allowed: str) -> None:
    """``ValueError("<name> = <value!r> is invalid; allowed: <allowed>")`` unless ``ok``."""
    if not ok:
        raise ValueError(f"{name} = {value!r} is invalid; allowed: {allowed}")


def to_float(value: Any) -> float | None:
    """``float(value)`` for a real number; ``None`` for bools, strings and non-numbers."""
    # float("0.2") and float(True) would succeed; numpy bools have dtype kind "b".
    if isinstance(value, (bool, str, bytes)) or getattr(getattr(value, "dtype", None), "kind",
                                                        None) == "b":
        return None
    try:
        return float(value)
    except (TypeError, ValueError):
        return None


def require_finite(name: str, value: Any) -> float:
    """``float(value)``, or ``ValueError`` naming ``name`` if it is not a finite number."""
    number = to_float(value)
    require(number is not None and math.isfinite(number), name, value, "a finite number")
    return number


def require_positive_finite(name: str, value: Any, *, allow_zero: bool = False) -> float:
    """``float(value)``, or ``ValueError`` naming ``name`` if it is not finite and > 0 (>= 0)."""
    number = to_float(value)
    require(number is not None, name, value, "a finite number")
    require(math.isfinite(number) and (number >= 0.0 if allow_zero else number > 0.0), name,
            value, f"a finite number {'>= 0' if allow_zero else '> 0'}")
    return number


def require_positive_fields(instance: Any, names: Iterable[str] | None = None, *,
                            allow_zero: bool = False) -> None:
    """:func:`require_positive_finite` on the fields ``names`` (default: every field) of the
    dataclass ``instance``, each named ``<Class>.<field>`` in the error."""
    owner = type(instance).__name__
    if names is None:
        names = [field.name for field in dataclasses.fields(instance)]
    for name in names:
        require_positive_finite(f"{owner}.{name}", getattr(instance, name),
                                allow_zero=allow_zero)


def require_finite_vector(name: str, value: Any, size: int, *,
                          flatten: bool = False) -> tuple[float, ...]:
    """The ``size`` finite numbers of ``value`` as floats, or ``ValueError`` naming ``name``.

    ``value`` must be a sequence of exactly ``size`` numbers (with ``flatten``, any array of
    ``size`` numbers in all, e.g. a 2×1 column).
    """
    allowed = f"{size} finite numbers"
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        array = None
    if array is not None and flatten:
        array = array.reshape(-1)
    require(array is not None and array.shape == (size,) and bool(np.all(np.isfinite(array))),
            name, value, allowed)
    return tuple(float(v) for v in array)


def require_plant_state(state: Any, time: float) -> np.ndarray:
    """A plant state given by a caller (``set_state`` of either plant) as a float vector:
    ``ValueError`` unless it has the 13 entries of ``signals.STATE`` and a unit quaternion
    (to 1e-6); :class:`NonFiniteSignalError` naming the entries if one is not finite."""
    vector = np.asarray(state, dtype=float).reshape(-1)
    if vector.shape != (STATE.size,):
        raise ValueError(f"state must have {STATE.size} entries; got {vector.shape}")
    check_finite("state", vector, time, STATE.labels)
    norm = np.linalg.norm(vector[STATE.span("qw", "qz")])
    if abs(norm - 1.0) > 1e-6:
        raise ValueError(f"state quaternion must have unit norm; got |q| = {norm}")
    return vector
