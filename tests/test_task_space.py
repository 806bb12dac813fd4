"""TaskSpaceController (stage 1, eq. 17–19): laws, tilt, anti-windup, scalar conversion."""

import dataclasses

import numpy as np
import pytest
from pydrake.autodiffutils import AutoDiffXd, ExtractGradient, InitializeAutoDiff
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from spherobot_drake.control.angle_mapper import PendulumAngleMapper
from spherobot_drake.control.task_space import (
    TaskSpaceConfig,
    TaskSpaceController,
    setpoint_acceleration,
)
from spherobot_drake.control.tilt import tilt_acceleration, tilt_for_acceleration
from spherobot_drake.params import RobotParams
from spherobot_drake.references import CircleReference
from spherobot_drake.validation import NonFiniteStateError

PARAMS = RobotParams()
R = PARAMS.radius


def plant_state(position=(0.0, 0.0), velocity=(0.0, 0.0)):
    state = np.zeros(13)
    state[0:2] = position
    state[2] = 1.0
    state[8] = -velocity[1] / R   # ẏ = −r ω_x
    state[9] = velocity[0] / R    # ẋ = r ω_y
    return state


def make(config, reference, state, params=PARAMS):
    controller = TaskSpaceController(config, params)
    context = controller.CreateDefaultContext()
    controller.GetInputPort("reference").FixValue(context, reference)
    controller.GetInputPort("state").FixValue(context, state)
    return controller, context


def outputs(controller, context):
    return (controller.GetOutputPort("tilt").Eval(context),
            controller.GetOutputPort("acceleration_desired").Eval(context))


def test_config_defaults_yaml_and_validation():
    config = TaskSpaceConfig()
    assert (config.mode, config.damping_ratio, config.natural_frequency, config.max_tilt,
            config.max_speed, config.velocity_derivative_gain) == (
        "trajectory", 1.0, 2.0, 0.5, 0.3, 0.0)
    loaded = yaml_load_typed(schema=TaskSpaceConfig,
                             data="mode: velocity\nnatural_frequency: 1.5\n")
    assert loaded == dataclasses.replace(config, mode="velocity", natural_frequency=1.5)
    assert yaml_load_typed(schema=TaskSpaceConfig, data=yaml_dump_typed(loaded)) == loaded
    bad = {"mode": "direction", "damping_ratio": 0.0, "natural_frequency": -1.0,
           "max_tilt": 0.0, "max_speed": np.inf, "velocity_derivative_gain": -0.1,
           "derivative_filter_time_constant": 0.0}
    for field, value in bad.items():
        with pytest.raises(ValueError, match=field):
            TaskSpaceController(dataclasses.replace(config, **{field: value}), PARAMS)
    with pytest.raises(ValueError, match="max_tilt"):
        TaskSpaceConfig(max_tilt=2.0).validate()
    assert config.anti_windup_band == 0.05
    for band in (-0.01, 1.5, np.nan):
        with pytest.raises(ValueError, match="anti_windup_band"):
            TaskSpaceConfig(anti_windup_band=band).validate()
    with pytest.raises(ValueError, match=r"0 <= anti_windup_band <= 1"):
        TaskSpaceConfig(anti_windup_band=1.5).validate()


def test_ports():
    controller = TaskSpaceController(TaskSpaceConfig(), PARAMS)
    assert [(controller.get_input_port(i).get_name(), controller.get_input_port(i).size())
            for i in range(2)] == [("reference", 6), ("state", 13)]
    assert [(controller.get_output_port(i).get_name(), controller.get_output_port(i).size())
            for i in range(3)] == [("tilt", 2), ("tilt_vector", 2), ("acceleration_desired", 2)]
    assert controller.num_continuous_states() == 0
    assert controller.HasAnyDirectFeedthrough()
    velocity = TaskSpaceController(TaskSpaceConfig(mode="velocity"), PARAMS)
    assert velocity.num_continuous_states() == 2
    with_d = TaskSpaceController(TaskSpaceConfig(mode="velocity",
                                                 velocity_derivative_gain=0.3), PARAMS)
    assert with_d.num_continuous_states() == 4


@pytest.mark.parametrize("mode", ["trajectory", "setpoint", "velocity"])
def test_zero_error_gives_zero_tilt(mode):
    reference = np.r_[0.4, -0.3, 0.0, 0.0, 0.0, 0.0]
    controller, context = make(TaskSpaceConfig(mode=mode), reference,
                               plant_state(position=(0.4, -0.3)))
    tilt, accel = outputs(controller, context)
    np.testing.assert_array_equal(accel, [0.0, 0.0])
    assert tilt[0] == 0.0


