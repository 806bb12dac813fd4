"""Tilt -> actuator angles and rates (eq. 20–28) and the PendulumAngleMapper block."""

import numpy as np
import pytest
from pydrake.autodiffutils import AutoDiffXd, ExtractGradient, InitializeAutoDiff
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from spherobot_drake.control.angle_mapper import (
    PendulumAngleMapper,
    actuator_angles_for_axis,
    actuator_angles_for_tilt,
    pendulum_axis_desired,
    pendulum_axis_from_tilt_vector,
)
from spherobot_drake.control.tilt import tilt_vector
from spherobot_drake.rotations import (
    cross3,
    quaternion_from_rotation,
    rot_x,
    rot_y,
    rot_z,
    rotation_from_quaternion,
    skew,
)
from spherobot_drake.validation import NonFiniteStateError

E_Z = np.array([0.0, 0.0, 1.0])
RNG = np.random.default_rng(20240517)


def random_rotation(rng):
    q = rng.normal(size=4)
    return rotation_from_quaternion(q / np.linalg.norm(q))


def shell_for(alpha_D, alpha_P, beta1, beta2):
    """A shell orientation for which the exact answer is (alpha_D, alpha_P)."""
    return rot_z(beta2) @ rot_x(beta1) @ rot_y(-alpha_P) @ rot_x(-alpha_D)


def rotate(R, omega, h):
    """exp([ω]× h) R (Rodrigues), ω in I."""
    angle = np.linalg.norm(omega) * h
    K = skew(omega / np.linalg.norm(omega))
    return (np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K) @ R


def state_vector(R_IS, omega, alpha):
    state = np.zeros(13)
    state[2:6] = quaternion_from_rotation(R_IS)
    state[6:8] = alpha
    state[8:11] = omega
    return state


def test_axis_closed_form():
    b1, b2 = 0.4, -2.1
    expected = [np.sin(b2) * np.sin(b1), -np.cos(b2) * np.sin(b1), np.cos(b1)]
    np.testing.assert_allclose(pendulum_axis_desired(b1, b2), expected, atol=1e-16)


def test_upright_shell_known_angles():
    # R_IS = I, tilt toward +y by β1 (β2 = 0): αD = β1, αP = 0.
    alpha, rate = actuator_angles_for_tilt(np.eye(3), np.zeros(3), 0.3, 0.0, np.zeros(2))
    np.testing.assert_allclose(alpha, [0.3, 0.0], atol=1e-15)
    np.testing.assert_allclose(rate, 0.0, atol=1e-16)
    # Tilt toward +x (β2 = −π/2): αP = −β1.
    alpha, _ = actuator_angles_for_tilt(np.eye(3), np.zeros(3), 0.3, -np.pi / 2, np.zeros(2))
    np.testing.assert_allclose(alpha, [0.0, -0.3], atol=1e-15)


def test_extraction_reproduces_pendulum_axis_random():
    worst = 0.0
    for _ in range(300):
        R_IS = random_rotation(RNG)
        beta1, beta2 = RNG.uniform(0.0, 0.6), RNG.uniform(-np.pi, np.pi)
        alpha_now = RNG.uniform(-20.0, 20.0, size=2)
        alpha, _ = actuator_angles_for_tilt(R_IS, np.zeros(3), beta1, beta2, alpha_now)
        z_from_actuators = R_IS @ rot_x(alpha[0]) @ rot_y(alpha[1]) @ E_Z
        worst = max(worst, np.max(np.abs(z_from_actuators - pendulum_axis_desired(beta1, beta2))))
        assert np.all(np.abs(alpha - alpha_now) <= np.pi + 1e-12)
    assert worst < 1e-12


@pytest.mark.parametrize("turns", [-3, 0, 1, 5])
def test_unwrapping_onto_present_branch(turns):
    R_IS = shell_for(0.1, 0.2, 0.3, 0.7)
    alpha_now = np.array([2 * np.pi * turns + 0.05, 2 * np.pi * turns - 0.02])
    alpha, _ = actuator_angles_for_tilt(R_IS, np.zeros(3), 0.3, 0.7, alpha_now)
    np.testing.assert_allclose(alpha, [2 * np.pi * turns + 0.1, 2 * np.pi * turns + 0.2],
                               atol=1e-11)


