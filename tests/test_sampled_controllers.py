"""Controller states sampled with a discrete plant (``control/sampled_state.py``)."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.autodiffutils import ExtractValue
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from spherobot_drake import closed_loop
from spherobot_drake.closed_loop import build_closed_loop, controller_with_mode, make_reference
from spherobot_drake.contact_plant import ContactPlantConfig
from spherobot_drake.control import pointing
from spherobot_drake.control.angle_mapper import PendulumAngleMapper
from spherobot_drake.control.state_predictor import StatePredictor
from spherobot_drake.control.task_space import TaskSpaceConfig, TaskSpaceController
from spherobot_drake.params import RobotParams
from spherobot_drake.plants import PlantConfig, make_plant
from spherobot_drake.rotations import quaternion_from_rotation, rotation_from_euler_xyz
from spherobot_drake.scenarios import named_scenario
from spherobot_drake.sensors import SensorConfig
from spherobot_drake.simulation import simulate

PERIOD = 2e-3


def _state(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    state = np.zeros(13)
    state[0:2] = rng.uniform(-1, 1, 2)
    state[2:6] = quaternion_from_rotation(rotation_from_euler_xyz(*rng.uniform(-1, 1, 3)))
    state[6:8] = rng.uniform(-1, 1, 2)
    state[8:13] = rng.uniform(-2, 2, 5)
    return state


def _one_sample(continuous, sampled, inputs: dict, z0) -> tuple[np.ndarray, np.ndarray]:
    """``(z after one sample of the sampled block, z0 + h ż of the continuous block)`` at the
    same fixed inputs and state ``z0``."""
    expected_context = continuous.CreateDefaultContext()
    for name, value in inputs.items():
        continuous.GetInputPort(name).FixValue(expected_context, value)
    expected_context.SetContinuousState(z0)
    rates = continuous.EvalTimeDerivatives(expected_context).CopyToVector()
    simulator = Simulator(sampled)
    context = simulator.get_mutable_context()
    for name, value in inputs.items():
        sampled.GetInputPort(name).FixValue(context, value)
    simulator.Initialize()
    context.SetDiscreteState(0, z0)
    simulator.AdvanceTo(0.5 * PERIOD)  # the update at t = 0 only
    return context.get_discrete_state(0).CopyToVector(), z0 + PERIOD * rates


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_a_sample_is_one_forward_euler_step_of_the_blocks_own_rates(seed):
    state, rng = _state(seed), np.random.default_rng(seed)
    mapper_inputs = {"tilt_vector": rng.uniform(-0.4, 0.4, 2), "state": state}
    z0 = np.r_[state[6:8] + rng.normal(scale=0.1, size=2), rng.normal(size=2)]
    options = dict(params=RobotParams(), torque_limits=(5.0, 5.0), max_tilt=0.5)
    after, expected = _one_sample(PendulumAngleMapper(**options),
                                  PendulumAngleMapper(**options, sample_period=PERIOD),
                                  mapper_inputs, z0)
    np.testing.assert_allclose(after, expected, rtol=0, atol=1e-14)
    assert np.max(np.abs(after - z0)) > 1e-4  # the update did something
    config = TaskSpaceConfig(mode="velocity", velocity_derivative_gain=0.05)
    task_inputs = {"reference": np.r_[0.0, 0.0, rng.normal(size=4)], "state": state}
    z0 = rng.normal(scale=0.1, size=4)
    after, expected = _one_sample(TaskSpaceController(config), TaskSpaceController(
        config, sample_period=PERIOD), task_inputs, z0)
    np.testing.assert_allclose(after, expected, rtol=0, atol=1e-14)
    sampled = TaskSpaceController(config, sample_period=PERIOD)
    assert sampled.num_continuous_states() == 0
    assert sampled.ToAutoDiffXd().sample_period == PERIOD


def test_a_sample_under_autodiff_equals_the_double_one():
    """The double update advances ``z`` in Drake's buffer in place; AutoDiffXd entries cannot
    be referenced from numpy, so the converted block writes a new value: both the same."""
    state, rng = _state(4), np.random.default_rng(4)
    options = dict(params=RobotParams(), torque_limits=(5.0, 5.0), max_tilt=0.5,
                   sample_period=PERIOD)
    mapper = PendulumAngleMapper(**options)
    z0 = np.r_[state[6:8] + rng.normal(scale=0.1, size=2), rng.normal(size=2)]
    tilt = rng.uniform(-0.4, 0.4, 2)
    updates = []
    for system in (mapper, mapper.ToAutoDiffXd()):
        context = system.CreateDefaultContext()
        system.GetInputPort("tilt_vector").FixValue(context, tilt)
        system.GetInputPort("state").FixValue(context, state)
        context.SetDiscreteState(0, z0)
        update = system.EvalUniquePeriodicDiscreteUpdate(context).get_vector(0)
        updates.append(ExtractValue(update.CopyToVector()).reshape(-1))
        # The context's own state is untouched (only Drake's buffer is advanced).
        after = ExtractValue(context.get_discrete_state(0).CopyToVector()).reshape(-1)
        np.testing.assert_array_equal(after, z0)
    np.testing.assert_array_equal(updates[1], updates[0])
    assert np.max(np.abs(updates[0] - z0)) > 1e-4


def _held_mapper_diagram(options: dict, tilt, state):
    """The held-state mapper with its Drake holder (``add_state_holder``), fixed inputs."""
    builder = DiagramBuilder()
    mapper = builder.AddNamedSystem("angle_mapper", PendulumAngleMapper(**options,
                                                                          held_state=True))
    tilt_source = builder.AddSystem(ConstantVectorSource(tilt))
    state_source = builder.AddSystem(ConstantVectorSource(state))
    builder.Connect(tilt_source.get_output_port(), mapper.GetInputPort("tilt_vector"))
    builder.Connect(state_source.get_output_port(), mapper.GetInputPort("state"))
    mapper.add_state_holder(builder)
    return builder.Build(), mapper


def test_a_held_mapper_state_is_the_python_sampled_one_bit_for_bit():
    """Drake's LinearSystem holding (α_d, α̇_d) starts where the block's own sampled state
    does (the plant's α, α̇ clipped to the rate limit) and takes the same forward-Euler
    samples, bit for bit; the outputs read it."""
    state, rng = _state(6), np.random.default_rng(6)
    state[11:13] = [0.4, -45.0]  # α̇_P beyond the rate limit: clipped at the start
    tilt = rng.uniform(-0.4, 0.4, 2)
    options = dict(params=RobotParams(), torque_limits=(5.0, 5.0), max_tilt=0.5,
                   sample_period=PERIOD)
    own = PendulumAngleMapper(**options)
    simulator = Simulator(own)
    own.GetInputPort("tilt_vector").FixValue(simulator.get_mutable_context(), tilt)
    own.GetInputPort("state").FixValue(simulator.get_mutable_context(), state)
    diagram, mapper = _held_mapper_diagram(options, tilt, state)
    held_simulator = Simulator(diagram)
    holder = diagram.GetSubsystemByName("angle_mapper_state")
    trajectories = []
    for sim, read in ((simulator, lambda c: c.get_discrete_state(0).CopyToVector()),
                      (held_simulator, lambda c: holder.GetMyContextFromRoot(c)
                       .get_discrete_state(0).CopyToVector())):
        sim.Initialize()
        values = [read(sim.get_context())]
        for k in range(1, 6):
            sim.AdvanceTo((k - 0.5) * PERIOD)
            values.append(read(sim.get_context()))
        trajectories.append(np.array(values))
    np.testing.assert_array_equal(trajectories[1], trajectories[0])
    limit = own.config.rate_limit
    np.testing.assert_array_equal(trajectories[0][0], np.r_[state[6:8], 0.4, -limit])
    assert np.max(np.abs(trajectories[0][-1] - trajectories[0][0])) > 1e-4
    context = mapper.GetMyContextFromRoot(held_simulator.get_context())
    np.testing.assert_array_equal(mapper.GetOutputPort("alpha_desired").Eval(context),
                                  trajectories[1][-1][:2])
    np.testing.assert_array_equal(mapper.GetOutputPort("alpha_rate_desired").Eval(context),
                                  trajectories[1][-1][2:])
    assert mapper.ToAutoDiffXd().held_state
    with pytest.raises(ValueError, match="held_state=True needs"):
        PendulumAngleMapper(held_state=True)
    with pytest.raises(ValueError, match="held_state=True"):
        own.add_state_holder(DiagramBuilder())


def test_the_loop_with_the_held_state_is_the_loop_with_the_blocks_own_bit_for_bit():
    """build_closed_loop's contact loop (the mapper's state held by Drake) against the same
    loop with a mapper that samples its own state (a Python update): the same plant states
    and torques, bit for bit, over 0.1 s of the circle."""
    params = RobotParams()
    controller = controller_with_mode(None, "trajectory")
    runs = []
    for own in (False, True):
        plant = make_plant(params, PlantConfig(kind="contact"))
        mapper = None
        if own:
            mapper = PendulumAngleMapper(
                config=controller.angle_mapper, params=params,
                torque_limits=closed_loop.stage2_torque_limits(params, controller).tolist(),
                max_tilt=controller.task_space.max_tilt, sample_period=1e-3)
        diagram = build_closed_loop(params, reference=make_reference(named_scenario("circle")),
                                    controller=controller, plant=plant, angle_mapper=mapper,
                                    with_loggers=False)
        assert diagram.HasSubsystemNamed("angle_mapper_state") != own
        simulator = Simulator(diagram)
        context = simulator.get_mutable_context()  # the robot at rest at the origin
        simulator.Initialize()
        samples = []
        for k in range(1, 11):
            simulator.AdvanceTo(0.01 * k)
            plant_context = plant.GetMyContextFromRoot(context)
            samples.append(np.r_[plant.get_state(plant_context),
                                 plant.GetInputPort("actuation").Eval(plant_context)])
        runs.append(np.array(samples))
    np.testing.assert_array_equal(runs[1], runs[0])
    assert np.max(np.abs(runs[0][-1, 11:13])) > 0.1  # the actuators moved


def test_the_contact_plants_loop_samples_its_controllers_at_the_plants_step():
    controller = controller_with_mode(None, "velocity")
    reference = make_reference(named_scenario("direction"))
    contact = build_closed_loop(RobotParams(), reference=reference, controller=controller,
                                plant=make_plant(RobotParams(), PlantConfig(
                                    kind="contact",
                                    contact=ContactPlantConfig(time_step=PERIOD))),
                                with_loggers=False)
    task_space = contact.GetSubsystemByName("task_space")
    assert task_space.controller_state.sampled and task_space.sample_period == PERIOD
    # The mapper's sampled state is held by Drake (sampled_state.add_held_state).
    mapper = contact.GetSubsystemByName("angle_mapper")
    assert mapper.held_state and mapper.sample_period == PERIOD
    holder = contact.GetSubsystemByName("angle_mapper_state")
    assert holder.time_period() == PERIOD and holder.num_continuous_states() == 0
    assert contact.CreateDefaultContext().num_continuous_states() == 0
    no_slip = build_closed_loop(RobotParams(), reference=make_reference(
        named_scenario("direction")), controller=controller, with_loggers=False)
    assert not no_slip.GetSubsystemByName("angle_mapper").controller_state.sampled
    assert no_slip.GetSubsystemByName("angle_mapper").num_continuous_states() == 4
    unsampled = build_closed_loop(RobotParams(), reference=make_reference(
        named_scenario("direction")), controller=controller, with_loggers=False,
        plant=make_plant(RobotParams(), PlantConfig(kind="contact", contact=ContactPlantConfig(
            sample_controllers=False))))
    assert unsampled.CreateDefaultContext().num_continuous_states() == 6
    with pytest.raises(ValueError, match="sample_controllers"):
        ContactPlantConfig(sample_controllers="yes").validate()


def test_one_evaluation_of_the_controllers_per_plant_update(monkeypatch):
    """Stage 1 + mapper are evaluated once per plant update (plus the log samples), not at
    every stage of an integrator between the updates; the loop still tracks."""
    calls = []
    law = pointing.pointing_law

    def counted(*args, **kwargs):
        calls.append(1)
        return law(*args, **kwargs)

    monkeypatch.setattr("spherobot_drake.control.angle_mapper.pointing_law", counted)
    plant = PlantConfig(kind="contact", contact=ContactPlantConfig(time_step=PERIOD))
    result = simulate("circle", duration=0.2, plant=plant, log_period=0.02)
    updates = result.statistics["plant_updates"]
    assert updates == 100 and result.statistics["derivative_evaluations"] == 0
    assert updates <= len(calls) <= updates + len(result.t) + 2
    calls.clear()
    before = simulate("circle", duration=0.2, log_period=0.02, plant=PlantConfig(
        kind="contact", contact=ContactPlantConfig(time_step=PERIOD, sample_controllers=False)))
    assert len(calls) >= 3 * updates  # RK3 between the updates
    # The two loops differ by the controllers' discretisation only (2 ms here; measured
    # 68 µm after 0.2 s of the start, where the demand changes fastest).
    gap = np.max(np.abs(result.position - before.position))
    assert 1e-6 < gap < 1e-4


def test_the_state_predictor_is_sampled_with_a_discrete_plant():
    """With a delayed sensor on the contact plant, the predictor's model state is sampled
    too (forward Euler of its own ż = f(x̂, τ)): nothing is left for the integrator."""
    params, torque = RobotParams(), np.array([0.3, -0.2])
    continuous = StatePredictor(params, 0.01, 0.02)
    sampled = StatePredictor(params, 0.01, 0.02, update_period=PERIOD)
    assert continuous.num_continuous_states() == 13 and sampled.num_continuous_states() == 0
    assert sampled.ToAutoDiffXd().update_period == PERIOD
    z0, measured = _state(4), _state(5)
    started = np.zeros(sampled.CreateDefaultContext().get_discrete_state(1).size())
    started[0] = 1.0  # after its first sample, no correction yet: x̂ = z
    expected_context = continuous.CreateDefaultContext()
    continuous.GetInputPort("measured_state").FixValue(expected_context, measured)
    continuous.GetInputPort("actuation").FixValue(expected_context, torque)
    expected_context.SetContinuousState(z0)
    expected_context.SetDiscreteState(0, started)
    rates = continuous.EvalTimeDerivatives(expected_context).CopyToVector()
    simulator = Simulator(sampled)
    context = simulator.get_mutable_context()
    sampled.GetInputPort("measured_state").FixValue(context, measured)
    sampled.GetInputPort("actuation").FixValue(context, torque)
    simulator.Initialize()
    context.SetDiscreteState(0, z0)
    context.SetDiscreteState(1, started)
    simulator.AdvanceTo(0.5 * PERIOD)  # the updates at t = 0 only
    np.testing.assert_allclose(context.get_discrete_state(0).CopyToVector(),
                               z0 + PERIOD * rates, rtol=0, atol=1e-14)
    assert np.max(np.abs(rates)) > 1.0  # the model moved
    result = simulate("circle", duration=0.1, plant=PlantConfig(
        kind="contact", contact=ContactPlantConfig(time_step=PERIOD)),
        sensor=SensorConfig(sample_period=0.01, delay=0.02))
    assert result.completed and result.statistics["plant_updates"] == 50
    assert result.statistics["steps"] == 0 and result.statistics["derivative_evaluations"] == 0
