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
    # 2.33 with the mapper's rate feed-forward (its tilt loop K_v K_e / ((s + K_v)(s + K_e)));
    # 2.06 with the former K_v = 200 1/s and no feed-forward.
    assert stage1_loop_margin(RobotParams(), paper).gain_margin == pytest.approx(2.33, abs=0.01)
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
    assert margin.gain_margin == pytest.approx(2.021, abs=1e-3)  # plateau 0.5: margin 2 (6 dB)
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


# Rule step 0: the nominal outer gains at the robot's time scale (Froude similarity).


def _scaled_paper_robot(length: float, gravity: float = 9.81) -> RobotParams:
    """The paper robot scaled by ``length`` in every length, masses by λ³, inertias by λ⁵,
    torques by λ⁴ (viscous friction τ·t by λ^4.5, rates by λ^−½): dynamically similar under
    gravity 9.81 (Froude), its time scale sqrt(λ) times the paper robot's."""
    p, lam = RobotParams(), length
    time = math.sqrt(lam * 9.81 / gravity)
    torque = lam ** 4 * gravity / 9.81
    return dataclasses.replace(
        p, radius=lam * p.radius, pendulum_offset=lam * p.pendulum_offset, gravity=gravity,
        shell_mass=lam ** 3 * p.shell_mass, spar_mass=lam ** 3 * p.spar_mass,
        pendulum_mass=lam ** 3 * p.pendulum_mass,
        shell_inertia=tuple(lam ** 5 * i for i in p.shell_inertia),
        spar_inertia=tuple(lam ** 5 * i for i in p.spar_inertia),
        pendulum_inertia=tuple(lam ** 5 * i for i in p.pendulum_inertia),
        spar_torque_limit=torque * p.spar_torque_limit,
        pendulum_torque_limit=torque * p.pendulum_torque_limit,
        spar_viscous=torque * time * p.spar_viscous,
        pendulum_viscous=torque * time * p.pendulum_viscous)


@pytest.mark.parametrize(("length", "gravity"), [(0.25, 9.81), (0.5, 9.81), (0.8, 9.81),
                                                 (1.0, 19.62), (0.5, 19.62)])
def test_the_rule_is_covariant_under_dynamic_similarity_for_faster_robots(length, gravity):
    """A robot similar to the paper robot with a shorter time scale (s >= 1) gets the paper
    robot's gains times s = sqrt((g/9.81)(0.2/r)): every step of the rule (0: nominal, 2:
    torque, 4: inverse response and the mapper's torque bound) scales with sqrt(g/r), so the
    stage-1 loop has the paper robot's plateau (the rule's quantity). The mapper's rate gain
    K_v = 60 1/s is not transported (an inner lag, kept >= 2 K_e with the feed-forward), so
    the exact gain margin moves a little (2.45 at λ = 0.25, 2.33 for the paper robot)."""
    from spherobot_drake.control.robot_gains import (
        inverse_response_zero,
        similarity_scale,
        stage1_loop_margin,
    )
    paper = ControllerConfig.for_robot(RobotParams())
    params = _scaled_paper_robot(length, gravity)
    scale = similarity_scale(params)
    assert scale == pytest.approx(math.sqrt(gravity / 9.81 / length), rel=1e-14)
    config = ControllerConfig.for_robot(params)
    assert config.task_space.natural_frequency == pytest.approx(2.0 * scale, rel=1e-12)
    assert config.angle_mapper.error_gain == pytest.approx(15.0 * scale, rel=1e-12)
    assert config.pfl.natural_frequency == pytest.approx(
        paper.pfl.natural_frequency * scale, rel=1e-12)  # 22.77 s (below the 50 cap)
    assert config.task_space.max_tilt == pytest.approx(paper.task_space.max_tilt, rel=1e-12)
    assert inverse_response_zero(params) == pytest.approx(
        inverse_response_zero(RobotParams()) * scale, rel=1e-12)
    margin, reference = stage1_loop_margin(params, config), stage1_loop_margin(
        RobotParams(), paper)
    assert margin.plateau == pytest.approx(reference.plateau, rel=1e-12)
    assert margin.stable and 2.3 < margin.gain_margin < 2.5
    assert reference.gain_margin == pytest.approx(2.33, abs=0.01)


@pytest.mark.parametrize(("length", "gravity"), [(2.5, 9.81), (1.6, 9.81), (1.0, 3.71)])
def test_a_slower_similar_robot_keeps_the_paper_target_within_its_own_bounds(length, gravity):
    """s < 1 (larger, or on Mars): step 0 does not lower the paper's 2 rad/s / 15 1/s; steps
    2–4 bound them by the robot's own physics, which scale with s: ωn1 = min(2, 2.544 s)
    (the inverse-response bound z/sqrt(20), z = 11.37 s), K_e = min(15, 28.80 s (torque),
    z²/(4 ωn1))."""
    from spherobot_drake.control.robot_gains import (
        inverse_response_zero,
        similarity_scale,
        torque_limited_error_gain,
    )
    params = _scaled_paper_robot(length, gravity)
    scale = similarity_scale(params)
    assert scale < 1.0
    config = ControllerConfig.for_robot(params)
    zero = inverse_response_zero(params)
    assert zero == pytest.approx(11.3738 * scale, rel=1e-4)
    omega1 = min(2.0, zero / math.sqrt(20.0))
    assert config.task_space.natural_frequency == pytest.approx(omega1, rel=1e-12)
    torque = torque_limited_error_gain(params, config)
    assert torque == pytest.approx(28.80 * scale, rel=1e-3)
    assert config.angle_mapper.error_gain == pytest.approx(
        min(15.0, torque, zero ** 2 / (4.0 * omega1)), rel=1e-12)


