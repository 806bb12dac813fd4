"""Gains from the robot (control/robot_gains.py, ControllerConfig.for_robot): the rule's
numbers against hand computations, the latency half from for_latency, the defaults it
replaces."""

from __future__ import annotations

import dataclasses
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


# Rule step 4: the inverse response (robot_gains module docstring).


def _family_robot(index: int) -> RobotParams:
    from spherobot_drake.studies.families import random_robot_params
    rng = np.random.default_rng(13)
    for _ in range(index):
        random_robot_params(rng)
    return random_robot_params(rng)


@pytest.mark.parametrize("params", [RobotParams(), RobotParams.preset("rt_g"),
                                    RobotParams.preset("desk_toy")], ids=["paper", "rt_g", "toy"])
def test_the_inverse_response_zero_comes_from_the_full_model(params):
    """The 1-D derivation's β̈ coefficient, checked against the full model at rest: a unit α̈
    (exact PFL) along each joint gives the rolling acceleration
    ``r (m r d − I_O) / (J + M r² − 2 m r d + I_O)`` against the direction a held tilt
    accelerates (inverse response), and z² = k / k_b with the 1-D slope k."""
    from spherobot_drake.control.robot_gains import inverse_response_zero, pendulum_side_inertia
    from spherobot_drake.control.tilt import rolling_inertia, tilt_slope
    from spherobot_drake.dynamics import RobotModel, pfl_torque, velocity_derivatives
    model = RobotModel(params)
    rest = np.zeros(13)
    rest[2] = 1.0
    r, m, d = params.radius, params.pendulum_mass, params.pendulum_offset
    zeros = []
    for joint, axis, sign in ((1, "x", 1.0), (0, "y", -1.0)):  # ẋ = r ω_y, ẏ = −r ω_x
        u = np.eye(2)[joint]
        nu = velocity_derivatives(model, rest, pfl_torque(model, rest, u)) - velocity_derivatives(
            model, rest, pfl_torque(model, rest, np.zeros(2)))
        reaction = sign * r * (nu[1] if axis == "x" else nu[0])  # rolling acc. per unit α̈
        lever = m * r * d - pendulum_side_inertia(params, axis)
        den = rolling_inertia(params, axis) + params.total_mass * r * r - m * r * d
        assert abs(reaction) == pytest.approx(r * lever / (den - lever), rel=1e-12)
        # A small held joint angle accelerates the other way (the steady 1-D relation).
        tilted = rest.copy()
        tilted[6 + joint] = 1e-3
        held = velocity_derivatives(model, tilted, pfl_torque(model, tilted, np.zeros(2)))
        steady = sign * r * (held[1] if axis == "x" else held[0])
        assert steady * reaction < 0.0
        k_b = r * lever / den
        zeros.append(math.sqrt(tilt_slope(params, axis) / k_b))
    assert inverse_response_zero(params) == pytest.approx(min(zeros), rel=1e-12)


def test_rule_step_4_keeps_the_paper_gains_and_bounds_a_large_robot():
    from spherobot_drake.control.robot_gains import inverse_response_zero, stage1_loop_margin
    paper = ControllerConfig.for_robot(RobotParams())
    assert paper.task_space.natural_frequency == 2.0 and paper.angle_mapper.error_gain == 15.0
    assert stage1_loop_margin(RobotParams(), paper).gain_margin == pytest.approx(2.06, abs=0.01)
    large = _family_robot(8)  # r = 0.375 m: lost tracking with ωn1 = 2, K_e = 15
    zero = inverse_response_zero(large)
    assert zero == pytest.approx(6.40, abs=0.01)
    old = ControllerConfig.for_robot(large)
    old.task_space.natural_frequency, old.angle_mapper.error_gain = 2.0, 15.0
    assert not stage1_loop_margin(large, old).stable
    config = ControllerConfig.for_robot(large)
    assert config.task_space.natural_frequency == pytest.approx(zero / math.sqrt(20.0))
    assert config.angle_mapper.error_gain == pytest.approx(5.0 * zero / math.sqrt(20.0))
    margin = stage1_loop_margin(large, config)
    assert margin.stable and margin.plateau == pytest.approx(0.5)
    assert 1.9 < margin.gain_margin < 2.0  # the plateau slightly overstates the exact margin
    paper_mapper = ControllerConfig.for_robot(large, base=ControllerConfig(
        angle_mapper=dataclasses.replace(ControllerConfig().angle_mapper, mode="paper")))
    assert stage1_loop_margin(large, paper_mapper).plateau == pytest.approx(0.5)


def test_the_check_flags_gains_the_inverse_response_makes_unstable():
    from spherobot_drake.feasibility import check_scenario
    from spherobot_drake.scenarios import CircleSpec, Scenario
    large = _family_robot(8)
    circle = Scenario(reference="circle", circle=CircleSpec(radius=1.875, frequency=0.03,
                                                            centre=[-1.875, 0.0]))
    config = ControllerConfig.for_robot(large)
    assert check_scenario(large, circle, config).verdict == "feasible"
    old = ControllerConfig.for_robot(large)
    old.task_space.natural_frequency, old.angle_mapper.error_gain = 2.0, 15.0
    verdict = check_scenario(large, circle, old)
    assert verdict.verdict == "infeasible" and verdict.limiting_factor == "inverse response"
    assert "zero at 6.4 rad/s" in verdict.reason
    old.angle_mapper.error_gain = 9.0  # plateau 0.88: stable, margin below the rule's
    assert check_scenario(large, circle, old).verdict == "marginal"


@pytest.mark.slow
def test_a_large_robot_tracks_with_the_rule_and_not_with_the_old_gains():
    """Family robot 8 (r = 0.375 m) on its circle (1.875 m, 0.35 m/s), 6 s: with ωn1 = 2 and
    K_e = 15 the stage-1 loop is unstable (the pendulum's pointing error reaches tenths of a
    radian within 2 s); with the rule's gains it is below 0.01 rad from 3 s on (the start
    from rest begins 0.5 rad off and decays at K_e)."""
    from spherobot_drake.scenarios import CircleSpec, Scenario
    from spherobot_drake.simulation import simulate
    large = _family_robot(8)
    circle = Scenario(reference="circle", duration=6.0, circle=CircleSpec(
        radius=1.875, frequency=0.352 / 1.875 / (2 * math.pi), centre=[-1.875, 0.0]))
    config = ControllerConfig.for_robot(large)
    good = simulate(circle, params=large, controller=config)
    old = ControllerConfig.for_robot(large)
    old.task_space.natural_frequency, old.angle_mapper.error_gain = 2.0, 15.0
    bad = simulate(circle, params=large, controller=old)
    late = good.t > 3.0
    assert good.status == "ok" and np.max(good.pointing_error[late]) < 0.01
    assert np.max(bad.pointing_error[bad.t > 1.0]) > 0.3
    error = np.linalg.norm(good.position - good.p_ref, axis=1)
    assert np.max(error[good.t > 4.0]) < 0.03
