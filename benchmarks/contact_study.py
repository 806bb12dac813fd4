"""The contact plant against the no-slip plant, friction and slopes (issue 14, part 4).

Run from the repository root::

    python benchmarks/contact_study.py           # all rows, a few minutes
    python benchmarks/contact_study.py --quick   # shorter runs

Prints one row per check (the README's "Contact plant and terrain" numbers come from here).
Every run uses the default ``ControllerConfig`` (the paper's gains, max tilt 0.5 rad), not the
gains derived from the robot:

* the paper's circle at friction 1 on both plants: the circle targets on the contact plant,
  the largest distance between the two plants' paths, the largest slip speed;
* the circle at friction 0.03: slip speed and tracking on the contact plant, and the run's
  outcome;
* the circle on a 5° slope: the two plants' paths;
* a set-point held on the 5° slope (both plants): final speed, offset, the offset the
  controller's tilt relation predicts.

The steepest slope climbed against the feasibility check's figure is
``benchmarks/steepest_slope.py`` (across robots).
"""

from __future__ import annotations

import argparse
import math
import sys
import time

import numpy as np

from spherobot_drake.contact_plant import ContactPlantConfig
from spherobot_drake.control.tilt import tilt_acceleration
from spherobot_drake.metrics import circle_metrics
from spherobot_drake.params import RobotParams
from spherobot_drake.plants import PlantConfig
from spherobot_drake.scenarios import ControllerConfig, Scenario
from spherobot_drake.simulation import simulate
from spherobot_drake.terrain import Terrain

#: Downhill along the ground's −y: the circle and the climbs then start rolling about the
#: shell's x axis (the spar axis), far from the keyhole (scenarios.py).
DOWNHILL_MINUS_Y = -0.5 * math.pi


def _plant(kind: str, terrain: Terrain, time_step: float = 1e-3) -> PlantConfig:
    return PlantConfig(kind=kind, terrain=terrain,
                       contact=ContactPlantConfig(time_step=time_step))


def compare_plants(scenario: str | Scenario, terrain: Terrain, duration: float,
                   params: RobotParams | None = None) -> dict:
    """Run ``scenario`` on both plants; the path difference, slip and tracking."""
    params = params or RobotParams()
    runs = {}
    for kind in ("no_slip", "contact"):
        start = time.perf_counter()
        runs[kind] = simulate(scenario, duration=duration, params=params,
                              controller=ControllerConfig(), plant=_plant(kind, terrain))
        runs[kind].statistics["wall"] = time.perf_counter() - start
    no_slip, contact = runs["no_slip"], runs["contact"]
    count = min(len(no_slip.t), len(contact.t))
    gap = np.linalg.norm(no_slip.position[:count] - contact.position[:count], axis=1)
    error = np.linalg.norm(contact.position - contact.p_ref, axis=1)
    return {"runs": runs, "path_gap_max": float(gap.max()),
            "slip_max": float(contact.slip_speed.max()),
            "contact_rms": float(np.sqrt(np.mean(error ** 2))),
            "contact_max": float(error.max()),
            # Reached the end (a lagging run may still be classed "tracking lost").
            "completed": all(r.t[-1] >= duration - 1e-9 for r in runs.values()),
            "status": (no_slip.status, contact.status)}


def setpoint_scenario(duration: float) -> Scenario:
    """Hold the origin (set-point mode) from rest."""
    return Scenario(name="hold", reference="waypoints", waypoints=[[0.0, 0.0]],
                    duration=duration)


def predicted_hold_offset(params: RobotParams, slope: float, controller: ControllerConfig
                          ) -> float:
    """Offset [m] downhill at which set-point mode holds the robot on ``slope`` [rad].

    At rest the weights balance about the contact point when the pendulum is tilted
    ``β_w = asin(M r sin s / (m_P d))`` from the vertical, i.e. ``β = β_w − s`` from the
    ground's normal, the tilt the controller commands. Its stage 1 commands that tilt for the
    acceleration ``a(β)`` of the 1-D relation (``tilt_for_acceleration``), reached at the
    position error ``a / Kp`` (PD, at rest).
    """
    beta = math.asin(params.total_mass * params.radius * math.sin(slope)
                     / (params.pendulum_mass * params.pendulum_offset)) - slope
    kp = controller.task_space.natural_frequency ** 2
    return float(tilt_acceleration(params, beta, axis="y")) / kp


