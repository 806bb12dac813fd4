"""Cache prerequisites for values computed from a system's state alone.

Drake's error-controlled integrators restore a rejected step's start state without marking
the state-dependent cache entries stale: ``IntegratorBase::StepOnceErrorControlledAtMost``
writes the saved state back through a reference it already holds and calls only
``SetTime`` (drake 1.51). RK5 and Bogacki–Shampine evaluate the rejected step's end state
last, so an entry that depends on the state alone (``{all_state_ticket()}``, or Drake's
``DeclareStateOutputPort``) still holds that end state when the retry's first stage reads
it: the controllers then act on a state the robot never reaches. RK3, radau3 and implicit
Euler happen not to evaluate anything there. ``tests/test_stale_state.py`` counts such reads
for every integration scheme.

The time does change on every restore, so an entry whose prerequisites include the time as
well is recomputed: that is :func:`state_and_time`.
"""

from __future__ import annotations

import weakref
from collections.abc import Callable

import numpy as np

__all__ = ["state_and_time", "declare_state_copy_port"]


def _nothing() -> None:
    """A dead weak reference's stand-in (returns None)."""


_DEAD = _nothing


def state_and_time(system) -> set:
    """``{time, all state}`` tickets of ``system``: the prerequisites of a value computed
    from the state (and parameters) alone that stays correct after a rejected step."""
    return {system.time_ticket(), system.all_state_ticket()}


def declare_state_copy_port(system, name: str, size: int,
                            read: Callable[..., np.ndarray] | None = None):
    """Declare a vector output port ``name`` of ``size`` entries that copies ``read(context)``
    (a view or copy of some of the system's state as an array, or the context's Drake vector
    itself, which is copied in one call: ``VectorBase.SetFrom``), with
    :func:`state_and_time` as its prerequisites, in place of Drake's
    ``DeclareStateOutputPort`` (see the module). ``read`` None: the whole continuous state
    (``context.get_continuous_state_vector()``, read without a further Python call).

    With ``read`` None the port keeps weak references to the last context it copied and
    that context's state vector: while both Python wrappers are alive (a run holds them,
    ``context_views.py``) the next copy in the same context takes the vector from there
    instead of asking the context again (a call into Drake less). The vector is the
    context's own object, not a copy of its values, so what is copied is always the state
    now; with no wrapper alive the references are dead and the context is asked."""
    if read is None:
        # Weak references (last context, its state vector), as one tuple replaced whole: a
        # thread evaluating the same system in another context never sees half a pair.
        kept = [(_DEAD, _DEAD)]

        def calc(context, output) -> None:
            last_context, last_vector = kept[0]
            if last_context() is context:
                vector = last_vector()
                if vector is not None:
                    output.SetFrom(vector)
                    return
            vector = context.get_continuous_state_vector()
            kept[0] = (weakref.ref(context), weakref.ref(vector))
            output.SetFrom(vector)
    else:
        def calc(context, output) -> None:
            value = read(context)
            if type(value) is np.ndarray:
                output.SetFromVector(value)
            else:
                output.SetFrom(value)
    return system.DeclareVectorOutputPort(name, size, calc,
                                          prerequisites_of_calc=state_and_time(system))
