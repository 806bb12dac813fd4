"""A one-entry memo for a block's shared computation, and Drake cache entries holding Python
objects.

Drake keeps one value per cache entry (and output port) and context and recomputes it whenever
a prerequisite *may* have changed: the integrator marks the state changed when it writes it,
even with the same numbers (an error-controlled step starts that way). So when the loggers
evaluate the loop at the end of an integrator step and the next step evaluates its derivatives
at that same state, every block computes twice (``benchmarks/run.py``, "re-evaluation after
publishes"). An :class:`InputMemo` remembers the last value computed by a float system
together with everything it may depend on (time, the context's continuous and discrete state,
numeric parameters and every input port's value), bit for bit, and serves it again when all of
them are the same.

A block's outputs that share one computation (a control law) each call the memo's
:meth:`InputMemo.Eval`: the first output evaluated at new inputs computes, the others are
served. That costs Drake no cache entry of its own: each Python cache entry in front of the
outputs was one more Drake-calls-Python callback per derivative evaluation
(``benchmarks/evaluation_cost.py``). :func:`declare_python_cache_entry` puts the same memo
behind a Drake cache entry, for a value that must be cached per context on every scalar type.

The memo evaluates every input port once per computation; with ``pass_inputs=True`` it hands
those values to the computation, so a block does not evaluate its ports a second time.

Within one :func:`logged_pass` (the step recorder's evaluation of the logged signals at a
step's first stage, ``step_log.py``) a memo serves the value it last returned again without
reading its inputs: during one ``Eval`` of a port in one root context nothing writes that
context, and a system has one subcontext in it, so every ``Eval`` of a system's memo in the
pass is at the same inputs. The logged outputs the loop itself never evaluates then cost
their callback and their write, not a second read of the block's inputs.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from pydrake.common.value import AbstractValue
from pydrake.systems.framework import CacheEntry, PortDataType, ValueProducer

__all__ = ["declare_python_cache_entry", "InputMemo", "logged_pass", "in_logged_pass"]

#: The number of the :func:`logged_pass` under way, 0 outside one (a list: mutable, read by
#: every :meth:`InputMemo.Eval` at one global look-up).
_PASS = [0]
_PASSES = [0]  # passes begun so far: each gets a new number


class logged_pass:  # noqa: N801 (used as a function: ``with logged_pass(): ...``)
    """Context manager around one ``Eval`` of an output port in one root context (and
    nothing else): inside it every :class:`InputMemo` serves the value it last returned in
    the pass without reading its inputs again (module docstring). Not reentrant."""

    __slots__ = ()

    def __enter__(self) -> None:
        _PASSES[0] += 1
        _PASS[0] = _PASSES[0]

    def __exit__(self, *exc) -> None:
        _PASS[0] = 0


def in_logged_pass() -> bool:
    """Whether a :func:`logged_pass` is under way."""
    return _PASS[0] != 0


class InputMemo:
    """``compute(context)`` (a new object each time) with a one-entry memo keyed on the exact
    inputs of the system's context (:meth:`key`); :meth:`Eval` returns the value.

    The memo is used only on float contexts (AutoDiffXd and symbolic contexts always
    compute) without abstract state or abstract parameters (their values cannot be compared
    here). It is one entry per system, shared by its contexts: a context whose inputs differ
    only misses. The value is shared with the memo: ``compute`` must return a new object each
    time and its users must not modify it (as for any Drake cache value).

    With ``pass_inputs`` it is called as ``compute(context, inputs)``, ``inputs`` the values
    of the system's input ports by port index (``None`` for a port without a value), on every
    scalar type.

    ``uses_time=False``: ``compute`` reads no time from the context (its value is a function
    of the inputs, state and parameters alone), so the key leaves the time out: the memo
    then also serves a later time with the same inputs, and costs one call into Drake less.
    ``state_port``: an output port of the system that outputs its whole continuous state
    (``state_tickets.declare_state_copy_port``), or, for a system without continuous state,
    its one discrete state group (Drake's ``DeclareStateOutputPort``), through which the key
    reads the state: the port's cached copy in one call, instead of two on the context.
    """

    def __init__(self, system, compute: Callable[..., Any], pass_inputs: bool = False, *,
                 uses_time: bool = True, state_port=None) -> None:
        self.system = system
        self.compute = compute
        self.pass_inputs = pass_inputs
        self.uses_time = uses_time
        self.state_port = state_port
        self.last: tuple | None = None
        # What a context of the system holds, resolved at the first call (after the
        # system has declared all its ports and state).
        self.ports: tuple | None = None
        self._evaluators: tuple = ()
        self._all_valued = True  # every input port had a value at the last call
        self._memo = False
        self._state = 0
        self._groups = (0, 0)
        # Float contexts: every input's value and bytes in one call (_reader), and whether
        # the key has more than the inputs' bytes (time, state, parameters: _prefix).
        self._read: Callable | None = None
        self._prefixed = True
        #: The continuous state that :meth:`key` read through ``state_port`` (a copy), or
        #: None: a computation may read the state from here instead of the context (one
        #: call into Drake less); set during a computation only.
        self.state = None
        #: The value of ``state_port`` that the last :meth:`Eval` read for its key (served
        #: in a :func:`logged_pass`: a copy of the one read in the pass), or None if it read
        #: none (no ``state_port``, a context the memo does not key): the state the
        #: returned value is for, an array the memo keeps only the bytes of, so the caller
        #: may take and modify it (the angle mapper's derivative,
        #: ``control/angle_mapper.py``).
        self.key_state = None
        #: ``(pass number, value, key_state)`` last returned inside a :func:`logged_pass`
        #: (``key_state`` a copy of the state the value is for, or None).
        self._in_pass: tuple = (0, None, None)

    def _resolve(self, context) -> None:
        system = self.system
        self.ports = tuple(system.get_input_port(i) for i in range(system.num_input_ports()))
        self._evaluators = tuple(port.Eval for port in self.ports)
        # Vector ports of a float context hold float64 arrays: their bytes are the key.
        # Abstract ports or state hold Python objects, which the memo cannot compare. A
        # system's contexts all have its scalar type: float, or no memo.
        self._memo = type(context.get_time()) is float and not (
            context.num_abstract_states() or context.num_abstract_parameters()
            or any(port.get_data_type() != PortDataType.kVectorValued
                   for port in self.ports))
        # A leaf context's continuous state is a BasicVector: its value() is a view, read
        # without a copy (float contexts only); 3: through state_port; 0: no continuous state.
        discrete = context.num_discrete_state_groups()
        continuous = context.num_continuous_states()
        self._state = 0 if continuous == 0 else (
            3 if self.state_port is not None else
            2 if hasattr(context.get_continuous_state_vector(), "value") else 1)
        if self.state_port is not None and continuous == 0 and discrete == 1:
            self._state, discrete = 3, 0  # the port outputs the one discrete group
        self._groups = (discrete, context.num_numeric_parameter_groups())
        self._prefixed = bool(self.uses_time or self._state or any(self._groups))
        self._read = _reader(self._evaluators) if self._memo else None
        if self._read is not None and self._state == 3 and not (
                self.uses_time or any(self._groups)):
            # The key's one entry before the inputs' is the state port's: read with them
            # (no _prefix call).
            self._read, self._prefixed = _state_reader(self, self._read), False

    def inputs(self, context) -> tuple:
        """The value of every input port of the system (by port index; None without a
        value)."""
        if self.ports is None:
            self._resolve(context)
        if self._all_valued:
            try:  # every port with a value (the loop's case): one pass
                return tuple([evaluate(context) for evaluate in self._evaluators])
            except RuntimeError:
                # A port without a value (or an error upstream, raised again below). Drake's
                # exception costs far more than a HasValue per port: ask first from now on.
                self._all_valued = False
        values = tuple([port.Eval(context) if port.HasValue(context) else None
                        for port in self.ports])
        self._all_valued = all(value is not None for value in values)
        return values

    def key(self, context, inputs: tuple | None = None) -> tuple | None:
        """``(time, continuous state, discrete state, parameters, inputs)`` as bytes (no
        time if not ``uses_time``), or None when the context is not a float context the memo
        can compare. ``inputs``: the values of :meth:`inputs` (evaluated here if not
        given)."""
        if self.ports is None:
            self._resolve(context)
        self.state = None
        if not self._memo:
            return None
        if inputs is None:
            inputs = self.inputs(context)
        return self._key(context, inputs)

    def _key(self, context, inputs: tuple) -> tuple:
        return self._prefix(context) + tuple([None if value is None else value.tobytes()
                                              for value in inputs])

    def _prefix(self, context) -> tuple:
        """The key's entries before the inputs': time, continuous state, discrete state,
        parameters (each only if the system has it); sets :attr:`state`."""
        key = [context.get_time()] if self.uses_time else []
        if self._state == 3:
            self.state = self.key_state = self.state_port.Eval(context)  # a copy (owned)
            key.append(self.state.tobytes())
        elif self._state:
            # A view into the context's state, for its bytes only: a view must not outlive
            # this call (the context may be gone by the next one).
            vector = context.get_continuous_state_vector()
            key.append((vector.value() if self._state == 2 else vector.CopyToVector())
                       .tobytes())
        discrete, parameters = self._groups
        if discrete or parameters:
            key += [context.get_discrete_state(group).value().tobytes()
                    for group in range(discrete)]
            key += [context.get_numeric_parameter(group).value().tobytes()
                    for group in range(parameters)]
        return tuple(key)

    def served_in_pass(self) -> bool:
        """Whether :meth:`Eval` would now serve a value of this :func:`logged_pass` (no
        input read, no call into Drake)."""
        number = _PASS[0]
        return number != 0 and self._in_pass[0] == number

    def Eval(self, context) -> Any:  # noqa: N802 (as Drake's CacheEntry.Eval)
        """The value of ``compute`` at ``context``: the memo's when every input is the same
        as at the last computation (float contexts), else computed (and remembered); in a
        :func:`logged_pass`, the value this memo last returned in it."""
        self.key_state = None
        number = _PASS[0]
        if number and self._in_pass[0] == number:
            _, value, state = self._in_pass
            # (A copy of the pass's key state: a caller may take and modify key_state.)
            self.key_state = None if state is None else state.copy()
            return value
        read = self._read
        if read is not None and self._all_valued:
            try:  # the loop's case: a float context, every port with a value
                inputs, key = read(context)
            except RuntimeError:
                self._all_valued = False  # (see inputs)
                inputs = self.inputs(context)
                key = self._key(context, inputs)
            else:
                if self._prefixed:
                    key = self._prefix(context) + key
        else:
            inputs = self.inputs(context)
            key = self._key(context, inputs) if self._memo else None
        if key is not None:
            last = self.last
            if last is not None and last[0] == key:
                self.state = None
                if number:
                    self._in_pass = (number, last[1], _copy(self.key_state))
                return last[1]
        else:
            self.state = None
        try:
            value = (self.compute(context, inputs) if self.pass_inputs
                     else self.compute(context))
        finally:
            self.state = None
        if key is not None:
            self.last = (key, value)
        if number:
            self._in_pass = (number, value, _copy(self.key_state))
        return value

    def __call__(self, context, value: AbstractValue) -> None:
        """A Drake ``ValueProducer`` calc: ``value.set_value(self.Eval(context))``."""
        value.set_value(self.Eval(context))


def _copy(state):
    """A copy of a key state (an array) or None."""
    return None if state is None else state.copy()


def _reader(evaluators: tuple) -> Callable:
    """``read(context) -> (values, their bytes)`` of the input ports' ``Eval`` methods
    (float contexts), written out for up to four ports: a comprehension is one more Python
    call per use (CPython 3.11), and the memo reads its inputs at every evaluation."""
    count = len(evaluators)
    if count == 1:
        (first,) = evaluators

        def read(context) -> tuple:
            a = first(context)
            return (a,), (a.tobytes(),)
    elif count == 2:
        first, second = evaluators

        def read(context) -> tuple:
            a, b = first(context), second(context)
            return (a, b), (a.tobytes(), b.tobytes())
    elif count == 3:
        first, second, third = evaluators

        def read(context) -> tuple:
            a, b, c = first(context), second(context), third(context)
            return (a, b, c), (a.tobytes(), b.tobytes(), c.tobytes())
    elif count == 4:
        first, second, third, fourth = evaluators

        def read(context) -> tuple:
            a, b, c, d = first(context), second(context), third(context), fourth(context)
            return (a, b, c, d), (a.tobytes(), b.tobytes(), c.tobytes(), d.tobytes())
    else:
        def read(context) -> tuple:
            values = tuple([evaluate(context) for evaluate in evaluators])
            return values, tuple([value.tobytes() for value in values])
    return read


def _state_reader(memo: InputMemo, read: Callable) -> Callable:
    """``read`` (:func:`_reader`) with the bytes of ``memo.state_port``'s value before the
    inputs' (the key :meth:`InputMemo._prefix` makes for a system whose key holds the state
    alone), the value kept in ``memo.state``."""
    evaluate = memo.state_port.Eval

    def read_with_state(context) -> tuple:
        inputs, key = read(context)
        state = memo.state = memo.key_state = evaluate(context)  # a copy, owned by the array
        return inputs, (state.tobytes(), *key)
    return read_with_state


class _Slot:
    """What a cache entry's ``calc(context, abstract_value)`` writes to through
    ``set_value`` (:func:`declare_python_cache_entry`)."""

    __slots__ = ("value",)

    def set_value(self, value: Any) -> None:
        self.value = value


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
    def compute(context, *inputs):
        slot = _Slot()
        calc(context, slot, *inputs)
        return slot.value

    model = AbstractValue.Make(None)
    memo = InputMemo(system, compute, pass_inputs)
    return system.DeclareCacheEntry(description, ValueProducer(allocate=model.Clone,
                                                               calc=memo),
                                    {system.all_sources_ticket()})
