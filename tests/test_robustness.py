"""Robustness: gimbal lock, actuator limits, infeasible commands, model mismatch, monitor."""

from __future__ import annotations

import numpy as np
import pytest
from achieved_levels import assert_at_achieved_level, cached_run
from pydrake.systems.framework import LeafSystem
from xdist_groups import SHARED_RUNS

from spherobot_drake import (
    CircleSpec,
    ControllerConfig,
    RobotParams,
    Scenario,
    TaskSpaceConfig,
    build_closed_loop,
    simulate,
)
from spherobot_drake.closed_loop import make_reference
from spherobot_drake.control.gimbal_guard import gimbal_guard_acceleration, spar_elevation
from spherobot_drake.monitor import MonitorConfig, gimbal_distance
from spherobot_drake.rotations import quaternion_from_rotation, rot_y
from spherobot_drake.sensors import SensorConfig

pytestmark = SHARED_RUNS  # cached_run's runs, made once per worker

GUARDED = ControllerConfig(task_space=TaskSpaceConfig(mode="", gimbal_guard_gain=0.5))


def test_gimbal_lock_is_detected_when_driving_along_the_spar_axis():
    result = simulate("gimbal_lock", monitor=MonitorConfig(stop_at_gimbal_lock=True))
    assert not result.completed
    assert "gimbal lock" in result.message
    radius = RobotParams().radius
    # The spar axis turns vertical after r·π/2 of rolling (MODEL.md): 0.314 m.
    x_at_lock = result.position[-1, 0]
    assert x_at_lock == pytest.approx(radius * np.pi / 2, rel=0.08)
    assert result.gimbal_lock_time == pytest.approx(result.t[-1], abs=0.03)
    assert 2.5 < result.gimbal_lock_time < 3.5
    assert gimbal_distance(result.alpha[-1, 1]) < 0.06
    # The run keeps its logs up to the stop, all finite.
    assert len(result.t) > 100 and np.all(np.isfinite(result.state))
    assert result.torque_demanded is not None
    assert np.max(np.abs(result.torque_demanded)) > 0.0


def test_gimbal_guard_keeps_alpha_P_away_from_the_lock_at_a_path_cost():
    result = simulate("gimbal_lock", controller=GUARDED)
    # It runs to the end, but it does not follow the command: honestly "tracking lost".
    assert result.statistics["final_time"] == pytest.approx(10.0)
    assert result.status == "tracking lost" and "velocity error" in result.outcome.reason
    margin = GUARDED.task_space.gimbal_guard_margin
    assert np.max(np.abs(result.alpha[:, 1])) <= np.pi / 2 - margin
    assert result.gimbal_lock_time is None
    # The cost: the robot stops short of the lock instead of following the command.
    assert np.max(result.position[:, 0]) < 0.31
    assert np.abs(result.velocity[-1, 0] - 0.15) > 0.1


def test_gimbal_guard_costs_little_on_the_circle():
    result = cached_run("circle_with_gimbal_guard")  # simulate("circle", 40 s, GUARDED)
    error = np.linalg.norm(result.position - result.p_ref, axis=1)[result.t >= 20.0]
    assert np.sqrt(np.mean(error ** 2)) < 0.005
    assert np.max(np.abs(result.alpha[:, 1])) < 1.0


def test_gimbal_guard_term_points_the_spar_axis_back_down():
    # Shell turned 1.2 rad about y: x_S = (cos 1.2, 0, −sin 1.2) points down (s < 0). Rolling
    # along −x lifts it back (ds/dt = −v·x_S,h / r), so the term points along −x.
    q = quaternion_from_rotation(rot_y(1.2))
    eta, s, direction = spar_elevation(q)
    assert eta == pytest.approx(1.2, abs=1e-12) and s < 0
    np.testing.assert_allclose(direction, [1.0, 0.0], atol=1e-12)
    accel = gimbal_guard_acceleration(q, 0.5, 0.25, 0.5)
    depth, gap = 1.2 - (np.pi / 2 - 0.25 - 0.5), np.pi / 2 - 0.25 - 1.2
    np.testing.assert_allclose(accel, [-0.5 * depth / gap, 0.0], rtol=1e-12)
    np.testing.assert_array_equal(gimbal_guard_acceleration(q, 0.5, 0.25, 0.05), [0.0, 0.0])
    np.testing.assert_array_equal(gimbal_guard_acceleration(q, 0.0, 0.25, 0.5), [0.0, 0.0])