def test_step_0_gives_the_presets_their_time_scale():
    """Numbers: paper s = 1 (2 rad/s, 15 1/s, unchanged); desk toy r = 0.05 m, s = 2: ωn1 =
    4, K_e = 30 (the inverse-response bound z²/(2·4·2) = 32.3 and the torque bound 44.6 are
    above); RoboBall-II r = 0.3175 m, s = 0.79 < 1: the paper's targets, bounded by step 4:
    ωn1 = z/sqrt(20) = 1.795, K_e = z²/(4 ωn1) = 8.97; RT-G r = 0.4 m, s = 0.71: ωn1 =
    ωn2/5 = 1.65, K_e from the torque (sqrt(2A/Δ) = 10.44)."""
    from spherobot_drake.control.robot_gains import (
        inverse_response_zero,
        torque_limited_error_gain,
    )
    paper = ControllerConfig.for_robot(RobotParams.preset("paper"))
    assert (paper.task_space.natural_frequency, paper.angle_mapper.error_gain) == (2.0, 15.0)
    toy = ControllerConfig.for_robot(RobotParams.preset("desk_toy"))
    assert toy.task_space.natural_frequency == pytest.approx(4.0, rel=1e-12)
    assert toy.angle_mapper.error_gain == pytest.approx(30.0, rel=1e-12)
    ball = RobotParams.preset("roboball2")
    config = ControllerConfig.for_robot(ball)
    zero = inverse_response_zero(ball)
    assert config.task_space.natural_frequency == pytest.approx(zero / math.sqrt(20.0))
    assert config.task_space.natural_frequency == pytest.approx(1.795, abs=1e-3)
    assert config.angle_mapper.error_gain == pytest.approx(
        zero ** 2 / (4.0 * config.task_space.natural_frequency))
    assert config.angle_mapper.error_gain == pytest.approx(8.974, abs=1e-3)
    rtg = RobotParams.preset("rt_g")
    config = ControllerConfig.for_robot(rtg)
    assert config.task_space.natural_frequency == pytest.approx(config.pfl.natural_frequency / 5)
    assert config.task_space.natural_frequency == pytest.approx(1.650, abs=1e-3)
    assert config.angle_mapper.error_gain == pytest.approx(
        torque_limited_error_gain(rtg, config))
    assert config.angle_mapper.error_gain == pytest.approx(10.44, abs=0.01)
    # A user's base keeps its own values as the caps (no transport).
    given = ControllerConfig.for_robot(RobotParams.preset("desk_toy"), base=ControllerConfig())
    assert given.task_space.natural_frequency == 2.0 and given.angle_mapper.error_gain == 15.0


def test_the_family_keeps_every_bound_of_the_rule():
    """50 robots of the seeded family (the benchmark's): every derived (ωn1, K_e) is within
    step 0's transported nominal, ``pointing.largest_error_gain`` (K_v/2 with the rate
    feed-forward), the cascade separations (ωn1 <= ωn2/5, K_e/5) and the inverse-response
    bound; every stage-1 loop is stable, the smallest exact gain margin 2.02 (the rule keeps 2
    on the plateau); every fast closed-loop mode at rest (Drake ``Linearize``) has ζ >= 0.6,
    the smallest 0.803 (the transported K_e close to ωn2 on a small robot)."""
    from spherobot_drake.analysis.linearization import linearize_closed_loop
    from spherobot_drake.analysis.report import fast_mode_damping
    from spherobot_drake.control.pointing import largest_error_gain
    from spherobot_drake.control.robot_gains import (
        inverse_response_zero,
        similarity_scale,
        stage1_loop_margin,
    )
    from spherobot_drake.studies.families import random_robot_params
    rng = np.random.default_rng(13)
    margins, scales, dampings = [], [], []
    for _ in range(50):
        params = random_robot_params(rng)
        config = ControllerConfig.for_robot(params)
        s = similarity_scale(params)
        omega1, k_e = config.task_space.natural_frequency, config.angle_mapper.error_gain
        zero = inverse_response_zero(params)
        target = max(1.0, s)  # step 0: the paper's gains, carried only to faster robots
        assert omega1 <= 2.0 * target * (1 + 1e-12) and k_e <= 15.0 * target * (1 + 1e-12)
        assert k_e <= largest_error_gain(config.angle_mapper.rate_gain) * (1 + 1e-12)
        assert omega1 <= min(config.pfl.natural_frequency, k_e) / 5.0 * (1 + 1e-12)
        assert omega1 <= zero / math.sqrt(20.0) * (1 + 1e-12)
        assert 2.0 * omega1 * k_e / zero ** 2 <= 0.5 * (1 + 1e-12)
        margin = stage1_loop_margin(params, config)
        assert margin.stable
        margins.append(margin.gain_margin)
        scales.append(s)
        # Issue 12's target on the derived gains: fast modes (> 5 rad/s) at rest, ζ >= 0.6.
        dampings.append(fast_mode_damping(linearize_closed_loop(params, config))[1])
        assert dampings[-1] >= 0.6
    assert min(margins) == pytest.approx(2.019, abs=1e-3)  # plateau 0.5
    assert min(dampings) == pytest.approx(0.803, abs=2e-3)
    assert min(scales) == pytest.approx(0.642, abs=1e-3) and max(scales) == pytest.approx(
        1.698, abs=1e-3)  # radius 0.485 ... 0.069 m
