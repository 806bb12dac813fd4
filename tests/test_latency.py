"""The latency-aware gain rule (SIMC), the state predictor and the latency targets."""

import math

import numpy as np
import pytest
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.primitives import LogVectorOutput

from spherobot_drake.closed_loop import build_closed_loop, make_reference, task_space_mode_for
from spherobot_drake.control.gains import (
    crossover_per_natural_frequency,
    gains_for_latency,
    loop_latency,
)
from spherobot_drake.control.state_predictor import StatePredictor, StatePredictor_
from spherobot_drake.dynamics import StateIndex
from spherobot_drake.metrics import circle_metrics, tumbled
from spherobot_drake.params import RobotParams
from spherobot_drake.scenarios import ControllerConfig, named_scenario
from spherobot_drake.sensors import NoisySensor, SensorConfig
from spherobot_drake.simulation import default_simulator_config, simulate


def _loop(omega: float, natural_frequency: float, zeta: float, latency: float) -> complex:
    """L(jω) of the PD loop on α̈ = u with a pure delay θ: (Kd jω + Kp) e^{−jωθ} / (jω)²."""
    s = 1j * omega
    return ((2 * zeta * natural_frequency * s + natural_frequency ** 2) * np.exp(-s * latency)
            / s ** 2)


@pytest.mark.parametrize("zeta", [0.5, 0.7, 1.0, 1.5])
def test_crossover_ratio_is_where_the_pd_loop_gain_is_one(zeta):
    ratio = crossover_per_natural_frequency(zeta)
    assert abs(_loop(ratio * 7.0, 7.0, zeta, 0.0)) == pytest.approx(1.0, abs=1e-12)
    assert crossover_per_natural_frequency(1.0) == pytest.approx(math.sqrt(2 + math.sqrt(5)),
                                                                 rel=1e-15)


@pytest.mark.parametrize(("period", "delay"), [(0.005, 0.005), (0.01, 0.01), (0.02, 0.02),
                                               (0.01, 0.0), (0.002, 0.03)])
def test_rule_puts_the_crossover_at_one_over_two_theta(period, delay):
    rule = gains_for_latency(period, delay, max_stage2_frequency=1e6, max_stage1_frequency=1e6)
    theta = delay + period / 2
    assert rule.latency == pytest.approx(theta, rel=1e-15) == loop_latency(period, delay)
    crossover = 1 / (2 * theta)
    assert rule.crossover == pytest.approx(crossover, rel=1e-15)
    # The loop with the delay crosses over at 1/(2θ) and keeps atan(2 c) − 0.5 rad of phase.
    loop = _loop(crossover, rule.stage2_natural_frequency, 1.0, theta)
    assert abs(loop) == pytest.approx(1.0, abs=1e-12)
    margin = math.pi + np.angle(loop)
    assert math.degrees(margin) == pytest.approx(
        math.degrees(math.atan(2 * crossover_per_natural_frequency(1.0)) - 0.5), abs=1e-9)
    assert math.degrees(margin) == pytest.approx(47.7, abs=0.05)
    assert rule.stage1_natural_frequency == pytest.approx(rule.stage2_natural_frequency / 5,
                                                          rel=1e-15)


def test_rule_numbers_and_bounds():
    rule = gains_for_latency(0.01, 0.01)
    assert rule.stage2_natural_frequency == pytest.approx(16.1956, abs=1e-4)
    assert rule.stage1_natural_frequency == 2.0          # capped by the nominal ωn₁
    slow = gains_for_latency(0.02, 0.02)
    assert slow.stage2_natural_frequency == pytest.approx(8.0978, abs=1e-4)
    assert slow.stage1_natural_frequency == pytest.approx(1.61956, abs=1e-5)
    assert gains_for_latency(0.001, 0.0).stage2_natural_frequency == 50.0
    assert gains_for_latency(0.01, 0.01, max_stage2_frequency=12.0).stage2_natural_frequency \
        == 12.0
    predicted = gains_for_latency(0.02, 0.02, predicted=True)
    assert (predicted.latency, predicted.crossover) == (0.01, 50.0)
    assert predicted.stage2_natural_frequency == pytest.approx(24.2934, abs=1e-4)
    assert gains_for_latency(0.01, 0.03, predicted=True).stage2_natural_frequency == \
        pytest.approx(48.5868, abs=1e-4)
    for kwargs, name in [({"sample_period": 0.0, "delay": 0.0}, "sample_period"),
                         ({"sample_period": 0.01, "delay": -1.0}, "delay"),
                         ({"sample_period": 0.01, "delay": 0.0, "separation": 0.5},
                          "separation"),
                         ({"sample_period": 0.01, "delay": 0.0, "damping_ratio": 0.0},
                          "damping_ratio")]:
        with pytest.raises(ValueError, match=name):
            gains_for_latency(**kwargs)