def test_no_jump_across_the_seam():
    outputs = []
    for alpha_D in np.linspace(np.pi - 0.01, np.pi + 0.01, 21):
        R_IS = shell_for(alpha_D, 0.1, 0.25, 1.0)
        alpha, _ = actuator_angles_for_tilt(R_IS, np.zeros(3), 0.25, 1.0, np.array([np.pi, 0.0]))
        outputs.append(alpha[0])
        assert alpha[0] == pytest.approx(alpha_D, abs=1e-12)
    assert np.max(np.abs(np.diff(outputs))) < 1.1e-3


def test_rates_match_central_difference():
    h = 1e-6
    worst = 0.0
    for _ in range(50):
        R_IS = random_rotation(RNG)
        omega = RNG.normal(size=3) * 3.0
        beta1, beta2 = RNG.uniform(0.0, 0.6), RNG.uniform(-np.pi, np.pi)
        alpha_now = RNG.uniform(-10.0, 10.0, size=2)
        alpha, rate = actuator_angles_for_tilt(R_IS, omega, beta1, beta2, alpha_now)
        if np.cos(alpha[1]) < 0.05:
            continue  # too near the gimbal lock for a clean finite difference
        plus, _ = actuator_angles_for_tilt(rotate(R_IS, omega, h), omega, beta1, beta2, alpha)
        minus, _ = actuator_angles_for_tilt(rotate(R_IS, omega, -h), omega, beta1, beta2, alpha)
        worst = max(worst, np.max(np.abs((plus - minus) / (2 * h) - rate)))
    assert worst < 1e-6


def test_near_gimbal_lock_rates_stay_finite():
    omega = np.array([0.3, -1.0, 2.0])
    n_dot_bound = np.linalg.norm(omega)  # |ṅ| <= |ω| |z_d|
    for margin in (1e-2, 1e-4, 1e-8, 0.0):
        R_IS = shell_for(0.4, np.pi / 2 - margin, 0.2, 0.3)
        alpha, rate = actuator_angles_for_tilt(R_IS, omega, 0.2, 0.3, np.array([0.4, 1.5]))
        assert np.all(np.isfinite(alpha)) and np.all(np.isfinite(rate))
        assert abs(rate[0]) <= n_dot_bound / 1e-3 * (1 + 1e-9)
        assert abs(rate[1]) <= n_dot_bound * (1 + 1e-9)
        assert alpha[1] == pytest.approx(np.pi / 2 - margin, abs=1e-7)


def test_exact_gimbal_lock_holds_alpha_D():
    # n = e_x exactly: αP = π/2, αD undefined -> the present αD is kept.
    R_IS = rot_y(-np.pi / 2)  # R_ISᵀ e_z = e_x
    alpha, rate = actuator_angles_for_tilt(R_IS, np.array([1.0, 2.0, 3.0]), 0.0, 0.0,
                                           np.array([7.0, 1.0]))
    np.testing.assert_allclose(alpha, [7.0, np.pi / 2], atol=1e-12)
    assert np.all(np.isfinite(rate)) and rate[0] == 0.0


# --- the block --------------------------------------------------------------------------
def fixed_context(system, tilt, state):
    """Context with the polar tilt ``(β1, β2)`` fed as the block's tilt vector."""
    context = system.CreateDefaultContext()
    system.GetInputPort("tilt_vector").FixValue(context, tilt_vector(*tilt))
    system.GetInputPort("state").FixValue(context, state)
    return context


def test_block_ports_and_values():
    mapper = PendulumAngleMapper(mode="paper")
    assert [mapper.get_input_port(i).get_name() for i in range(2)] == ["tilt_vector", "state"]
    assert [mapper.get_input_port(i).size() for i in range(2)] == [2, 13]
    assert [mapper.get_output_port(i).get_name() for i in range(4)] == [
        "alpha_desired", "alpha_rate_desired", "alpha_acceleration_desired", "pointing_error"]
    assert [mapper.get_output_port(i).size() for i in range(4)] == [2, 2, 2, 1]
    assert mapper.num_continuous_states() == 0 and mapper.HasAnyDirectFeedthrough()
    R_IS = random_rotation(RNG)
    omega, alpha_now = np.array([0.5, -0.2, 0.1]), np.array([12.0, -0.3])
    context = fixed_context(mapper, [0.35, 2.0], state_vector(R_IS, omega, alpha_now))
    alpha, rate = actuator_angles_for_tilt(R_IS, omega, 0.35, 2.0, alpha_now)
    np.testing.assert_allclose(mapper.GetOutputPort("alpha_desired").Eval(context), alpha,
                               atol=1e-13)
    np.testing.assert_allclose(mapper.GetOutputPort("alpha_rate_desired").Eval(context), rate,
                               atol=1e-13)


