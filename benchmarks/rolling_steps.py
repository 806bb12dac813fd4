"""Issue 17's "every preset >= 20x" on the desk toy's 60 s circle: what the error control
alone gives, and the fixed rolling steps ``simulate`` switches to
(``fixed_steps.rolling_step``; README "Issue 17", the desk toy).

Run from the repository root (~2 min)::

    python benchmarks/rolling_steps.py                  # the desk toy
    python benchmarks/rolling_steps.py --preset paper   # any preset (its own reference)
    python benchmarks/rolling_steps.py --saturated      # the presets' 3 m/s runs, rule off/on
    python benchmarks/rolling_steps.py --family         # small robots' fast feasible circles
    python benchmarks/rolling_steps.py --family --robots 29,desk_toy --rates 10

Rows: the error control alone (session 9's absolute 1e-2, and accuracies scaled with the
rolling rate, the rule the session-10 brief proposed: 0.3 % of ``v/r``, and 4e-2), the fixed
rolling steps at three turns per step, and fixed 8 ms steps from the start; each against
the RK5 1e-8 reference (``speed_table.SMOOTH_REFERENCE``; bounds for a run the rule changes:
path within 1 mm, every circle metric within 2 %), the runs back to back between two machine
calibrations. "rejected tries": RK3 spends three evaluations a try.

``--family`` (~15 s a case, 75 cases): the family's 14 robots with r < 0.2 m and the desk
toy, each on circles rolling at 6, 8, 10, 12 and 15 1/s from rest and sized inside its
envelope (:func:`fast_circle`; ``feasibility.check_scenario`` says feasible), with error
control alone ("off") and with the rule ("on"), each against the run's own RK5 1e-8
reference: evaluations, path gap, each metric's deviation (:func:`family_metrics`),
issue 13's targets and the outcome.
"""

from __future__ import annotations

import argparse
import math
import pathlib
import sys

import numpy as np
from pydrake.systems.analysis import SimulatorConfig
from pydrake.trajectories import PiecewisePolynomial

from spherobot_drake import fixed_steps, integrator_choice
from spherobot_drake.feasibility import check_scenario, robot_envelope
from spherobot_drake.fixed_steps import ROLLING_PER_STEP
from spherobot_drake.metrics import circle_metrics
from spherobot_drake.params import RobotParams
from spherobot_drake.presets import PRESET_NAMES
from spherobot_drake.scenarios import ControllerConfig, Scenario

sys.path.insert(0, str(pathlib.Path(__file__).parent))
from integrator_study import path_gap, run  # noqa: E402, I001
from machine import print_calibration  # noqa: E402  (benchmarks/machine.py)
from speed_table import (  # noqa: E402
    SATURATED_REFERENCE, SCENARIOS, SMOOTH_REFERENCE, deviations, metric_values)

#: (label, fixed_steps.ROLLING_PER_STEP [rad], SimulatorConfig or None for the run's
#: own choice, accuracy of the chosen RK3 or None for its own).
SETTINGS = (
    ("error control only (session 9's choice)", math.inf, None, None),
    ("error control, accuracy 0.3 % of v/r (3.77e-2)", math.inf, None, 3.77e-2),
    ("error control, accuracy 4e-2", math.inf, None, 4e-2),
    ("error control, accuracy 4e-2, max step 10 ms", math.inf,
     SimulatorConfig(integration_scheme="runge_kutta3", accuracy=4e-2, max_step_size=0.010),
     None),
    ("chosen: fixed rolling steps, 0.1 rad", 0.1, None, None),
    ("fixed rolling steps, 0.09 rad", 0.09, None, None),
    ("fixed rolling steps, 0.12 rad", 0.12, None, None),
    ("fixed 8 ms from the start", math.inf,
     SimulatorConfig(integration_scheme="runge_kutta3", max_step_size=0.008,
                     use_error_control=False), None),
)


def run_with_rolling(per_step: float, config, accuracy, params, duration: float = 60.0,
                     scenario="circle", **options):
    """``integrator_study.run`` of ``scenario`` (default the paper's circle) with
    ``fixed_steps.ROLLING_PER_STEP = per_step`` and ``simulate``'s opt-in
    ``fixed_rolling_steps`` (``math.inf``: off, error control throughout)
    and, if ``accuracy`` is given, the chosen RK3 at that accuracy; both restored
    afterwards. ``options``: more of ``simulate``'s (a trajectory)."""
    saved = fixed_steps.ROLLING_PER_STEP, integrator_choice.explicit_config

    def explicit(rate=math.nan):
        chosen = saved[1](rate)
        chosen.accuracy = accuracy
        return chosen
    fixed_steps.ROLLING_PER_STEP = per_step
    options.setdefault("fixed_rolling_steps", math.isfinite(per_step) and config is None)
    if accuracy is not None:
        integrator_choice.explicit_config = explicit
    try:
        return run(scenario, duration, config, params=params, **options)
    finally:
        fixed_steps.ROLLING_PER_STEP, integrator_choice.explicit_config = saved