def hold_setpoint(terrain: Terrain, duration: float, params: RobotParams | None = None
                  ) -> dict:
    """Set-point hold on ``terrain`` on both plants: final speed and offset."""
    params = params or RobotParams()
    rows = {}
    for kind in ("no_slip", "contact"):
        result = simulate(setpoint_scenario(duration), params=params,
                          controller=ControllerConfig(), plant=_plant(kind, terrain))
        tail = result.t > duration - 2.0
        rows[kind] = {"completed": result.completed,
                      "final_speed": float(np.linalg.norm(result.velocity[-1])),
                      "offset": float(np.linalg.norm(result.position[-1])),
                      "offset_spread": float(np.ptp(np.linalg.norm(result.position[tail],
                                                                   axis=1))),
                      "offset_direction": result.position[-1] / max(
                          np.linalg.norm(result.position[-1]), 1e-12)}
    rows["predicted_offset"] = predicted_hold_offset(params, terrain.slope, ControllerConfig())
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="shorter runs")
    args = parser.parse_args(argv)
    circle_duration, slope_duration = (20.0, 10.0) if args.quick else (60.0, 20.0)

    print(f"# circle, friction 1, {circle_duration:g} s: contact plant vs no-slip plant")
    row = compare_plants("circle", Terrain(), circle_duration)
    contact = row["runs"]["contact"]
    if circle_duration >= 60.0:
        metrics = circle_metrics(contact)
        print(f"contact plant circle targets: RMS {metrics.rms_error * 1e3:.2f} mm, max "
              f"{metrics.max_error * 1e3:.2f} mm (20-60 s) -> passed {metrics.passed}")
    print(f"path gap max {row['path_gap_max'] * 1e3:.3f} mm; slip max "
          f"{row['slip_max'] * 1e3:.4f} mm/s; wall {contact.statistics['wall']:.1f} s")

    print(f"\n# circle, friction 0.03, {circle_duration:g} s: contact plant")
    row = compare_plants("circle", Terrain(friction=0.03), circle_duration)
    contact = row["runs"]["contact"]
    slipping = float(np.sum(np.diff(contact.t, append=contact.t[-1])[contact.slip_speed > 0.01]))
    print(f"slip max {row['slip_max']:.3f} m/s, time with slip > 1 cm/s {slipping:.1f} s; "
          f"tracking RMS {row['contact_rms'] * 1e3:.1f} mm, max "
          f"{row['contact_max'] * 1e3:.1f} mm; path gap to no-slip max "
          f"{row['path_gap_max'] * 1e3:.1f} mm")
    print(f"status: {contact.status} ({contact.outcome.reason})")

    slope = math.radians(5.0)
    terrain = Terrain(slope=slope, downhill_direction=DOWNHILL_MINUS_Y)
    print(f"\n# circle on a 5 deg slope (downhill -y), {slope_duration:g} s")
    row = compare_plants("circle", terrain, slope_duration)
    print(f"path gap max {row['path_gap_max'] * 1e3:.3f} mm; slip max "
          f"{row['slip_max'] * 1e3:.3f} mm/s; contact tracking RMS "
          f"{row['contact_rms'] * 1e3:.1f} mm")

    print(f"\n# set-point held on the 5 deg slope, {slope_duration:g} s")
    rows = hold_setpoint(terrain, slope_duration)
    for kind in ("no_slip", "contact"):
        hold = rows[kind]
        print(f"{kind}: final speed {hold['final_speed'] * 1e3:.3f} mm/s, offset "
              f"{hold['offset'] * 1e3:.2f} mm (spread over the last 2 s "
              f"{hold['offset_spread'] * 1e3:.3f} mm), direction "
              f"{np.round(hold['offset_direction'], 3)}")
    print(f"predicted offset (PD at rest, tilt relation): {rows['predicted_offset'] * 1e3:.2f} mm")

    return 0


if __name__ == "__main__":
    sys.exit(main())
