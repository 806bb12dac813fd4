"""The closed loop's exponents about steady rolling (``analysis.rolling_modes``): the
co-moving generator, the plant alone neutral, the loop's wobble growing, and the nonlinear
run growing at the predicted rate (README, "Fast rolling")."""

import dataclasses

import numpy as np
import pytest
from pydrake.common.eigen_geometry import Quaternion
from pydrake.systems.analysis import SimulatorConfig

from spherobot_drake.analysis import linearize_plant, misalignment, rolling_modes, rolling_run
from spherobot_drake.analysis.rolling_modes import (
    FREE_MODE,
    comoving_generator,
    envelope_growth,
    least_damped_along,
    rolling_simulator,
)
from spherobot_drake.dynamics import STATE_SIZE, StateIndex
from spherobot_drake.params import RobotParams
from spherobot_drake.scenarios import ControllerConfig

PAPER = RobotParams.preset("paper")


def test_comoving_generator_is_right_multiplication_by_half_the_body_rate():
    rng = np.random.default_rng(3)
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    rate = rng.normal(size=3)
    state = np.zeros(STATE_SIZE)
    state[StateIndex.QUATERNION] = q
    size = np.linalg.norm(0.5 * rate)
    pure = Quaternion(wxyz=np.r_[0.0, 0.5 * rate] / size)  # Drake's takes unit ones only
    product = size * Quaternion(wxyz=q).multiply(pure).wxyz()
    moved = comoving_generator(rate, STATE_SIZE) @ state
    np.testing.assert_allclose(moved[StateIndex.QUATERNION], product, rtol=0, atol=1e-15)
    assert not np.any(np.delete(moved, np.arange(StateIndex.QUATERNION.start,
                                                 StateIndex.QUATERNION.stop)))


def test_plant_alone_is_neutral_while_rolling():
    """No torque, no friction: a conservative system, every co-moving exponent on the
    imaginary axis (up to the quaternion-norm mode -2k)."""
    model = linearize_plant(PAPER, operating_point="rolling", speed=6.0 * PAPER.radius)
    values = np.linalg.eigvals(model.A - comoving_generator(np.array([-6.0, 0.0, 0.0]),
                                                            STATE_SIZE))
    values = values[(np.abs(values) >= FREE_MODE) & (np.abs(values + 2.0) > 1e-6)]
    assert np.max(np.abs(values.real)) < 1e-9
    assert np.max(np.abs(values.imag)) > 5.0


def test_closed_loop_wobble_grows_with_the_rolling_rate():
    slow, fast = rolling_modes(PAPER, 2.0), rolling_modes(PAPER, 6.0)
    # A relative equilibrium: the Taylor model's f0 is the symmetry's drift exactly.
    assert fast.residual < 1e-12 and slow.residual < 1e-12
    assert fast.least_damped.real == pytest.approx(0.0657, abs=5e-4)
    assert abs(fast.least_damped.imag) == pytest.approx(5.60, abs=0.01)
    assert slow.least_damped.real == pytest.approx(0.0121, abs=2e-4)
    assert {"alpha_P_dot [rad/s]", "alpha_P_d_dot"} & set(fast.modes[0].states)
    # The snapshot's eigenvalues are not the motion's exponents: all decay here.
    snapshot = fast.snapshot[np.abs(fast.snapshot) >= FREE_MODE]
    assert snapshot.real.max() == pytest.approx(-0.2553, abs=1e-3)


def test_nonlinear_misalignment_grows_at_the_comoving_exponent():
    """The paper robot rolling straight at 6 1/s with its spar axis 0.02 rad off: sin(delta)
    grows at sigma (0.0655 1/s measured against 0.0657 predicted; README)."""
    config = SimulatorConfig(integration_scheme="runge_kutta5", accuracy=1e-8,
                             max_step_size=0.005)
    record = rolling_run(PAPER, 6.0, 12.0, config)
    amplitude = misalignment(record.states[:, :STATE_SIZE])
    growth, peaks = envelope_growth(record.times, amplitude)
    assert peaks[0] == pytest.approx(0.020, abs=0.001)
    assert growth == pytest.approx(rolling_modes(PAPER, 6.0).least_damped.real, rel=0.03)


def test_stage1_drives_the_wobble_and_the_pfl_gains_do_not_enter():
    """Stage 2's PFL makes alpha follow alpha_d exactly, so its gains leave sigma alone; with
    stage 1 nearly open sigma falls in proportion to its natural frequency (README)."""
    base = ControllerConfig.for_robot(PAPER)
    sigma = rolling_modes(PAPER, 6.0, base).least_damped.real

    def with_(block, **fields):
        return dataclasses.replace(base, **{block: dataclasses.replace(getattr(base, block),
                                                                       **fields)})
    faster_pfl = with_("pfl", natural_frequency=4.0 * base.pfl.natural_frequency,
                       damping_ratio=0.5)
    assert rolling_modes(PAPER, 6.0, faster_pfl).least_damped.real == pytest.approx(
        sigma, abs=1e-9)
    open_loop = [rolling_modes(PAPER, 6.0, with_(
        "task_space", natural_frequency=f * base.task_space.natural_frequency)
    ).least_damped.real for f in (0.1, 0.01)]
    assert open_loop[0] == pytest.approx(0.0061, abs=2e-4)
    assert open_loop[1] == pytest.approx(0.0011, abs=1e-4)
    assert sigma > 10.0 * open_loop[0] > 0.0


def test_the_run_loop_at_steady_rolling_gives_the_same_exponents():
    """least_damped_along on the run's own loop (trajectory source, t = 0) at the steady
    state: the snapshot and co-moving eigenvalues of rolling_modes' analysis diagram."""
    diagram, simulator = rolling_simulator(PAPER, 6.0, 1.0, offset=0.0)
    snapshot, comoving = least_damped_along(diagram, simulator.get_context())
    modes = rolling_modes(PAPER, 6.0)
    assert comoving.real == pytest.approx(modes.least_damped.real, abs=1e-9)
    assert abs(comoving.imag) == pytest.approx(abs(modes.least_damped.imag), abs=1e-8)
    free = modes.snapshot[np.abs(modes.snapshot) >= FREE_MODE]
    assert snapshot.real == pytest.approx(free.real.max(), abs=1e-9)
