"""Closed-loop results at the level the code achieves (issue 19, part 3).

The closed-loop tests assert the issues' targets (2 cm, 5 cm, 1 mm/s, …) as one check and,
separately, that each metric stays within a stated margin of what the code achieved when it
was last measured: a ten-fold regression that still meets a loose target fails here. The
achieved values live in ``achieved_levels.json``, written by
``benchmarks/measure_achieved_levels.py`` (which runs the same scenarios and these same metric
functions); re-measure after a change that moves them on purpose, and say why in the commit.

Margins: errors (which a regression makes larger) may grow to ``1.5×`` the achieved value;
angles that must stay below a limit may grow by ``0.05 rad``.
"""

from __future__ import annotations

import functools
import json
import pathlib
from collections.abc import Callable

import numpy as np

LEVELS_FILE = pathlib.Path(__file__).with_name("achieved_levels.json")
RATIO = 1.5        # errors: at most 1.5× the achieved value
ANGLE_MARGIN = 0.05  # [rad] angles: at most the achieved value + 0.05 rad


def _window(result, start: float, stop: float = np.inf):
    return (result.t >= start) & (result.t <= stop)


def position_error(result) -> np.ndarray:
    return np.linalg.norm(result.position - result.p_ref, axis=1)


def rms_position_error(result, start: float = 20.0) -> float:
    """RMS of |p − p_ref| [m] for t >= start."""
    return float(np.sqrt(np.mean(position_error(result)[_window(result, start)] ** 2)))


def max_position_error(result, start: float = 20.0) -> float:
    """max |p − p_ref| [m] for t >= start."""
    return float(np.max(position_error(result)[_window(result, start)]))


def max_abs_alpha_P(result) -> float:
    """max |α_P| [rad] over the run."""
    return float(np.max(np.abs(result.alpha[:, 1])))


def velocity_relative_error_at(result, time: float = 5.0, command: float = 0.15) -> float:
    """max over (vx, vy) of |v(t) − v_cmd| / v_cmd at ``time`` [-]."""
    v = result.velocity[np.searchsorted(result.t, time)]
    return float(np.max(np.abs(v - command)) / command)


def velocity_max_error_after(result, start: float = 10.0, command: float = 0.15) -> float:
    """max |v − v_cmd| per component [m/s] for t >= start."""
    return float(np.max(np.abs(result.velocity[result.t >= start] - command)))


#: Metrics of each named run: ``{run: {metric: (function, kind)}}``, kind "error" (ratio) or
#: "angle" (additive margin). The runs themselves are in the tests and in the benchmark.
METRICS: dict[str, dict[str, tuple[Callable, str]]] = {
    "direction": {
        "relative_error_at_5s": (velocity_relative_error_at, "error"),
        "max_error_after_10s_m_s": (velocity_max_error_after, "error"),
    },
    "circle": {
        "rms_error_m": (rms_position_error, "error"),
        "max_error_m": (max_position_error, "error"),
        "max_abs_alpha_P_rad": (max_abs_alpha_P, "angle"),
    },
    "spline_trajectory": {
        "max_error_m": (lambda r: max_position_error(r, 0.0), "error"),
        "final_error_m": (lambda r: float(np.linalg.norm(r.position[-1] - [1.0, 0.2])),
                          "error"),
    },
    "waypoints": {
        "final_error_m": (lambda r: float(np.linalg.norm(r.position[-1] - [0.3, 0.3])),
                          "error"),
        "final_speed_m_s": (lambda r: float(np.linalg.norm(r.velocity[-1])), "error"),
    },
    "model_scale_0.8": {
        "rms_error_m": (rms_position_error, "error"),
        "max_error_m": (max_position_error, "error"),
    },
    "model_scale_1.2": {
        "rms_error_m": (rms_position_error, "error"),
        "max_error_m": (max_position_error, "error"),
    },
    "sensor_noise_and_delay": {
        "rms_error_m": (rms_position_error, "error"),
        "max_abs_alpha_P_rad": (max_abs_alpha_P, "angle"),
    },
    "circle_with_gimbal_guard": {
        "rms_error_m": (rms_position_error, "error"),
        "max_abs_alpha_P_rad": (max_abs_alpha_P, "angle"),
    },
}


def _spline_run():
    from pydrake.trajectories import PiecewisePolynomial

    from spherobot_drake import Scenario, simulate
    knots = np.array([[0.0, 0.4, 1.0], [0.0, 0.3, 0.2]])
    spline = PiecewisePolynomial.CubicWithContinuousSecondDerivatives(
        [0.0, 4.0, 8.0], knots, np.zeros((2, 1)), np.zeros((2, 1)))
    return simulate(Scenario(reference="trajectory", duration=10.0), trajectory=spline,
                    log_period=0.05)


def _waypoint_run():
    from spherobot_drake import Scenario, simulate
    return simulate(Scenario(reference="waypoints", waypoints=[[0.3, 0.0], [0.3, 0.3]],
                             waypoint_tolerance=0.03, duration=8.0), log_period=0.05)


def _circle_40s(**options):
    from spherobot_drake import simulate
    return simulate("circle", duration=40.0, **options)


def _robustness(name: str):
    import test_robustness
    return getattr(test_robustness, name)


def _model_scale(scale: float):
    from spherobot_drake import ControllerConfig
    return _circle_40s(controller=ControllerConfig(model_scale=scale))


#: The runs behind each entry of :data:`METRICS`, exactly as the tests make them (the tests
#: call these, or the same ``simulate`` for their module fixtures).
RUNS: dict[str, Callable] = {
    "direction": lambda: __import__("spherobot_drake").simulate("direction", duration=20.0),
    "circle": lambda: __import__("spherobot_drake").simulate("circle", duration=60.0),
    "spline_trajectory": _spline_run,
    "waypoints": _waypoint_run,
    "model_scale_0.8": lambda: _model_scale(0.8),
    "model_scale_1.2": lambda: _model_scale(1.2),
    "sensor_noise_and_delay": lambda: _circle_40s(sensor=_robustness("NOISY")),
    "circle_with_gimbal_guard": lambda: _circle_40s(controller=_robustness("GUARDED")),
}


@functools.cache
def cached_run(name: str):
    """``RUNS[name]()``, once per test session (the target test and the achieved-level test
    of a run share it)."""
    return RUNS[name]()


def measure(run: str, result) -> dict[str, float]:
    """Every metric of ``run`` on ``result``."""
    return {name: function(result) for name, (function, _) in METRICS[run].items()}


def load_levels() -> dict[str, dict[str, float]]:
    return json.loads(LEVELS_FILE.read_text())["achieved"]


def bound(run: str, metric: str, achieved: float) -> float:
    """The largest value the tests accept for ``metric`` of ``run``."""
    kind = METRICS[run][metric][1]
    return achieved * RATIO if kind == "error" else achieved + ANGLE_MARGIN


def assert_at_achieved_level(run: str, result) -> dict[str, float]:
    """Assert each metric of ``run`` is within its margin of the achieved level; return the
    measured values."""
    achieved = load_levels()[run]
    values = measure(run, result)
    assert set(values) == set(achieved), (run, set(values), set(achieved))
    failures = [f"{run}.{name} = {value:.6g} > {bound(run, name, achieved[name]):.6g} "
                f"(achieved {achieved[name]:.6g})"
                for name, value in values.items() if value > bound(run, name, achieved[name])]
    assert not failures, "; ".join(failures) + (
        " — a regression, or re-measure with benchmarks/measure_achieved_levels.py")
    return values