def test_controller_config_for_latency():
    config = ControllerConfig.for_latency(0.02, 0.02)
    assert config.pfl.natural_frequency == pytest.approx(8.0978, abs=1e-4)
    assert config.task_space.natural_frequency == pytest.approx(1.61956, abs=1e-5)
    assert config.servo.natural_frequency == pytest.approx(8.0978, abs=1e-4)
    fast = ControllerConfig.for_latency(0.001, 0.0)
    assert (fast.pfl.natural_frequency, fast.servo.natural_frequency,
            fast.task_space.natural_frequency) == (50.0, 15.0, 2.0)
    bounded = ControllerConfig.for_latency(0.001, 0.0, max_stage2_frequency=20.0)
    assert bounded.pfl.natural_frequency == 20.0
    assert ControllerConfig().pfl.natural_frequency == 50.0      # base not modified



# --- the state predictor ---------------------------------------------------------------------

def _predictor_loop(sample_period, delay, model_scale=1.0):
    """The circle's loop with a sensor and a predictor (the controllers' model, scaled by
    ``model_scale``), loggers on the predictor's and the sensor's outputs; a Simulator."""
    params = RobotParams()
    scenario = named_scenario("circle")
    controller = ControllerConfig.for_latency(sample_period, delay, predicted=True)
    controller.model_scale = model_scale
    controller.task_space.mode = task_space_mode_for(scenario.reference)
    logs = {}

    def add(builder, plant):
        for name, (system, port) in {"predicted": ("state_predictor", "predicted_state"),
                                     "measured": ("sensor", "measured_state"),
                                     "true": ("plant", "state")}.items():
            logs[name] = LogVectorOutput(
                builder.GetSubsystemByName(system).GetOutputPort(port), builder, 0.01)

    diagram = build_closed_loop(
        params, reference=make_reference(scenario), controller=controller, with_loggers=False,
        add_systems=add, sensor=NoisySensor(SensorConfig(sample_period=sample_period,
                                                         delay=delay)),
        state_predictor=StatePredictor(params.scaled(model_scale) if model_scale != 1.0
                                       else params, sample_period, delay))
    simulator = Simulator(diagram)
    ApplySimulatorConfig(default_simulator_config(), simulator)
    simulator.Initialize()
    return diagram, simulator, logs


def _errors(simulator, logs):
    """max |signal − true state| per state group, for the predicted and measured logs."""
    context = simulator.get_context()
    true = logs["true"].FindLog(context).data().T
    groups = {"position": slice(0, 2), "alpha": StateIndex.ALPHA,
              "alpha_dot": StateIndex.ALPHA_DOT, "omega": StateIndex.OMEGA}
    return {name: {group: float(np.max(np.abs(
        logs[name].FindLog(context).data().T[:, index] - true[:, index])))
        for group, index in groups.items()} for name in ("predicted", "measured")}


def test_predictor_equals_the_true_state_with_a_matched_model():
    _, simulator, logs = _predictor_loop(0.01, 0.02)
    simulator.AdvanceTo(3.0)
    errors = _errors(simulator, logs)
    for group, error in errors["predicted"].items():
        assert error <= 1e-12, group
    # ... while the delayed measurement the predictor starts from is far off.
    assert errors["measured"]["position"] > 0.01
    assert errors["measured"]["alpha_dot"] > 1.0


def test_predictor_recovers_from_a_wrong_estimate_within_delay_plus_a_sample():
    diagram, simulator, _ = _predictor_loop(0.01, 0.02)
    simulator.AdvanceTo(1.0)
    plant = diagram.GetSubsystemByName("plant")
    predictor = diagram.GetSubsystemByName("state_predictor")
    context = simulator.get_mutable_context()
    predictor_context = predictor.GetMyMutableContextFromRoot(context)
    discrete = predictor_context.get_discrete_state(0).CopyToVector()
    wrong = np.zeros(13)
    wrong[[0, 6, 7, 9, 11]] = [0.01, 0.05, -0.05, 0.1, 0.5]      # m, rad, rad, rad/s, rad/s
    discrete[1:14] += wrong                                      # the correction K
    predictor_context.SetDiscreteState(0, discrete)

    def error():
        truth = plant.GetOutputPort("state").Eval(plant.GetMyContextFromRoot(context))
        return np.abs(predictor.GetOutputPort("predicted_state").Eval(predictor_context)
                      - truth)

    np.testing.assert_allclose(error(), np.abs(wrong), atol=1e-12)
    # Samples at 1.01 and 1.02 s still see measurements from before the error; the one at
    # 1.03 s sees its effect and removes it to first order (measured: 10× smaller).
    simulator.AdvanceTo(1.0205)
    assert np.max(error()) > 0.4
    simulator.AdvanceTo(1.0305)
    assert np.max(error()) < 0.12 * np.max(np.abs(wrong))
    simulator.AdvanceTo(2.0)
    assert np.max(error()) < 1e-9