def test_block_zero_tilt_upright_is_zero():
    mapper = PendulumAngleMapper(mode="paper")
    context = fixed_context(mapper, [0.0, -np.pi / 2], state_vector(np.eye(3), np.zeros(3),
                                                                    np.zeros(2)))
    np.testing.assert_allclose(mapper.GetOutputPort("alpha_desired").Eval(context), 0.0,
                               atol=1e-15)


def test_block_autodiff_agrees_and_differentiates():
    mapper = PendulumAngleMapper(gimbal_lock_guard=2e-3, mode="paper")
    mapper_ad = mapper.ToAutoDiffXd()
    assert mapper_ad.gimbal_lock_guard == 2e-3
    R_IS = random_rotation(RNG)
    omega, alpha_now = np.array([0.5, -0.2, 0.1]), np.array([1.0, 0.2])
    state = state_vector(R_IS, omega, alpha_now)
    context = fixed_context(mapper, [0.3, 0.4], state)
    context_ad = mapper_ad.CreateDefaultContext()
    tilt0 = tilt_vector(0.3, 0.4)
    tilt_ad = InitializeAutoDiff(tilt0).reshape(-1)
    mapper_ad.GetInputPort("tilt_vector").FixValue(context_ad, tilt_ad)
    mapper_ad.GetInputPort("state").FixValue(context_ad, [AutoDiffXd(s) for s in state])
    for name in ("alpha_desired", "alpha_rate_desired"):
        value_ad = mapper_ad.GetOutputPort(name).Eval(context_ad)
        np.testing.assert_allclose([v.value() for v in value_ad],
                                   mapper.GetOutputPort(name).Eval(context), atol=1e-15)
    # d alpha_desired / d tilt vector against a central difference of the float function.
    gradient = ExtractGradient(mapper_ad.GetOutputPort("alpha_desired").Eval(context_ad))
    h = 1e-6

    def alpha_of(t):
        return actuator_angles_for_axis(R_IS, omega, pendulum_axis_from_tilt_vector(t),
                                        alpha_now)[0]

    for j in range(2):
        step = np.zeros(2)
        step[j] = h
        np.testing.assert_allclose(gradient[:, j],
                                   (alpha_of(tilt0 + step) - alpha_of(tilt0 - step)) / (2 * h),
                                   atol=1e-8)


def test_tilt_vector_axis_equals_the_polar_one_and_is_smooth_at_zero():
    for beta1 in (0.0, 1e-9, 1e-5, 0.01, 0.3, 1.2):
        for beta2 in np.linspace(-np.pi, np.pi, 7):
            np.testing.assert_allclose(
                pendulum_axis_from_tilt_vector(tilt_vector(beta1, beta2)),
                pendulum_axis_desired(beta1, beta2), atol=1e-15)
    # At zero tilt the axis' derivative is exact: z_d ≈ (−t_x, −t_y, 1 − |t|²/2).
    axis = pendulum_axis_from_tilt_vector(InitializeAutoDiff(np.zeros(2)).reshape(-1))
    np.testing.assert_array_equal(ExtractGradient(axis), [[-1, 0], [0, -1], [0, 0]])


def test_block_rejects_nan_and_bad_guard():
    mapper = PendulumAngleMapper(mode="paper")
    context = fixed_context(mapper, [np.nan, 0.0], state_vector(np.eye(3), np.zeros(3),
                                                                np.zeros(2)))
    with pytest.raises(NonFiniteStateError, match="tilt"):
        mapper.GetOutputPort("alpha_desired").Eval(context)
    state = state_vector(np.eye(3), np.zeros(3), np.zeros(2))
    state[9] = np.nan
    context = fixed_context(mapper, [0.1, 0.0], state)
    with pytest.raises(NonFiniteStateError, match="state"):
        mapper.GetOutputPort("alpha_rate_desired").Eval(context)
    for bad in (0.0, -1e-3, 1.0, np.nan):
        with pytest.raises(ValueError, match="gimbal_lock_guard"):
            PendulumAngleMapper(gimbal_lock_guard=bad)