def test_trajectory_law_eq19_and_exact_tilt():
    config = TaskSpaceConfig(mode="trajectory", damping_ratio=0.8, natural_frequency=1.5)
    kp, kd = 2.25, 2.4
    reference = np.r_[0.3, 0.1, 0.1, 0.0, 0.02, -0.01]
    position, velocity = np.array([0.1, -0.2]), np.array([0.05, 0.02])
    controller, context = make(config, reference, plant_state(position, velocity))
    tilt, accel = outputs(controller, context)
    expected = reference[4:6] + kd * (reference[2:4] - velocity) + kp * (reference[0:2] - position)
    np.testing.assert_allclose(accel, expected, rtol=0, atol=1e-15)
    np.testing.assert_allclose(expected, [0.02 + 2.4 * 0.05 + 2.25 * 0.2,
                                          -0.01 - 2.4 * 0.02 + 2.25 * 0.3], atol=1e-15)
    assert tilt_acceleration(PARAMS, tilt[0]) == pytest.approx(np.hypot(*expected), rel=1e-12)
    assert tilt[1] == pytest.approx(np.arctan2(expected[1], expected[0]) - np.pi / 2, abs=1e-15)


def test_saturation_keeps_direction():
    config = TaskSpaceConfig(mode="trajectory", max_tilt=0.4, natural_frequency=1.0)
    reference = np.r_[-3.0, 4.0, 0.0, 0.0, 0.0, 0.0]
    controller, context = make(config, reference, plant_state())
    tilt, accel = outputs(controller, context)
    np.testing.assert_allclose(accel, [-3.0, 4.0], atol=1e-15)   # Kp = 1, unsaturated a_d
    assert tilt[0] == 0.4
    assert tilt[1] == pytest.approx(np.arctan2(4.0, -3.0) - np.pi / 2, abs=1e-15)


def test_setpoint_far_cruises_at_max_speed_near_is_pd():
    config = TaskSpaceConfig(mode="setpoint", max_speed=0.25, damping_ratio=1.0,
                             natural_frequency=2.0)
    kp, kd = 4.0, 4.0
    velocity = np.array([0.1, 0.0])
    # Far: Kp/Kd |e| = 5 m/s > 0.25 -> speed command 0.25 m/s toward the target.
    reference = np.r_[3.0, 4.0, 9.0, 9.0, 9.0, 9.0]    # v_ref, a_ref ignored
    controller, context = make(config, reference, plant_state((0.0, 0.0), velocity))
    _, accel = outputs(controller, context)
    np.testing.assert_allclose(accel, kd * (0.25 * np.array([0.6, 0.8]) - velocity), atol=1e-15)
    # Near: plain PD, a_d = Kp e − Kd v.
    reference = np.r_[0.02, -0.01, 0.0, 0.0, 0.0, 0.0]
    controller, context = make(config, reference, plant_state((0.0, 0.0), velocity))
    _, accel = outputs(controller, context)
    np.testing.assert_allclose(accel, kp * np.array([0.02, -0.01]) - kd * velocity, atol=1e-15)
    np.testing.assert_allclose(setpoint_acceleration(np.zeros(2), np.zeros(2), velocity,
                                                     kp, kd, 0.25), -kd * velocity)


def test_velocity_law_with_integral_state():
    config = TaskSpaceConfig(mode="velocity", damping_ratio=0.7, natural_frequency=1.2,
                             velocity_setpoint_weight=1.0)
    kp, ki = 2 * 0.7 * 1.2, 1.44
    reference = np.r_[0.0, 0.0, 0.15, 0.15, 0.01, 0.0]
    velocity = np.array([0.05, 0.1])
    controller, context = make(config, reference, plant_state((5.0, 5.0), velocity))
    context.SetContinuousState([0.02, -0.03])
    _, accel = outputs(controller, context)
    error = reference[2:4] - velocity
    np.testing.assert_allclose(accel, reference[4:6] + kp * error + ki * np.array([0.02, -0.03]),
                               atol=1e-15)
    derivatives = controller.EvalTimeDerivatives(context).CopyToVector()
    np.testing.assert_allclose(derivatives, error, atol=1e-16)
    assert np.allclose(controller.integral_state(context), [0.02, -0.03])
    # Setpoint weight b: the proportional term acts on b v_ref − v (b = 0.25 here).
    weighted = TaskSpaceConfig(mode="velocity", damping_ratio=0.7, natural_frequency=1.2,
                               velocity_setpoint_weight=0.25)
    controller, context = make(weighted, reference, plant_state((5.0, 5.0), velocity))
    context.SetContinuousState([0.02, -0.03])
    _, accel = outputs(controller, context)
    np.testing.assert_allclose(accel, reference[4:6] + kp * (0.25 * reference[2:4] - velocity)
                               + ki * np.array([0.02, -0.03]), atol=1e-15)
    with pytest.raises(ValueError, match="velocity_setpoint_weight"):
        TaskSpaceConfig(mode="velocity", velocity_setpoint_weight=1.5).validate()