def rows(preset: str = "desk_toy", settings=SETTINGS, duration: float = 60.0) -> None:
    """Print the table (module docstring) for ``preset``'s circle."""
    params = RobotParams.preset(preset)
    reference, _ = run("circle", duration, SMOOTH_REFERENCE, params=params)
    theirs = metric_values(circle_metrics, reference)
    print_calibration()
    rolling = float(np.linalg.norm(reference.v_ref[-1])) / params.radius
    print(f"\n## {preset} circle {duration:g} s (v/r = {rolling:.3g} 1/s); reference RK5 1e-8: "
          f"{reference.statistics['derivative_evaluations']} evaluations\n"
          "| setting | evaluations | steps | rejected tries | CPU [s] | x real time (CPU) | "
          "fixed steps from | path, t <= 15 s [µm] | path [µm] | worst metric |\n"
          "|---|---|---|---|---|---|---|---|---|---|")
    for label, per_step, config, accuracy in settings:
        result, cpu = run_with_rolling(per_step, config, accuracy, params, duration)
        stats = result.statistics
        ours = metric_values(circle_metrics, result)
        worst, name = max((abs(ours[k] - v) / abs(v), k) for k, v in theirs.items())
        start = stats.get("fixed_step_from", math.nan)
        print(f"| {label} | {stats['derivative_evaluations']} | {stats['steps']} | "
              f"{stats['derivative_evaluations'] // 3 - stats['steps']} | {cpu:.2f} | "
              f"{duration / cpu:.1f} | {'-' if math.isnan(start) else f'{start:g} s'} | "
              f"{path_gap(result, reference, 15.0) * 1e6:.0f} | "
              f"{path_gap(result, reference) * 1e6:.0f} | {worst * 100:.2f} % ({name}) |",
              flush=True)
    print_calibration()


def saturated_rows(duration: float = 5.0) -> None:
    """Every preset's saturated run (``speed_table``'s 3 m/s command, gains from the robot,
    ``duration`` [s]) with the rule off and on, against RK3 1e-5 (``speed_table.
    SATURATED_REFERENCE``): the runs the rule changes beyond the desk toy's circle."""
    print(f"\n## 3 m/s command, {duration:g} s, gains from the robot; reference RK3 1e-5\n"
          "| preset | rolling rate at 3 s [1/s] | error control's mean step, 0-3 s [ms] | "
          "rule | evaluations | fixed steps from | path [µm] | worst metric |\n"
          "|---|---|---|---|---|---|---|---|")
    scenario = SCENARIOS["3 m/s (saturated)"][0]
    for preset in PRESET_NAMES:
        params = RobotParams.preset(preset)
        reference, _ = run(scenario, duration, SATURATED_REFERENCE, params=params)
        for label, per_step in (("off", math.inf), ("on", ROLLING_PER_STEP)):
            saved = fixed_steps.ROLLING_PER_STEP
            fixed_steps.ROLLING_PER_STEP = per_step
            try:
                result, _ = run(scenario, duration, None, params=params,
                                fixed_rolling_steps=math.isfinite(per_step))
            finally:
                fixed_steps.ROLLING_PER_STEP = saved
            stats, watch = result.statistics, result.statistics["rate_watch"]
            path, worst, name = deviations(result, reference, None)
            start = stats["fixed_step_from"]
            print(f"| {preset} | {watch['rolling_rates'][0]:.3g} | "
                  f"{watch['mean_steps'][0] * 1e3:.2f} | {label} | "
                  f"{stats['derivative_evaluations']} | "
                  f"{'-' if math.isnan(start) else f'{start:g} s'} | {path * 1e6:.0f} | "
                  f"{worst * 100:.2f} % ({name}) |", flush=True)


