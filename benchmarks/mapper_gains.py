"""Should the mapper's pointing gains follow stage 2's bandwidth? (issue 12 §2; README
"Through the keyhole", "The mapper's gains and stage 2's bandwidth").

Run: PYTHONPATH=$PWD python benchmarks/mapper_gains.py [--quick] [--family N] [--runs]

The mapper's K_e, K_v of the gain rule (the defaults 15 and 60 1/s with the rate
feed-forward, K_e lowered for some robots by ``for_robot``'s step 4) are compared with the
fixed defaults and with gains scaled with the stage-2 natural frequency ωn₂ the gain rule
chose (:func:`scaled_gains`: 0.3 ωn₂ and 1.2 ωn₂, i.e. the defaults' ratio to the default
50 rad/s kept at every ωn₂).

The default table: a row per (robot, gain source: ``ControllerConfig()`` defaults,
``for_latency``, ``for_robot`` with and without a sensor) with the smallest damping ratio of the
full closed loop's modes faster than 5 rad/s over the four operating points of
``spherobot analyze`` (rest, tilt, rolling 0.3 m/s along +y and +x; Drake ``Linearize`` /
``FirstOrderTaylorApproximation``, the robust mapper, the true state: the linear model has no
sampling or delay). Target: ζ >= 0.6. Robots: the four presets and ``--family N`` robots of
the seeded issue-13 random family. ``--quick``: rest only, presets only.

``--runs`` prints instead simulations with both choices: the paper circle (60 s, RMS over
t in [20, 60] s) through a sensor with 10 + 10 and 20 + 20 ms and the state predictor
(``for_latency``; issue 12's targets RMS <= 1 cm and <= 3 cm) and with 10 + 10 ms without it,
then each preset's circle of ``benchmarks/robot_family.py`` (sized inside its envelope,
``for_robot`` gains without a sensor, 30 s with ``--quick``, else 60 s; issue 13's RMS target
after 10 s).
"""

from __future__ import annotations

import argparse
import dataclasses
import pathlib
import sys
import time

import numpy as np

from spherobot_drake.analysis.linearization import linearize_closed_loop
from spherobot_drake.analysis.report import DAMPING_OPERATING_POINTS, fast_mode_damping
from spherobot_drake.closed_loop import controller_with_mode
from spherobot_drake.control.pointing import AngleMapperConfig
from spherobot_drake.params import RobotParams
from spherobot_drake.presets import PRESET_NAMES
from spherobot_drake.scenarios import ControllerConfig
from spherobot_drake.studies.families import random_robot

#: The mapper's default (K_e, K_v) [1/s] (``pointing.AngleMapperConfig``).
FIXED = (AngleMapperConfig.error_gain, AngleMapperConfig.rate_gain)
#: The default stage-2 natural frequency [rad/s] the defaults are paired with.
DEFAULT_STAGE2_FREQUENCY = 50.0
FIXED_LABEL = f"fixed {FIXED[0]:g}/{FIXED[1]:g}"


def scaled_gains(controller: ControllerConfig) -> tuple[float, float]:
    """:data:`FIXED` times ``ωn₂ / 50 rad/s`` (0.3 ωn₂, 1.2 ωn₂) [1/s] for the stage 2 in
    use: the alternative to :data:`FIXED`."""
    frequency = controller.stage2_natural_frequency
    ratio = frequency / DEFAULT_STAGE2_FREQUENCY
    return FIXED[0] * ratio, FIXED[1] * ratio


def gain_sources(params: RobotParams, paper: bool) -> dict[str, ControllerConfig]:
    """The gain rules a run may use for ``params``."""
    sources = {"for_robot": ControllerConfig.for_robot(params),
               "for_robot 10+10 ms, predictor": ControllerConfig.for_robot(
                   params, sample_period=0.01, delay=0.01, predicted=True),
               "for_robot 20+20 ms, predictor": ControllerConfig.for_robot(
                   params, sample_period=0.02, delay=0.02, predicted=True),
               "for_robot 10+10 ms, rule only": ControllerConfig.for_robot(
                   params, sample_period=0.01, delay=0.01)}
    if paper:
        sources = {"defaults": ControllerConfig(),
                   "for_latency 20+20 ms, predictor": ControllerConfig.for_latency(
                       0.02, 0.02, predicted=True),
                   "for_latency 10+10 ms, rule only": ControllerConfig.for_latency(
                       0.01, 0.01), **sources}
    return sources


def smallest_damping(params: RobotParams, controller: ControllerConfig, gains,
                     points) -> float:
    """Smallest ζ of the fast modes over ``points`` with the mapper's ``gains`` (K_e, K_v)."""
    controller = controller_with_mode(controller, "velocity")
    controller.angle_mapper = dataclasses.replace(
        controller.angle_mapper, error_gain=gains[0], rate_gain=gains[1])
    zetas = [fast_mode_damping(linearize_closed_loop(params, controller, **keywords))[1]
             for _, keywords in points]
    return float(np.nanmin(zetas)) if not np.all(np.isnan(zetas)) else float("nan")


