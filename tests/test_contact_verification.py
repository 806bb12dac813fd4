"""Issue 14's verification: the contact plant against the no-slip plant in closed loop, low
friction, a 5° slope, set-point holding and the steepest slope climbed.

The runs are ``benchmarks/contact_study.py``'s (which prints the README's numbers); here they
are asserted. The long ones are marked slow.
"""

from __future__ import annotations

import importlib.util
import math
import pathlib

import numpy as np
import pytest

from spherobot_drake.metrics import circle_metrics
from spherobot_drake.params import RobotParams
from spherobot_drake.terrain import Terrain

_PATH = pathlib.Path(__file__).resolve().parents[1] / "benchmarks" / "contact_study.py"
_SPEC = importlib.util.spec_from_file_location("contact_study", _PATH)
study = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(study)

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


@pytest.mark.slow
@pytest.mark.parametrize("params", [RobotParams(), ASYMMETRIC], ids=["defaults", "asymmetric"])
def test_steepest_slope_climbed_matches_the_static_balance(params):
    """Bisection on the slope the robot climbs at 0.1 m/s, against the static balance with the
    controller's tilt limit measured from the slope's normal (the controller's frame):
    measured 3.5 % (defaults) and 3.1 % (asymmetric) below it."""
    beta = study.usable_tilt(params, 0.5)
    tolerance = math.radians(0.2)
    climbed = study.steepest_climb(params, max_tilt=0.5, tolerance=tolerance)
    expected = study.static_slope(params, beta, from_normal=True)
    assert expected * 0.95 < climbed < expected + tolerance
    # The feasibility check's formula takes the tilt from the vertical: 20-30 % lower here.
    assert climbed > 1.1 * study.static_slope(params, beta, from_normal=False)
