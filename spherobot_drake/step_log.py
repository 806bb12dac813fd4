"""Logging at every integrator step without a publish: the logged signals taken at each
step's first stage (``simulate(log_scheme="resample")``, issue 17).

Drake's loggers at every step (``LogVectorOutput(..., publish_period=0)``) publish at each
step's end state, which evaluates every block there; when the next step starts, the
integrator marks the state changed (with the same numbers), so its first stage evaluates
every block again at the same time and state (the blocks' memos make that second pass
cheaper, not free: ``benchmarks/evaluation_cost.py``, "step"). An explicit Runge–Kutta
step's first stage *is* the previous step's end state, so :class:`StepRecorder` takes the
logged signals there instead: a stateless block, registered first in the diagram, whose
``DoCalcTimeDerivatives`` evaluates its one input (a ``Multiplexer`` of the logged ports,
the same ports the loggers read, in the same order) when the run monitor has *armed* it at
a step's end and the evaluation is at that end state. The values are then the loggers' bit
for bit: the same ports evaluated at the same time, state and parameters.

What keeps it exact:

* The arming stores the step's end time and its whole continuous state; a stage is taken
  only in the simulator's own context at exactly that time and state. Any other first
  evaluation (another context, e.g. a study evaluating the diagram elsewhere, or an
  integrator whose first evaluation is not at the end state) is not taken: the sample is
  then computed in a scratch context set to the end state (counted in
  :attr:`StepRecorder.fallbacks`; zero on the schemes of :data:`FIRST_STAGE_SCHEMES`).
* :func:`records_at_first_stage` says when a run may use it: an explicit scheme whose
  steps start with an evaluation at the step's start (:data:`FIRST_STAGE_SCHEMES`,
  ``tests/test_step_log.py`` checks each) and a loop whose state is continuous only (a
  discrete update between a step's end and the next step's first stage would change what
  the blocks output there). Anything else keeps Drake's loggers.
* The run monitor arms the recorder after checking the step (``monitor.RunMonitor``) and
  defers what it records (progress, keyhole passes, gimbal lock) until the sample is taken:
  if evaluating the loop at that state raises (a non-finite signal), nothing of that step
  is recorded, as when the loggers' publish raised before the monitor ran. A monitor that
  stops the run takes the sample first (:meth:`StepRecorder.take_now`).
* The t = 0 sample: Drake calls the monitor at ``Initialize``; the last one: ``simulate``
  takes the pending sample at the run's end state (:meth:`StepRecorder.take_now`), and at
  the end of each ``advance_watching_rate`` piece before the loop is linearised.

The evaluation is one :func:`caching.logged_pass`: a block's outputs after the first then
serve its memo's value (the law of that stage) without reading its inputs again.

The recorder is templated (``AutoDiffXd`` copies convert, so ``Linearize`` and the rate
watch still work); a converted copy records nothing.
"""

from __future__ import annotations

import sys
from collections.abc import Callable

import numpy as np
from pydrake.systems.analysis import SimulatorConfig
from pydrake.systems.framework import LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from .caching import logged_pass
from .signals import split_columns

__all__ = ["StepRecorder_", "StepRecorder", "FIRST_STAGE_SCHEMES", "RECORDER_NAME",
           "records_at_first_stage"]

#: Subsystem name of the recorder in ``closed_loop.build_closed_loop(step_recorder=True)``.
RECORDER_NAME = "step_recorder"

#: Drake integration schemes whose every step's first derivative evaluation is at the step's
#: start (time and state), with no other evaluation between two steps: explicit Runge–Kutta
#: schemes (checked on a run of each: ``tests/test_step_log.py``). The implicit schemes
#: first evaluate Jacobians at perturbed states; they keep the loggers.
FIRST_STAGE_SCHEMES = ("runge_kutta2", "runge_kutta3", "runge_kutta5", "bogacki_shampine3",
                       "explicit_euler")


def records_at_first_stage(config: SimulatorConfig, *, continuous_only: bool) -> bool:
    """Whether a run with ``config`` may log through a :class:`StepRecorder`: its scheme is
    one of :data:`FIRST_STAGE_SCHEMES` and (``continuous_only``) the loop has no discrete
    or abstract state."""
    return continuous_only and config.integration_scheme in FIRST_STAGE_SCHEMES


