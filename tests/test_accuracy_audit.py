"""``benchmarks/accuracy_audit.py`` (session 11): the default integrator against RK5 1e-8 on
robots and paths outside the presets. Its bounds say what the docstring says, its similar
robot is similar, and one cheap row (the high-friction robot's direction step) is within the
bounds with the numbers measured."""

from __future__ import annotations

import math

import pytest
from benchmark_modules import load_benchmark

from spherobot_drake.params import RobotParams


@pytest.fixture(scope="module")
def audit():
    return load_benchmark("accuracy_audit")


def test_the_bounds_and_their_floors(audit):
    paper = RobotParams.preset("paper")
    assert audit.path_bound(paper) == pytest.approx(5e-4)
    assert audit.path_bound(paper.replace(radius=0.6, pendulum_offset=0.3)) == pytest.approx(
        1.5e-3)
    assert audit.path_bound(paper.replace(radius=0.05, pendulum_offset=0.03)) == 5e-4
    reference = {"tracking": (0.010, "length"), "torque share": (0.0, "share"),
                 "ripple": (2e-4, "velocity"), "max alpha_P": (0.3, "angle")}
    ours = {"tracking": (0.01019, "length"), "torque share": (0.0009, "share"),
            "ripple": (2.15e-4, "velocity"), "max alpha_P": (0.3, "angle")}
    relative = audit.deviations(ours, reference)
    assert relative["tracking"] == pytest.approx(0.019)  # relative to the 10 mm itself
    assert relative["torque share"] == pytest.approx(0.018)  # 0.0009 of the 0.05 floor
    assert relative["ripple"] == pytest.approx(0.015)  # 15 um/s of the 1 mm/s floor
    assert relative["max alpha_P"] == 0.0
    assert audit.within_bounds(4.9e-4, 5e-4, relative, (True, True))
    assert not audit.within_bounds(5.1e-4, 5e-4, relative, (True, True))
    assert not audit.within_bounds(4.9e-4, 5e-4, relative, (True, False))
    ours["torque share"] = (0.0011, "share")  # 2.2 % of the floor
    assert not audit.within_bounds(0.0, 5e-4, audit.deviations(ours, reference), (True, True))
    assert not audit.within_bounds(0.0, 5e-4, {"tracking": math.nan}, (True, True))
    ours["tracking"] = (0.01021, "length")  # 2.1 %
    ours["torque share"] = (0.0, "share")
    assert not audit.within_bounds(0.0, 5e-4, audit.deviations(ours, reference), (True, True))


def test_the_big_robot_is_the_paper_robot_similar(audit):
    paper = RobotParams.preset("paper")
    big = audit.similar(paper, 3.0)
    assert big.radius == pytest.approx(0.6) and big.total_mass == pytest.approx(27 * 4.0)
    # The same shape: inertia per m r^2, the offset per radius, limit per holding torque.
    for name, mass in (("shell_inertia", "shell_mass"), ("pendulum_inertia", "pendulum_mass")):
        assert (getattr(big, name)[0] / (getattr(big, mass) * big.radius ** 2)
                == pytest.approx(getattr(paper, name)[0]
                                 / (getattr(paper, mass) * paper.radius ** 2)))
    holding = [p.pendulum_mass * p.gravity * p.pendulum_offset for p in (paper, big)]
    assert big.spar_torque_limit / holding[1] == pytest.approx(
        paper.spar_torque_limit / holding[0])
    # Friction's rate b / J scales as the pendulum's sqrt(g / r): by 3^-1/2.
    assert (big.spar_viscous / big.pendulum_inertia[0]) == pytest.approx(
        paper.spar_viscous / paper.pendulum_inertia[0] / math.sqrt(3.0))
    names = [name for name, _, _ in audit.audit_robots()]
    assert {"big", "heavy", "light pendulum", "high friction", "servo"} <= set(names)
    assert len(names) == len(audit.FAMILY_INDICES) + 5 + 4 == 31


def test_a_cheap_row_is_within_the_bounds(audit):
    (name, params, controller), = audit.audit_robots(["high friction"])
    (case,) = audit.audit_cases(params, controller, ["direction"])
    assert case[4] == "feasible" and case[1].duration == 20.0
    row = audit.audit_row(name, params, controller, case)
    assert row["within"] and row["met"] == (True, True)
    # The friction's rate (about 190 1/s) sets the max step at the start (the first 3 s; the
    # re-measured loop's 27.5 1/s gives the 22 ms cap after that).
    assert row["integrator"] == "runge_kutta3"
    assert row["max_step"] == pytest.approx(7.27e-3, rel=0.01)
    assert row["evaluations"] == pytest.approx(3573, rel=0.02)
    assert row["path_gap"] < 1e-5  # 2 um measured
    relative = row["relative"]
    assert relative["ripple"] == pytest.approx(0.0178, abs=0.002)
    assert relative["tracking"] == pytest.approx(0.0162, abs=0.002)
    assert max(relative["torque share"], relative["max alpha_P"]) < 1e-3


@pytest.mark.slow
def test_a_row_outside_the_bounds_comes_inside_at_a_shorter_cap(audit, monkeypatch):
    """Family robot #42 (r = 0.193 m, pendulum 64 % of the mass) on its direction step: the
    default's 22 ms cap leaves the speed's RMS error 3.06 % off the reference's (the README's
    measured negative result); a 16 ms cap brings it within the bounds (1.07 %)."""
    from spherobot_drake import integrator_choice
    (name, params, controller), = audit.audit_robots(["#42"])
    (case,) = audit.audit_cases(params, controller, ["direction"])
    row = audit.audit_row(name, params, controller, case)
    assert row["max_step"] == 0.022 and row["evaluations"] == pytest.approx(2745, rel=0.02)
    assert not row["within"] and row["met"] == (True, True)  # the targets do not change
    assert row["relative"]["tracking"] == pytest.approx(0.0306, abs=0.003)
    assert row["relative"]["ripple"] == pytest.approx(0.0251, abs=0.003)
    assert row["path_gap"] < 5e-5
    monkeypatch.setattr(integrator_choice, "MAX_STEP", 0.016)
    shorter = audit.audit_row(name, params, controller, case, row["reference"])
    assert shorter["within"] and shorter["max_step"] == 0.016
    assert shorter["relative"]["tracking"] == pytest.approx(0.0107, abs=0.002)
    assert shorter["evaluations"] == pytest.approx(3765, rel=0.02)
