"""Check the closed-loop tracking targets (issue 7 / the controller issue) at a simulator config.

Run: python benchmarks/check_targets.py [--scheme runge_kutta3 --accuracy 1e-3 --max-step 0.02]

Without options each run uses the integrator ``simulate`` chooses for it (``integrator_choice``:
RK3, its max step following the loop's rate); with options, ``default_simulator_config()``
changed by them. Prints the measured values next to the limits and exits non-zero if a target
is missed.
"""

from __future__ import annotations

import argparse
import pathlib
import sys
import time
from collections.abc import Callable

from pydrake.systems.analysis import SimulatorConfig

import spherobot_drake
from spherobot_drake.metrics import circle_metrics, direction_metrics
from spherobot_drake.simulation import default_simulator_config

sys.path.insert(0, str(pathlib.Path(__file__).parent))
from wobble_option import add_wobble_damping_argument, wobble_damping  # noqa: E402, I001


def check(config: SimulatorConfig | None, simulate: Callable | None = None) -> bool:
    """Run both scenarios at ``config`` (None: the run's own choice), print each target
    metric against its limit (the library's :mod:`spherobot_drake.metrics`, as ``spherobot
    demo``), return all met.

    ``simulate``: called as ``simulate(name, duration=..., simulator_config=config)``;
    default ``spherobot_drake.simulate`` (a test hands in runs it already has)."""
    simulate = simulate if simulate is not None else spherobot_drake.simulate
    start = time.perf_counter()
    circle = simulate("circle", duration=60.0, simulator_config=config)
    wall = time.perf_counter() - start
    m = circle_metrics(circle)
    print(f"circle 60 s: wall {wall:.2f} s, {circle.statistics}, completed={circle.completed}")
    rows = [("rms_error_m", m.rms_error, m.rms_tolerance),
            ("max_error_m", m.max_error, m.max_tolerance),
            ("max_abs_alpha_P", m.max_abs_alpha_p, m.alpha_p_limit)]
    ok = _report(rows, circle.completed and m.passed)
    start = time.perf_counter()
    direction = simulate("direction", duration=20.0, simulator_config=config)
    wall = time.perf_counter() - start
    d = direction_metrics(direction)
    print(f"direction 20 s: wall {wall:.2f} s, {direction.statistics}, "
          f"completed={direction.completed}")
    rows = [("rel_error_at_5s", max(d.relative_error_at_check), d.tolerance),
            ("max_error_after_10s", d.steady_max_error, d.steady_tolerance)]
    return _report(rows, direction.completed and d.passed) and ok


def _report(rows, passed: bool) -> bool:
    for key, value, limit in rows:
        print(f"  {key:22s} {value:.6g}  (limit {limit:.4g})  {'ok' if value <= limit else 'FAIL'}")
    return passed


def main(argv=None, *, simulate: Callable | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scheme")
    parser.add_argument("--accuracy", type=float)
    parser.add_argument("--max-step", type=float)
    parser.add_argument("--fixed-step", action="store_true")
    add_wobble_damping_argument(parser)
    args = parser.parse_args(argv)
    with wobble_damping(args.wobble_damping):
        return run(args, simulate)


def run(args, simulate: Callable | None = None) -> int:
    """The check ``main``'s arguments ask for (inside ``--wobble-damping``'s setting)."""
    config = None
    if args.scheme or args.accuracy or args.max_step or args.fixed_step:
        config = default_simulator_config()
        if args.scheme:
            config.integration_scheme = args.scheme
        if args.accuracy:
            config.accuracy = args.accuracy
        if args.max_step:
            config.max_step_size = args.max_step
        if args.fixed_step:
            config.use_error_control = False
        print(f"integrator {config.integration_scheme}, accuracy {config.accuracy}, max step "
              f"{config.max_step_size} s, error control {config.use_error_control}")
    else:
        print("integrator: each run's own choice (simulate without a SimulatorConfig)")
    ok = check(config, simulate)
    print("ALL TARGETS MET" if ok else "TARGETS MISSED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