@TemplateSystem.define("StepRecorder_", scope=sys.modules[__name__])
def StepRecorder_(T):  # noqa: N802 (Drake's template naming)

    class Impl(LeafSystem_[T]):
        """Takes its input, the logged signals side by side, at a step's first stage when
        armed (module docstring). Input ``logged``: the signals of ``signals``
        (``(name, size)`` pairs) in that order. No state, no outputs."""

        def _construct(self, signals: tuple[tuple[str, int], ...] = (),
                       converter=None) -> None:
            LeafSystem_[T].__init__(self, converter=converter)
            self.signals = tuple((name, int(size)) for name, size in signals)
            self.logged = self.DeclareVectorInputPort(
                "logged", sum(size for _, size in self.signals))
            #: ``(time, state bytes, on_taken)`` of the step end to take, or None.
            self._pending = None
            self._diagram = self._root = self._context = self._scratch = None
            self._root_state = None
            self.times: list[float] = []
            self.rows: list[np.ndarray] = []
            #: Samples computed in a scratch context (the first stage was elsewhere).
            self.fallbacks = 0
            # The armed class named as the recorder (the template names its class after
            # it is defined).
            Armed.__name__, Armed.__qualname__ = Impl.__name__, Impl.__qualname__

        def _construct_copy(self, other, converter=None) -> None:
            Impl._construct(self, other.signals, converter=converter)

        def start(self, diagram, root_context) -> None:
            """Record in ``root_context`` (the simulator's context of ``diagram``, which
            holds this recorder) from now on, with no samples yet."""
            self._diagram, self._root = diagram, root_context
            self._context = self.GetMyContextFromRoot(root_context)
            # The root's continuous state vector: the context's own object for its life
            # (its wrapper keeps the root's alive), read at every step without asking the
            # context for it again (a call into Drake less).
            self._root_state = root_context.get_continuous_state_vector()
            self._pending, self._scratch = None, None
            self.__class__ = Impl
            self.times, self.rows, self.fallbacks = [], [], 0

        def arm(self, on_taken: Callable[[], None] | None = None,
                state: np.ndarray | None = None) -> None:
            """Take the next sample at the simulator context's present time and state (a
            step's end); ``on_taken()`` is called once it is taken. ``state``: that
            context's whole continuous state, if the caller has just copied it (the run
            monitor: one read instead of two), else read here."""
            if state is None:
                state = self._root_state.CopyToVector()
            self._pending = (self._root.get_time(), state.tobytes(), on_taken)
            self.__class__ = Armed

        def records_in(self, root_context) -> bool:
            """Whether ``root_context`` is the context this recorder records in."""
            return root_context is self._root

        def state_slice(self, system) -> slice | None:
            """Where ``system``'s continuous state sits in the recording context's whole
            continuous state vector, or None (``system`` not a subsystem of the recorded
            diagram, or with q or v entries). Drake stacks every subsystem's q, then every
            v, then every z, in the order they were added; checked against the
            subsystem's own vector."""
            diagram, root = self._diagram, self._root
            sizes, index = [], None
            for i, subsystem in enumerate(diagram.GetSystems()):
                state = subsystem.GetMyContextFromRoot(root).get_continuous_state()
                sizes.append((state.num_q(), state.num_v(), state.num_z()))
                if subsystem is system:
                    index = i
            if index is None or sizes[index][0] or sizes[index][1]:
                return None
            start = (sum(q for q, _, _ in sizes) + sum(v for _, v, _ in sizes)
                     + sum(z for _, _, z in sizes[:index]))
            part = slice(start, start + sizes[index][2])
            whole = root.get_continuous_state_vector().CopyToVector()
            own = system.GetMyContextFromRoot(root).get_continuous_state_vector()
            return part if np.array_equal(whole[part], own.CopyToVector()) else None

        def take_now(self) -> None:
            """Take the armed sample now (the simulator's context is still at its state),
            if there is one."""
            if self._pending is not None:
                self._take(self._context)

        def _take(self, context) -> None:
            time, state, on_taken = self._pending
            if (context is self._context and context.get_time() == time
                    and self._root_state.CopyToVector().tobytes() == state):
                with logged_pass():  # (each block's law read once: caching.py)
                    value = self.logged.Eval(context)
            else:
                value = self._value_at(time, state)
            self._pending = None
            self.__class__ = Impl  # no derivative callback until armed again
            self.times.append(time)
            self.rows.append(value)
            if on_taken is not None:
                on_taken()

        def _value_at(self, time: float, state: bytes) -> np.ndarray:
            """The input at ``time`` and ``state`` in a scratch context of the diagram."""
            if self._scratch is None:
                self._scratch = self._diagram.CreateDefaultContext()
            scratch = self._scratch
            scratch.SetTimeStateAndParametersFrom(self._root)
            scratch.SetTime(time)
            scratch.SetContinuousState(np.frombuffer(state))
            self.fallbacks += 1
            with logged_pass():
                return self.logged.Eval(self.GetMyContextFromRoot(scratch))

        def logs(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
            """Signal name -> ``(sample times (N,) [s], values (N, size))``, as the
            loggers' ``sample_times()`` and ``data().T``."""
            times = np.array(self.times, dtype=float)
            total = sum(size for _, size in self.signals)
            data = (np.array(self.rows, dtype=float) if self.rows
                    else np.zeros((0, total))).reshape(len(times), total)
            return split_columns(times, data, self.signals)

    class Armed(Impl):
        """The recorder while armed: only this class has a ``DoCalcTimeDerivatives``, which
        Drake calls at every stage of every step for an instance of a class that defines
        one (pybind looks the override up on the instance's class at each call), so the
        idle recorder costs no Python call per stage (:meth:`Impl.arm` and
        :meth:`Impl._take` switch the class)."""

        def DoCalcTimeDerivatives(self, context, derivatives) -> None:  # noqa: N802
            if self._pending is not None:
                self._take(context)

    return Impl


#: The float recorder.
StepRecorder = StepRecorder_[None]
