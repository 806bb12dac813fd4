"""What sets the integrator's step (issue 17, integrator_diagnosis.py): Drake's RK3 and RK5
steps replayed by hand, the state whose error sets the step, the loop's rate along a run, and
the rejected tries rebuilt."""

import numpy as np
import pytest
from pydrake.systems.analysis import ApplySimulatorConfig, SimulatorConfig

from spherobot_drake.closed_loop import controller_with_mode
from spherobot_drake.integrator_choice import RK3_STABILITY_LIMIT
from spherobot_drake.integrator_diagnosis import (
    RK5_LOOSEST_ACCURACY,
    limiting_shares,
    next_try,
    rates_along,
    record_steps,
    rejected_tries,
    replay_errors,
    rk5_step,
    state_labels,
)
from spherobot_drake.params import RobotParams
from spherobot_drake.scenarios import named_scenario
from spherobot_drake.simulation import default_simulator_config, loop_simulator

ACTUATOR_RATES = ("alpha_D_dot [rad/s]", "alpha_P_dot [rad/s]", "angle_mapper[2]",
                  "angle_mapper[3]")


@pytest.fixture(scope="module")
def circle_steps():
    """The paper's circle, 3 s, at the default RK3 setting: diagram, config, record, a
    scratch context, the replayed errors and the replay's mismatch."""
    scenario = named_scenario("circle")
    diagram, simulator, _ = loop_simulator(RobotParams(), scenario, None,
                                           controller_with_mode(None, "trajectory"))
    config = default_simulator_config()
    ApplySimulatorConfig(config, simulator)
    simulator.Initialize()
    record = record_steps(simulator, 3.0)
    scratch = diagram.CreateDefaultContext()
    scratch.SetTimeStateAndParametersFrom(simulator.get_context())
    errors, mismatch = replay_errors(diagram, scratch, record)
    return diagram, config, record, scratch, errors, mismatch, simulator


def test_replay_is_drakes_step_and_its_error_control(circle_steps):
    """The hand step ends where Drake's did, and Drake accepted exactly the steps whose
    largest error entry is within the accuracy; in the start's transient (the steps below the
    max step) the error control takes it close to it (0.91 of it measured)."""
    diagram, config, record, _, errors, mismatch, simulator = circle_steps
    assert len(record.steps) == simulator.get_integrator().get_num_steps_taken()
    assert mismatch < 1e-11
    largest = errors.max(axis=1)
    assert largest.max() <= config.accuracy * (1 + 1e-9)
    assert largest.max() > 0.8 * config.accuracy
    assert len(state_labels(diagram)) == record.states.shape[1] == 17


def test_circle_steps_are_set_by_the_actuator_rates(circle_steps):
    """Below the max step (the start's transient: 28 of the 3 s's 154 steps), every step is
    set by an actuator rate (the plant's α̇ or the mapper's α̇_d, rad/s); positions and the
    quaternion err two orders of magnitude less."""
    diagram, config, record, _, errors, _, _ = circle_steps
    labels = state_labels(diagram)
    free = record.steps < 0.999 * config.max_step_size
    assert free.sum() > 20
    shares = limiting_shares(errors[free], labels)
    assert sum(shares.get(label, 0.0) for label in ACTUATOR_RATES) > 0.95
    pose = [labels.index(label) for label in ("x [m]", "y [m]", "qw", "qx", "qy", "qz")]
    assert errors[:, pose].max() < 1e-2 * config.accuracy


def test_the_running_loop_is_as_fast_as_stage_2(circle_steps):
    """With the mapper's rate feed-forward and K_v = 60 1/s (``pointing`` docstring) its
    modes sit below stage 2's: at the start (the mapper's acceleration limit active) and
    rolling, the loop's fastest rate is stage 2's 50 1/s, RK3's stable step 50.2 ms. (With
    the former K_v = 200 1/s and no feed-forward the mapper's modes rolled at 97.5 1/s.)"""
    diagram, _, record, scratch, _, _, _ = circle_steps
    times, rates = rates_along(diagram, scratch, record, 4)
    assert times[0] == 0.0
    np.testing.assert_allclose(rates, 50.0, rtol=1e-6)
    assert RK3_STABILITY_LIMIT / rates[-1] == pytest.approx(0.0502, abs=1e-4)


def test_rk5_replay_is_drakes_step_at_its_loosest_accuracy():
    """Drake's RK5 on the paper's circle (3 s, asked for 1e-2): the Dormand–Prince hand step
    ends where Drake's did, every accepted step's largest error entry is within 1e-3 (not
    1e-2), the error control works up to it, and the recorded rejections are Drake's."""
    scenario = named_scenario("circle")
    diagram, simulator, _ = loop_simulator(RobotParams(), scenario, None,
                                           controller_with_mode(None, "trajectory"))
    ApplySimulatorConfig(SimulatorConfig(integration_scheme="runge_kutta5", accuracy=1e-2,
                                         max_step_size=0.022), simulator)
    simulator.Initialize()
    record = record_steps(simulator, 3.0)
    scratch = diagram.CreateDefaultContext()
    scratch.SetTimeStateAndParametersFrom(simulator.get_context())
    errors, mismatch = replay_errors(diagram, scratch, record, step=rk5_step)
    assert mismatch < 1e-11
    largest = errors.max(axis=1)
    assert largest.max() <= RK5_LOOSEST_ACCURACY * (1 + 1e-9)
    assert largest.max() > 0.5 * RK5_LOOSEST_ACCURACY
    integrator = simulator.get_integrator()
    assert record.rejections.sum() == integrator.get_num_step_shrinkages_from_error_control()
    assert len(record.rejections) == len(record.steps) == integrator.get_num_steps_taken()


def test_drakes_step_control_is_rebuilt_from_the_replayed_errors(circle_steps):
    """``next_try`` from each accepted step's replayed error gives the next step's length
    wherever Drake accepted its first try, and the rebuilt first tries before the rejected
    ones err above the accuracy (Drake rejected them)."""
    diagram, config, record, scratch, errors, _, _ = circle_steps
    from spherobot_drake.integrator_diagnosis import rk3_step
    tries = rejected_tries(diagram, scratch, record, errors, rk3_step, config.accuracy, 3,
                           config.max_step_size)
    # 146/148 at 4c8755f, 145/148 after session 9's reordered reduced equations: the misses
    # are holds (growth below 1.2x or below the previous ideal step) where the rebuild's
    # ideal step is not Drake's (the start: its first ideal step).
    assert float(tries["rebuilt"]) > 0.97
    assert len(tries["index"]) == np.count_nonzero(record.rejections[1:])
    assert len(tries["index"]) > 0 and np.all(tries["error"] > config.accuracy)
    # The rule itself: 0.9 h (accuracy/error)^(1/3), held between 1x and 1.2x, at most 5x.
    assert next_try(0.01, 1e-3, 0.01, 1e-2, 3, 1.0) == pytest.approx(0.009 * 10 ** (1 / 3))
    assert next_try(0.01, 0.8e-2, 0.01, 1e-2, 3, 1.0) == 0.01
    assert next_try(0.01, 0.0, 0.01, 1e-2, 3, 1.0) == pytest.approx(0.05)
    assert next_try(0.01, 2e-2, 0.01, 1e-2, 3, 1.0) == pytest.approx(0.009 * 0.5 ** (1 / 3))
