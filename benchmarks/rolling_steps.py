"""Issue 17's "every preset >= 20x" on the desk toy's 60 s circle: what the error control
alone gives, and the fixed rolling steps ``simulate`` switches to
(``fixed_steps.rolling_step``; README "Issue 17", the desk toy).

Run from the repository root (~2 min)::

    python benchmarks/rolling_steps.py                  # the desk toy
    python benchmarks/rolling_steps.py --preset paper   # any preset (its own reference)
    python benchmarks/rolling_steps.py --saturated      # the presets' 3 m/s runs, rule off/on

Rows: the error control alone (session 9's absolute 1e-2, and accuracies scaled with the
rolling rate, the rule the session-10 brief proposed: 0.3 % of ``v/r``, and 4e-2), the fixed
rolling steps at three turns per step, and fixed 8 ms steps from the start; each against
the RK5 1e-8 reference (``speed_table.SMOOTH_REFERENCE``; bounds for a run the rule changes:
path within 1 mm, every circle metric within 2 %), the runs back to back between two machine
calibrations. "rejected tries": RK3 spends three evaluations a try.
"""

from __future__ import annotations

import argparse
import math
import pathlib
import sys

import numpy as np
from pydrake.systems.analysis import SimulatorConfig

from spherobot_drake import fixed_steps, integrator_choice
from spherobot_drake.fixed_steps import ROLLING_PER_STEP
from spherobot_drake.metrics import circle_metrics
from spherobot_drake.params import RobotParams
from spherobot_drake.presets import PRESET_NAMES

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


def run_with_rolling(per_step: float, config, accuracy, params, duration: float = 60.0):
    """``integrator_study.run`` of the circle with ``fixed_steps.ROLLING_PER_STEP =
    per_step`` (``math.inf``: error control throughout) and, if ``accuracy`` is given, the
    chosen RK3 at that accuracy; both restored afterwards."""
    saved = fixed_steps.ROLLING_PER_STEP, integrator_choice.explicit_config

    def explicit(rate=math.nan):
        chosen = saved[1](rate)
        chosen.accuracy = accuracy
        return chosen
    fixed_steps.ROLLING_PER_STEP = per_step
    if accuracy is not None:
        integrator_choice.explicit_config = explicit
    try:
        return run("circle", duration, config, params=params)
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
                result, _ = run(scenario, duration, None, params=params)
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


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="desk_toy", choices=PRESET_NAMES)
    parser.add_argument("--duration", type=float, default=60.0, help="simulated time [s]")
    parser.add_argument("--saturated", action="store_true",
                        help="instead: every preset's 3 m/s run, rule off and on")
    args = parser.parse_args(argv)
    if args.saturated:
        saturated_rows()
    else:
        rows(args.preset, duration=args.duration)
    return 0


if __name__ == "__main__":
    sys.exit(main())
