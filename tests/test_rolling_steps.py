"""Fixed RK3 steps where the shell rolls fast (issue 17's "every preset >= 20x";
``fixed_steps.rolling_step``, README "Issue 17", the desk toy)."""

import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from spherobot_drake.closed_loop import build_closed_loop, controller_with_mode, make_reference
from spherobot_drake.dynamics import StateIndex
from spherobot_drake.fixed_steps import (
    ROLLING_PER_STEP,
    expected_rolling,
    rolling_rate,
    rolling_step,
)
from spherobot_drake.integrator_choice import MAX_STEP, REMEASURE_PERIOD, stable_max_step
from spherobot_drake.params import RobotParams
from spherobot_drake.scenarios import named_scenario
from spherobot_drake.simulation import default_simulator_config, simulate


def test_rolling_rate_is_the_horizontal_angular_velocity():
    diagram = build_closed_loop(RobotParams(), reference=make_reference(named_scenario("circle")),
                                controller=controller_with_mode(None, "trajectory"),
                                with_loggers=False)
    simulator = Simulator(diagram)
    plant = diagram.GetSubsystemByName("plant")
    plant_context = plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    state = plant_context.get_continuous_state_vector().CopyToVector()
    state[StateIndex.OMEGA] = [3.0, -4.0, 12.0]  # the spin about the vertical does not count
    plant_context.SetContinuousState(state)
    assert rolling_rate(plant_context) == 5.0


def test_rolling_step_only_where_stable_and_cheaper():
    desk_toy = 2 * math.pi * 2.0 * 0.05 / 0.05  # the paper's circle: v / r [1/s] at r = 5 cm
    step = ROLLING_PER_STEP / desk_toy
    assert step == pytest.approx(7.958e-3, rel=1e-4)
    assert rolling_step(desk_toy, MAX_STEP, 0.0077) == step        # error control finer
    assert math.isnan(rolling_step(desk_toy, MAX_STEP, 0.0090))    # error control coarser
    assert rolling_step(desk_toy, MAX_STEP, math.nan) == step      # already fixed: go on
    assert math.isnan(rolling_step(desk_toy, 0.9 * step, 0.001))   # beyond the stable step
    assert math.isnan(rolling_step(0.0, MAX_STEP, 0.001))          # at rest
    # The paper robot's circle (v / r = pi 1/s): 31.8 ms, above the 22 ms cap; so for any
    # robot rolling slower than 0.1 / 22 ms = 4.55 1/s.
    assert math.isnan(rolling_step(math.pi, MAX_STEP, 0.001))
    assert math.isnan(rolling_step(ROLLING_PER_STEP / MAX_STEP, MAX_STEP, 0.001))


def test_expected_rolling_extrapolates_only_upwards():
    assert expected_rolling(0.0, 12.5) == 25.0     # from rest: twice the rate
    assert expected_rolling(10.5, 13.0) == 15.5    # speeding up
    assert expected_rolling(13.0, 10.5) == 10.5    # slowing down: the present rate
    assert expected_rolling(12.5, 12.5) == 12.5