def test_predictor_with_a_mismatched_model_is_much_closer_than_the_measurement():
    _, simulator, logs = _predictor_loop(0.01, 0.02, model_scale=1.2)
    simulator.AdvanceTo(5.0)
    errors = _errors(simulator, logs)
    assert errors["predicted"]["position"] < 0.05 * errors["measured"]["position"]
    assert errors["predicted"]["alpha"] < 0.2 * errors["measured"]["alpha"]
    assert errors["predicted"]["alpha_dot"] < 0.3 * errors["measured"]["alpha_dot"]


def test_predictor_block_ports_conversion_and_errors():
    predictor = StatePredictor(RobotParams(), 0.01, 0.03)
    assert predictor.GetInputPort("measured_state").size() == 13
    assert predictor.GetInputPort("actuation").size() == 2
    assert predictor.GetOutputPort("predicted_state").size() == 13
    assert predictor.delay_steps == 3
    converted = predictor.ToAutoDiffXd()
    assert converted.delay_steps == 3 and converted.num_continuous_states() == 13
    assert StatePredictor_[float] is StatePredictor
    with pytest.raises(ValueError, match="delay"):
        StatePredictor(RobotParams(), 0.01, 0.015)
    with pytest.raises(ValueError, match="sample_period"):
        StatePredictor(RobotParams(), 0.0, 0.0)
    with pytest.raises(ValueError, match="needs a sensor"):
        simulate("circle", duration=0.1, predict_state=True)


def test_simulate_with_a_delayed_sensor_uses_the_rule_and_the_predictor():
    seen = {}

    def look(builder, plant):
        seen["predictor"] = builder.HasSubsystemNamed("state_predictor")
        seen["omega2"] = builder.GetSubsystemByName("actuator_controller").config \
            .natural_frequency

    simulate("circle", duration=0.05, sensor=SensorConfig(sample_period=0.02, delay=0.02),
             add_systems=look)
    assert seen == {"predictor": True, "omega2": pytest.approx(24.2934, abs=1e-4)}
    simulate("circle", duration=0.05, sensor=SensorConfig(sample_period=0.01, delay=0.01),
             add_systems=look, predict_state=False)
    assert seen == {"predictor": False, "omega2": pytest.approx(16.1956, abs=1e-4)}
    simulate("circle", duration=0.05, sensor=SensorConfig(sample_period=0.005),
             add_systems=look)
    assert seen == {"predictor": False, "omega2": 50.0}        # θ = 2.5 ms: no bound


# --- the latency targets (paper robot, 5 N·m limits, gains from the rule) --------------------

@pytest.mark.slow
@pytest.mark.parametrize(("period", "delay", "rms_target"), [(0.01, 0.01, 0.01),
                                                             (0.02, 0.02, 0.03)])
def test_circle_with_a_delayed_sensor_meets_the_latency_target(period, delay, rms_target):
    result = simulate("circle", sensor=SensorConfig(sample_period=period, delay=delay))
    assert result.completed, result.message
    assert result.t[-1] == pytest.approx(60.0)
    assert not tumbled(result)
    assert circle_metrics(result).rms_error <= rms_target


def test_latency_study_prints_a_row_with_the_rules_gains():
    import importlib.util
    import pathlib
    path = pathlib.Path(__file__).resolve().parents[1] / "benchmarks" / "latency_study.py"
    spec = importlib.util.spec_from_file_location("latency_study", path)
    study = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(study)
    row = study.run_row("small", 0.02, 0.02, "predictor", duration=1.0).split("|")
    assert [cell.strip() for cell in row[1:7]] == ["small", "20", "20", "predictor", "24.3",
                                                   "2.00"]
    assert row[10].strip() == "no"
    assert set(study.ROBOTS) >= {"paper", "small", "heavy", "asymmetric"}
