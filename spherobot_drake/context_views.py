"""Keep pydrake's Python wrappers of a context's objects alive through a run (issue 17).

Each time Drake calls a Python block (an output port's calc, ``DoCalcTimeDerivatives``)
pybind hands it the subsystem's ``Context`` and the output's ``BasicVector``, and each time
a block asks for ``context.get_continuous_state_vector()`` it hands back the state's
vector. pybind reuses a Python wrapper only while one is alive for that C++ object; with
none alive it makes a new one (a type look-up, an allocation and the registration of the
instance) and frees it when the call returns. So in a run every crossing paid for a new
wrapper of objects that live as long as the context: the subcontexts, the output ports'
cache values and the state vectors.

:func:`hold_context_views` makes one wrapper of each up front and keeps it until the run
ends: Drake's objects, calls and values are the same (nothing is evaluated, nothing is
written), so a run is bit for bit the same, with fewer instructions per step
(``benchmarks/evaluation_cost.py --instructions``, README "Performance").
"""

from __future__ import annotations

from pydrake.systems.framework import Diagram, PortDataType

__all__ = ["ContextViews", "hold_context_views"]


class ContextViews:
    """The wrappers :func:`hold_context_views` keeps (:attr:`views`), until :meth:`release`
    or the object is dropped."""

    __slots__ = ("views",)

    def __init__(self, views: list) -> None:
        self.views = views

    def release(self) -> None:
        """Drop the wrappers (pybind makes new ones per call again)."""
        self.views = []

    def __len__(self) -> int:
        return len(self.views)


def hold_context_views(diagram: Diagram, root_context) -> ContextViews:
    """Wrappers of ``root_context``'s objects that Python blocks are handed at every
    evaluation: the root's continuous state vector, and for every leaf system of
    ``diagram`` (nested diagrams included) its subcontext, its continuous state vector and
    each vector output port's cache value (the ``BasicVector`` its calc writes). Read
    without evaluating anything: a cache value up to date is taken as it is, one out of
    date as the storage the next calc writes.

    Release the views (or drop them) before ``root_context`` is destroyed: each held
    wrapper keeps the root's wrapper alive (pydrake's keep-alive), and the root's wrapper
    must keep the context alive (a context the caller owns, or a simulator's). A wrapper
    kept past its object's life would be handed out by pybind for a new object at the same
    address."""
    views: list = [root_context]
    if root_context.num_continuous_states():
        views.append(root_context.get_continuous_state_vector())
    for system in _leaves(diagram):
        context = system.GetMyContextFromRoot(root_context)
        views.append(context)
        if context.num_continuous_states():
            views.append(context.get_continuous_state_vector())
        for index in range(system.num_output_ports()):
            port = system.get_output_port(index)
            if port.get_data_type() != PortDataType.kVectorValued or not hasattr(
                    port, "cache_entry"):
                continue  # (an abstract value's calc is handed the AbstractValue itself)
            entry = port.cache_entry()
            value = entry.get_mutable_cache_entry_value(context)
            views.append(value.GetMutableValueOrThrow() if entry.is_out_of_date(context)
                         else value.GetValueOrThrow())
    return ContextViews(views)


def _leaves(diagram: Diagram) -> list:
    """Every leaf system of ``diagram``, in nested diagrams too."""
    leaves = []
    for system in diagram.GetSystems():
        leaves.extend(_leaves(system) if isinstance(system, Diagram) else [system])
    return leaves
