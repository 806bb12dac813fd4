"""``spherobot robots``, ``check``, ``--robot`` and the honest status of ``simulate``."""

from __future__ import annotations

import numpy as np
from test_cli import spherobot

WEAK = "radius: 0.2\nspar_torque_limit: 0.1\npendulum_torque_limit: 0.1\n"
#: The issue's user robot (issue 13: "a heavier robot of their own, 0.3 m radius, about 8 kg")
#: with 0.5 N*m motors: a 4 kg pendulum at 0.15 m (a 0.08 m cube), a 3 kg thin shell
#: (2/3 m r^2), a 1 kg spar rod of 0.6 m. Holding 0.5 rad would take 2.8 N*m.
USER_8KG = """\
radius: 0.3
shell_mass: 3.0
shell_inertia: [0.18, 0.18, 0.18]
spar_mass: 1.0
spar_inertia: [0.002, 0.03, 0.03]
pendulum_mass: 4.0
pendulum_offset: 0.15
pendulum_inertia: [0.004, 0.004, 0.004]
spar_torque_limit: 0.5
pendulum_torque_limit: 0.5
"""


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


def test_the_circle_with_0_5_nm_motors_is_flagged_runs_and_ends_tracking_lost(tmp_path):
    """Issue 13's target: the paper's circle with 0.5 N*m motors on the issue's own 0.3 m,
    8 kg robot: ``check`` says infeasible (and exits 1), ``simulate`` warns, runs the whole
    run, ends "tracking lost" with the reason, and exits 1."""
    (tmp_path / "user.yaml").write_text(USER_8KG)
    check = spherobot("check", "circle", "--robot", "user.yaml", cwd=tmp_path)
    assert check.returncode == 1
    assert "motor torque limit (weaker joint): 0.5 N*m" in check.stdout
    assert "verdict: infeasible (limited by the torque limit): needs 0.197 m/s^2 but only " \
        "0.1 m/s^2 is available" in check.stdout
    completed = spherobot("simulate", "circle", "--robot", "user.yaml", "--duration", 4,
                          "--no-plots", "--out", "o", cwd=tmp_path)
    assert completed.returncode == 1
    assert "warning: circle is infeasible for this robot" in completed.stderr
    assert "status: tracking lost (at t = 0.42 s position error above 0.25 m for 2 s" \
        in completed.stdout
    # The derived gains keep the tilt where the weak motors can hold it: the tilt saturates.
    assert "causes: tilt saturation (beta1 at 0.0424" in completed.stdout
    summary = (tmp_path / "o" / "circle_summary.md").read_text()
    assert "status: tracking lost" in summary and "infeasible" in summary
    with np.load(tmp_path / "o" / "circle.npz") as data:
        assert float(data["t"][-1]) == 4.0  # the whole run is in the files
