"""Seeded smooth random drives through the keyhole (issue 12): one row per drive.

Run: PYTHONPATH=$PWD python benchmarks/random_drives.py [--seeds 20] [--duration 600]
     [--first-seed 0] [--mapper robust|paper]

Each drive is ``drives.random_drive_trajectory(seed, duration)`` (a spline through a random
point every 10 s, speed <= 0.3 m/s) tracked by the default controller (trajectory mode,
eq. 19) on the paper's robot with its 5 N·m limits. A row gives the keyhole passes
(``metrics.keyhole_passes``), the position error RMS and max over the whole drive, the peak
torque demanded, the time at a torque limit, the mapper's largest pointing error and "ok"
(finished, no tumble: ``metrics.tumbled``); the last line says whether every drive met the
targets (no tumble, RMS <= 1 cm, max <= 5 cm, time at a torque limit <= 0.5 %). Exit status
1 if one did not. ``--when`` adds a line per drive: when [s] the peak torque and the max error
happened, and the keyhole passes' times (is a peak at a pass?).
"""

from __future__ import annotations

import argparse
import dataclasses
import pathlib
import sys
import time

import numpy as np

from spherobot_drake.closed_loop import stage2_torque_limits
from spherobot_drake.drives import random_drive_trajectory
from spherobot_drake.metrics import tracking_metrics
from spherobot_drake.params import RobotParams
from spherobot_drake.scenarios import ControllerConfig, Scenario
from spherobot_drake.simulation import simulate

sys.path.insert(0, str(pathlib.Path(__file__).parent))
from wobble_option import add_wobble_damping_argument, wobble_damping  # noqa: E402, I001


def run_drive(seed: int, duration: float, mapper: str = "robust"):
    """Simulate one drive; return ``(metrics, wall-clock seconds, when)``, ``when`` the times
    [s] of the peak |τ demanded| / limit and of the max position error."""
    controller = ControllerConfig()
    controller.angle_mapper = dataclasses.replace(controller.angle_mapper, mode=mapper)
    trajectory = random_drive_trajectory(seed, duration)
    start = time.perf_counter()
    # 10 Hz logs (the statistics need no more; the monitor counts keyhole passes every step).
    result = simulate(Scenario(name=f"drive {seed}", reference="trajectory",
                               duration=duration), trajectory=trajectory, controller=controller,
                      log_period=0.1)
    wall = time.perf_counter() - start
    limits = stage2_torque_limits(RobotParams(), controller)
    demanded = result.torque_demanded if result.torque_demanded is not None else result.torque
    error = np.linalg.norm(result.position - result.p_ref, axis=1)
    when = (float(result.t[np.argmax(np.max(np.abs(demanded) / np.asarray(limits), axis=1))]),
            float(result.t[np.argmax(error)]))
    return tracking_metrics(result, torque_limits=limits), wall, when


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20, help="number of drives (20)")
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--duration", type=float, default=600.0, help="seconds per drive")
    parser.add_argument("--mapper", default="robust", choices=("robust", "paper"))
    parser.add_argument("--when", action="store_true",
                        help="per drive: the times of the peak torque, the max error, the passes")
    add_wobble_damping_argument(parser)
    args = parser.parse_args(argv)
    with wobble_damping(args.wobble_damping):
        return run(args)


def run(args) -> int:
    """The drives ``main``'s arguments ask for (inside ``--wobble-damping``'s setting)."""
    print(f"{args.seeds} drives of {args.duration:g} s, mapper {args.mapper}")
    print(f"{'seed':>4} {'passes':>6} {'rms_cm':>7} {'max_cm':>7} {'peak_tau/lim':>12} "
          f"{'at_limit_%':>10} {'max_pointing_rad':>16} {'ok':>5} {'met':>4} {'wall_s':>7}")
    all_met = True
    for seed in range(args.first_seed, args.first_seed + args.seeds):
        m, wall, (peak_at, max_at) = run_drive(seed, args.duration, args.mapper)
        all_met &= m.passed
        print(f"{seed:>4} {m.passes.count:>6} {100 * m.rms_error:>7.3f} {100 * m.max_error:>7.3f} "
              f"{m.peak_torque_ratio:>12.3f} {100 * m.time_at_torque_limit:>10.3f} "
              f"{m.max_pointing_error:>16.3f} {str(m.completed and not m.tumbled):>5} "
              f"{'yes' if m.passed else 'NO':>4} {wall:>7.1f}", flush=True)
        if args.when:
            passes = ", ".join(f"{t:.1f}" for t in m.passes.times)
            print(f"     seed {seed}: peak torque at {peak_at:.1f} s, max error at {max_at:.1f} s;"
                  f" keyhole passes: {passes + ' s' if passes else 'none'}", flush=True)
    print(f"all drives met the targets: {'yes' if all_met else 'NO'}")
    return 0 if all_met else 1


if __name__ == "__main__":
    sys.exit(main())
