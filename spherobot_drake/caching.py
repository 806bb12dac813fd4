"""Drake cache entries that hold Python objects, for outputs that share one computation."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from pydrake.common.value import AbstractValue
from pydrake.systems.framework import CacheEntry, ValueProducer

__all__ = ["declare_python_cache_entry"]


def declare_python_cache_entry(system, description: str,
                               calc: Callable[[Any, AbstractValue], None]) -> CacheEntry:
    """Declare on ``system`` a Drake cache entry holding any Python object, computed by
    ``calc(context, abstract_value)`` (which calls ``abstract_value.set_value(...)``) from the
    system's inputs, state, parameters and time; ``entry.Eval(context)`` returns the object.

    Outputs that share one computation read it from here, so Drake computes it once per
    context and invalidates it whenever a prerequisite changes.
    """
    model = AbstractValue.Make(None)
    return system.DeclareCacheEntry(description, ValueProducer(allocate=model.Clone, calc=calc),
                                    {system.all_sources_ticket()})
