"""Drake cache entries that hold Python objects, for outputs that share one computation.

Drake keeps one value per cache entry and context and recomputes it whenever a prerequisite
*may* have changed: the integrator marks the state changed when it writes it, even with the
same numbers. So when the loggers evaluate the loop at the end of an integrator step and the
next step evaluates its derivatives at that same state, every block computes twice
(``benchmarks/run.py``, "re-evaluation after publishes"). A :class:`InputMemo` remembers the
last value computed by a float system together with everything it may depend on (time, the
context's continuous and discrete state, numeric parameters and every input port's value),
bit for bit, and serves it again when all of them are the same.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import CacheEntry, ValueProducer

__all__ = ["declare_python_cache_entry", "InputMemo"]


class InputMemo:
    """``calc(context, abstract_value)`` of a cache entry with a one-entry memo keyed on the
    exact inputs of the system's context (:meth:`key`).

    The memo is used only on float contexts (AutoDiffXd and symbolic contexts always
    compute) without abstract state or abstract parameters (their values cannot be compared
    here). It is one entry per system, shared by its contexts: a context whose inputs differ
    only misses. The value is shared with the memo: the calc must return a new object each
    time and its users must not modify it (as for any Drake cache value).
    """

    def __init__(self, system, calc: Callable[[Any, AbstractValue], None]) -> None:
        self.system = system
        self.calc = calc
        self.ports = [system.get_input_port(i) for i in range(system.num_input_ports())]
        self.last: tuple | None = None

    def key(self, context) -> tuple | None:
        """``(time, continuous state, discrete state, parameters, inputs)`` as bytes, or
        None when the context is not a float context the memo can compare."""
        time = context.get_time()
        if type(time) is not float or context.num_abstract_states() or \
                context.num_abstract_parameters():
            return None
        parts = [time, context.get_continuous_state_vector().CopyToVector().tobytes()]
        for group in range(context.num_discrete_state_groups()):
            parts.append(context.get_discrete_state(group).value().tobytes())
        for group in range(context.num_numeric_parameter_groups()):
            parts.append(context.get_numeric_parameter(group).value().tobytes())
        for port in self.ports:
            if not port.HasValue(context):
                parts.append(None)
                continue
            value = port.Eval(context)
            if type(value) is not np.ndarray or value.dtype != np.float64:
                return None
            parts.append(value.tobytes())
        return tuple(parts)

    def __call__(self, context, value: AbstractValue) -> None:
        key = self.key(context)
        last = self.last
        if key is not None and last is not None and last[0] == key:
            value.set_value(last[1])
            return
        self.calc(context, value)
        if key is not None:
            self.last = (key, value.get_value())


def declare_python_cache_entry(system, description: str,
                               calc: Callable[[Any, AbstractValue], None]) -> CacheEntry:
    """Declare on ``system`` a Drake cache entry holding any Python object, computed by
    ``calc(context, abstract_value)`` (which calls ``abstract_value.set_value(...)`` with a
    new object) from the system's inputs, state, parameters and time;
    ``entry.Eval(context)`` returns the object.

    Outputs that share one computation read it from here, so Drake computes it once per
    context and invalidates it whenever a prerequisite changes; on a float context the
    :class:`InputMemo` in front of ``calc`` serves the last value again when every input is
    bit for bit the same (after Drake invalidated it without a change). The memo is
    bypassed on AutoDiffXd and symbolic contexts, which always compute.
    """
    model = AbstractValue.Make(None)
    memo = InputMemo(system, calc)
    return system.DeclareCacheEntry(description, ValueProducer(allocate=model.Clone,
                                                               calc=memo),
                                    {system.all_sources_ticket()})
