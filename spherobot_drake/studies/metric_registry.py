"""The metrics a study can record, by name: one line each in :data:`METRICS`.

Each metric reads a finished :class:`~spherobot_drake.simulation.SimulationResult` through
the library's own measures (:mod:`spherobot_drake.metrics`, ``result.saturation``) so that a
study reports exactly what ``spherobot demo`` and the benchmarks report. Tracking metrics are
taken over the study's evaluation window ``[start, end]`` [s] (default: the last two thirds
of the run, which is the paper's ``[20, 60]`` s for the 60 s circle).

To add a metric: one ``Metric(...)`` line in :data:`METRICS` (a unit, a description and a
function of a :class:`MetricInput`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np

from ..metrics import circle_metrics, direction_metrics, keyhole_passes, tumbled
from ..simulation import SimulationResult

__all__ = ["Metric", "MetricInput", "METRICS", "metric_names", "measure"]


@dataclasses.dataclass(frozen=True)
class MetricInput:
    """What a metric function sees: the run's result, its evaluation window [s] and the
    reference kind of its scenario (``"velocity"``, ``"circle"``, ...)."""

    result: SimulationResult
    window: tuple[float, float]
    reference: str

    def circle(self):
        """The library's circle metrics over the window (any position reference)."""
        return circle_metrics(self.result, window=self.window)

    def ripple(self) -> float:
        """Max |v − v_cmd| [m/s] over the window (the library's direction metric); NaN for
        references that are not a velocity command."""
        if self.reference != "velocity" or not len(self.result.t):
            return math.nan
        command = tuple(float(v) for v in self.result.v_ref[-1])
        return direction_metrics(self.result, command, steady_from=self.window[0]).steady_max_error


@dataclasses.dataclass(frozen=True)
class Metric:
    """A recorded quantity: ``unit`` ("" for none), ``description``, ``compute(input)`` →
    a float (NaN when undefined) or a short string."""

    unit: str
    description: str
    compute: Callable[[MetricInput], float | str]


def _peak(values: np.ndarray | None, column: int) -> float:
    if values is None or not len(values):
        return math.nan
    return float(np.max(np.abs(values[:, column])))


def _verdict(given: MetricInput, field: str) -> str:
    verdict = getattr(given.result, "verdict", None)
    return "" if verdict is None else str(getattr(verdict, field))


def _optional_number(value: float | None) -> float:
    return math.nan if value is None else float(value)


#: Name -> metric. Units SI; "time at a limit" is seconds of the whole run.
METRICS: dict[str, Metric] = {
    "rms_error": Metric("m", "position error RMS over the window", lambda m: m.circle().rms_error),
    "max_error": Metric("m", "position error max over the window", lambda m: m.circle().max_error),
    "ripple": Metric("m/s", "max |v - v_cmd| over the window (velocity commands)",
                     lambda m: m.ripple()),
    "max_abs_alpha_p": Metric("rad", "max |alpha_P| over the run",
                              lambda m: m.circle().max_abs_alpha_p),
    "time_at_tilt_limit": Metric("s", "time with beta1 at max_tilt",
                                 lambda m: m.result.saturation.get("tilt", math.nan)),
    "time_at_tau_D_limit": Metric("s", "time with tau_D at its limit",
                                  lambda m: m.result.saturation.get("tau_D", math.nan)),
    "time_at_tau_P_limit": Metric("s", "time with tau_P at its limit",
                                  lambda m: m.result.saturation.get("tau_P", math.nan)),
    "peak_tau_D": Metric("N*m", "max |tau_D| applied", lambda m: _peak(m.result.torque, 0)),
    "peak_tau_P": Metric("N*m", "max |tau_P| applied", lambda m: _peak(m.result.torque, 1)),
    "peak_tau_D_demanded": Metric("N*m", "max |tau_D| stage 2 asked for (before saturation)",
                                  lambda m: _peak(m.result.torque_demanded, 0)),
    "peak_tau_P_demanded": Metric("N*m", "max |tau_P| stage 2 asked for (before saturation)",
                                  lambda m: _peak(m.result.torque_demanded, 1)),
    "gimbal_lock_time": Metric("s", "first time alpha_P came near +-pi/2 (NaN: never)",
                               lambda m: _optional_number(m.result.gimbal_lock_time)),
    "simulated_time": Metric("s", "simulated time reached",
                             lambda m: float(m.result.t[-1]) if len(m.result.t) else math.nan),
    "integrator_steps": Metric("", "integrator steps taken",
                               lambda m: float(m.result.statistics.get("steps", math.nan))),
    "keyhole_passes": Metric("", "passes of alpha_P through the keyhole +-pi/2 (mod pi)",
                             lambda m: float(keyhole_passes(m.result).count)),
    "tumbled": Metric("", "1 if the robot tumbled (stopped early or pendulum above the "
                      "horizontal), else 0", lambda m: float(tumbled(m.result))),
    "verdict": Metric("", "feasibility check before the run: feasible, marginal, infeasible",
                      lambda m: _verdict(m, "verdict")),
    "limiting_factor": Metric("", "what limits the robot on the scenario (feasibility check)",
                              lambda m: _verdict(m, "limiting_factor")),
}

#: Columns every row has whatever the study asks for (not metrics: the runner records them).
ALWAYS_RECORDED = ("status", "reason", "wall_time")


def metric_names() -> tuple[str, ...]:
    """Names a study may list under ``metrics`` (plus ``status``, ``wall_time``, which are
    always recorded)."""
    return tuple(METRICS)


def measure(names: tuple[str, ...], result: SimulationResult, window: tuple[float, float],
            reference: str) -> dict[str, float | str]:
    """The named metrics of ``result``; a metric that raises gives NaN (the run's other
    metrics are kept)."""
    given = MetricInput(result, window, reference)
    values: dict[str, float | str] = {}
    for name in names:
        try:
            values[name] = METRICS[name].compute(given)
        except (ValueError, IndexError, ZeroDivisionError, FloatingPointError):
            values[name] = math.nan
    return values
