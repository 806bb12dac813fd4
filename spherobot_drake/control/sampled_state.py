"""A controller block's own state: integrated continuously, or sampled with a discrete plant.

A block whose state ``z`` obeys ``ż = rates(context)`` declares it here once:

* ``sample_period = 0`` (default): a continuous state; the block's ``DoCalcTimeDerivatives``
  returns ``rates(context)`` and the simulator's integrator carries it (the no-slip plant's
  loop; linearisation and scalar conversion see the continuous system).
* ``sample_period = h > 0``: a discrete state, advanced every ``h`` [s] by forward Euler
  ``z ← z + h rates(context)`` in a periodic **discrete** update at offset 0 — the event kind
  of the contact plant's ``MultibodyPlant`` step (``contact_plant.py``, drake 1.51). Drake
  computes all discrete updates of one instant from the same context, so at each update the
  plant's actuation and every block's new state come from one evaluation of the loop: a
  discrete-time controller sampled at the plant's rate (as the robot's computer would run
  it), ``u_k = g(x_k, z_k)``, ``z_{k+1} = z_k + h f(x_k, z_k)``, instead of an integrator
  evaluating the blocks several times per plant step between the plant's updates.
  Drake runs an instant's unrestricted updates first, then its discrete updates from the
  context the unrestricted ones left: were the plant's step unrestricted, the blocks would
  see ``x_{k+1}``; both are discrete updates here. (Discrete, not unrestricted, also spares
  the simulator a copy of the whole diagram's state and a new search for witness functions
  at every update.)

The rates function is the block's own (one implementation for both forms).

:func:`add_held_state` is a third form for a sampled state whose rates are linear in the
state and in signals the loop computes anyway, ``ż = S z + R u`` (the angle mapper's
``(α̇_d, α̈_d)``: ``α̇_d`` is part of ``z``, ``α̈_d`` its own output): Drake's C++
``LinearSystem`` holds ``z`` and advances it, ``z ← (I + h S) z + h R u``, the same forward
Euler step bit for bit (the matrices' entries are 0, 1 and ``h``, so each entry is
``z_i + h ż_i`` as the Python update computes it), without a Python call at each update.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from pydrake.systems.framework import LeafSystem
from pydrake.systems.primitives import LinearSystem

from ..validation import require_positive_finite

__all__ = ["ControllerState", "add_held_state"]


class ControllerState:
    """The state ``z`` (``size`` entries) of ``system`` (a ``LeafSystem_[T]`` being
    constructed), continuous or sampled every ``sample_period`` [s] (see the module).

    ``rates(context)`` returns ``ż``. With ``rates_take_state`` it is called as
    ``rates(context, z)`` at a sample, ``z`` the present ``z_k`` as a list of its entries
    (Python floats on a float context), so that it need not read the state from the context
    again (one call into Drake less), and returns ``ż`` as a sequence of ``size`` entries;
    the block's own continuous-time derivatives call it as ``rates(context, None)``."""

    def __init__(self, system, size: int, rates: Callable, sample_period: float = 0.0, *,
                 rates_take_state: bool = False) -> None:
        self.sample_period = require_positive_finite("sample_period", sample_period,
                                                     allow_zero=True)
        self.rates = rates
        self._pass_state = rates_take_state
        self.sampled = self.sample_period > 0.0
        self._in_place = isinstance(system, LeafSystem)  # double: z as a numpy view
        if self.sampled:
            self.index = system.DeclareDiscreteState(size)
            system.DeclarePeriodicDiscreteUpdateEvent(self.sample_period, 0.0,
                                                      self._update)
        else:
            self.index = None
            system.DeclareContinuousState(size)

    def value(self, context) -> np.ndarray:
        """``z`` in ``context`` (a copy)."""
        if self.sampled:
            return context.get_discrete_state(self.index).CopyToVector()
        return context.get_continuous_state_vector().CopyToVector()

    def set(self, state, values) -> None:
        """Write ``values`` as ``z`` into a ``State`` (e.g. in an initialisation event)."""
        if self.sampled:
            state.get_mutable_discrete_state(self.index).SetFromVector(values)
        else:
            state.get_mutable_continuous_state().SetFromVector(values)

    def _update(self, context, discrete_state) -> None:
        # Drake fills ``discrete_state`` with the context's values before calling this
        # (LeafSystem::DispatchDiscreteVariableUpdateHandler), so ``z`` is z_k on entry and
        # is advanced where it is: no copy of z_k out of the context and back.
        h = self.sample_period
        if not self._in_place:  # AutoDiffXd/symbolic entries cannot be referenced (a copy)
            z = discrete_state.value(self.index)
            rates = self.rates(context, list(z)) if self._pass_state else self.rates(context)
            discrete_state.set_value(self.index, z + h * np.asarray(rates))
            return
        z = discrete_state.get_mutable_value(self.index)
        if self._pass_state:
            # z_k and ż as Python floats, z_k + h ż entry by entry (the same IEEE operations
            # as numpy's z += h * rates: bit for bit the same), each written into the buffer;
            # numpy's arithmetic on a 4-vector, or a slice assignment from a list, costs more
            # than these few float operations.
            values = z.tolist()
            for i, rate in enumerate(self.rates(context, values)):
                z[i] = values[i] + h * rate
        else:
            z += h * np.asarray(self.rates(context))


def add_held_state(builder, name: str, period: float, state_rates: np.ndarray,
                   input_rates: np.ndarray, rate_input, initial: Callable[[], Sequence[float]]):
    """Add to ``builder`` a sampled state ``z`` held by Drake (module docstring): a discrete
    ``LinearSystem`` named ``name``, ``z_{k+1} = z_k + h (S z_k + R u_k)`` every ``period``
    ``h`` [s] at offset 0 (the event kind and times of :class:`ControllerState`'s sampled
    form), ``S = state_rates`` (n × n), ``R = input_rates`` (n × m), ``u`` the output port
    ``rate_input`` (m); output ``z`` (no direct feedthrough). Returns that output port.

    ``Simulator.Initialize`` sets ``z_0 = initial()`` in an initialization event of the
    holder (a discrete one: after every unrestricted initialization event, so a block's own
    one can have computed the value, from its inputs as they are before any
    initialization). Float contexts only: ``ToAutoDiffXd`` copies the ``LinearSystem``
    without that event (its ``z_0`` is then 0)."""
    state_rates, input_rates = np.asarray(state_rates, float), np.asarray(input_rates, float)
    size, width = state_rates.shape[0], rate_input.size()
    if state_rates.shape != (size, size) or input_rates.shape != (size, width):
        raise ValueError(f"add_held_state({name!r}): rates of shapes {state_rates.shape} and "
                         f"{input_rates.shape}; allowed: ({size}, {size}) and ({size}, "
                         f"{width}) for an input of {width} entries")
    period = require_positive_finite("period", period)
    holder = builder.AddNamedSystem(name, LinearSystem(
        np.eye(size) + period * state_rates, period * input_rates, np.eye(size),
        np.zeros((size, width)), period))
    builder.Connect(rate_input, holder.get_input_port())

    def initialise(context, discrete_state) -> None:
        discrete_state.set_value(0, np.asarray(initial(), dtype=float))

    holder.DeclareInitializationDiscreteUpdateEvent(initialise)
    return holder.get_output_port()
