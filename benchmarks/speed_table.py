"""The integrator/logging table of issue 17: cost and accuracy of each setting, old and new
side by side in one run.

Run from the repository root::

    python benchmarks/speed_table.py            # circle 60 s, direction 20 s, 3 m/s 5 s
    python benchmarks/speed_table.py --quick    # circle only, fewer settings
    python benchmarks/speed_table.py --only presets   # or table, saturated, contact
    python benchmarks/speed_table.py --only presets --targets  # + issue 13's rows (~5 min)
    python benchmarks/speed_table.py --only presets --wobble-damping 1  # the opt-in term on
    python benchmarks/speed_table.py --only overheads  # a run's costs outside its steps

Each row: integrator, accuracy, max step, logging (50 Hz periodic loggers, or every step
resampled onto the 50 Hz grid), derivative evaluations, steps, CPU and wall time of
``simulate`` (the median of ``--repeats`` runs; this machine is shared, so the CPU time is the
steadier number), and the deviation from the reference run (RK5 at accuracy 1e-8, max step
5 ms, periodic 50 Hz logging; RK3 at 1e-5 for the saturated run) at the common samples: the
largest position difference and the largest relative difference of any target metric
(``metrics.circle_metrics``/``direction_metrics`` fields). The last column says whether the
row meets issue 17's bounds (path within 0.5 mm, every metric within 2 %).
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import pathlib
import statistics
import sys
import time

import numpy as np
from pydrake.systems.analysis import SimulatorConfig

from spherobot_drake import integrator_choice
from spherobot_drake.integrator_choice import MAX_STEP
from spherobot_drake.metrics import circle_metrics, direction_metrics
from spherobot_drake.params import RobotParams
from spherobot_drake.presets import PRESET_NAMES
from spherobot_drake.scenarios import Scenario
from spherobot_drake.simulation import simulate

PATH_BOUND = 5e-4     # [m]
METRIC_BOUND = 0.02   # relative

SMOOTH_REFERENCE = SimulatorConfig(integration_scheme="runge_kutta5", max_step_size=0.005,
                                   accuracy=1e-8)
SATURATED_REFERENCE = SimulatorConfig(integration_scheme="runge_kutta3", max_step_size=0.005,
                                      accuracy=1e-5)


def rk3(accuracy: float, max_step: float) -> SimulatorConfig:
    return SimulatorConfig(integration_scheme="runge_kutta3", accuracy=accuracy,
                           max_step_size=max_step)


#: label -> (SimulatorConfig or None for the run's own choice, log_scheme)
SETTINGS = {
    "old default": (rk3(1e-2, 0.02), "periodic"),
    "rk3 1e-2, 0.02 s, resampled": (rk3(1e-2, 0.02), "resample"),
    "rk3 2e-3, 0.02 s, resampled": (rk3(2e-3, 0.02), "resample"),
    "rk3 1e-2, 0.05 s, resampled": (rk3(1e-2, 0.05), "resample"),
    "rk3 3e-2, 0.1 s, resampled": (rk3(3e-2, 0.1), "resample"),
    "rk3 1e-1, 0.1 s, resampled": (rk3(1e-1, 0.1), "resample"),
    "chosen integrator, resampled": (None, "resample"),
}
QUICK = ("old default", "chosen integrator, resampled")

SCENARIOS = {
    "circle": ("circle", 60.0, SMOOTH_REFERENCE, circle_metrics),
    "direction": ("direction", 20.0, SMOOTH_REFERENCE, direction_metrics),
    "3 m/s (saturated)": (Scenario(name="3 m/s", reference="velocity",
                                   velocity=[2.1213, 2.1213], duration=5.0), 5.0,
                          SATURATED_REFERENCE, None),
}


def timed_run(scenario, duration, config, log_scheme, repeats):
    cpu, wall, result = [], [], None
    for _ in range(repeats):
        c, w = time.process_time(), time.perf_counter()
        result = simulate(scenario, duration=duration, simulator_config=config,
                          log_scheme=log_scheme)
        cpu.append(time.process_time() - c)
        wall.append(time.perf_counter() - w)
    return result, statistics.median(cpu), statistics.median(wall)


def metric_values(metrics_of, result) -> dict[str, float]:
    if metrics_of is None:
        return {f"saturation {k}": v for k, v in result.saturation.items()}
    values = {}
    for field in dataclasses.fields(metrics_of(result)):
        value = getattr(metrics_of(result), field.name)
        if isinstance(value, float) and "tolerance" not in field.name and "time" not in \
                field.name and "from" not in field.name and "limit" not in field.name:
            values[field.name] = value
    return values


def deviations(result, reference, metrics_of) -> tuple[float, float, str]:
    n = min(len(result.t), len(reference.t))
    assert np.allclose(result.t[:n], reference.t[:n]), "same sample grid"
    path = float(np.max(np.linalg.norm(result.position[:n] - reference.position[:n], axis=1)))
    ours, theirs = metric_values(metrics_of, result), metric_values(metrics_of, reference)
    worst, name = 0.0, ""
    for key, value in theirs.items():
        scale = abs(value) if metrics_of is not None else max(abs(value), 1.0)
        relative = abs(ours[key] - value) / scale if scale > 0 else 0.0
        if relative > worst:
            worst, name = relative, key
    return path, worst, name


def max_step(stats) -> str:
    """The max step [s]: fixed, or at the start → at the end when it followed the loop's
    rate (``integrator_choice.advance_watching_rate``)."""
    final = stats.get("max_step_size_final")
    start = f"{stats['max_step_size']:.3g}"
    return f"{start} s" if final is None else f"{start} → {final:.3g} s"


def running_rate(stats) -> str:
    """The loop's fastest rate [1/s] at the start and, if measured, at the run's last
    re-measurement."""
    start = max(stats["closed_loop_rate"], stats["friction_rate"])
    rates = stats.get("rate_watch", {}).get("rates", [])
    return f"{start:.0f}" if not rates else f"{start:.0f} → {rates[-1]:.0f}"


def table(names, settings, repeats) -> None:
    header = ("| setting | integrator | accuracy | max step | logging | evaluations | steps | "
              "CPU [s] | wall [s] | x real time (CPU) | path vs reference | worst metric | "
              "bounds |")
    for name in names:
        scenario, duration, reference_config, metrics_of = SCENARIOS[name]
        reference, cpu, wall = timed_run(scenario, duration, reference_config, "periodic", 1)
        reference_metrics = {k: round(v, 6)
                             for k, v in metric_values(metrics_of, reference).items()}
        print(f"\n## {name}, {duration:g} s; reference {reference_config.integration_scheme} "
              f"{reference_config.accuracy:g}: "
              f"{reference.statistics['derivative_evaluations']} evaluations, CPU {cpu:.1f} s; "
              f"metrics {reference_metrics}")
        print(header)
        print("|" + "---|" * 13)
        for label in settings:
            config, log_scheme = SETTINGS[label]
            result, cpu, wall = timed_run(scenario, duration, config, log_scheme, repeats)
            path, worst, metric = deviations(result, reference, metrics_of)
            stats = result.statistics
            ok = path <= PATH_BOUND and worst <= METRIC_BOUND
            logging = "50 Hz" if log_scheme == "periodic" else "every step, resampled 50 Hz"
            print(f"| {label} | {stats['integrator']} | {stats['accuracy']:g} | "
                  f"{max_step(stats)} | {logging} | "
                  f"{stats['derivative_evaluations']} | {stats['steps']} | {cpu:.2f} | "
                  f"{wall:.2f} | {duration / cpu:.0f} | {path * 1e6:.0f} µm | "
                  f"{worst * 100:.2f} % ({metric}) | {'met' if ok else 'MISSED'} |",
                  flush=True)


def step_limit(stats, duration: float) -> str:
    """What set the run's steps: the mean step against the max step (a mean well below it:
    accuracy-bound), how many of the run's max-step measurements were the cap
    (``integrator_choice.MAX_STEP``) rather than the loop's rate, and when the run went to
    fixed rolling steps (``fixed_steps.rolling_step``), if it did."""
    steps = stats.get("rate_watch", {}).get("max_steps", [])
    capped = sum(step >= MAX_STEP for step in steps)
    cap = f"; max step at the cap {capped}/{len(steps)}" if steps else ""
    fixed = [step for step in stats.get("rate_watch", {}).get("fixed_steps", []) if step == step]
    rolling = (f"; fixed steps from {stats['fixed_step_from']:g} s "
               f"({min(fixed) * 1e3:.1f}-{max(fixed) * 1e3:.1f} ms)" if fixed else "")
    return f"mean step {duration / stats['steps'] * 1e3:.1f} ms{cap}{rolling}"


def preset_rows(duration: float = 60.0, targets: bool = False,
                fixed_rolling_steps: bool = False) -> None:
    """Every preset's circle with the integrator chosen for it and resampled logging: CPU
    time and real-time factor (issue 17: each >= 20x), the runs back to back between two
    machine calibrations (``run.py``); with ``targets``, then issue 13's rows of each preset
    (``robot_family.py --family 0``: five paths) and how many meet their targets. With
    ``fixed_rolling_steps``, ``simulate``'s opt-in fixed rolling steps (``fixed_steps.py``)."""
    import run  # noqa: PLC0415  (benchmarks/run.py imports this module)
    run.print_calibration()
    print(f"\n## presets: circle, {duration:g} s, integrator chosen per robot, resampled logging"
          f"{', fixed rolling steps (opt-in)' if fixed_rolling_steps else ''}")
    print("| preset | integrator | accuracy | fastest rate [1/s] | max step | steps set by | "
          "evaluations | steps | CPU [s] | wall [s] | x real time (CPU) | x real time (wall) "
          "| outcome |")
    print("|" + "---|" * 13)
    for name in PRESET_NAMES:
        params = RobotParams.preset(name)
        c, w = time.process_time(), time.perf_counter()
        result = simulate("circle", duration=duration, params=params, log_scheme="resample",
                          fixed_rolling_steps=fixed_rolling_steps)
        cpu, wall = time.process_time() - c, time.perf_counter() - w
        stats = result.statistics
        print(f"| {name} | {stats['integrator']} | {stats['accuracy']:g} | "
              f"{running_rate(stats)} | {max_step(stats)} | {step_limit(stats, duration)} | "
              f"{stats['derivative_evaluations']} | {stats['steps']} | {cpu:.2f} | "
              f"{wall:.2f} | {duration / cpu:.0f} | {duration / wall:.0f} | "
              f"{result.outcome.status} |", flush=True)
    run.print_calibration()
    if targets:
        import robot_family  # noqa: PLC0415  (benchmarks/robot_family.py, issue 13's rows)
        met = {name: [row["met"] for row in robot_family.preset_rows(False, only=name)]
               for name in PRESET_NAMES}
        print("\n| preset | robot targets met (issue 13, five paths) |\n|---|---|")
        for name, rows in met.items():
            print(f"| {name} | {sum(rows)}/{len(rows)} |")


