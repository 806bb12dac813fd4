"""The opt-in wobble damping (``control/wobble_damping.py``): the closed form, its zeros,
the config's validation, and the co-moving exponents it gives (AutoDiff through the loop)."""

import dataclasses
import math

import numpy as np
import pytest

from spherobot_drake.analysis import rolling_modes
from spherobot_drake.control.task_space_config import TaskSpaceConfig
from spherobot_drake.control.wobble_damping import wobble_damping_acceleration
from spherobot_drake.params import RobotParams
from spherobot_drake.rotations import quaternion_from_rotation, rot_x, rot_z
from spherobot_drake.scenarios import ControllerConfig

PAPER = RobotParams.preset("paper")


def _closed_form(R, omega, gain, wn1, radius):
    """c |v| wn1 f(|w_h| / 2 wn1) (s.n)(s.t) n with unit vectors (module docstring)."""
    spar = R[:, 0]
    horizontal = np.array([omega[0], omega[1], 0.0])
    rate = np.linalg.norm(horizontal)
    n = horizontal / rate
    t = np.cross([0.0, 0.0, 1.0], n)
    x = rate / (2.0 * wn1)
    f = x ** 4 / math.sqrt(1.0 + x ** 8)
    return (gain * radius * rate * wn1 * f * (spar @ n) * (spar @ t) * n)[:2]


def test_the_term_is_its_closed_form_and_vanishes_when_aligned_or_off():
    R = rot_z(0.3) @ rot_x(1.1)             # spar axis yawed 0.3 rad, shell rolled about it
    omega = np.array([-6.0 * math.cos(0.1), -6.0 * math.sin(0.1), 0.4])  # rolling axis at 0.1
    q = quaternion_from_rotation(R)
    term = wobble_damping_acceleration(q, omega, 1.5, 2.5, 0.2)
    np.testing.assert_allclose(term, _closed_form(R, omega, 1.5, 2.5, 0.2), rtol=1e-12)
    assert np.linalg.norm(term) > 0.1
    # Along the rolling axis (both ways round) and at rest: zero; gain 0: zeros.
    for yaw in (0.1, 0.1 + math.pi):
        aligned = quaternion_from_rotation(rot_z(yaw) @ rot_x(1.1))
        assert np.max(np.abs(wobble_damping_acceleration(aligned, omega, 1.5, 2.5, 0.2))) < 1e-12
    assert not np.any(wobble_damping_acceleration(q, np.zeros(3), 1.5, 2.5, 0.2))
    assert not np.any(wobble_damping_acceleration(q, omega, 0.0, 2.5, 0.2))


def test_config_default_off_and_validated():
    assert TaskSpaceConfig().wobble_damping == 0.0
    with pytest.raises(ValueError, match="TaskSpaceConfig.wobble_damping = -1.0 is invalid"):
        TaskSpaceConfig(wobble_damping=-1.0).validate()
    with pytest.raises(ValueError, match="wobble_damping"):
        TaskSpaceConfig(wobble_damping=math.inf).validate()


def test_damping_makes_the_wobble_decay_at_fast_rolling():
    """Through Drake's AutoDiff (FirstOrderTaylorApproximation of the loop with the term):
    the paper robot's sigma at 6 1/s from +0.0657 to -0.775 1/s, at 2 1/s +0.012 -> +0.014
    (the term fades out below twice stage 1's rate; README)."""
    base = ControllerConfig.for_robot(PAPER)
    on = dataclasses.replace(base, task_space=dataclasses.replace(base.task_space,
                                                                  wobble_damping=1.0))
    assert rolling_modes(PAPER, 6.0, base).least_damped.real == pytest.approx(0.0657,
                                                                              abs=5e-4)
    assert rolling_modes(PAPER, 6.0, on).least_damped.real == pytest.approx(-0.775, abs=2e-3)
    assert rolling_modes(PAPER, 2.0, on).least_damped.real == pytest.approx(0.014, abs=1e-3)


def test_linearize_at_rest_works_with_the_term_and_it_vanishes_there():
    """Drake's Linearize (AutoDiffXd) of the closed loop at rest with the term on: the term is
    of third order in the shell's rate, so the model equals the one without it."""
    from spherobot_drake.analysis import linearize_closed_loop
    base = ControllerConfig.for_robot(PAPER)
    on = dataclasses.replace(base, task_space=dataclasses.replace(base.task_space,
                                                                  wobble_damping=1.0))
    with_term = linearize_closed_loop(PAPER, on)
    without = linearize_closed_loop(PAPER, base)
    assert with_term.is_equilibrium
    np.testing.assert_allclose(with_term.A, without.A, rtol=0, atol=1e-12)
