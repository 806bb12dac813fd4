"""Issue 13's targets on a small subset (the family is in benchmarks/robot_family.py)."""

from __future__ import annotations

import pathlib
import sys

import numpy as np
import pytest

from spherobot_drake.metrics import circle_metrics, direction_metrics
from spherobot_drake.params import RobotParams
from spherobot_drake.scenarios import ControllerConfig
from spherobot_drake.simulation import simulate

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "benchmarks"))
import robot_family  # noqa: E402


@pytest.mark.slow
def test_paper_robot_with_its_derived_gains_meets_the_paper_targets():
    circle = simulate("circle", params=RobotParams())  # a robot, no gains: derived gains
    metrics = circle_metrics(circle)
    assert circle.status == "ok" and metrics.passed, metrics
    assert metrics.rms_error < 0.005
    direction = direction_metrics(simulate("direction", params=RobotParams()))
    assert direction.passed, direction


@pytest.mark.slow
@pytest.mark.parametrize("robot, path", [("roboball2", "direction"), ("rt_g", "circle"),
                                         ("desk_toy", "figure-eight")])
def test_presets_on_paths_sized_by_the_check(robot, path):
    params = RobotParams.preset(robot)
    controller = ControllerConfig.for_robot(params)
    cases = {c[0]: c for c in robot_family.scenarios_for(params, controller, quick=True)}
    kind, scenario, extra = cases[path]
    trajectory = extra if scenario.reference == "trajectory" else None
    result = simulate(scenario, params=params, controller=controller, trajectory=trajectory)
    assert result.verdict.verdict == "feasible"
    measured = robot_family.measure(result, params, controller, kind)
    assert result.status == "ok" and not measured["tumbled"], result.outcome.reason
    assert measured["torque_share"] <= 0.01
    if kind != "direction":
        assert measured["tracking"] <= measured["target"], measured
    else:
        assert measured["tracking"] <= 0.01 * np.hypot(*scenario.velocity), measured