@pytest.mark.parametrize("scenario", [
    Scenario(name="3 m/s", reference="velocity", velocity=[2.1213, 2.1213], duration=5.0),
    Scenario(name="0.2 m circle at 1 Hz", reference="circle",
             circle=CircleSpec(radius=0.2, frequency=1.0, centre=[-0.2, 0.0]), duration=3.0),
], ids=["fast", "tight"])
def test_infeasible_commands_saturate_and_finish(scenario):
    result = simulate(scenario, monitor=MonitorConfig(max_wall_time=60.0))
    # It runs to the end without NaN, but it is flagged before and reported after: honest.
    assert result.statistics["final_time"] == pytest.approx(scenario.duration)
    assert result.verdict.verdict == "infeasible", result.verdict.reason
    assert result.status == "tracking lost" and not result.completed
    assert "tilt saturation" in result.outcome.reason
    for name in ("state", "beta", "torque", "alpha_desired"):
        assert np.all(np.isfinite(getattr(result, name))), name
    assert result.saturation["tilt"] > 0.2
    assert np.max(result.beta[:, 0]) == pytest.approx(0.5, abs=1e-12)
    # The robust mapper's rate and acceleration limits keep stage 2's demand inside the
    # 5 N·m limits even here (the paper mode's exact inverse saturated them).
    assert max(result.saturation["tau_D"], result.saturation["tau_P"]) == 0.0
    assert np.max(result.peak_torque_demanded) < 5.0


@pytest.mark.parametrize("scale", [0.8, 1.2])
def test_pfl_with_a_20_percent_wrong_model_still_tracks_the_circle(scale):
    # simulate("circle", duration=40.0, controller=ControllerConfig(model_scale=scale))
    result = cached_run(f"model_scale_{scale}")
    assert result.completed, result.message
    error = np.linalg.norm(result.position - result.p_ref, axis=1)[result.t >= 20.0]
    assert np.sqrt(np.mean(error ** 2)) < 0.01
    assert np.max(error) < 0.02


class _NanAfter(LeafSystem):
    """A stage-2 stand-in that outputs NaN torque after ``t_bad``."""

    def __init__(self, t_bad: float) -> None:
        super().__init__()
        self.t_bad = t_bad
        for name in ("alpha_desired", "alpha_rate_desired"):
            self.DeclareVectorInputPort(name, 2)
        self.DeclareVectorInputPort("state", 13)
        self.DeclareVectorOutputPort("actuation", 2, self._calc)

    def _calc(self, context, output) -> None:
        output.SetFromVector([np.nan, 0.0] if context.get_time() > self.t_bad else [0.0, 0.0])


def test_monitor_stops_on_non_finite_torque_and_keeps_the_logs(monkeypatch):
    import spherobot_drake.closed_loop as closed_loop
    import spherobot_drake.simulation as simulation
    original = closed_loop.build_closed_loop

    def with_bad_actuator(*args, **kwargs):
        return original(*args, actuator_controller=_NanAfter(0.5), **kwargs)

    monkeypatch.setattr(closed_loop, "build_closed_loop", with_bad_actuator)
    result = simulation.simulate("direction", duration=2.0)
    assert not result.completed
    assert "non-finite actuation" in result.message and "tau_D" in result.message
    assert 0.45 <= result.t[-1] <= 0.52
    assert np.all(np.isfinite(result.state))


def test_monitor_stops_on_normalisation_drift_and_wall_clock():
    drift = simulate("circle", duration=5.0,
                     monitor=MonitorConfig(quaternion_norm_tolerance=1e-300))
    assert not drift.completed and "normalisation drifted" in drift.message
    slow = simulate("circle", duration=60.0, monitor=MonitorConfig(max_wall_time=0.3))
    assert not slow.completed and "wall-clock limit of 0.3 s" in slow.message
    assert 0.0 < slow.t[-1] < 60.0 and len(slow.t) == len(slow.torque)
    with pytest.raises(ValueError, match="gimbal_lock_margin"):
        simulate("circle", monitor=MonitorConfig(gimbal_lock_margin=2.0))


def test_same_inputs_give_bit_identical_outputs():
    first = simulate("direction", duration=2.0)
    second = simulate("direction", duration=2.0)
    for name in ("t", "state", "beta", "alpha_desired", "torque"):
        np.testing.assert_array_equal(getattr(first, name), getattr(second, name))


