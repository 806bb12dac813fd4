"""outcome.py: status and reason of a run, on constructed signals (no simulation)."""

from __future__ import annotations

import math
import types

import numpy as np
import pytest

from spherobot_drake.outcome import OutcomeConfig, classify_outcome, pendulum_elevation

LIMITS = np.array([5.0, 5.0])


def run(t, error=None, alpha_P=None, torque=None, beta1=None, alpha_D=None):
    """A SimulationResult-like record with a position error along x of ``error(t)``."""
    n = len(t)
    state = np.zeros((n, 13))
    state[:, 2] = 1.0
    state[:, 6] = 0.0 if alpha_D is None else alpha_D
    state[:, 7] = 0.0 if alpha_P is None else alpha_P
    p_ref = np.column_stack([np.cos(0.5 * np.pi * t), np.sin(0.5 * np.pi * t)])  # 1 m, 4 s
    position = p_ref.copy()
    if error is not None:
        position[:, 0] += error
    return types.SimpleNamespace(
        t=t, state=state, position=position, p_ref=p_ref, velocity=np.zeros((n, 2)),
        v_ref=np.zeros((n, 2)), alpha=state[:, 6:8],
        torque=np.zeros((n, 2)) if torque is None else torque,
        beta=np.column_stack([np.full(n, 0.1) if beta1 is None else beta1, np.zeros(n)]))


def classify(result, **kwargs):
    options = dict(completed=True, message="", torque_limits=LIMITS, max_tilt=0.5,
                   mode="trajectory")
    options.update(kwargs)
    return classify_outcome(result, **options)


T = np.arange(0.0, 20.0, 0.02)


def test_a_clean_run_is_ok():
    outcome = classify(run(T, error=0.01 * np.sin(T)))
    assert outcome.status == "ok" and outcome.reason == "" and outcome.line == "status: ok"


def test_a_persistent_error_loses_tracking_at_its_onset_with_its_causes():
    error = np.where(T >= 8.0, 0.4, 0.0)
    torque = np.zeros((len(T), 2))
    torque[T >= 7.5, 1] = 5.0
    alpha_P = np.where(T >= 7.0, math.pi / 2 - 0.01, 0.0)
    outcome = classify(run(T, error=error, torque=torque, alpha_P=alpha_P))
    assert outcome.status == "tracking lost"
    assert outcome.time == pytest.approx(8.0)
    assert outcome.reason.startswith("at t = 8.00 s position error above 0.25 m for 2 s")
    assert outcome.causes == ("keyhole (alpha_P near pi/2) at t = 7.00 s",
                              "torque saturation (tau_P at 5 N*m) from t = 7.50 s")


def test_a_passing_excursion_is_not_a_loss_but_an_oscillating_error_is():
    short = np.where((T >= 5.0) & (T < 6.0), 0.4, 0.0)
    assert classify(run(T, error=short)).status == "ok"
    oscillating = np.where(np.sin(8.0 * T) > -0.7, 0.4, 0.0) * (T > 10.0)  # ~75 % above
    outcome = classify(run(T, error=oscillating))
    assert outcome.status == "tracking lost" and 10.0 <= outcome.time <= 11.0


def test_the_bound_scales_with_a_small_path():
    small = run(T, error=0.12 * (T > 5))
    small.p_ref *= 0.2  # a 0.2 m circle: bound min(0.25, 0.5 * 0.2) = 0.1 m
    small.position = small.p_ref + np.column_stack([0.12 * (T > 5), np.zeros(len(T))])
    outcome = classify(small)
    assert outcome.status == "tracking lost" and "above 0.1 m" in outcome.reason
    relaxed = classify(small, config=OutcomeConfig(relative_error_bound=1.0))
    assert relaxed.status == "ok"


def test_pendulum_above_the_horizontal_is_a_tumble():
    alpha_D = np.where(T >= 3.0, 1.7, 0.0)  # spar turned past 90°: the pendulum points up
    outcome = classify(run(T, alpha_D=alpha_D), mode="setpoint")
    assert outcome.status == "tracking lost"
    assert outcome.reason.startswith("at t = 3.00 s the pendulum went above the horizontal")
    assert pendulum_elevation(run(T[:1]).state)[0] == pytest.approx(-1.0, abs=1e-15)
    state = run(T[:1], alpha_D=np.array([1.7])).state
    assert pendulum_elevation(state)[0] == pytest.approx(-math.cos(1.7), abs=1e-15)


def test_slip_is_a_cause_when_the_plant_logs_it():
    error = np.where(T >= 8.0, 0.4, 0.0)
    result = run(T, error=error)
    result.slip_speed = np.where(T >= 7.2, 0.05, 0.001)
    outcome = classify(result)
    assert outcome.causes == ("slip (faster than 0.02 m/s) from t = 7.20 s",)


def test_set_point_runs_ignore_the_distance_to_the_target():
    assert classify(run(T, error=np.full(len(T), 3.0)), mode="setpoint").status == "ok"


def test_diverged_and_stopped():
    result = run(T[:50])
    diverged = classify(result, completed=False, message="non-finite plant state at t = 1 s")
    assert diverged.status == "diverged" and "non-finite" in diverged.reason
    assert diverged.time == pytest.approx(T[49])
    stopped = classify(result, completed=False, message="wall-clock limit of 1 s reached")
    assert stopped.status == "stopped"


def test_bad_outcome_config_names_the_field():
    with pytest.raises(ValueError, match="OutcomeConfig.error_hold_time"):
        OutcomeConfig(error_hold_time=0.0).validate()
    with pytest.raises(ValueError, match="error_hold_share"):
        OutcomeConfig(error_hold_share=1.5).validate()