def test_desk_toy_circle_switches_to_fixed_rolling_steps():
    """The desk toy on the paper's circle: the error control's mean step shrinks as it
    settles into circling (12.4, 12.2, 10.6, 9.0, 7.7 ms over the first five 3 s pieces);
    once it is below 0.1 rad of rolling (7.9 ms at 12.6 1/s; the rate extrapolated to the
    next piece's end where it rises), the next pieces run at fixed steps of that length,
    re-sized at each re-measurement."""
    duration = 24.5
    result = simulate("circle", duration=duration, params=RobotParams.preset("desk_toy"),
                      fixed_rolling_steps=True)
    stats = result.statistics
    watch = stats["rate_watch"]
    times = np.asarray(watch["times"])
    np.testing.assert_array_equal(times, REMEASURE_PERIOD * np.arange(1, 9))
    assert watch["max_steps"] == [stable_max_step(r) for r in watch["rates"]] == [MAX_STEP] * 8
    fixed, mean = np.asarray(watch["fixed_steps"]), np.asarray(watch["mean_steps"])
    np.testing.assert_allclose(mean[:5], [12.45e-3, 12.24e-3, 10.60e-3, 9.04e-3, 7.65e-3],
                               rtol=1e-3)
    assert np.isnan(fixed[:4]).all() and np.isnan(mean[5:]).all()
    rolling, expected = np.asarray(watch["rolling_rates"]), np.asarray(watch["expected_rolling"])
    previous = np.r_[0.0, rolling[:-1]]  # a start from rest
    np.testing.assert_array_equal(expected, np.maximum(rolling, 2 * rolling - previous))
    np.testing.assert_array_equal(fixed[4:], ROLLING_PER_STEP / expected[4:])
    # v / r = 12.57 1/s, but the shell's rate wobbles as it circles (10.55 1/s at 24 s)
    np.testing.assert_allclose(rolling[:7], 12.57, rtol=0.01)
    assert rolling[7] == pytest.approx(10.551, rel=1e-3)
    assert stats["fixed_step_from"] == 15.0
    assert stats["fixed_step_final"] == fixed[-1]
    assert stats["accuracy_in_use"] == 1e-2 and math.isnan(stats["accuracy_in_use_final"])
    assert f"fixed steps of {fixed[4] * 1e3:.3g} ms from t = 15 s" in stats["integrator_reason"]
    # Drake took those steps: every step of a fixed piece has its length but the last, cut
    # at the piece's end.
    steps = np.asarray(result.step_samples["t"])
    for k, start in enumerate(times[4:], start=4):
        end = min(start + REMEASURE_PERIOD, duration)
        piece = np.diff(steps[(steps >= start - 1e-12) & (steps <= end + 1e-12)])
        np.testing.assert_allclose(piece[:-1], fixed[k], rtol=1e-9)
        assert 0.0 < piece[-1] <= fixed[k] * (1 + 1e-9)
    assert stats["derivative_evaluations"] == 8514


def test_fixed_rolling_steps_are_opt_in():
    """By default the desk toy's circle stays under error control where the opt-in would
    switch (at 15 s: ``test_desk_toy_circle_switches_to_fixed_rolling_steps``), and the
    opt-in with a caller's ``SimulatorConfig`` is an error, not silently ignored."""
    stats = simulate("circle", duration=16.5, params=RobotParams.preset("desk_toy")).statistics
    assert math.isnan(stats["fixed_step_from"]) and math.isnan(stats["fixed_step_final"])
    assert np.isnan(stats["rate_watch"]["fixed_steps"]).all()
    assert stats["accuracy_in_use_final"] == 1e-2 and "fixed steps" not in \
        stats["integrator_reason"]
    with pytest.raises(ValueError, match="fixed_rolling_steps = True needs the chosen"):
        simulate("circle", duration=0.1, simulator_config=default_simulator_config(),
                 fixed_rolling_steps=True)


