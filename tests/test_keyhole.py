"""Issue 12: the singularity-robust β → α stage, the well-damped inner loop, the keyhole."""

import dataclasses

import numpy as np
import pytest

from spherobot_drake.analysis.linearization import linearize_closed_loop
from spherobot_drake.closed_loop import simulate
from spherobot_drake.control.angle_mapper import PendulumAngleMapper
from spherobot_drake.control.pointing import AngleMapperConfig, pointing_law
from spherobot_drake.control.tilt import tilt_vector
from spherobot_drake.rotations import quaternion_from_rotation, rot_y
from spherobot_drake.scenarios import ControllerConfig


def _state(R_IS, omega, alpha, alpha_dot=(0.0, 0.0)):
    x = np.zeros(13)
    x[2:6] = quaternion_from_rotation(R_IS)
    x[6:8], x[8:11], x[11:13] = alpha, omega, alpha_dot
    return x


def test_robust_mapper_ports_state_and_feedthrough():
    mapper = PendulumAngleMapper()
    assert mapper.num_continuous_states() == 4
    context = mapper.CreateDefaultContext()
    context.SetContinuousState([0.3, -0.2, 1.0, -2.0])
    mapper.GetInputPort("tilt_vector").FixValue(context, tilt_vector(0.2, 0.4))
    mapper.GetInputPort("state").FixValue(context, _state(np.eye(3), [0.5, 0.1, 0.0],
                                                          [0.0, 0.0]))
    np.testing.assert_array_equal(mapper.GetOutputPort("alpha_desired").Eval(context),
                                  [0.3, -0.2])
    np.testing.assert_array_equal(mapper.GetOutputPort("alpha_rate_desired").Eval(context),
                                  [1.0, -2.0])
    # α_d and α̇_d are the state (no feedthrough); α̈_d is the state's own derivative.
    ports = {mapper.get_output_port(i).get_name(): i for i in range(4)}
    for name in ("alpha_desired", "alpha_rate_desired"):
        assert not any(mapper.HasDirectFeedthrough(j, ports[name]) for j in range(2))
    derivative = mapper.EvalTimeDerivatives(context).CopyToVector()
    np.testing.assert_array_equal(derivative[2:4], mapper.GetOutputPort(
        "alpha_acceleration_desired").Eval(context))
    np.testing.assert_array_equal(derivative[0:2], [1.0, -2.0])


def test_pointing_law_is_exact_inverse_away_from_keyhole_and_bounded_at_it():
    config = AngleMapperConfig().validate()
    # Away from the keyhole, with α_d on the target and α̇_d = α̇_ref: α̇_ref = J⁻¹ ṅ_d.
    R_IS, omega, z_d = np.eye(3), [0.0, 0.6, 0.0], [0.0, 0.0, 1.0]
    law = pointing_law(R_IS.tolist(), omega, z_d, [0.0, 0.0], [0.0, 0.0], config)
    assert law.pointing_error == pytest.approx(0.0, abs=1e-15)
    # Shell turning about y at 0.6 rad/s: the pendulum must turn at −0.6 rad/s about y.
    np.testing.assert_allclose(law.alpha_rate_reference, [0.0, -0.6], atol=1e-15)
    # At the keyhole (spar axis vertical) a sideways target motion would need an infinite αD
    # rate; the damped rate stays at most |w| / (2 λ0) and below the rate limit.
    R_IS = rot_y(-np.pi / 2)    # shell x axis points up
    law = pointing_law(R_IS.tolist(), [0.0, 0.0, 0.0], [0.0, 0.0, 1.0],
                       [0.0, np.pi / 2 - 1e-4], [0.0, 0.0], config)
    assert law.singular_value < 1e-3
    big = pointing_law(R_IS.tolist(), [5.0, 0.0, 0.0], [0.0, 0.0, 1.0],
                       [0.0, np.pi / 2 - 1e-4], [0.0, 0.0], config)
    assert np.all(np.abs(big.alpha_rate_reference) <= config.rate_limit)
    assert np.all(np.abs(big.alpha_acceleration) <= config.acceleration_limit)


@pytest.mark.parametrize("operating_point", ["rest", "tilt"])
def test_every_fast_closed_loop_mode_is_well_damped(operating_point):
    model = linearize_closed_loop(operating_point=operating_point)
    fast = [v for v in model.eigenvalues if abs(v) > 5.0]
    assert len(fast) >= 8
    assert min(-v.real / abs(v) for v in fast) >= 0.6
    paper = ControllerConfig()
    paper.angle_mapper = dataclasses.replace(paper.angle_mapper, mode="paper")
    old = linearize_closed_loop(controller=paper, operating_point=operating_point)
    # The paper's stateless extraction: ζ ≈ 0.23–0.30 at ~51 rad/s (issue 12).
    assert min(-v.real / abs(v) for v in old.eigenvalues if abs(v) > 5.0) < 0.35


@pytest.mark.slow
def test_gimbal_lock_scenario_goes_through_the_keyhole():
    result = simulate("gimbal_lock", duration=60.0)
    assert result.completed, result.message
    alpha_P = result.alpha[:, 1]
    # About 9 m at 0.15 m/s: αP turns with the shell (r = 0.2 m), many keyhole passes.
    assert result.position[-1, 0] == pytest.approx(0.15 * 60.0, abs=0.25)
    assert np.max(np.abs(alpha_P)) > 10 * np.pi
    steady = result.t >= 3.0
    assert np.max(np.abs(result.velocity[steady, 0] - 0.15)) <= 0.01
    assert np.max(np.abs(result.position[:, 1])) <= 0.02
    assert np.max(result.peak_torque_demanded) <= 10.0
    assert max(result.saturation["tau_D"], result.saturation["tau_P"]) <= 0.01 * 60.0
