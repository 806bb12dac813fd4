"""Issue 14's verification: the contact plant against the no-slip plant in closed loop, low
friction, a 5° slope, set-point holding and the steepest slope climbed.

The runs are ``benchmarks/contact_study.py``'s and ``benchmarks/steepest_slope.py``'s (which
print the README's numbers); here they are asserted. The long ones are marked slow.
"""

from __future__ import annotations

import importlib.util
import math
import pathlib

import numpy as np
import pytest

from spherobot_drake.feasibility import robot_envelope
from spherobot_drake.metrics import circle_metrics
from spherobot_drake.params import RobotParams
from spherobot_drake.presets import load_preset
from spherobot_drake.terrain import Terrain


def _benchmark(name: str):
    path = pathlib.Path(__file__).resolve().parents[1] / "benchmarks" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


study = _benchmark("contact_study")
slopes = _benchmark("steepest_slope")

SLOPE = Terrain(slope=math.radians(5.0), downhill_direction=study.DOWNHILL_MINUS_Y)
ASYMMETRIC = RobotParams(
    radius=0.25, shell_mass=1.2, shell_inertia=(0.031, 0.047, 0.066), spar_mass=0.7,
    spar_inertia=(0.0021, 0.0052, 0.0063), pendulum_mass=1.3, pendulum_offset=0.17,
    pendulum_inertia=(0.0011, 0.0029, 0.0034), spar_viscous=0.03, pendulum_viscous=0.05)


@pytest.mark.slow
def test_paper_circle_at_friction_one_matches_the_no_slip_plant():
    row = study.compare_plants("circle", Terrain(friction=1.0), 60.0)
    contact = row["runs"]["contact"]
    assert row["completed"]
    assert circle_metrics(contact).passed
    assert row["path_gap_max"] <= 2e-3
    assert row["slip_max"] <= 1e-3


@pytest.mark.slow
def test_low_friction_slip_is_measured():
    row = study.compare_plants("circle", Terrain(friction=0.03), 20.0)
    contact = row["runs"]["contact"]
    # The paper circle's start asks for ~1.4 m/s², far more than μ g = 0.29 m/s² can give.
    assert row["slip_max"] > 0.05
    assert row["path_gap_max"] > 0.05  # it no longer follows the no-slip plant
    assert contact.slip_speed.max() == pytest.approx(row["slip_max"])
    # The run's status says so: tracking lost, slip among the causes.
    assert contact.status == "tracking lost"
    assert "slip (faster than" in contact.outcome.reason
    # At friction 1 the same run is ok and names no slip.
    assert row_ok_status() == ("ok", "")


def row_ok_status():
    result = study.simulate("circle", duration=5.0, plant="contact")
    return result.status, result.outcome.reason


@pytest.mark.slow
def test_plants_agree_on_a_five_degree_slope():
    row = study.compare_plants("circle", SLOPE, 20.0)
    assert row["completed"]
    assert row["path_gap_max"] <= 5e-3
    assert row["slip_max"] <= 2e-3


@pytest.mark.parametrize("params", [RobotParams(), ASYMMETRIC], ids=["defaults", "asymmetric"])
def test_set_point_is_held_on_a_five_degree_slope(params):
    """Both plants come to rest downhill of the set-point, at the offset where stage 1's PD
    commands the tilt that balances the slope (``predicted_hold_offset``)."""
    rows = study.hold_setpoint(SLOPE, 20.0, params)
    predicted = rows["predicted_offset"]
    for kind in ("no_slip", "contact"):
        hold = rows[kind]
        assert hold["completed"]
        assert hold["final_speed"] < 1e-4
        assert hold["offset_spread"] < 1e-4
        assert hold["offset"] == pytest.approx(predicted, rel=0.03)
        np.testing.assert_allclose(hold["offset_direction"], SLOPE.downhill(), atol=1e-3)
    assert abs(rows["no_slip"]["offset"] - rows["contact"]["offset"]) < 5e-3


@pytest.mark.parametrize("robot", ["paper", "desk_toy", "rt_g"])
def test_steepest_slope_climbed_is_the_checks_figure_within_ten_percent(robot):
    """The no-slip plant under the robot's own gains climbs at 0.1 m/s 10 % below the
    feasibility check's steepest slope and not 10 % above it (``benchmarks/steepest_slope.py``
    bisects: every robot within 3 %, README); the old figure (tilt from the vertical) is below
    what the robot climbs. rt_g's slow stage 2 (8.3 rad/s) climbs it only because stage 2's
    model has the slope (with a flat-ground model it stopped 16.8 % short)."""
    params = RobotParams() if robot == "paper" else load_preset(robot).params
    figure = robot_envelope(params, 0.5).max_slope  # the check's own figure
    assert slopes.check_figure(params, 0.5) == figure
    assert slopes.climbs(params, 0.9 * figure)
    assert not slopes.climbs(params, 1.1 * figure)
    assert slopes.old_figure(params, 0.5) < 0.85 * figure