#: The family's robots smaller than the paper robot (r < 0.2 m; README, issue 13's gain rule
#: step 0: ``robot_family.py --robots ...``), by index in the seeded family.
SMALL_ROBOTS = (1, 3, 5, 11, 14, 29, 33, 34, 35, 36, 38, 42, 46, 48)
#: Rolling rates ``v / r`` [1/s] of :func:`fast_circle`: above 4.5 1/s, where the rule can
#: switch (``ROLLING_PER_STEP / integrator_choice.MAX_STEP``), to beyond the desk toy's
#: paper circle (12.6 1/s).
FAMILY_ROLLING = (6.0, 8.0, 10.0, 12.0, 15.0)


def small_robots(names=None):
    """``(name, params)`` of :data:`SMALL_ROBOTS` (``"#i"``) and the desk toy, or of those
    in ``names`` (``"29"``, ``"desk_toy"``)."""
    from robot_family import family_robots  # noqa: PLC0415  (benchmarks/robot_family.py)
    wanted = None if names is None else {str(n).lstrip("#") for n in names}
    robots = [(f"#{i}", p) for i, p in family_robots(max(SMALL_ROBOTS) + 1,
                                                      only=frozenset(SMALL_ROBOTS))]
    robots.append(("desk_toy", RobotParams.preset("desk_toy")))
    return [(n, p) for n, p in robots if wanted is None or n.lstrip("#") in wanted]


def fast_circle(params: RobotParams, rolling: float):
    """A circle the shell rolls at ``rolling`` [1/s] (speed ``v = rolling r``) inside the
    robot's envelope, from rest. ``budget``: ``robot_family``'s for its inside circles (half
    the weakest acceleration, less the 1.5 tracking margin). Radius ``max(1.5 v^2 / budget,
    10 r)`` (the centripetal part 2/3 of the budget); the angular rate rises as a smoothstep
    over ``T = 2.15 v / budget`` (peak tangential acceleration ``1.5 v / T`` = 0.7 budget),
    since a start at full speed lags ``v^2 / (2 a)`` (above 1 m for the larger robots) and
    the outcome calls that tracking lost; then 30 s at the full rate. A cubic spline
    sampled every 20 ms, so ``feasibility.check_scenario`` sees the peak (it bounds only the
    motors' speed otherwise). Returns ``(Scenario, trajectory, ControllerConfig.for_robot,
    Verdict)``."""
    from robot_family import ENVELOPE_SHARE  # noqa: PLC0415
    controller = ControllerConfig.for_robot(params)
    envelope = robot_envelope(params, controller.task_space.max_tilt)
    budget = ENVELOPE_SHARE * envelope.weakest_acceleration / 1.5
    speed = rolling * params.radius
    radius = max(1.5 * speed * speed / budget, 10.0 * params.radius)
    ramp, omega = 2.15 * speed / budget, speed / radius
    duration = math.ceil(ramp) + 30.0
    times = np.arange(0.0, duration + 0.02, 0.02)
    x = np.minimum(times / ramp, 1.0)
    angle = omega * (ramp * (x ** 3 - 0.5 * x ** 4) + np.maximum(times - ramp, 0.0))
    points = np.vstack([radius * (np.cos(angle) - 1.0), radius * np.sin(angle)])
    trajectory = PiecewisePolynomial.CubicWithContinuousSecondDerivatives(times, points, False)
    scenario = Scenario(name=f"circle {rolling:g} 1/s", reference="trajectory",
                        duration=duration)
    verdict = check_scenario(params, scenario, controller, trajectory=trajectory)
    return scenario, trajectory, controller, verdict, radius, ramp


def family_metrics(result, params, controller, duration: float) -> dict[str, float]:
    """The metrics compared with the reference: ``circle_metrics`` over 10 s .. the end (RMS
    and largest position error [m], largest |alpha_P| [rad]) and issue 13's
    (``robot_family.measure``: RMS after 10 s [m], time at a torque limit after 5 s, met)."""
    from robot_family import measure  # noqa: PLC0415
    values = metric_values(lambda r: circle_metrics(r, window=(10.0, duration)), result)
    targets = measure(result, params, controller, "circle")
    values["torque_share"] = targets["torque_share"]
    return values | {"met": targets["met"], "target": targets["target"]}


