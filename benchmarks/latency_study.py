"""The latency-aware gain rule across robots and latencies: the 60 s circle with a delayed sensor.

Run: python benchmarks/latency_study.py [--duration 60] [--robots paper,small] [--quick]

For each (robot, sample period, delay) and each way of handling the latency it prints one row:
the gains the rule chose (``ControllerConfig.for_latency``: stage-2 ωn₂ and stage-1 ωn₁), the
position error RMS and max over t in [20, 60] s (``metrics.circle_metrics``), the largest
|α_P|, whether the robot tumbled (``metrics.tumbled``) and the wall time. Ways:

* ``predictor``: what ``simulate(..., sensor=...)`` does by default when the sensor has a delay
  (state predictor + the rule with θ = T/2);
* ``no sensor (true state)``: the reference row, default gains (T and delay print as 0);
* ``rule only``: the rule with θ = delay + T/2 and no predictor (``predict_state=False``);
* ``predictor, model 1.2`` / ``0.8``: the predictor and PFL with every mass and inertia of
  their model 20 % off (paper robot only);
* ``…, noisy``: with measurement noise (:data:`NOISE`: 2 mm, 5 mrad, 0.01 rad/s, 2 mrad,
  0.01 rad/s; paper robot only).

The robots are the paper's defaults and three others that differ in size, mass distribution and
gravity; all keep the default 5 N·m torque limits.
"""

from __future__ import annotations

import argparse
import pathlib
import sys
import time

import numpy as np

from spherobot_drake.metrics import circle_metrics, tumbled
from spherobot_drake.params import RobotParams
from spherobot_drake.scenarios import ControllerConfig, named_scenario
from spherobot_drake.sensors import SensorConfig
from spherobot_drake.simulation import simulate

sys.path.insert(0, str(pathlib.Path(__file__).parent))
from wobble_option import add_wobble_damping_argument, wobble_damping  # noqa: E402, I001

ROBOTS = {
    "paper": RobotParams(),
    "small": RobotParams(radius=0.12, shell_mass=0.6, shell_inertia=(0.0058, 0.0058, 0.0058),
                         spar_mass=0.2, spar_inertia=(0.0004, 0.0008, 0.0008),
                         pendulum_mass=0.9, pendulum_offset=0.07,
                         pendulum_inertia=(0.0003, 0.0003, 0.0003)),
    "heavy": RobotParams(radius=0.25, shell_mass=3.0, shell_inertia=(0.12, 0.12, 0.12),
                         spar_mass=0.8, spar_inertia=(0.004, 0.008, 0.008),
                         pendulum_mass=3.5, pendulum_offset=0.16,
                         pendulum_inertia=(0.003, 0.003, 0.003)),
    "asymmetric": RobotParams(
        radius=0.25, shell_mass=1.2, shell_inertia=(0.031, 0.047, 0.066), spar_mass=0.7,
        spar_inertia=(0.0021, 0.0052, 0.0063), pendulum_mass=1.3, pendulum_offset=0.17,
        pendulum_inertia=(0.0011, 0.0029, 0.0034), gravity=9.7, spar_viscous=0.03,
        pendulum_viscous=0.05),
}

#: Measurement noise of the noisy rows (standard deviations, ``SensorConfig`` fields, SI).
NOISE = {"position_noise": 0.002, "orientation_noise": 0.005, "shell_rate_noise": 0.01,
         "actuator_angle_noise": 0.002, "actuator_rate_noise": 0.01, "seed": 3}

LATENCIES = [(0.005, 0.005), (0.01, 0.01), (0.02, 0.02), (0.01, 0.03)]  # (T, delay) [s]
QUICK_LATENCIES = [(0.01, 0.01), (0.02, 0.02)]
#: The reference row of each robot: no sensor, the controllers read the true state.
BASELINE = "no sensor (true state)"


def run_row(robot: str, period: float, delay: float, way: str, duration: float) -> str:
    """One simulation; the printed row."""
    params = ROBOTS[robot]
    if way == BASELINE:
        sensor, predicted, controller = None, None, ControllerConfig()
    else:
        noise = NOISE if way.endswith("noisy") else {}
        sensor = SensorConfig(sample_period=period, delay=delay, **noise)
        predicted = not way.startswith("rule only")
        controller = ControllerConfig.for_latency(period, delay, predicted=predicted)
    if way.startswith("predictor, model"):
        controller.model_scale = float(way.split()[-1])
    scenario = named_scenario("circle")
    scenario.duration = duration
    start = time.perf_counter()
    result = simulate(scenario, params=params, controller=controller, sensor=sensor,
                      predict_state=predicted)
    wall = time.perf_counter() - start
    metrics = circle_metrics(result, window=(20.0, max(20.0, min(60.0, duration))))
    if way == BASELINE:
        period = delay = 0.0
    return (f"| {robot} | {1000 * period:g} | {1000 * delay:g} | {way} "
            f"| {controller.pfl.natural_frequency:.1f} "
            f"| {controller.task_space.natural_frequency:.2f} "
            f"| {1000 * metrics.rms_error:.1f} | {1000 * metrics.max_error:.1f} "
            f"| {np.max(np.abs(result.alpha[:, 1])):.2f} "
            f"| {'yes' if tumbled(result) else 'no'} | {wall:.0f} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=60.0, help="simulated time [s]")
    parser.add_argument("--robots", default=",".join(ROBOTS),
                        help=f"comma-separated subset of {', '.join(ROBOTS)}")
    parser.add_argument("--quick", action="store_true",
                        help="only 10+10 and 20+20 ms, predictor rows only")
    add_wobble_damping_argument(parser)
    args = parser.parse_args()
    with wobble_damping(args.wobble_damping):
        run(args, parser)


def run(args, parser) -> None:
    """The rows ``main``'s arguments ask for (inside ``--wobble-damping``'s setting)."""
    robots = [name.strip() for name in args.robots.split(",") if name.strip()]
    unknown = sorted(set(robots) - set(ROBOTS))
    if unknown:
        parser.error(f"unknown robots {unknown}; allowed: {', '.join(ROBOTS)}")
    print("| robot | T [ms] | delay [ms] | latency handled by | ωn₂ [rad/s] | ωn₁ [rad/s] "
          "| RMS [mm] | max [mm] | max abs α_P [rad] | tumble | wall [s] |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for robot in robots:
        if not args.quick:
            print(run_row(robot, 0.0, 0.0, BASELINE, args.duration), flush=True)
        for period, delay in (QUICK_LATENCIES if args.quick else LATENCIES):
            ways = ["predictor"] if args.quick else ["predictor", "rule only"]
            if robot == "paper" and not args.quick:
                ways += ["predictor, model 1.2", "predictor, model 0.8", "predictor, noisy",
                         "rule only, noisy"]
            for way in ways:
                print(run_row(robot, period, delay, way, args.duration), flush=True)


if __name__ == "__main__":
    main()
