"""Every logged array of a few runs, saved to compare two code versions bit for bit.

Run from the repository root of each version::

    python benchmarks/logged_arrays.py save before.npz     # on the old code
    python benchmarks/logged_arrays.py save after.npz      # on the new code
    python benchmarks/logged_arrays.py compare before.npz after.npz

The runs: the 60 s circle, the direction run, the desk toy's 30 s circle, 30 s of the
gimbal-lock scenario and 10 s of the circle with periodic logging, all at one fixed
integrator (RK3, accuracy 1e-2, max step 0.02 s: the default before the integrator was
chosen per run), so that a change of the integrator choice does not hide or fake a change
of the blocks; 5 s of the circle and the direction run on the contact plant; 10 s of the
circle on the paper robot and the desk toy with ``simulate``'s own integrator choice; the
circle at RK5 and at radau3; and two runs the monitor stops (gimbal lock, normalisation
drift). Besides the arrays: steps and evaluations, the stop (completed, message), keyhole
passes, gimbal-lock time, saturation report and ``step_samples``. ``compare`` prints every
array that differs with its largest relative difference (``np.array_equal`` otherwise) and
"all identical" when none does.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
from pydrake.systems.analysis import SimulatorConfig

import spherobot_drake
from spherobot_drake.monitor import MonitorConfig
from spherobot_drake.presets import robot_from_argument

RK3 = SimulatorConfig(integration_scheme="runge_kutta3", max_step_size=0.02, accuracy=1e-2)
RK5 = SimulatorConfig(integration_scheme="runge_kutta5", max_step_size=0.02, accuracy=1e-3)
RADAU3 = SimulatorConfig(integration_scheme="radau3", max_step_size=0.02, accuracy=1e-2)
FIELDS = ("t", "state", "gamma", "gamma_dot", "beta", "acceleration_desired", "alpha_desired",
          "torque", "p_ref", "v_ref", "a_ref", "torque_demanded", "pointing_error",
          "slip_velocity", "normal_force")


def runs() -> dict[str, dict]:
    """Name -> ``simulate`` keyword arguments."""
    return {
        "circle": dict(scenario="circle", duration=60.0, simulator_config=RK3),
        "direction": dict(scenario="direction", simulator_config=RK3),
        "desk_toy_circle": dict(scenario="circle", duration=30.0, simulator_config=RK3,
                                params=robot_from_argument("desk_toy")),
        "gimbal_lock": dict(scenario="gimbal_lock", duration=30.0, simulator_config=RK3),
        "circle_periodic_logging": dict(scenario="circle", duration=10.0,
                                        simulator_config=RK3, log_scheme="periodic"),
        "contact_circle": dict(scenario="circle", duration=5.0, plant="contact"),
        "contact_direction": dict(scenario="direction", duration=5.0, plant="contact"),
        # simulate's own integrator choice (RK3 with the max step re-measured every 3 s):
        "circle_chosen_integrator": dict(scenario="circle", duration=10.0),
        "desk_toy_chosen_integrator": dict(scenario="circle", duration=10.0,
                                           params=robot_from_argument("desk_toy")),
        # other caller-given schemes, and runs stopped early by the monitor:
        "circle_rk5": dict(scenario="circle", duration=5.0, simulator_config=RK5),
        "circle_radau3": dict(scenario="circle", duration=2.0, simulator_config=RADAU3),
        "gimbal_lock_stop": dict(scenario="gimbal_lock", duration=30.0,
                                 monitor=MonitorConfig(stop_at_gimbal_lock=True)),
        "norm_drift_stop": dict(scenario="circle", duration=2.0,
                                monitor=MonitorConfig(quaternion_norm_tolerance=1e-7)),
    }


def save(path: str) -> None:
    arrays = {}
    for name, options in runs().items():
        result = spherobot_drake.simulate(**options)
        statistics = result.statistics
        print(f"{name}: completed {result.completed}, "
              f"{statistics.get('derivative_evaluations')} derivative evaluations", flush=True)
        for field in FIELDS:
            value = getattr(result, field)
            if value is not None:
                arrays[f"{name}.{field}"] = np.asarray(value)
        arrays[f"{name}.derivative_evaluations"] = np.array(
            statistics.get("derivative_evaluations", -1))
        # What else a run reports from its steps: steps, stop, keyhole passes, saturation.
        arrays[f"{name}.steps"] = np.array(statistics.get("steps", -1))
        arrays[f"{name}.completed"] = np.array(result.completed)
        arrays[f"{name}.message"] = np.array(result.message)
        arrays[f"{name}.keyhole_pass_times"] = np.array(result.keyhole_pass_times, float)
        arrays[f"{name}.gimbal_lock_time"] = np.array(
            np.nan if result.gimbal_lock_time is None else result.gimbal_lock_time)
        arrays[f"{name}.saturation"] = np.array([result.saturation[key]
                                                 for key in sorted(result.saturation)])
        for key, value in (result.step_samples or {}).items():
            arrays[f"{name}.step_samples.{key}"] = np.asarray(value)
    np.savez(path, **arrays)


def compare(before: str, after: str) -> int:
    """Print the differences; return the number of arrays that differ."""
    a, b = np.load(before), np.load(after)
    differing = 0
    for key in sorted(set(a) | set(b)):
        if key not in a or key not in b:
            print(f"{key}: only in {'after' if key not in a else 'before'}")
            differing += 1
        elif a[key].shape != b[key].shape:
            print(f"{key}: shape {a[key].shape} -> {b[key].shape}")
            differing += 1
        elif a[key].dtype.kind == "U" or b[key].dtype.kind == "U":
            if str(a[key]) != str(b[key]):
                print(f"{key}: {str(a[key])!r} -> {str(b[key])!r}")
                differing += 1
        elif not np.array_equal(a[key], b[key], equal_nan=True):
            scale = max(float(np.max(np.abs(a[key]))), 1e-300)
            print(f"{key}: largest relative difference "
                  f"{float(np.max(np.abs(a[key] - b[key]))) / scale:.3g}")
            differing += 1
    print("all identical" if differing == 0 else f"{differing} arrays differ")
    return differing


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("save").add_argument("path")
    pair = sub.add_parser("compare")
    pair.add_argument("before")
    pair.add_argument("after")
    args = parser.parse_args(argv)
    if args.command == "save":
        save(args.path)
        return 0
    return 1 if compare(args.before, args.after) else 0


if __name__ == "__main__":
    sys.exit(main())