def family_robot(seed: int, index: int) -> RobotParams:
    """Robot ``index`` of the seeded issue-13 family (``studies.families.random_robot``)."""
    rng = np.random.default_rng([seed, index])
    _, settings = random_robot(rng)
    return RobotParams(**{key.removeprefix("robot."): tuple(value) if isinstance(value, list)
                          else value for key, value in settings.items()})


def with_gains(controller: ControllerConfig, gains) -> ControllerConfig:
    """``controller`` with the mapper's K_e, K_v set (None: :func:`scaled_gains`)."""
    gains = gains if gains is not None else scaled_gains(controller)
    return dataclasses.replace(controller, angle_mapper=dataclasses.replace(
        controller.angle_mapper, error_gain=gains[0], rate_gain=gains[1]))


def simulation_rows(quick: bool) -> None:
    """The ``--runs`` table (module docstring)."""
    from spherobot_drake.metrics import circle_metrics, tumbled
    from spherobot_drake.scenarios import named_scenario
    from spherobot_drake.sensors import SensorConfig
    from spherobot_drake.simulation import simulate
    sys.path.insert(0, str(pathlib.Path(__file__).parent))
    import robot_family
    print("| robot | path | mapper gains | wn2 [rad/s] | K_e, K_v [1/s] | status | RMS [mm] | "
          "target [mm] | met | wall [s] |")
    print("|---|---|---|---|---|---|---|---|---|---|")

    def row(robot: str, path: str, label: str, controller: ControllerConfig, run) -> None:
        started = time.perf_counter()
        result, rms, target = run(controller)
        wall = time.perf_counter() - started
        gains = (controller.angle_mapper.error_gain, controller.angle_mapper.rate_gain)
        met = result.status == "ok" and not tumbled(result) and rms <= target
        print(f"| {robot} | {path} | {label} | {controller.stage2_natural_frequency:.3g} | "
              f"{gains[0]:.3g}, {gains[1]:.3g} | {result.status} | {1000 * rms:.2f} | "
              f"{1000 * target:.3g} | {'yes' if met else 'NO'} | {wall:.0f} |", flush=True)

    for period, predicted, target in ((0.01, True, 0.01), (0.02, True, 0.03),
                                      (0.01, False, float("inf"))):
        def latency_run(controller, period=period, predicted=predicted, target=target):
            result = simulate(named_scenario("circle"), controller=controller,
                              sensor=SensorConfig(sample_period=period, delay=period),
                              predict_state=predicted)
            return result, circle_metrics(result, window=(20.0, 60.0)).rms_error, target

        base = ControllerConfig.for_latency(period, period, predicted=predicted)
        way = "predictor" if predicted else "rule only"
        for label, gains in ((FIXED_LABEL, FIXED), ("scaled", None)):
            row("paper", f"circle, {1000 * period:g}+{1000 * period:g} ms, {way}", label,
                with_gains(base, gains), latency_run)
    for name in PRESET_NAMES:
        params = RobotParams.preset(name)
        base = ControllerConfig.for_robot(params)
        for kind, scenario, _ in robot_family.scenarios_for(params, base, quick):
            if kind != "circle":
                continue

            def family_run(controller, scenario=scenario, kind=kind, params=params):
                result = simulate(scenario, params=params, controller=controller)
                m = robot_family.measure(result, params, controller, kind)
                return result, m["tracking"], m["target"]

            for label, gains in ((FIXED_LABEL, FIXED), ("scaled", None)):
                row(name, f"{kind}, for_robot", label, with_gains(base, gains), family_run)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--family", type=int, default=4, metavar="N")
    parser.add_argument("--seed", type=int, default=13)
    parser.add_argument("--runs", action="store_true", help="simulations (docstring)")
    args = parser.parse_args(argv)
    if args.runs:
        simulation_rows(args.quick)
        return
    points = DAMPING_OPERATING_POINTS[:1] if args.quick else DAMPING_OPERATING_POINTS
    robots = {name: RobotParams.preset(name) for name in PRESET_NAMES}
    if not args.quick:
        robots.update({f"family #{i}": family_robot(args.seed, i) for i in range(args.family)})
    print("| robot | gains | wn2 [rad/s] | K_e, K_v of the rule [1/s] | min zeta, rule | "
          f"min zeta, {FIXED_LABEL} | K_e, K_v scaled [1/s] | min zeta, scaled |")
    print("|---|---|---|---|---|---|---|---|")
    for name, params in robots.items():
        for source, controller in gain_sources(params, name == "paper").items():
            frequency = controller.stage2_natural_frequency
            scaled = scaled_gains(controller)
            own = (controller.angle_mapper.error_gain, controller.angle_mapper.rate_gain)
            own_zeta = smallest_damping(params, controller, own, points)
            fixed_zeta = smallest_damping(params, controller, FIXED, points)
            scaled_zeta = smallest_damping(params, controller, scaled, points)
            print(f"| {name} | {source} | {frequency:.3g} | {own[0]:.3g}, {own[1]:.3g} | "
                  f"{own_zeta:.3f} | {fixed_zeta:.3f} | {scaled[0]:.3g}, {scaled[1]:.3g} | "
                  f"{scaled_zeta:.3f} |", flush=True)


if __name__ == "__main__":
    main()
