"""The mapper's pointing gains and stage 2's bandwidth (issue 12 §2; README "Through the
keyhole"): scaling K_e, K_v with ωn₂ was measured to cost tracking, so no gain rule scales
them with ωn₂ (K_e only from for_robot's steps 0 and 4); the linear damping numbers the README
quotes."""

from __future__ import annotations

import dataclasses

import pytest

from spherobot_drake.analysis.linearization import linearize_closed_loop
from spherobot_drake.analysis.report import fast_mode_damping
from spherobot_drake.closed_loop import controller_with_mode, make_angle_mapper
from spherobot_drake.control.robot_gains import similarity_scale
from spherobot_drake.params import RobotParams
from spherobot_drake.scenarios import ControllerConfig

PRESETS = ("paper", "roboball2", "desk_toy", "rt_g")
LATENCIES = [(0.01, 0.01, True), (0.02, 0.02, True), (0.01, 0.01, False), (0.01, 0.03, False)]


def mapper_gains(params: RobotParams, controller: ControllerConfig) -> tuple[float, float]:
    """K_e, K_v of the mapper the closed loop builds."""
    config = make_angle_mapper(params, controller_with_mode(controller, "velocity")).config
    return config.error_gain, config.rate_gain


@pytest.mark.parametrize("period, delay, predicted", LATENCIES)
def test_no_gain_rule_scales_the_mapper_with_the_stage2_bandwidth(period, delay, predicted):
    assert mapper_gains(RobotParams(), ControllerConfig()) == (15.0, 60.0)
    latency = ControllerConfig.for_latency(period, delay, predicted=predicted)
    assert latency.stage2_natural_frequency < 50.0  # the rule lowered ωn₂ ...
    assert mapper_gains(RobotParams(), latency) == (15.0, 60.0)  # ... not the mapper's
    for name in PRESETS:
        params = RobotParams.preset(name)
        alone = ControllerConfig.for_robot(params)
        behind = ControllerConfig.for_robot(params, sample_period=period, delay=delay,
                                            predicted=predicted)
        for controller in (alone, behind):
            error_gain, rate_gain = mapper_gains(params, controller)
            # K_e only from rule steps 0 and 4 (the robot's time scale, inverse response and
            # torque), <= 15 max(1, s), s = sqrt((g/9.81)(0.2/r)) (robot_gains.similarity_scale).
            assert error_gain == controller.angle_mapper.error_gain <= 15.0 * max(
                1.0, similarity_scale(params)) * (1 + 1e-12)
            assert rate_gain == 60.0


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
    # RoboBall-II with its derived gains: ωn₂ = 19.03 rad/s (torque bound), K_e = 8.97 1/s
    # (rule step 4): every fast mode critically damped; the fixed defaults 15/60 give a mode
    # at ζ = 0.44, and 0.3 ωn₂ / 1.2 ωn₂ would damp it too (at the tracking cost the README
    # measures).
    params = RobotParams.preset("roboball2")
    controller = ControllerConfig.for_robot(params)
    frequency = controller.pfl.natural_frequency
    assert frequency == pytest.approx(19.0318, rel=1e-4)
    own = (controller.angle_mapper.error_gain, controller.angle_mapper.rate_gain)
    assert own[0] == pytest.approx(8.9742, rel=1e-4) and own[1] == 60.0
    assert smallest_fast_damping(params, controller, own) == pytest.approx(1.0, abs=1e-6)
    assert smallest_fast_damping(params, controller, (15.0, 60.0)) == pytest.approx(
        0.436, abs=0.005)
    assert smallest_fast_damping(params, controller, (0.3 * frequency, 1.2 * frequency)) == \
        pytest.approx(1.0, abs=1e-6)
    # The paper robot's defaults (K_v = 60 1/s with the rate feed-forward): the pointing
    # loop's modes at ζ = 0.895 at rest (−25.5 ± 8.7j 1/s...), stage 2's critically damped.
    assert smallest_fast_damping(RobotParams(), ControllerConfig(), (15.0, 60.0)) == \
        pytest.approx(0.895, abs=0.005)
