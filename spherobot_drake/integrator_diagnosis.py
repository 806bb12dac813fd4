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

The same for Drake's ``RungeKutta5Integrator`` (:func:`rk5_step`: the Dormand–Prince 5(4)
pair, ``ε = |x₅ − x₄|``; its hand replay ends within 1e-13 of Drake's state). Drake's RK5
does not work at an accuracy looser than :data:`RK5_LOOSEST_ACCURACY` = 1e-3
(``RungeKutta5Integrator::DoInitialize`` caps the accuracy in use there, RK3 at 1e-1):
``SimulatorConfig(integration_scheme="runge_kutta5", accuracy=1e-2)`` runs at 1e-3 (the
same steps and evaluations as 1e-1 or 1e-3; ``tests/test_integrator_choice.py``).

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

from .integrator_choice import LOOSEST_ACCURACY, closed_loop_rate
from .signals import STATE

__all__ = ["StepRecord", "state_labels", "record_steps", "rk3_step", "rk5_step",
           "RK5_LOOSEST_ACCURACY", "replay_errors", "next_try", "rejected_tries",
           "limiting_shares", "rates_along"]

#: The loosest accuracy Drake's ``RungeKutta5Integrator`` uses [-]
#: (``integrator_choice.LOOSEST_ACCURACY``).
RK5_LOOSEST_ACCURACY = LOOSEST_ACCURACY["runge_kutta5"]


