"""What sets the integrator's step (issue 17): each state's share of the error estimate, and
the loop's fastest rate along a run.

Drake accepts an error-controlled step when ``‖ε‖ <= accuracy`` (``integrator_base.cc``,
``CalcStateChangeNorm``): a weighted infinity norm of the embedded error estimate ``ε``.
Every continuous state of this project's blocks is a "misc" (z) state, whose weights pydrake
1.51 leaves at 1, so the norm is ``max_i |ε_i|`` with each entry in its own unit (m, rad,
rad/s, ...). Drake does not report ``ε``, so :func:`replay_errors` recomputes it: Drake's
``RungeKutta3Integrator`` step (``runge_kutta3_integrator.cc``: stages at ``t``, ``t + h/2``,
``t + h``; ``x₁ = x₀ + h/6 (k₁ + 4 k_a + k_b)``; ``ε = |x₀ + h k_a − x₁|``, the midpoint
rule's difference) repeated by hand from each accepted step's start, checked against Drake's
own end state. The entry with the largest ``|ε_i|`` is the one that set that step.

Second, the time scale: RK3 is stable for ``h |λ| <= 2.51`` on the negative real axis
(``integrator_choice.RK3_STABILITY_LIMIT``), so a mode ``λ`` of the loop bounds the step
whatever the accuracy. :func:`rates_along` linearises the loop at recorded states
(``integrator_choice.closed_loop_rate``).

Measured with ``benchmarks/step_limit.py`` (README, "Performance").
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.systems.framework import EventStatus

from .integrator_choice import closed_loop_rate
from .signals import STATE

__all__ = ["StepRecord", "state_labels", "record_steps", "rk3_step", "replay_errors",
           "limiting_shares", "rates_along"]


@dataclasses.dataclass
class StepRecord:
    """The accepted steps of a run: ``times`` (N + 1,) [s], the step ends after the start;
    ``states`` (N + 1, n): the diagram's continuous state there (Drake's order)."""

    times: np.ndarray
    states: np.ndarray

    @property
    def steps(self) -> np.ndarray:
        """(N,) step lengths [s]."""
        return np.diff(self.times)


def state_labels(diagram) -> list[str]:
    """Labels of the diagram's continuous state entries, in Drake's order: the plant's own
    (``signals.STATE``), ``"<subsystem>[i]"`` for the other blocks."""
    labels = []
    for system in diagram.GetSystems():
        count = system.num_continuous_states()
        if system.get_name() == "plant" and count == len(STATE.labels):
            labels += list(STATE.labels)
        else:
            labels += [f"{system.get_name()}[{i}]" for i in range(count)]
    return labels


def record_steps(simulator, end_time: float) -> StepRecord:
    """Advance an initialised ``simulator`` to ``end_time`` [s], recording the time and
    continuous state at the start and after every accepted step (a simulator monitor;
    it replaces any monitor the simulator had)."""
    times, states = [], []

    def monitor(context):
        times.append(context.get_time())
        states.append(context.get_continuous_state_vector().CopyToVector())
        return EventStatus.Succeeded()

    monitor(simulator.get_context())
    simulator.set_monitor(monitor)
    simulator.AdvanceTo(end_time)
    simulator.clear_monitor()
    keep = np.concatenate(([True], np.diff(times) > 0.0))
    return StepRecord(np.asarray(times)[keep], np.asarray(states)[keep])


def rk3_step(diagram, context, time: float, state: np.ndarray,
             h: float) -> tuple[np.ndarray, np.ndarray]:
    """Drake's RK3 step of length ``h`` [s] from ``(time, state)``, evaluated in ``context``
    (a scratch context of ``diagram``, overwritten): ``(x₁, ε)`` with ``ε`` the absolute
    error estimate (module docstring)."""
    def derivatives(t, x):
        context.SetTime(t)
        context.SetContinuousState(x)
        return diagram.EvalTimeDerivatives(context).CopyToVector()

    k1 = derivatives(time, state)
    ka = derivatives(time + h / 2, state + h / 2 * k1)
    kb = derivatives(time + h, state - h * k1 + 2 * h * ka)
    end = state + h / 6 * (k1 + 4 * ka + kb)
    return end, np.abs(state + h * ka - end)


def replay_errors(diagram, context, record: StepRecord) -> tuple[np.ndarray, float]:
    """RK3 error estimates of every recorded step: ``(errors (N, n), mismatch)`` with
    ``mismatch`` the largest difference between the hand step's end state and Drake's (a
    check that the replay is Drake's step). ``context``: a context of ``diagram`` holding the
    run's discrete/abstract state and parameters (overwritten)."""
    errors, mismatch = [], 0.0
    for k, h in enumerate(record.steps):
        end, error = rk3_step(diagram, context, record.times[k], record.states[k], h)
        mismatch = max(mismatch, float(np.max(np.abs(end - record.states[k + 1]))))
        errors.append(error)
    return np.array(errors), mismatch


def limiting_shares(errors: np.ndarray, labels: list[str]) -> dict[str, float]:
    """Share of the steps whose largest error entry is each label (largest first)."""
    counts = np.bincount(np.argmax(errors, axis=1), minlength=len(labels))
    order = np.argsort(-counts)
    return {labels[i]: counts[i] / len(errors) for i in order if counts[i]}


def rates_along(diagram, context, record: StepRecord, count: int) -> tuple[np.ndarray,
                                                                             np.ndarray]:
    """``(times, rates)``: the loop's fastest ``|λ|`` [1/s] at ``count`` recorded states,
    evenly spread over the run (``context`` as in :func:`replay_errors`)."""
    picks = np.linspace(0, len(record.times) - 1, count).round().astype(int)
    rates = []
    for k in picks:
        context.SetTime(record.times[k])
        context.SetContinuousState(record.states[k])
        rates.append(closed_loop_rate(diagram, context))
    return record.times[picks], np.array(rates)
