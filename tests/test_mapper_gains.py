"""The mapper's pointing gains and stage 2's bandwidth (issue 12 §2; README "Through the
keyhole"): scaling K_e, K_v with ωn₂ was measured to cost tracking, so every gain rule keeps
15 and 200 1/s; the linear damping numbers the README quotes for both choices."""

from __future__ import annotations

import dataclasses

import pytest

from spherobot_drake.analysis.linearization import linearize_closed_loop
from spherobot_drake.analysis.report import fast_mode_damping
from spherobot_drake.closed_loop import controller_with_mode, make_angle_mapper
from spherobot_drake.params import RobotParams
from spherobot_drake.scenarios import ControllerConfig

PRESETS = ("paper", "roboball2", "desk_toy", "rt_g")
LATENCIES = [(0.01, 0.01, True), (0.02, 0.02, True), (0.01, 0.01, False), (0.01, 0.03, False)]


def mapper_gains(params: RobotParams, controller: ControllerConfig) -> tuple[float, float]:
    """K_e, K_v of the mapper the closed loop builds."""
    config = make_angle_mapper(params, controller_with_mode(controller, "velocity")).config
    return config.error_gain, config.rate_gain


@pytest.mark.parametrize("period, delay, predicted", LATENCIES)
def test_every_gain_rule_keeps_the_mappers_gains(period, delay, predicted):
    assert mapper_gains(RobotParams(), ControllerConfig()) == (15.0, 200.0)
    for name in PRESETS:
        params = RobotParams.preset(name)
        for controller in (ControllerConfig.for_robot(params),
                           ControllerConfig.for_latency(period, delay, predicted=predicted),
                           ControllerConfig.for_robot(params, sample_period=period,
                                                      delay=delay, predicted=predicted)):
            assert controller.stage2_natural_frequency < 50.0  # the rule lowered ωn₂ ...
            assert mapper_gains(params, controller) == (15.0, 200.0)  # ... not the mapper's


def test_stage2_natural_frequency_is_the_stage_in_use():
    config = ControllerConfig()
    assert config.stage2_natural_frequency == 50.0
    assert dataclasses.replace(config, stage2="servo").stage2_natural_frequency == 15.0


def smallest_fast_damping(params, controller, gains) -> float:
    controller = controller_with_mode(controller, "velocity")
    controller.angle_mapper = dataclasses.replace(
        controller.angle_mapper, error_gain=gains[0], rate_gain=gains[1])
    return fast_mode_damping(linearize_closed_loop(params, controller))[1]


def test_the_damping_the_readme_quotes_for_fixed_and_scaled_gains():
    # RoboBall-II with its derived gains: ωn₂ = 19.03 rad/s from the torque bound; the fixed
    # pointing loop (15 1/s) sits on stage 2 (a fast mode at ζ = 0.17, issue 12's target
    # missed), 0.3 ωn₂ / 4 ωn₂ would damp it (0.69) at the tracking cost the README measures.
    params = RobotParams.preset("roboball2")
    controller = ControllerConfig.for_robot(params)
    frequency = controller.pfl.natural_frequency
    assert frequency == pytest.approx(19.0318, rel=1e-4)
    assert smallest_fast_damping(params, controller, (15.0, 200.0)) == pytest.approx(
        0.174, abs=0.005)
    assert smallest_fast_damping(params, controller, (0.3 * frequency, 4.0 * frequency)) == \
        pytest.approx(0.693, abs=0.005)
    # The paper robot's defaults: every fast mode critically damped.
    assert smallest_fast_damping(RobotParams(), ControllerConfig(), (15.0, 200.0)) == \
        pytest.approx(1.0, abs=1e-6)