def test_diagram_with_guard_still_converts_to_autodiff():
    diagram = build_closed_loop(RobotParams(), reference=make_reference(Scenario()),
                                controller=ControllerConfig(task_space=TaskSpaceConfig(
                                    mode="velocity", gimbal_guard_gain=0.5)),
                                with_loggers=False)
    assert diagram.ToAutoDiffXd().num_continuous_states() == 19  # plant 13, ξ 2, mapper 4


NOISY = SensorConfig(position_noise=0.002, orientation_noise=0.005, shell_rate_noise=0.01,
                     actuator_angle_noise=0.002, actuator_rate_noise=0.01,
                     sample_period=0.005, delay=0.005, seed=3)


def test_circle_is_still_tracked_with_sensor_noise_and_delay():
    result = cached_run("sensor_noise_and_delay")   # simulate("circle", 40 s, sensor=NOISY)
    assert result.completed, result.message
    error = np.linalg.norm(result.position - result.p_ref, axis=1)[result.t >= 20.0]
    assert np.sqrt(np.mean(error ** 2)) < 0.01
    assert np.max(np.abs(result.alpha[:, 1])) < np.pi / 2 - 0.1


def test_sensor_samples_adds_seeded_noise_and_delays():
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource

    from spherobot_drake.sensors import NoisySensor

    def measured(config, duration):
        builder = DiagramBuilder()
        state = np.r_[0.3, -0.2, 1.0, np.zeros(10)]
        source = builder.AddSystem(ConstantVectorSource(state))
        sensor = builder.AddSystem(NoisySensor(config))
        builder.Connect(source.get_output_port(), sensor.GetInputPort("state"))
        simulator = Simulator(builder.Build())
        simulator.AdvanceTo(duration)
        context = sensor.GetMyContextFromRoot(simulator.get_context())
        return state, sensor.GetOutputPort("measured_state").Eval(context)

    state, clean = measured(SensorConfig(delay=0.02), 0.1)
    np.testing.assert_array_equal(clean, state)
    # Delay: x(t) = t, sampled every 10 ms, handed on 20 ms late.
    from pydrake.systems.primitives import TrajectorySource
    from pydrake.trajectories import PiecewisePolynomial
    knots = np.zeros((13, 2))
    knots[2] = 1.0
    knots[0, 1] = 1.0
    builder = DiagramBuilder()
    ramp = builder.AddSystem(TrajectorySource(PiecewisePolynomial.FirstOrderHold([0, 1],
                                                                                 knots)))
    sensor = builder.AddSystem(NoisySensor(SensorConfig(sample_period=0.01, delay=0.02)))
    builder.Connect(ramp.get_output_port(), sensor.GetInputPort("state"))
    simulator = Simulator(builder.Build())
    simulator.AdvanceTo(0.105)
    out = sensor.GetOutputPort("measured_state").Eval(
        sensor.GetMyContextFromRoot(simulator.get_context()))
    assert out[0] == pytest.approx(0.08, abs=1e-12)
    state, noisy = measured(NOISY, 0.1)
    _, again = measured(NOISY, 0.1)
    np.testing.assert_array_equal(noisy, again)                     # seeded: reproducible
    assert 0 < np.max(np.abs(noisy[0:2] - state[0:2])) < 5 * 0.002
    assert np.linalg.norm(noisy[2:6]) == pytest.approx(1.0, abs=1e-15)
    _, other = measured(SensorConfig(**{**NOISY.__dict__, "seed": 4}), 0.1)
    assert not np.array_equal(noisy, other)
    with pytest.raises(ValueError, match="SensorConfig.delay"):
        NoisySensor(SensorConfig(delay=0.015, sample_period=0.01))
    with pytest.raises(ValueError, match="SensorConfig.position_noise"):
        NoisySensor(SensorConfig(position_noise=-1.0))


@pytest.mark.parametrize("run", ["model_scale_0.8", "model_scale_1.2", "sensor_noise_and_delay",
                                 "circle_with_gimbal_guard"])
def test_robustness_runs_at_their_achieved_level(run):
    """Within the stated margin (``achieved_levels``) of what the code achieved."""
    result = cached_run(run)
    assert result.completed, result.message
    assert_at_achieved_level(run, result)
