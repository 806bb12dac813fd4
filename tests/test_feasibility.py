"""feasibility.py: the envelope's closed forms against independent computations, the verdict."""

from __future__ import annotations

import math

import numpy as np
import pytest

from spherobot_drake.control.tilt import tilt_acceleration
from spherobot_drake.feasibility import (
    Demand,
    FeasibilityConfig,
    axis_acceleration,
    axis_peak_tilt,
    check_demand,
    check_scenario,
    holding_torque,
    robot_envelope,
    scenario_demand,
    steepest_slope,
    step_response_peak_rate,
    tilt_for_axis_acceleration,
)
from spherobot_drake.params import RobotParams
from spherobot_drake.scenarios import CircleSpec, Scenario, named_scenario

PAPER = RobotParams()


def test_holding_torque_of_the_paper_robot():
    assert holding_torque(PAPER, 0.5) == pytest.approx(2.0 * 9.81 * 0.12 * math.sin(0.5),
                                                       rel=1e-15)
    assert holding_torque(PAPER, 0.5) == pytest.approx(1.128759, abs=1e-6)


@pytest.mark.parametrize("axis", ["x", "y"])
def test_axis_relation_is_the_tilt_module_one_and_its_inverse_and_peak(axis):
    rng = np.random.default_rng(3)
    for _ in range(20):
        radius = rng.uniform(0.1, 0.5)
        params = PAPER.replace(radius=radius, pendulum_mass=rng.uniform(0.5, 5),
                               pendulum_offset=radius * rng.uniform(0.2, 0.9))
        beta = rng.uniform(0.01, 1.0)
        a = axis_acceleration(params, beta, axis)
        assert a == pytest.approx(float(tilt_acceleration(params, beta, axis)), rel=1e-14)
        peak = axis_peak_tilt(params, axis)
        grid = np.linspace(0.0, math.pi, 200001)
        values = [axis_acceleration(params, b, axis) for b in grid[::100]]
        assert grid[::100][int(np.argmax(values))] == pytest.approx(peak, abs=2e-3)
        if beta < peak:
            assert tilt_for_axis_acceleration(params, a, axis) == pytest.approx(beta, abs=1e-12)
        assert math.isnan(tilt_for_axis_acceleration(
            params, 1.001 * axis_acceleration(params, peak, axis), axis))


def test_paper_envelope_numbers():
    envelope = robot_envelope(PAPER, 0.5)
    assert envelope.max_tilt == 0.5 and envelope.tilt_limited_by == "controller max tilt"
    assert envelope.torque_limited_tilt == pytest.approx(math.pi / 2)  # 2.5 N*m > 2.35 N*m
    # x: J = Iyy_S + Iyy_D = 0.044; y: J = Ixx_S = 0.04; M r^2 = 0.16, m r d = 0.048.
    for axis, J in (("x", 0.044), ("y", 0.04)):
        expected = 0.2 * 2.0 * 9.81 * 0.12 * math.sin(0.5) / (J + 0.16 - 0.048 * math.cos(0.5))
        assert envelope.max_acceleration[axis] == pytest.approx(expected, rel=1e-14)
    assert envelope.max_acceleration["x"] == pytest.approx(1.39460, abs=1e-5)
    assert envelope.keyhole_distance == pytest.approx(0.2 * math.pi / 2, rel=1e-15)
    assert envelope.circle_speed(2.0) == pytest.approx(math.sqrt(2.0 * 1.39460), abs=1e-5)
    assert math.isinf(envelope.max_rolling_speed)


def _moment_about_contact(params: RobotParams, slope: float, tilt_from_vertical: float
                          ) -> float:
    """Horizontal moment arm sum ``Σ m x`` [kg m] of the weights about the contact point on
    ``slope``: every body's centre ``r sin s`` downhill of the contact (shell and spar centred
    at the sphere centre), the pendulum's mass ``d sin β_w`` uphill of the centre."""
    downhill = params.total_mass * params.radius * math.sin(slope)
    return params.pendulum_mass * params.pendulum_offset * math.sin(tilt_from_vertical) \
        - downhill


@pytest.mark.parametrize("seed", range(4))
def test_steepest_slope_balances_the_moments_about_the_contact_point(seed):
    """Random robots: the controller's tilt β is measured from the ground's normal, so the
    pendulum is β + s from the vertical and the moments balance at the figure; where the
    motor is the limit, its full torque holds the pendulum's weight there."""
    rng = np.random.default_rng(seed)
    radius = rng.uniform(0.05, 0.5)
    params = PAPER.replace(radius=radius, pendulum_offset=rng.uniform(0.2, 0.8) * radius,
                           shell_mass=rng.uniform(0.2, 30), spar_mass=rng.uniform(0.1, 10),
                           pendulum_mass=rng.uniform(0.2, 80))
    weight = params.pendulum_mass * params.gravity * params.pendulum_offset
    for tilt in rng.uniform(0.1, 1.4, 5):
        strong = params.replace(spar_torque_limit=2 * weight, pendulum_torque_limit=2 * weight)
        s = steepest_slope(strong, tilt)
        assert _moment_about_contact(params, s, tilt + s) == pytest.approx(0.0, abs=1e-12)
        assert robot_envelope(strong, tilt).max_slope == pytest.approx(
            steepest_slope(strong, min(tilt, robot_envelope(strong, tilt).peak_tilt)),
            rel=1e-15)
        # A weaker motor than that holding needs: its full torque sets the slope.
        limit = 0.9 * weight * math.sin(tilt + s)
        weak = params.replace(spar_torque_limit=limit, pendulum_torque_limit=5 * limit)
        s_weak = steepest_slope(weak, tilt)
        assert s_weak < s
        beta_w = math.asin(limit / weight)  # the tilt from the vertical the motor holds
        assert _moment_about_contact(params, s_weak, beta_w) == pytest.approx(0.0, abs=1e-12)