#: The parts of ``simulate`` outside the integrator's steps that ``overhead_rows`` times:
#: (label, module, attribute) looked up at call time by ``simulate``.
OVERHEADS = (("build the loop (closed_loop.build_closed_loop)", "closed_loop", "build_closed_loop"),
             ("choose the integrator (its own loop, first linearisation)", "simulation",
              "integrator_for_run"),
             ("collect the logs (resampling, gamma)", "simulation", "collect_logs"),
             ("saturation report", "simulation", "saturation_report"),
             ("feasibility verdict", "simulation", "check_scenario"),
             ("outcome", "simulation", "classify_outcome"))


def overhead_rows(robots=("paper", "desk_toy"), duration: float = 60.0,
                  repeats: int = 3) -> None:
    """CPU of the parts of ``simulate("circle")`` outside the integrator's steps (the
    build, the integrator's choice, the rate re-measurements of ``RateWatch``, the logs,
    the reports), the least of ``repeats`` runs each, against the whole run's least. The
    build is called twice (the run's loop and, inside the choice, its own); the last row is
    the run less Drake's stepping (``advance_watching_rate`` less the rate watch)."""
    spent: dict[str, list[float]] = {}
    calls: dict[str, int] = {}

    def timed(label, function):
        def wrapper(*args, **kwargs):
            start = time.process_time()
            try:
                return function(*args, **kwargs)
            finally:
                spent[label][-1] += time.process_time() - start
                calls[label] = calls.get(label, 0) + 1
        return wrapper

    watch = ("re-measure the rate (RateWatch calls)", integrator_choice.RateWatch, "__call__")
    convert = ("convert the loop to AutoDiffXd (RateWatch)", integrator_choice.RateWatch,
               "__init__")
    simulation = importlib.import_module("spherobot_drake.simulation")
    advance = ("the steps (advance_watching_rate)", simulation, "advance_watching_rate")
    targets = [(label, importlib.import_module(f"spherobot_drake.{module}"), name)
               for label, module, name in OVERHEADS] + [convert, watch, advance]
    originals = [(owner, name, getattr(owner, name)) for _, owner, name in targets]
    try:
        for label, owner, name in targets:
            setattr(owner, name, timed(label, getattr(owner, name)))
        for robot in robots:
            params = RobotParams.preset(robot)
            for label, _, _ in targets:
                spent[label] = [0.0]
            simulate("circle", duration=1.0, params=params)  # imports, first calls
            totals = []
            for label, _, _ in targets:
                spent[label] = []
            for _ in range(repeats):
                for label, _, _ in targets:
                    spent[label].append(0.0)
                calls.clear()
                start = time.process_time()
                result = simulate("circle", duration=duration, params=params)
                totals.append(time.process_time() - start)
            total = min(totals)
            print(f"\n## {robot}: circle {duration:g} s, {result.statistics['steps']} steps, "
                  f"{result.statistics['derivative_evaluations']} evaluations; the least CPU "
                  f"of {repeats} runs: {total:.3f} s\n| part | calls | CPU [ms] | share of "
                  "the run |\n|---|---|---|---|")
            for label, _, _ in targets:
                least = min(spent[label])
                print(f"| {label} | {calls.get(label, 0)} | {least * 1e3:.1f} | "
                      f"{least / total * 100:.1f} % |")
            # Per run: the whole run less Drake's stepping (the rate watch is inside it).
            outside = min(t - spent[advance[0]][i] + spent[watch[0]][i] + spent[convert[0]][i]
                          for i, t in enumerate(totals))
            print(f"| everything outside the integrator's steps | | {outside * 1e3:.1f} | "
                  f"{outside / total * 100:.1f} % |", flush=True)
    finally:
        for owner, name, original in originals:
            setattr(owner, name, original)


