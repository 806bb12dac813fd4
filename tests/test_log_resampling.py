"""Logging at every integrator step, resampled onto the log grid (issue 17,
``simulation.resample_logs``, ``simulate(log_scheme=...)``)."""

import numpy as np
import pytest
from pydrake.systems.analysis import SimulatorConfig

from spherobot_drake.config import ControllerConfig
from spherobot_drake.dynamics import StateIndex
from spherobot_drake.scenarios import Scenario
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
    ends integrator steps: the periodic run's steps stop at every 20 ms sample (at least
    8 s / 20 ms of them), the resampled run's do not (measured 382 against 421 with the 22 ms
    max step of integrator_choice.MAX_STEP)."""
    resampled = simulate("circle", duration=8.0)  # the default scheme
    periodic = simulate("circle", duration=8.0, log_scheme="periodic")
    np.testing.assert_array_equal(resampled.t, periodic.t)
    gap = np.max(np.linalg.norm(resampled.position - periodic.position, axis=1))
    assert gap < 2e-4
    samples = round(8.0 / 0.02)
    assert resampled.statistics["steps"] < samples
    assert periodic.statistics["steps"] >= samples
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


def test_time_at_a_limit_is_counted_on_the_integrator_steps():
    """A resampled run counts the time at the tilt limit on its steps, not on the
    interpolated grid (a grid sample where the limit is reached or left falls short of it).
    Against an accurate run (RK3 1e-6, steps <= 2 ms, counted on its steps; measured 1.241 s
    of the 3 m/s command's 2 s): the resampled default within 10 ms (measured 1.2375 s), the
    periodic run within its 20 ms sample (1.26 s), the grid count more than 15 ms short
    (1.20 s)."""
    scenario = Scenario(name="3 m/s", reference="velocity", velocity=[2.1213, 2.1213],
                        duration=2.0)
    resampled = simulate(scenario)
    periodic = simulate(scenario, log_scheme="periodic")
    accurate = simulate(scenario, simulator_config=SimulatorConfig(
        integration_scheme="runge_kutta3", accuracy=1e-6, max_step_size=0.002))
    samples = resampled.step_samples
    assert periodic.step_samples is None
    assert len(samples["t"]) == resampled.statistics["steps"] + 1
    assert samples["beta"].shape == (len(samples["t"]), 2)
    truth = accurate.saturation["tilt"]
    assert truth == pytest.approx(1.241, abs=0.005)
    assert resampled.saturation["tilt"] == pytest.approx(truth, abs=0.01)
    assert periodic.saturation["tilt"] == pytest.approx(truth, abs=0.021)
    max_tilt = ControllerConfig().task_space.max_tilt
    on_grid = float(np.diff(resampled.t, append=resampled.t[-1])[
        resampled.beta[:, 0] >= max_tilt * (1 - 1e-9)].sum())
    assert on_grid < resampled.saturation["tilt"] - 0.015


def test_gamma_of_a_run_is_computed_for_all_samples_at_once_bit_for_bit():
    """``collect_logs`` takes γ, γ̇ of every sample in one call
    (``paper_model.gamma_from_state`` on an ``(N, 13)`` array): the very values of the rows
    one by one, at random states and at cos θ = 0 (the floored
    Euler rate), and an empty run gives empty arrays."""
    from spherobot_drake.dynamics import RobotModel
    from spherobot_drake.paper_model import gamma_from_state
    from spherobot_drake.rotations import quaternion_from_rotation, rotation_from_euler_xyz
    rng = np.random.default_rng(5)
    states = rng.uniform(-2.0, 2.0, (40, 13))
    for row, angles in zip(states, rng.uniform(-3.0, 3.0, (40, 3))):
        row[StateIndex.QUATERNION] = quaternion_from_rotation(rotation_from_euler_xyz(*angles))
    states[0, StateIndex.QUATERNION] = quaternion_from_rotation(
        rotation_from_euler_xyz(0.3, np.pi / 2, -0.2))
    states[1, StateIndex.QUATERNION] *= 1.5   # not unit length: normalised the same way
    model = RobotModel()
    gamma, gamma_dot = gamma_from_state(model, states)
    rows = [gamma_from_state(model, row) for row in states]
    assert np.array_equal(gamma, np.array([g for g, _ in rows]))
    assert np.array_equal(gamma_dot, np.array([d for _, d in rows]))
    assert abs(gamma_dot[0, 4]) > 1e6     # the floored 1/cos θ, finite
    empty = gamma_from_state(model, states[:0])
    assert empty[0].shape == (0, 7) and empty[1].shape == (0, 7)
    result = simulate("circle", duration=0.5)
    assert np.array_equal(result.gamma, gamma_from_state(model, result.state)[0])
