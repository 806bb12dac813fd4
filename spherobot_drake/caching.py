"""Drake cache entries that hold Python objects, for outputs that share one computation.

Drake keeps one value per cache entry and context and recomputes it whenever a prerequisite
*may* have changed: the integrator marks the state changed when it writes it, even with the
same numbers (an error-controlled step starts that way). So when the loggers evaluate the loop
at the end of an integrator step and the next step evaluates its derivatives at that same
state, every block computes twice (``benchmarks/run.py``, "re-evaluation after publishes"). A
:class:`InputMemo` remembers the last value computed by a float system together with
everything it may depend on (time, the context's continuous and discrete state, numeric
parameters and every input port's value), bit for bit, and serves it again when all of them
are the same.

The memo evaluates every input port once per computation; with ``pass_inputs=True`` it hands
those values to the calc, so a block does not evaluate its ports a second time.
"""

from __future__ import annotations

from collections.abc import Callable

from pydrake.common.value import AbstractValue
from pydrake.systems.framework import CacheEntry, PortDataType, ValueProducer

__all__ = ["declare_python_cache_entry", "InputMemo"]

class InputMemo:
    """``calc(context, abstract_value)`` of a cache entry with a one-entry memo keyed on the
    exact inputs of the system's context (:meth:`key`).

    The memo is used only on float contexts (AutoDiffXd and symbolic contexts always
    compute) without abstract state or abstract parameters (their values cannot be compared
    here). It is one entry per system, shared by its contexts: a context whose inputs differ
    only misses. The value is shared with the memo: the calc must return a new object each
    time and its users must not modify it (as for any Drake cache value).

    With ``pass_inputs`` the calc is called as ``calc(context, abstract_value, inputs)``,
    ``inputs`` the values of the system's input ports by port index (``None`` for a port
    without a value), on every scalar type.
    """

    def __init__(self, system, calc: Callable[..., None], pass_inputs: bool = False) -> None:
        self.system = system
        self.calc = calc
        self.pass_inputs = pass_inputs
        self.last: tuple | None = None
        # What a context of the system holds, resolved at the first call (after the
        # system has declared all its ports and state).
        self.ports: tuple | None = None
        self._comparable = True
        self._state = 0
        self._groups = (0, 0)

    def _resolve(self, context) -> None:
        system = self.system
        self.ports = tuple(system.get_input_port(i) for i in range(system.num_input_ports()))
        # Vector ports of a float context hold float64 arrays: their bytes are the key.
        # Abstract ports or state hold Python objects, which the memo cannot compare.
        self._comparable = not (context.num_abstract_states()
                                or context.num_abstract_parameters()
                                or any(port.get_data_type() != PortDataType.kVectorValued
                                       for port in self.ports))
        # A leaf context's continuous state is a BasicVector: its value() is a view, read
        # without a copy (float contexts only); 0: no continuous state.
        self._state = 0 if context.num_continuous_states() == 0 else (
            2 if hasattr(context.get_continuous_state_vector(), "value") else 1)
        self._groups = (context.num_discrete_state_groups(),
                        context.num_numeric_parameter_groups())

    def inputs(self, context) -> tuple:
        """The value of every input port of the system (by port index; None without a
        value)."""
        if self.ports is None:
            self._resolve(context)
        try:
            return tuple([port.Eval(context) for port in self.ports])
        except RuntimeError:
            pass
        values = []
        for port in self.ports:
            try:
                values.append(port.Eval(context))
            except RuntimeError:
                if port.HasValue(context):
                    raise  # an error upstream, not a missing value
                values.append(None)
        return tuple(values)

    def key(self, context, inputs: tuple | None = None) -> tuple | None:
        """``(time, continuous state, discrete state, parameters, inputs)`` as bytes, or
        None when the context is not a float context the memo can compare. ``inputs``: the
        values of :meth:`inputs` (evaluated here if not given)."""
        if self.ports is None:
            self._resolve(context)
        time = context.get_time()
        if type(time) is not float or not self._comparable:
            return None
        if inputs is None:
            inputs = self.inputs(context)
        if self._state:
            vector = context.get_continuous_state_vector()
            state = vector.value() if self._state == 2 else vector.CopyToVector()
            key = [time, state.tobytes()]
        else:
            key = [time]
        discrete, parameters = self._groups
        if discrete or parameters:
            key += [context.get_discrete_state(group).value().tobytes()
                    for group in range(discrete)]
            key += [context.get_numeric_parameter(group).value().tobytes()
                    for group in range(parameters)]
        key += [None if value is None else value.tobytes() for value in inputs]
        return tuple(key)

    def __call__(self, context, value: AbstractValue) -> None:
        inputs = self.inputs(context)
        key = self.key(context, inputs)
        last = self.last
        if key is not None and last is not None and last[0] == key:
            value.set_value(last[1])
            return
        if self.pass_inputs:
            self.calc(context, value, inputs)
        else:
            self.calc(context, value)
        if key is not None:
            self.last = (key, value.get_value())


def declare_python_cache_entry(system, description: str, calc: Callable[..., None], *,
                               pass_inputs: bool = False) -> CacheEntry:
    """Declare on ``system`` a Drake cache entry holding any Python object, computed by
    ``calc(context, abstract_value)`` (which calls ``abstract_value.set_value(...)`` with a
    new object) from the system's inputs, state, parameters and time;
    ``entry.Eval(context)`` returns the object.

    Outputs that share one computation read it from here, so Drake computes it once per
    context and invalidates it whenever a prerequisite changes; on a float context the
    :class:`InputMemo` in front of ``calc`` serves the last value again when every input is
    bit for bit the same (after Drake invalidated it without a change). The memo is
    bypassed on AutoDiffXd and symbolic contexts, which always compute.

    ``pass_inputs``: call ``calc(context, abstract_value, inputs)`` with the input ports'
    values by port index (None for a port without a value), which the memo has evaluated
    anyway: the calc reads its inputs from there instead of evaluating the ports again.
    """
    model = AbstractValue.Make(None)
    memo = InputMemo(system, calc, pass_inputs)
    return system.DeclareCacheEntry(description, ValueProducer(allocate=model.Clone,
                                                               calc=memo),
                                    {system.all_sources_ticket()})