def contact_row(duration: float = 5.0) -> None:
    """The contact plant (MultibodyPlant, discrete) on the circle: real-time factor."""
    c, w = time.process_time(), time.perf_counter()
    result = simulate("circle", duration=duration, plant="contact")
    cpu, wall = time.process_time() - c, time.perf_counter() - w
    print(f"\n## contact plant: circle, {duration:g} s: CPU {cpu:.2f} s ({duration / cpu:.1f}x "
          f"real time), wall {wall:.2f} s ({duration / wall:.1f}x); "
          f"{result.statistics['steps']} steps; {result.statistics['integrator_reason']}",
          flush=True)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--only", choices=("table", "saturated", "presets", "contact",
                                           "overheads"),
                        default=None)
    parser.add_argument("--targets", action="store_true",
                        help="with the presets' rows: issue 13's targets of each preset")
    parser.add_argument("--fixed-rolling-steps", action="store_true",
                        help="the presets' rows with simulate's opt-in fixed rolling steps")
    sys.path.insert(0, str(pathlib.Path(__file__).parent))
    from wobble_option import add_wobble_damping_argument, wobble_damping  # noqa: PLC0415
    add_wobble_damping_argument(parser)
    args = parser.parse_args(argv)
    with wobble_damping(args.wobble_damping):
        _run(args)
    return 0


def _run(args: argparse.Namespace) -> None:
    """The parts ``main``'s arguments ask for (inside ``--wobble-damping``'s setting)."""
    if args.only == "saturated":   # the table's 3 m/s rows alone
        table(["3 m/s (saturated)"], list(SETTINGS), args.repeats)
    if args.only in (None, "table"):
        if args.quick:
            table(["circle"], QUICK, 1)
        else:
            table(list(SCENARIOS), list(SETTINGS), args.repeats)
    if args.only in (None, "presets"):
        preset_rows(targets=args.targets, fixed_rolling_steps=args.fixed_rolling_steps)
    if args.only in (None, "contact"):
        contact_row()
    if args.only == "overheads":
        overhead_rows(repeats=args.repeats)


if __name__ == "__main__":
    sys.exit(main())
