"""The latency-aware gain rule (SIMC), the state predictor and the latency targets."""

import math

import numpy as np
import pytest

from spherobot_drake.control.gains import (
    crossover_per_natural_frequency,
    gains_for_latency,
    loop_latency,
)
from spherobot_drake.scenarios import ControllerConfig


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