def test_steepest_slope_of_the_paper_robot():
    # tan s = m_P d sin 0.5 / (M r - m_P d cos 0.5), m_P d = 0.24, M r = 0.8.
    expected = math.atan(0.24 * math.sin(0.5) / (0.8 - 0.24 * math.cos(0.5)))
    assert robot_envelope(PAPER, 0.5).max_slope == pytest.approx(expected, rel=1e-14)
    assert math.degrees(expected) == pytest.approx(11.05, abs=0.01)


def test_weak_motors_limit_the_tilt():
    weak = PAPER.replace(spar_torque_limit=0.5, pendulum_torque_limit=2.0)
    envelope = robot_envelope(weak, 0.5)
    assert envelope.torque_limit == 0.5 and envelope.tilt_limited_by == "torque limit"
    assert envelope.max_tilt == pytest.approx(math.asin(0.25 / (2.0 * 9.81 * 0.12)), rel=1e-14)
    half = robot_envelope(weak, 0.5, FeasibilityConfig(holding_fraction=1.0))
    assert half.max_tilt == pytest.approx(math.asin(0.5 / (2.0 * 9.81 * 0.12)), rel=1e-14)


def test_rated_motor_speed_limits_the_rolling_speed():
    envelope = robot_envelope(PAPER.replace(spar_max_speed=2.0), 0.5)
    assert envelope.max_rolling_speed == pytest.approx(0.4, rel=1e-15)
    assert envelope.circle_speed(100.0) == pytest.approx(0.4, rel=1e-15)
    verdict = check_scenario(PAPER.replace(spar_max_speed=2.0), named_scenario("circle"))
    assert verdict.verdict == "infeasible" and verdict.limiting_factor == "motor speed"


@pytest.mark.parametrize("zeta", [0.4, 0.7, 1.0, 1.5])
def test_step_response_peak_rate(zeta):
    t = np.linspace(0, 40, 400001)
    # Impulse response of wn^2/(s^2 + 2 zeta wn s + wn^2) for wn = 1 by integration.
    y, ydot, best = 0.0, 0.0, 0.0
    dt = t[1] - t[0]
    for _ in t:
        yddot = 1.0 - y - 2 * zeta * ydot
        ydot += dt * yddot
        y += dt * ydot
        best = max(best, ydot)
    assert step_response_peak_rate(zeta) == pytest.approx(best, rel=1e-3)
    if zeta == 1.0:
        assert step_response_peak_rate(zeta) == math.exp(-1.0)


def test_demands_of_the_named_scenarios():
    circle = scenario_demand(named_scenario("circle"))
    assert circle.peak_acceleration == pytest.approx(2.0 * (2 * math.pi * 0.05) ** 2, rel=1e-14)
    assert circle.acceleration == pytest.approx(1.5 * circle.peak_acceleration, rel=1e-14)
    assert circle.peak_speed == pytest.approx(0.6283, abs=1e-4)
    direction = scenario_demand(named_scenario("direction"))
    assert direction.peak_acceleration == pytest.approx(0.15 * math.sqrt(2) * 2.0 / math.e,
                                                        rel=1e-14)


def test_verdicts_and_the_limiting_factor():
    envelope = robot_envelope(PAPER, 0.5)
    a_max = envelope.max_acceleration["x"]
    assert check_demand(PAPER, Demand(0.5 * a_max, 0.9 * a_max, 0.1, ""), envelope).feasible
    marginal = check_demand(PAPER, Demand(0.9 * a_max, 1.2 * a_max, 0.1, ""), envelope)
    assert marginal.verdict == "marginal" and marginal.limiting_factor == "controller max tilt"
    assert math.isnan(marginal.tilt_needed) is False or marginal.tilt_needed > 0.5
    infeasible = check_demand(PAPER, Demand(1.1 * a_max, 1.6 * a_max, 0.1, ""), envelope)
    assert infeasible.verdict == "infeasible"
    fast = Scenario(name="fast", reference="circle",
                    circle=CircleSpec(radius=0.2, frequency=1.0, centre=[-0.2, 0.0]))
    assert check_scenario(PAPER, fast).verdict == "infeasible"
    weak = PAPER.replace(spar_torque_limit=0.1, pendulum_torque_limit=0.1)
    verdict = check_scenario(weak, named_scenario("circle"))
    assert verdict.verdict == "infeasible" and verdict.limiting_factor == "torque limit"
    assert "torque" in verdict.reason


def test_feasible_verdict_reports_tilt_and_torque_needed():
    verdict = check_scenario(PAPER, named_scenario("circle"))
    assert verdict.feasible
    a = 1.5 * 2.0 * (2 * math.pi * 0.05) ** 2
    assert axis_acceleration(PAPER, verdict.tilt_needed, "x") == pytest.approx(a, rel=1e-12)
    assert verdict.torque_needed == pytest.approx(holding_torque(PAPER, verdict.tilt_needed))


def test_bad_config_is_a_clear_error():
    with pytest.raises(ValueError, match="holding_fraction"):
        FeasibilityConfig(holding_fraction=0.0)
    with pytest.raises(ValueError, match="tracking_margin"):
        FeasibilityConfig(tracking_margin=-1.0)
