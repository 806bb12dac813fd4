"""Logging at every integrator step, resampled onto the log grid (issue 17,
``simulation.resample_logs``, ``simulate(log_scheme=...)``)."""

import numpy as np
import pytest

from spherobot_drake.dynamics import StateIndex
from spherobot_drake.simulation import LOG_SCHEMES, resample_logs, simulate


def test_linear_signals_are_exact_on_the_grid():
    times = np.array([0.0, 0.013, 0.013, 0.031, 0.05, 0.061])  # a repeated sample time
    state = np.zeros((len(times), 13))
    state[:, 0] = 2.0 * times + 1.0
    state[:, StateIndex.QUATERNION] = [1.0, 0.0, 0.0, 0.0]
    grid, logs = resample_logs(times, {"state": state}, 0.02)
    np.testing.assert_allclose(grid, [0.0, 0.02, 0.04, 0.06])
    np.testing.assert_allclose(logs["state"][:, 0], 2.0 * grid + 1.0, rtol=0, atol=1e-15)


def test_quaternion_renormalised_and_tilt_direction_unwrapped():
    times = np.array([0.0, 0.1])
    angle = np.array([0.0, 0.4])
    state = np.zeros((2, 13))
    state[:, StateIndex.QUATERNION] = np.column_stack(
        [np.cos(angle / 2), np.sin(angle / 2), 0 * angle, 0 * angle])
    beta = np.array([[0.2, 3.1], [0.2, -3.1]])   # β2 crosses ±π
    grid, logs = resample_logs(times, {"state": state, "beta": beta}, 0.05)
    q = logs["state"][:, StateIndex.QUATERNION]
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-15)
    assert logs["beta"][1, 1] == pytest.approx(np.pi, abs=1e-12)  # the midpoint is ±π, not 0


def test_resampled_run_matches_periodic_logging_with_fewer_steps():
    """Same sample times; the paths agree far inside the 0.5 mm budget; logging no longer
    ends integrator steps."""
    resampled = simulate("circle", duration=8.0)  # the default scheme
    periodic = simulate("circle", duration=8.0, log_scheme="periodic")
    np.testing.assert_array_equal(resampled.t, periodic.t)
    gap = np.max(np.linalg.norm(resampled.position - periodic.position, axis=1))
    assert gap < 2e-4
    assert resampled.statistics["steps"] < 0.9 * periodic.statistics["steps"]
    norms = np.linalg.norm(resampled.state[:, StateIndex.QUATERNION], axis=1)
    np.testing.assert_allclose(norms, 1.0, atol=1e-12)


def test_every_step_logging_is_not_resampled():
    result = simulate("direction", duration=0.5, log_period=0.0, log_scheme="resample")
    assert len(np.unique(np.round(np.diff(result.t), 9))) > 1


def test_unknown_log_scheme_is_a_clear_error():
    assert LOG_SCHEMES == ("resample", "periodic")
    with pytest.raises(ValueError, match="log_scheme = 'dense' is unknown; allowed: resample, "
                                         "periodic"):
        simulate("direction", duration=0.1, log_scheme="dense")
