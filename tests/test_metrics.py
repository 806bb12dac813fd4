"""metrics.py on synthetic results, with numbers worked out by hand."""

import math

import numpy as np
import pytest

from spherobot_drake.metrics import (
    ALPHA_P_LIMIT,
    circle_metrics,
    direction_metrics,
    summary_markdown,
)
from spherobot_drake.simulation import SimulationResult


def _result(t, *, position=None, velocity=None, p_ref=None, alpha_p=None):
    n = len(t)
    gamma, gamma_dot = np.zeros((n, 7)), np.zeros((n, 7))
    if position is not None:
        gamma[:, 0:2] = position
    if velocity is not None:
        gamma_dot[:, 0:2] = velocity
    if alpha_p is not None:
        gamma[:, 6] = alpha_p
    zeros2 = np.zeros((n, 2))
    return SimulationResult(scenario="synthetic", t=np.asarray(t, float), state=np.zeros((n, 13)),
                            gamma=gamma, gamma_dot=gamma_dot, beta=zeros2,
                            acceleration_desired=zeros2, alpha_desired=zeros2, torque=zeros2,
                            p_ref=zeros2 if p_ref is None else p_ref, v_ref=zeros2,
                            a_ref=zeros2)


def test_direction_metrics_interpolate_at_5_s_and_take_the_steady_max():
    t = np.array([0.0, 4.0, 6.0, 10.0, 15.0, 20.0])
    vx = np.array([0.0, 0.148, 0.15, 0.1505, 0.1492, 0.15])
    vy = np.array([0.0, 0.14, 0.15, 0.15, 0.15, 0.1503])
    m = direction_metrics(_result(t, velocity=np.column_stack([vx, vy])))
    assert m.velocity_at_check == pytest.approx((0.149, 0.145))
    assert m.relative_error_at_check == pytest.approx((0.001 / 0.15, 0.005 / 0.15))
    assert m.steady_max_error == pytest.approx(0.0008)  # |0.1492 - 0.15|; t = 10 s included
    assert m.settled_in_time and m.steady and m.passed


def test_direction_metrics_fail_outside_the_targets():
    t = np.array([0.0, 5.0, 10.0, 20.0])
    velocity = np.array([[0.0, 0.0], [0.142, 0.15], [0.15, 0.15], [0.15, 0.1512]])
    m = direction_metrics(_result(t, velocity=velocity))
    assert m.relative_error_at_check[0] == pytest.approx(0.008 / 0.15)  # 5.33 % > 5 %
    assert not m.settled_in_time
    assert m.steady_max_error == pytest.approx(0.0012) and not m.steady
    assert not m.passed


def test_direction_metrics_of_a_run_too_short_are_nan_and_fail():
    m = direction_metrics(_result([0.0, 1.0, 2.0], velocity=np.full((3, 2), 0.15)))
    assert all(math.isnan(v) for v in m.velocity_at_check)
    assert math.isnan(m.steady_max_error)
    assert not m.passed


def test_circle_metrics_over_the_window_only():
    t = np.array([0.0, 10.0, 20.0, 40.0, 60.0, 70.0])
    p_ref = np.zeros((6, 2))
    # errors |p - p_ref|: 1 (outside), 0.5 (outside), 0.03, 0.0, 0.04 (3-4-5 m / 100), 9 (outside)
    position = np.array([[1.0, 0.0], [0.0, 0.5], [0.03, 0.0], [0.0, 0.0], [0.024, 0.032],
                         [9.0, 0.0]])
    alpha_p = np.array([0.1, -1.2, 0.3, 0.0, 0.2, 0.0])
    m = circle_metrics(_result(t, position=position, p_ref=p_ref, alpha_p=alpha_p))
    assert m.rms_error == pytest.approx(math.sqrt((0.03 ** 2 + 0.04 ** 2) / 3))
    assert m.max_error == pytest.approx(0.04)
    assert m.max_abs_alpha_p == pytest.approx(1.2)  # over the whole run
    assert m.rms_error > 0.02  # 0.0289 m
    assert not m.tracking and m.alpha_p_ok and not m.passed


def test_circle_metrics_pass_and_the_alpha_limit():
    t = np.linspace(0.0, 60.0, 61)
    position = np.column_stack([np.full(61, 0.01), np.zeros(61)])
    m = circle_metrics(_result(t, position=position, p_ref=np.zeros((61, 2)),
                               alpha_p=np.full(61, -1.4)))
    assert m.rms_error == pytest.approx(0.01) and m.max_error == pytest.approx(0.01)
    assert ALPHA_P_LIMIT == pytest.approx(math.pi / 2 - 0.1)
    assert m.passed
    m = circle_metrics(_result(t, position=position, p_ref=np.zeros((61, 2)),
                               alpha_p=np.full(61, ALPHA_P_LIMIT)))
    assert not m.alpha_p_ok  # strictly below the limit


def test_summary_markdown_lists_every_metric():
    t = np.linspace(0.0, 60.0, 601)
    direction = direction_metrics(_result(t, velocity=np.full((601, 2), 0.15)))
    circle = circle_metrics(_result(t, position=np.zeros((601, 2)), p_ref=np.zeros((601, 2))))
    text = summary_markdown(direction, circle)
    lines = text.strip().splitlines()
    assert lines[0].startswith("| scenario | metric | measured | target | met |")
    assert len(lines) == 2 + 3 + 3
    assert "0.1500 m/s (0.00 % off)" in text and "0.000 mm/s" in text
    assert text.count("| yes |") == 6
    failed = summary_markdown(None, circle_metrics(_result([0.0, 1.0], position=np.ones((2, 2)),
                                                            p_ref=np.zeros((2, 2)))))
    assert "**no**" in failed and "direction" not in failed
