"""The presets' circles at the chosen integrator (issue 17, README "Issue 17: integrator per
robot"): what sets their steps, counted in steps and evaluations (machine-independent), not
timed."""


import numpy as np
import pytest

from spherobot_drake.dynamics import StateIndex
from spherobot_drake.integrator_choice import MAX_STEP
from spherobot_drake.params import RobotParams
from spherobot_drake.simulation import simulate


@pytest.mark.parametrize("preset", ["paper", "roboball2", "rt_g"])
def test_presets_roll_at_the_max_step_cap(preset):
    """Their loops' fastest modes (<= 60 1/s with the mapper's feed-forward) leave the max
    step at the 22 ms cap, and the steps sit there (9.5 s: 440-451 steps against 432 at the
    cap, about three evaluations each): the 60 s circle's 8253-8460 evaluations."""
    duration = 9.5
    result = simulate("circle", duration=duration, params=RobotParams.preset(preset))
    stats = result.statistics
    assert stats["rate_watch"]["max_steps"] == [MAX_STEP] * 3
    assert duration / MAX_STEP <= stats["steps"] <= 1.05 * duration / MAX_STEP
    assert stats["derivative_evaluations"] <= 3.1 * stats["steps"]


def test_desk_toy_circle_is_accuracy_bound():
    """Under error control alone (the default: the fixed rolling steps are opt-in,
    ``tests/test_rolling_steps.py``) the desk toy circles steadily from about 20 s on with
    steps far below its max step (4.1 ms against 22 ms): set by the error control (its
    actuator rates), not by its modes or the cap, which is why no max-step rule speeds it
    up."""
    result = simulate("circle", duration=25.0, params=RobotParams.preset("desk_toy"))
    assert np.isnan(result.statistics["rate_watch"]["fixed_steps"]).all()
    assert result.statistics["rate_watch"]["max_steps"] == [MAX_STEP] * 8
    times = np.asarray(result.step_samples["t"])
    late = np.diff(times[times >= 20.0]).mean()
    assert late == pytest.approx(4.11e-3, rel=0.05)
    assert late < 0.25 * MAX_STEP


@pytest.mark.parametrize("preset, ratio", [("paper", 1.0063), ("desk_toy", 1.3442)])
def test_spar_turns_at_about_the_rolling_rate(preset, ratio):
    """Why the desk toy's actuator rates are large on the paper's circle: the spar turns at
    about the rolling rate v/r (RMS over 20-25 s: paper 3.16 rad/s at v/r 3.14 1/s, desk toy
    16.9 at 12.6), four times the paper robot's at a quarter of its radius."""
    params = RobotParams.preset(preset)
    result = simulate("circle", duration=25.0, params=params)
    late = result.t >= 20.0
    spar_rate = np.sqrt(np.mean(result.state[late][:, StateIndex.ALPHA_DOT][:, 0] ** 2))
    rolling_rate = np.linalg.norm(result.v_ref[-1]) / params.radius
    assert spar_rate / rolling_rate == pytest.approx(ratio, abs=1e-3)
