"""Check the closed-loop tracking targets (issue 7 / the controller issue) at a simulator config.

Run: python benchmarks/check_targets.py [--scheme runge_kutta3 --accuracy 1e-3 --max-step 0.02]

Without options it uses ``closed_loop.default_simulator_config()``. Prints the measured values
next to the limits and exits non-zero if a target is missed.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np
from pydrake.systems.analysis import SimulatorConfig

import spherobot_drake
from spherobot_drake.closed_loop import default_simulator_config

SPEED = 0.15


def circle_metrics(result) -> dict:
    error = np.linalg.norm(result.position - result.p_ref, axis=1)
    window = (result.t >= 20.0) & (result.t <= 60.0)
    return {"rms_error_m": float(np.sqrt(np.mean(error[window] ** 2))),
            "max_error_m": float(np.max(error[window])),
            "max_abs_alpha_P": float(np.max(np.abs(result.alpha[:, 1])))}


def direction_metrics(result) -> dict:
    t, v = result.t, result.velocity
    at5 = v[np.searchsorted(t, 5.0)]
    late = v[t >= 10.0]
    return {"rel_error_at_5s": float(np.max(np.abs(at5 - SPEED)) / SPEED),
            "max_error_after_10s": float(np.max(np.abs(late - SPEED)))}


def check(config: SimulatorConfig) -> bool:
    ok = True
    start = time.perf_counter()
    circle = spherobot_drake.simulate("circle", duration=60.0, simulator_config=config)
    wall = time.perf_counter() - start
    m = circle_metrics(circle)
    limits = {"rms_error_m": 0.02, "max_error_m": 0.05, "max_abs_alpha_P": np.pi / 2 - 0.1}
    print(f"circle 60 s: wall {wall:.2f} s, {circle.statistics}, completed={circle.completed}")
    for key, limit in limits.items():
        passed = circle.completed and m[key] < limit
        ok &= passed
        print(f"  {key:22s} {m[key]:.6g}  (limit {limit:.4g})  {'ok' if passed else 'FAIL'}")
    start = time.perf_counter()
    direction = spherobot_drake.simulate("direction", duration=20.0, simulator_config=config)
    wall = time.perf_counter() - start
    m = direction_metrics(direction)
    limits = {"rel_error_at_5s": 0.05, "max_error_after_10s": 1e-3}
    print(f"direction 20 s: wall {wall:.2f} s, {direction.statistics}, "
          f"completed={direction.completed}")
    for key, limit in limits.items():
        passed = direction.completed and m[key] < limit
        ok &= passed
        print(f"  {key:22s} {m[key]:.6g}  (limit {limit:.4g})  {'ok' if passed else 'FAIL'}")
    return ok


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scheme")
    parser.add_argument("--accuracy", type=float)
    parser.add_argument("--max-step", type=float)
    parser.add_argument("--fixed-step", action="store_true")
    args = parser.parse_args(argv)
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
    ok = check(config)
    print("ALL TARGETS MET" if ok else "TARGETS MISSED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