def test_velocity_derivative_term_uses_filtered_acceleration():
    config = TaskSpaceConfig(mode="velocity", velocity_derivative_gain=0.5,
                             derivative_filter_time_constant=0.1, velocity_setpoint_weight=1.0,
                             natural_frequency=1.0)
    reference = np.r_[0.0, 0.0, 0.2, 0.0, 0.03, 0.0]
    velocity = np.array([0.1, 0.0])
    controller, context = make(config, reference, plant_state(velocity=velocity))
    context.SetContinuousState([0.0, 0.0, 0.08, 0.0])   # filter state z
    _, accel = outputs(controller, context)
    accel_estimate = (0.1 - 0.08) / 0.1
    kp = 2.0
    expected_x = 0.03 + kp * 0.1 + 0.5 * (0.03 - accel_estimate)
    np.testing.assert_allclose(accel, [expected_x, 0.0], atol=1e-15)
    np.testing.assert_allclose(controller.EvalTimeDerivatives(context).CopyToVector(),
                               [0.1, 0.0, accel_estimate, 0.0], atol=1e-15)


PI_ON_ERROR = TaskSpaceConfig(mode="velocity", velocity_setpoint_weight=1.0,
                              natural_frequency=1.0)


def simulate_integrator(reference, velocity, duration, initial=(0.0, 0.0),
                        config=PI_ON_ERROR):
    controller, context = make(config, reference,
                               plant_state(velocity=velocity))
    context.SetContinuousState(initial)
    simulator = Simulator(controller, context)
    simulator.get_mutable_integrator().set_target_accuracy(1e-8)
    simulator.AdvanceTo(duration)
    return controller, context


def test_integrator_unsaturated_grows_linearly():
    reference = np.r_[0.0, 0.0, 0.15, 0.15, 0.0, 0.0]
    _, context = simulate_integrator(reference, (0.0, 0.0), 2.0)
    np.testing.assert_allclose(context.get_continuous_state_vector().CopyToVector(),
                               [0.3, 0.3], atol=1e-10)


@pytest.mark.parametrize("band", [0.0, 0.05, 0.2])
def test_anti_windup_stops_integration_at_the_tilt_limit(band):
    # e = (0.5, 0): a_d = Kp e + Ki ξ = 1 + ξ (Kp = 2, Ki = 1) reaches a_max = a(max_tilt)
    # = 1.43 m/s² at t1 = 0.86 s. Past it ȧ = Ki w e = 0.5 (1 + δ − a/a_max)/δ: a tends to
    # (1 + δ) a_max with time constant T = δ a_max / 0.5 [s] (δ = 0: it stops at a_max),
    # instead of growing to 2.5 by t = 3 s.
    reference = np.r_[0.0, 0.0, 0.5, 0.0, 0.0, 0.0]
    config = dataclasses.replace(PI_ON_ERROR, anti_windup_band=band)
    controller, context = simulate_integrator(reference, (0.0, 0.0), 3.0, config=config)
    a_max = tilt_acceleration(PARAMS, 0.5)
    t1 = (a_max - 1.0) / 0.5
    fade = band * a_max * np.exp(-(3.0 - t1) / (band * a_max / 0.5)) if band else 0.0
    xi = context.get_continuous_state_vector().CopyToVector()
    assert xi[0] == pytest.approx((1.0 + band) * a_max - fade - 1.0, abs=1e-6)
    assert xi[1] == 0.0
    tilt, _ = outputs(controller, context)
    assert tilt[0] == pytest.approx(0.5, abs=1e-6)
    # Saturated and error pushing further: ξ̇ = 0. Error reversed: it unwinds at once.
    controller, context = make(config, reference, plant_state())
    context.SetContinuousState([2.0, 0.0])
    assert tilt_for_acceleration(PARAMS, 3.0, 0.5).saturated
    np.testing.assert_array_equal(controller.EvalTimeDerivatives(context).CopyToVector(), 0.0)
    controller.GetInputPort("reference").FixValue(context, np.r_[0.0, 0.0, -0.2, 0.0, 0, 0])
    np.testing.assert_allclose(controller.EvalTimeDerivatives(context).CopyToVector(),
                               [-0.2, 0.0], atol=1e-16)