def test_block_in_a_diagram_converts():
    builder = DiagramBuilder()
    mapper = builder.AddNamedSystem("mapper", PendulumAngleMapper(mode="paper"))
    tilt = builder.AddSystem(ConstantVectorSource(tilt_vector(0.2, 0.1)))
    state = builder.AddSystem(ConstantVectorSource(state_vector(np.eye(3), np.zeros(3),
                                                                np.zeros(2))))
    builder.Connect(tilt.get_output_port(), mapper.GetInputPort("tilt_vector"))
    builder.Connect(state.get_output_port(), mapper.GetInputPort("state"))
    builder.ExportOutput(mapper.GetOutputPort("alpha_desired"), "alpha_desired")
    diagram = builder.Build()
    diagram_ad = diagram.ToAutoDiffXd()
    value = diagram_ad.GetOutputPort("alpha_desired").Eval(diagram_ad.CreateDefaultContext())
    expected = actuator_angles_for_tilt(np.eye(3), np.zeros(3), 0.2, 0.1, np.zeros(2))[0]
    np.testing.assert_allclose([v.value() for v in value], expected, atol=1e-15)


def test_cross3_consistency_of_rate_formula():
    # ṅ = −R_ISᵀ (ω × z_d): for ω parallel to z_d the pendulum axis does not move in S.
    z_d = pendulum_axis_desired(0.3, 0.5)
    _, rate = actuator_angles_for_tilt(random_rotation(RNG), 2.0 * z_d, 0.3, 0.5, np.zeros(2))
    assert np.max(np.abs(cross3(2.0 * z_d, z_d))) < 1e-15
    np.testing.assert_allclose(rate, 0.0, atol=1e-14)


@pytest.mark.parametrize("sample_period", [0.0, 1e-3])
def test_state_output_is_alpha_desired_and_rate_and_stage_2_reads_it_through_a_split(
        sample_period):
    """The robust mapper's ``angle_mapper_state`` (Drake's state port) equals its
    ``alpha_desired`` and ``alpha_rate_desired`` outputs; in the loop stage 2 is fed from it
    (``closed_loop.connect_loop``), the paper mode's outputs directly."""
    from spherobot_drake.closed_loop import connect_loop
    from spherobot_drake.control.pfl import PflController
    from spherobot_drake.control.task_space import TaskSpaceConfig, TaskSpaceController
    from spherobot_drake.plant import SphericalRobotPlant
    from spherobot_drake.references import CircleReference

    mapper = PendulumAngleMapper(sample_period=sample_period)
    context = mapper.CreateDefaultContext()
    values = np.array([0.3, -1.2, 4.0, -0.5])
    if sample_period:
        context.SetDiscreteState(values)
    else:
        context.SetContinuousState(values)
    np.testing.assert_array_equal(mapper.GetOutputPort("angle_mapper_state").Eval(context),
                                  values)
    np.testing.assert_array_equal(mapper.GetOutputPort("alpha_desired").Eval(context),
                                  values[:2])
    np.testing.assert_array_equal(mapper.GetOutputPort("alpha_rate_desired").Eval(context),
                                  values[2:])
    assert not PendulumAngleMapper(mode="paper").HasOutputPort("angle_mapper_state")
    for mode, split in (("robust", True), ("paper", False)):
        builder = DiagramBuilder()
        plant = builder.AddNamedSystem("plant", SphericalRobotPlant())
        blocks = {"reference": CircleReference(),
                  "task_space": TaskSpaceController(TaskSpaceConfig(mode="trajectory")),
                  "angle_mapper": PendulumAngleMapper(mode=mode),
                  "actuator_controller": PflController()}
        for name, system in blocks.items():
            builder.AddNamedSystem(name, system)
        connect_loop(builder, plant, plant.GetOutputPort("state"), **blocks)
        diagram = builder.Build()
        assert diagram.HasSubsystemNamed("angle_mapper_state_split") == split
        root = diagram.CreateDefaultContext()
        if split:
            diagram.GetMutableSubsystemContext(blocks["angle_mapper"], root) \
                .SetContinuousState(values)
        stage2 = blocks["actuator_controller"]
        stage2_context = stage2.GetMyContextFromRoot(root)
        mapper_context = blocks["angle_mapper"].GetMyContextFromRoot(root)
        for port in ("alpha_desired", "alpha_rate_desired"):
            np.testing.assert_array_equal(
                stage2.GetInputPort(port).Eval(stage2_context),
                blocks["angle_mapper"].GetOutputPort(port).Eval(mapper_context))
