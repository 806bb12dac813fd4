"""Gains from the robot (control/robot_gains.py, ControllerConfig.for_robot): the rule's
numbers against hand computations, the latency half from for_latency, the defaults it
replaces."""

from __future__ import annotations

import math

import numpy as np
import pytest

from spherobot_drake.control.gains import gains_for_latency
from spherobot_drake.control.robot_gains import (
    actuator_inertia_at_rest,
    torque_limited_stage2_frequency,
)
from spherobot_drake.params import RobotParams
from spherobot_drake.scenarios import ControllerConfig


def test_actuator_inertia_at_rest_is_the_pendulum_about_its_joints():
    params = RobotParams()
    S = actuator_inertia_at_rest(params)
    assert S[0, 1] == pytest.approx(0.0, abs=1e-15) and S[1, 0] == pytest.approx(0.0, abs=1e-15)
    # Rolling shell reaction reduces the bare joint inertias m_P d² + I_P (+ spar for α_D).
    bare_D = 2.0 * 0.12 ** 2 + 0.001 + 0.002
    bare_P = 2.0 * 0.12 ** 2 + 0.001
    assert 0.8 * bare_D < S[0, 0] < bare_D and 0.8 * bare_P < S[1, 1] < bare_P
    np.testing.assert_allclose(np.diag(S), [0.0298675, 0.0273962], rtol=1e-5)


def test_torque_half_of_the_rule_for_the_paper_robot():
    gains = torque_limited_stage2_frequency(RobotParams())
    assert gains.max_tilt == 0.5 and gains.max_tilt_limited_by == "controller max tilt"
    hold = 2.0 * 9.81 * 0.12 * math.sin(0.5)
    assert gains.holding_torque == pytest.approx(hold, rel=1e-14)
    assert gains.torque_left == pytest.approx(5.0 - hold, rel=1e-14)
    expected = math.sqrt((5.0 - hold) / (gains.actuator_inertia * 0.25))
    assert gains.stage2_frequency_bound == pytest.approx(expected, rel=1e-14)
    assert gains.stage2_frequency_bound == pytest.approx(22.77, abs=0.01)


def test_weak_motors_lower_the_tilt_and_the_bandwidth():
    weak = RobotParams(spar_torque_limit=1.0, pendulum_torque_limit=1.5)
    gains = torque_limited_stage2_frequency(weak)
    assert gains.max_tilt_limited_by == "torque limit"
    assert gains.holding_torque == pytest.approx(0.5, rel=1e-12)  # half the weaker motor
    assert gains.torque_left == pytest.approx(0.5, rel=1e-12)
    config = ControllerConfig.for_robot(weak)
    assert config.task_space.max_tilt == pytest.approx(math.asin(0.5 / (2 * 9.81 * 0.12)))
    assert config.pfl.natural_frequency == pytest.approx(gains.stage2_frequency_bound)
    assert config.task_space.natural_frequency == pytest.approx(
        gains.stage2_frequency_bound / 5.0)


def test_for_robot_keeps_the_nominal_caps_and_uses_the_latency_rule():
    strong = RobotParams(spar_torque_limit=500.0, pendulum_torque_limit=500.0)
    config = ControllerConfig.for_robot(strong)
    assert config.pfl.natural_frequency == 50.0 and config.task_space.natural_frequency == 2.0
    assert config.servo.nominal_inertia == pytest.approx(
        float(np.max(np.diag(actuator_inertia_at_rest(strong)))))
    latency = ControllerConfig.for_robot(strong, sample_period=0.01, delay=0.01)
    rule = gains_for_latency(0.01, 0.01)
    assert latency.pfl.natural_frequency == pytest.approx(rule.stage2_natural_frequency)
    # With the torque bound below the latency's, the torque bound wins.
    rtg = RobotParams.preset("rt_g")
    bound = torque_limited_stage2_frequency(rtg).stage2_frequency_bound
    both = ControllerConfig.for_robot(rtg, sample_period=0.01, delay=0.01)
    assert bound < rule.stage2_natural_frequency
    assert both.pfl.natural_frequency == pytest.approx(bound)


def test_presets_get_their_own_gains():
    frequencies = {name: ControllerConfig.for_robot(RobotParams.preset(name)).pfl
                   .natural_frequency for name in ("paper", "roboball2", "desk_toy", "rt_g")}
    assert frequencies["rt_g"] < frequencies["roboball2"] < frequencies["paper"] < (
        frequencies["desk_toy"])
    with pytest.raises(ValueError, match="design_step"):
        torque_limited_stage2_frequency(RobotParams(), design_step=0.0)


def test_the_cli_derives_the_gains_when_a_robot_comes_without_them(tmp_path):
    from test_cli import spherobot
    completed = spherobot("simulate", "circle", "--robot", "rt_g", "--print-config",
                          cwd=tmp_path)
    assert completed.returncode == 0, completed.stderr
    bound = torque_limited_stage2_frequency(RobotParams.preset("rt_g")).stage2_frequency_bound
    assert f"natural_frequency: {bound!r}" in completed.stdout
    (tmp_path / "gains.yaml").write_text("controller: {pfl: {natural_frequency: 30.0}}\n")
    given = spherobot("simulate", "circle", "--robot", "rt_g", "--config", "gains.yaml",
                      "--print-config", cwd=tmp_path)
    assert "natural_frequency: 30.0" in given.stdout
