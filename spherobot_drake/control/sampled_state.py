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
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from pydrake.systems.framework import LeafSystem

from ..validation import require_positive_finite

__all__ = ["ControllerState"]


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