@dataclasses.dataclass
class StepRecord:
    """The accepted steps of a run: ``times`` (N + 1,) [s], the step ends after the start;
    ``states`` (N + 1, n): the diagram's continuous state there (Drake's order);
    ``rejections`` (N,): the error control's rejected tries before each step."""

    times: np.ndarray
    states: np.ndarray
    rejections: np.ndarray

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
    continuous state at the start and after every accepted step, and Drake's count of
    error-control rejections (``get_num_step_shrinkages_from_error_control``) before each
    (a simulator monitor; it replaces any monitor the simulator had)."""
    times, states, rejections = [], [], []
    integrator = simulator.get_integrator()

    def monitor(context):
        times.append(context.get_time())
        states.append(context.get_continuous_state_vector().CopyToVector())
        rejections.append(integrator.get_num_step_shrinkages_from_error_control())
        return EventStatus.Succeeded()

    monitor(simulator.get_context())
    simulator.set_monitor(monitor)
    simulator.AdvanceTo(end_time)
    simulator.clear_monitor()
    keep = np.concatenate(([True], np.diff(times) > 0.0))
    counts = np.asarray(rejections)[keep]
    return StepRecord(np.asarray(times)[keep], np.asarray(states)[keep], np.diff(counts))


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


#: Dormand–Prince 5(4): the stages' times (c), their weights on the earlier stages (a), the
#: fifth-order solution's weights (its last stage is the FSAL one, weight 0) and the
#: fourth-order embedded solution's.
_DP_C = (0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0, 1.0)
_DP_A = ((), (1 / 5,), (3 / 40, 9 / 40), (44 / 45, -56 / 15, 32 / 9),
         (19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729),
         (9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656),
         (35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84))
_DP_B5 = np.array(_DP_A[6] + (0.0,))
_DP_B4 = np.array((5179 / 57600, 0.0, 7571 / 16695, 393 / 640, -92097 / 339200, 187 / 2100,
                   1 / 40))


def rk5_step(diagram, context, time: float, state: np.ndarray,
             h: float) -> tuple[np.ndarray, np.ndarray]:
    """Drake's RK5 step (Dormand–Prince 5(4)) of length ``h`` [s] from ``(time, state)``, as
    :func:`rk3_step`: ``(x₁, ε)``, ``x₁`` the fifth-order solution, ``ε = |x₅ − x₄|``."""
    stages = []
    for c, weights in zip(_DP_C, _DP_A):
        x = state + h * sum(w * k for w, k in zip(weights, stages)) if stages else state
        context.SetTime(time + c * h)
        context.SetContinuousState(x)
        stages.append(diagram.EvalTimeDerivatives(context).CopyToVector())
    stages = np.array(stages)
    return state + h * (_DP_B5 @ stages), np.abs(h * ((_DP_B5 - _DP_B4) @ stages))


def replay_errors(diagram, context, record: StepRecord,
                  step=rk3_step) -> tuple[np.ndarray, float]:
    """Error estimates of every recorded step (``step``: :func:`rk3_step` or
    :func:`rk5_step`, the run's integrator): ``(errors (N, n), mismatch)`` with
    ``mismatch`` the largest difference between the hand step's end state and Drake's (a
    check that the replay is Drake's step). ``context``: a context of ``diagram`` holding the
    run's discrete/abstract state and parameters (overwritten)."""
    errors, mismatch = [], 0.0
    for k, h in enumerate(record.steps):
        end, error = step(diagram, context, record.times[k], record.states[k], h)
        mismatch = max(mismatch, float(np.max(np.abs(end - record.states[k + 1]))))
        errors.append(error)
    return np.array(errors), mismatch


def next_try(step: float, error: float, ideal: float, accuracy: float, order: int,
             max_step: float) -> float:
    """The step [s] Drake's error control tries after accepting a step of ``step`` [s] whose
    error norm was ``error``, with ``ideal`` [s] its previous ideal next step
    (``IntegratorBase::CalcAdjustedStepSize``: safety 0.9, growth at most 5x and only past
    1.2x, a shrink of at least 0.9x, never below 0.1x; ``order`` the error estimate's, RK3 3,
    RK5 5), at most ``max_step`` [s]."""
    new = 5.0 * step if error == 0.0 else 0.9 * step * (accuracy / error) ** (1.0 / order)
    if new > step and (new < 1.2 * step or step < ideal):
        new = step
    if new < step:
        new = step if error <= accuracy else min(new, 0.9 * step)
    return min(max(new, 0.1 * step), 5.0 * step, max_step)


def rejected_tries(diagram, context, record: StepRecord, errors: np.ndarray, step,
                   accuracy: float, order: int, max_step: float) -> dict[str, np.ndarray]:
    """The first try before every accepted step that followed a rejection, rebuilt with
    :func:`next_try` from the previous step's replayed error (``errors``:
    :func:`replay_errors` with the same ``step`` function) and replayed.

    Returns ``"index"`` (the accepted steps), ``"tried"`` [s], ``"error"`` (the try's largest
    error entry; above ``accuracy`` if the rebuild is Drake's) and ``"surprise"``: that error
    over its smooth prediction ``ε_prev (h_try / h_prev)^order`` (about 1 where the
    right-hand side is smooth over the step; far above 1 at a kink, a switch or a fast
    transient). ``"rebuilt"``: the share of the steps without a rejection (and not cut by
    the run's end) whose length the rebuild gives (within 1e-9 relative)."""
    largest = errors.max(axis=1)
    steps = record.steps
    ideal = steps[0]
    index, tried, error, surprise, matched, total = [], [], [], [], 0, 0
    for k in range(1, len(steps)):
        attempt = next_try(steps[k - 1], largest[k - 1], ideal, accuracy, order, max_step)
        ideal = attempt
        if record.rejections[k] == 0:
            if k < len(steps) - 1:
                total += 1
                matched += abs(attempt - steps[k]) <= 1e-9 * steps[k]
            continue
        _, estimate = step(diagram, context, record.times[k], record.states[k], attempt)
        index.append(k)
        tried.append(attempt)
        error.append(estimate.max())
        predicted = largest[k - 1] * (attempt / steps[k - 1]) ** order
        surprise.append(estimate.max() / predicted if predicted > 0.0 else np.inf)
    return {"index": np.array(index, dtype=int), "tried": np.array(tried),
            "error": np.array(error), "surprise": np.array(surprise),
            "rebuilt": np.array(matched / total if total else np.nan)}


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