def rolling_steps_benchmark(monkeypatch):
    """``benchmarks/rolling_steps.py`` as a module (its folder on the path)."""
    import importlib.util
    import pathlib
    folder = pathlib.Path(__file__).parent.parent / "benchmarks"
    monkeypatch.syspath_prepend(str(folder))
    spec = importlib.util.spec_from_file_location("benchmark_rolling_steps",
                                                  folder / "rolling_steps.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_benchmark_sets_and_restores_the_rule(monkeypatch):
    """``benchmarks/rolling_steps.py`` runs the circle with the rule's constant (and the chosen
    RK3's accuracy) replaced, and restores both."""
    from spherobot_drake import fixed_steps, integrator_choice
    module = rolling_steps_benchmark(monkeypatch)
    explicit = integrator_choice.explicit_config
    desk_toy = RobotParams.preset("desk_toy")
    # 0.4 rad a step: 15.9 ms at the 25.1 1/s extrapolated from rest to 12.6 1/s at 3 s,
    # longer than the first piece's mean step (12.4 ms)
    fixed, cpu = module.run_with_rolling(0.4, None, None, desk_toy, duration=3.5)
    watch = fixed.statistics["rate_watch"]
    assert watch["expected_rolling"] == [2 * watch["rolling_rates"][0]]
    assert watch["fixed_steps"] == [0.4 / watch["expected_rolling"][0]] and cpu > 0.0
    assert fixed_steps.ROLLING_PER_STEP == ROLLING_PER_STEP
    looser, _ = module.run_with_rolling(math.inf, None, 3.77e-2, desk_toy, duration=3.5)
    assert looser.statistics["accuracy_in_use"] == 3.77e-2
    assert fixed_steps.ROLLING_PER_STEP == ROLLING_PER_STEP
    assert integrator_choice.explicit_config is explicit
    assert simulate("circle", duration=0.2).statistics["accuracy_in_use"] == 1e-2


def test_a_run_that_keeps_error_control_says_so():
    """The paper robot's circle: at 3 s, rolling at about pi 1/s after a start from rest, it
    is expected at 2 pi 1/s (0.1 rad in 15.7 ms), but the error control's first piece
    stepped longer (19.5 ms); from 6 s on 0.1 rad takes 31.8 ms, beyond the 22 ms max step.
    Every piece stays under error control."""
    stats = simulate("circle", duration=2 * REMEASURE_PERIOD + 0.5).statistics
    watch = stats["rate_watch"]
    assert np.isnan(watch["fixed_steps"]).all() and len(watch["fixed_steps"]) == 2
    rolling, expected = watch["rolling_rates"], watch["expected_rolling"]
    np.testing.assert_allclose(rolling, math.pi, rtol=0.02)
    assert expected[0] == 2 * rolling[0]  # a start from rest
    assert watch["mean_steps"][0] == pytest.approx(19.48e-3, rel=1e-3)
    assert ROLLING_PER_STEP / expected[0] < watch["mean_steps"][0]
    assert ROLLING_PER_STEP / expected[1] > MAX_STEP == watch["max_steps"][1]
    assert math.isnan(stats["fixed_step_from"]) and math.isnan(stats["fixed_step_final"])
    assert stats["accuracy_in_use_final"] == stats["accuracy_in_use"] == 1e-2
    assert "fixed steps" not in stats["integrator_reason"]


@pytest.mark.slow
def test_a_small_robot_on_a_fast_circle_within_the_bounds(monkeypatch):
    """Robot 34 of the family (r = 0.131 m) on a feasible circle rolling at 10 1/s
    (``rolling_steps.fast_circle``: 2.93 m, from rest over 3.2 s, then 30 s): the rule
    switches at 24 s and saves 5 % of the evaluations; the path stays within 1 mm of the
    RK5 1e-8 reference and every metric within 2 %, as under error control alone, and both
    meet issue 13's targets. (Other fast circles miss these bounds: README, issue 17.)"""
    module = rolling_steps_benchmark(monkeypatch)
    (_, params), = module.small_robots(["34"])
    case = module.family_case(params, 10.0)
    assert case["verdict"] == "feasible" and case["radius"] == pytest.approx(2.93, abs=5e-3)
    off, on = case["off"], case["on"]
    assert math.isnan(off["result"].statistics["fixed_step_from"])
    assert on["result"].statistics["fixed_step_from"] == 24.0
    evaluations = [r["result"].statistics["derivative_evaluations"] for r in (off, on)]
    assert evaluations == [9555, 8991]
    for run in (off, on):
        assert run["path"] < 1e-3 and run["worst"][0] < 0.02
        assert run["metrics"]["met"] and run["result"].status == "ok"
        assert run["torque_share_change"] == 0.0
    assert on["path"] == pytest.approx(103e-6, abs=1e-6)
    assert off["path"] == pytest.approx(107e-6, abs=1e-6)


@pytest.mark.slow
def test_a_small_robot_on_a_fast_circle_where_the_rule_misses_the_bounds(monkeypatch):
    """A known miss, kept as a test so that it cannot be forgotten: robot 38 (r = 0.091 m) on
    a feasible circle rolling at 6 1/s (1.41 m). Error control alone stays 36 µm and 0.14 %
    from the RK5 1e-8 reference; the rule switches at 21 s to fixed 16.7 ms steps (0.1 rad)
    while the error control's mean step was still falling (21.9 -> 16.5 ms, 9.9 ms by the
    end under error control alone) and ends 0.98 mm and 3.4 % (max_error) off. A rule that
    fixes this should update this test and README issue 17."""
    module = rolling_steps_benchmark(monkeypatch)
    (_, params), = module.small_robots(["38"])
    case = module.family_case(params, 6.0)
    off, on = case["off"], case["on"]
    assert case["verdict"] == "feasible"
    assert on["result"].statistics["fixed_step_from"] == 21.0
    evaluations = [r["result"].statistics["derivative_evaluations"] for r in (off, on)]
    assert evaluations == [8178, 5964]
    assert off["path"] < 50e-6 and off["worst"][0] < 0.002
    assert on["path"] == pytest.approx(975e-6, abs=1e-6)
    assert on["worst"] == (pytest.approx(0.0344, abs=1e-4), "max_error")
    assert on["metrics"]["met"] and off["metrics"]["met"]