def family_case(params, rolling: float, labels=("off", "on")) -> dict:
    """The fast circle (:func:`fast_circle`) with the rule, with error control alone and at the
    RK5 1e-8 reference: evaluations, path gap [m], each metric's deviation from the
    reference (relative; the torque share's absolute), targets met, outcome. ``labels``: the
    runs besides the reference (``"off"``: error control alone, ``"on"``: the rule)."""
    scenario, trajectory, controller, verdict, radius, ramp = fast_circle(params, rolling)
    duration = scenario.duration
    reference, _ = run(scenario, duration, SMOOTH_REFERENCE, params=params,
                       trajectory=trajectory)
    theirs = family_metrics(reference, params, controller, duration)
    case = {"scenario": scenario, "verdict": verdict.verdict, "reference": reference,
            "reference_metrics": theirs, "radius": radius, "ramp": ramp}
    for label in labels:
        per_step = {"off": math.inf, "on": ROLLING_PER_STEP}[label]
        result, cpu = run_with_rolling(per_step, None, None, params, duration, scenario,
                                       trajectory=trajectory)
        ours = family_metrics(result, params, controller, duration)
        relative = {k: abs(ours[k] - v) / abs(v) for k, v in theirs.items()
                    if k not in ("met", "target", "torque_share")}
        worst = max(relative, key=relative.get)
        case[label] = {"result": result, "cpu": cpu, "metrics": ours, "relative": relative,
                       "worst": (relative[worst], worst), "path": path_gap(result, reference),
                       "torque_share_change": abs(ours["torque_share"]
                                                  - theirs["torque_share"])}
    return case


def family_rows(names=None, rates=FAMILY_ROLLING) -> list[dict]:
    """Print a row per robot (:func:`small_robots`) and rolling rate: the fast circle with error
    control alone ("off") and with the rule ("on"), each against its RK5 1e-8 reference."""
    print_calibration()
    print("\n## fast feasible circles from rest (smoothstep ramp, then 30 s), gains from the "
          "robot; reference RK5 1e-8\n| robot | r [m] | v/r [1/s] | circle R [m] | v [m/s] | "
          "ramp [s] | verdict | evaluations "
          "ref / off / on | fixed steps from | path off / on [µm] | path on / r | worst metric "
          "off / on | torque share change on [%] | RMS after 10 s ref / on [mm] | targets "
          "ref / off / on | outcome on |\n|" + "---|" * 16)
    cases = []
    for name, params in small_robots(names):
        for rolling in rates:
            case = family_case(params, rolling)
            cases.append(case | {"robot": name, "rolling": rolling})
            off, on = case["off"], case["on"]
            start = on["result"].statistics["fixed_step_from"]
            met = [("yes" if c["met"] else "no") for c in
                   (case["reference_metrics"], off["metrics"], on["metrics"])]
            print(f"| {name} | {params.radius:.3f} | {rolling:g} | {case['radius']:.2f} | "
                  f"{rolling * params.radius:.2f} | {case['ramp']:.1f} | {case['verdict']} | "
                  f"{case['reference'].statistics['derivative_evaluations']} / "
                  f"{off['result'].statistics['derivative_evaluations']} / "
                  f"{on['result'].statistics['derivative_evaluations']} | "
                  f"{'-' if math.isnan(start) else f'{start:g} s'} | "
                  f"{off['path'] * 1e6:.0f} / {on['path'] * 1e6:.0f} | "
                  f"{on['path'] / params.radius:.2g} | "
                  f"{off['worst'][0] * 100:.2f} % / {on['worst'][0] * 100:.2f} % "
                  f"({on['worst'][1]}) | "
                  f"{on['torque_share_change'] * 100:.2f} | "
                  f"{case['reference_metrics']['rms_error'] * 1e3:.3g} / "
                  f"{on['metrics']['rms_error'] * 1e3:.3g} | {' / '.join(met)} | "
                  f"{on['result'].status} |", flush=True)
    print_calibration()
    return cases


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="desk_toy", choices=PRESET_NAMES)
    parser.add_argument("--duration", type=float, default=60.0, help="simulated time [s]")
    parser.add_argument("--saturated", action="store_true",
                        help="instead: every preset's 3 m/s run, rule off and on")
    parser.add_argument("--family", action="store_true",
                        help="instead: the small robots' fast feasible circles, rule off and on")
    parser.add_argument("--robots", default="", metavar="I,J,...",
                        help="with --family: only these (family indices, desk_toy)")
    parser.add_argument("--rates", default="", metavar="W,...",
                        help="with --family: rolling rates [1/s] (default 6,8,10,12,15)")
    args = parser.parse_args(argv)
    if args.family:
        family_rows(args.robots.split(",") if args.robots else None,
                    tuple(float(w) for w in args.rates.split(",")) if args.rates
                    else FAMILY_ROLLING)
    elif args.saturated:
        saturated_rows()
    else:
        rows(args.preset, duration=args.duration)
    return 0


if __name__ == "__main__":
    sys.exit(main())