@pytest.mark.parametrize("mode", ["trajectory", "setpoint", "velocity"])
def test_autodiff_agrees_with_float(mode):
    config = TaskSpaceConfig(mode=mode, damping_ratio=0.9, natural_frequency=1.3,
                             velocity_derivative_gain=0.2)
    reference = np.r_[0.3, 0.1, 0.1, 0.05, 0.02, -0.01]
    state = plant_state((0.1, -0.2), (0.05, 0.02))
    controller, context = make(config, reference, state)
    controller_ad = controller.ToAutoDiffXd()
    assert controller_ad.config == config and controller_ad.params == PARAMS
    context_ad = controller_ad.CreateDefaultContext()
    if controller.num_continuous_states():
        xc = 0.01 * np.arange(1, controller.num_continuous_states() + 1)
        context.SetContinuousState(xc)
        context_ad.SetContinuousState([AutoDiffXd(v) for v in xc])
    reference_ad = InitializeAutoDiff(reference).reshape(-1)
    controller_ad.GetInputPort("reference").FixValue(context_ad, reference_ad)
    controller_ad.GetInputPort("state").FixValue(context_ad, [AutoDiffXd(s) for s in state])
    for name in ("tilt", "acceleration_desired"):
        value_ad = controller_ad.GetOutputPort(name).Eval(context_ad)
        np.testing.assert_allclose([v.value() for v in value_ad],
                                   controller.GetOutputPort(name).Eval(context), atol=1e-15)
    # d beta / d reference against a central difference of the float block.
    gradient = ExtractGradient(controller_ad.GetOutputPort("tilt").Eval(context_ad))
    h = 1e-6
    for j in range(6):
        step = np.zeros(6)
        step[j] = h
        controller.GetInputPort("reference").FixValue(context, reference + step)
        plus = controller.GetOutputPort("tilt").Eval(context).copy()
        controller.GetInputPort("reference").FixValue(context, reference - step)
        minus = controller.GetOutputPort("tilt").Eval(context).copy()
        np.testing.assert_allclose(gradient[:, j], (plus - minus) / (2 * h), atol=1e-7)


def test_nan_input_raises():
    reference = np.r_[0.0, np.nan, 0.0, 0.0, 0.0, 0.0]
    controller, context = make(TaskSpaceConfig(), reference, plant_state())
    with pytest.raises(NonFiniteStateError, match="p_ref_y"):
        controller.GetOutputPort("tilt").Eval(context)
    state = plant_state()
    state[8] = np.inf
    controller, context = make(TaskSpaceConfig(mode="velocity"), np.zeros(6), state)
    with pytest.raises(NonFiniteStateError, match="state"):
        controller.EvalTimeDerivatives(context)


def test_stage_one_diagram_builds_and_converts():
    builder = DiagramBuilder()
    reference = builder.AddNamedSystem("reference", CircleReference(2.0, 0.05))
    controller = builder.AddNamedSystem("task_space",
                                        TaskSpaceController(
                                            TaskSpaceConfig(natural_frequency=1.0), PARAMS))
    mapper = builder.AddNamedSystem("angle_mapper", PendulumAngleMapper(mode="paper"))
    builder.Connect(reference.GetOutputPort("reference"), controller.GetInputPort("reference"))
    builder.Connect(controller.GetOutputPort("tilt_vector"), mapper.GetInputPort("tilt_vector"))
    builder.ExportInput(controller.GetInputPort("state"), "state")
    builder.ConnectInput("state", mapper.GetInputPort("state"))
    builder.ExportOutput(mapper.GetOutputPort("alpha_desired"), "alpha_desired")
    diagram = builder.Build()
    diagram_ad = diagram.ToAutoDiffXd()
    context = diagram.CreateDefaultContext()
    diagram.GetInputPort("state").FixValue(context, plant_state())
    alpha = diagram.GetOutputPort("alpha_desired").Eval(context)
    # t = 0: p_ref = (2, 0), v_ref = (0, 2πfR), a_ref = (−(2πf)² R, 0); robot at rest at the
    # origin, Kp = 1, Kd = 2: a_d saturates the tilt (|a_d| > 1.43 m/s²).
    omega = 2 * np.pi * 0.05
    a_d = np.array([2.0 - omega ** 2 * 2.0, 2.0 * omega * 2.0])
    beta2 = np.arctan2(a_d[1], a_d[0]) - np.pi / 2
    # Upright shell: n = z_d = (sin β2 sin β1, −cos β2 sin β1, cos β1) = Rx(αD) Ry(αP) e_z.
    n = [np.sin(beta2) * np.sin(0.5), -np.cos(beta2) * np.sin(0.5), np.cos(0.5)]
    expected = [np.arctan2(-n[1], n[2]), np.arcsin(n[0])]
    np.testing.assert_allclose(alpha, expected, atol=1e-14)
    context_ad = diagram_ad.CreateDefaultContext()
    diagram_ad.GetInputPort("state").FixValue(context_ad, [AutoDiffXd(s) for s in plant_state()])
    value_ad = diagram_ad.GetOutputPort("alpha_desired").Eval(context_ad)
    np.testing.assert_allclose([v.value() for v in value_ad], alpha, atol=1e-15)
