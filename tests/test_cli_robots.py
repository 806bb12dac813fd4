"""``spherobot robots``, ``check``, ``--robot`` and the honest status of ``simulate``."""

from __future__ import annotations

import numpy as np
from test_cli import spherobot

WEAK = "radius: 0.2\nspar_torque_limit: 0.1\npendulum_torque_limit: 0.1\n"


def test_robots_lists_every_preset(tmp_path):
    completed = spherobot("robots", cwd=tmp_path)
    assert completed.returncode == 0, completed.stderr
    for name in ("paper", "roboball2", "desk_toy", "rt_g"):
        assert f"\n{name} " in completed.stdout
    assert "0.095 m" in completed.stdout and "73.4 kg" in completed.stdout


def test_check_prints_the_envelope_and_a_verdict(tmp_path):
    completed = spherobot("check", "circle", "--robot", "paper", cwd=tmp_path)
    assert completed.returncode == 0, completed.stderr
    assert "holding torque at the controller's max tilt 0.5 rad: 1.13 N*m" in completed.stdout
    assert "largest steady acceleration: 1.39 m/s^2 along shell x" in completed.stdout
    assert "distance to the keyhole driving along shell x: 0.314 m" in completed.stdout
    assert "verdict: feasible" in completed.stdout
    (tmp_path / "weak.yaml").write_text(WEAK)
    weak = spherobot("check", "circle", "--robot", "weak.yaml", cwd=tmp_path)
    assert weak.returncode == 1
    assert "verdict: infeasible (limited by the torque limit)" in weak.stdout
    unknown = spherobot("check", "--robot", "nope", cwd=tmp_path)
    assert unknown.returncode == 2 and "not a preset" in unknown.stderr


def test_an_infeasible_circle_is_flagged_runs_and_ends_tracking_lost(tmp_path):
    (tmp_path / "weak.yaml").write_text(WEAK)
    completed = spherobot("simulate", "circle", "--robot", "weak.yaml", "--duration", 8,
                          "--no-plots", "--out", "o", cwd=tmp_path)
    assert completed.returncode == 1
    assert "warning: circle is infeasible for this robot" in completed.stderr
    assert "status: tracking lost (at t = " in completed.stdout
    # The derived gains keep the tilt where the weak motors can hold it: the tilt saturates.
    assert "causes: tilt saturation (beta1 at 0.0212" in completed.stdout
    summary = (tmp_path / "o" / "circle_summary.md").read_text()
    assert "status: tracking lost" in summary and "infeasible" in summary
    with np.load(tmp_path / "o" / "circle.npz") as data:
        assert float(data["t"][-1]) == 8.0  # the whole run is in the files
