"""Numbers quoted in the README's prose, measured (issue 19, part 4).

The README marks each such number as ``<!-- value:NAME -->text<!-- /value -->``; this script
computes ``text`` for every ``NAME`` it knows and prints them, and ``--write-readme`` puts them
into the README. ``tests/test_readme_numbers.py`` checks that the README holds what the script
computes. ``--write-readme`` also copies the results table from ``spherobot demo``'s
committed ``diagrams/figures/summary.md`` (regenerate that with ``spherobot demo --out
diagrams/figures``). The physics table has its own script, ``physics_checks.py``.

Run (about 10 s)::

    PYTHONPATH=$PWD python benchmarks/readme_values.py [--write-readme]
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import math
import pathlib
import re
import sys

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))  # the tests' runs (achieved_levels.cached_run)
SPAN = re.compile(r"<!-- value:(?P<name>[a-z_]+) -->(?P<text>.*?)<!-- /value -->", re.S)
#: How long after the lock is first detected the paper-mode demand is watched [s].
AFTER_LOCK = 0.6


@functools.cache
def _paper_mode_gimbal_lock_run():
    """The ``gimbal_lock`` scenario for 5 s with the paper's stateless extraction (no
    mitigation); the monitor records when it first sees ``α_P`` near ``±π/2``."""
    from spherobot_drake import simulate
    from spherobot_drake.scenarios import ControllerConfig
    controller = ControllerConfig()
    controller.angle_mapper = dataclasses.replace(controller.angle_mapper, mode="paper")
    run = simulate("gimbal_lock", duration=5.0, controller=controller, log_period=0.01)
    if run.gimbal_lock_time is None or run.t[-1] < run.gimbal_lock_time + AFTER_LOCK:
        raise RuntimeError(f"the paper-mode gimbal_lock run did not reach the lock and run "
                           f"{AFTER_LOCK} s past it: {run.message}")
    return run


def gimbal_lock_detection() -> str:
    from spherobot_drake.params import RobotParams
    run = _paper_mode_gimbal_lock_run()
    index = int(np.searchsorted(run.t, run.gimbal_lock_time))
    travelled = float(np.linalg.norm(run.position[index] - run.position[0]))
    radius = RobotParams().radius
    return (f"after {travelled:.2f} m (r·π/2 = {radius * math.pi / 2:.2f} m), at "
            f"t = {run.gimbal_lock_time:.2f} s")


def gimbal_lock_peak_torque() -> str:
    run = _paper_mode_gimbal_lock_run()
    after = (run.t >= run.gimbal_lock_time) & (run.t <= run.gimbal_lock_time + AFTER_LOCK)
    peak = np.max(np.abs(run.torque_demanded[after]), axis=0)
    return f"{peak[0]:.1f} N·m (τD) and {peak[1]:.1f} N·m (τP) within {AFTER_LOCK:g} s"


@functools.cache
def _circle(duration: float, guarded: bool, pfl_frequency: float | None = None):
    from spherobot_drake import ControllerConfig, PflConfig, TaskSpaceConfig, simulate
    controller = ControllerConfig()   # with the paper's mapper: the guard's case
    controller.angle_mapper = dataclasses.replace(controller.angle_mapper, mode="paper")
    if guarded:
        controller.task_space = TaskSpaceConfig(mode="", gimbal_guard_gain=0.5)
    if pfl_frequency is not None:
        controller.pfl = PflConfig(natural_frequency=pfl_frequency)
    return simulate("circle", duration=duration, controller=controller)


def _rms_after_20s(result, until: float = math.inf) -> float:
    """RMS of |p − p_ref| [m] for 20 s <= t <= ``until``."""
    window = (result.t >= 20.0) & (result.t <= until)
    error = np.linalg.norm(result.position - result.p_ref, axis=1)[window]
    return float(np.sqrt(np.mean(error ** 2)))


def _max_alpha_P(result, until: float = math.inf) -> float:
    """max |α_P| [rad] for t <= ``until``."""
    return float(np.max(np.abs(result.alpha[result.t <= until, 1])))


def gimbal_guard_on_the_circle() -> str:
    """The guard's cost on the 40 s circle with the paper's mapper: RMS error for t >= 20 s
    and max |α_P|, guarded against unguarded. The unguarded numbers are the first 40 s of the
    60 s run (the same steps: a run does not depend on its end time before it)."""
    guarded, plain = _circle(40.0, True), _circle(60.0, False)
    return (f"{1e3 * _rms_after_20s(guarded):.2f} mm RMS against "
            f"{1e3 * _rms_after_20s(plain, 40.0):.2f} mm unguarded (t in [20, 40] s), max "
            f"|α_P| {_max_alpha_P(guarded):.2f} rad against {_max_alpha_P(plain, 40.0):.2f} "
            "rad")


def alpha_p_drift_on_the_circle() -> str:
    """max |α_P| in the first period (20 s) and over the 60 s circle (paper's mapper)."""
    run = _circle(60.0, False)
    first = np.max(np.abs(run.alpha[run.t <= 20.0, 1]))
    return f"{first:.2f} rad in the first period to {np.max(np.abs(run.alpha[:, 1])):.2f} rad"


def softer_loop_on_the_circle() -> str:
    """The 60 s circle with PFL ωn2 = 30 rad/s and the paper's mapper, unguarded and
    guarded."""
    plain, guarded = _circle(60.0, False, 30.0), _circle(60.0, True, 30.0)
    if plain.gimbal_lock_time is not None:
        unguarded = f"the unguarded run reaches gimbal lock at t = {plain.gimbal_lock_time:.1f} s"
    else:
        unguarded = (f"the unguarded run stays clear of gimbal lock (max |α_P| "
                     f"{np.max(np.abs(plain.alpha[:, 1])):.2f} rad, "
                     f"{1e3 * _rms_after_20s(plain):.1f} mm RMS)")
    return (f"{unguarded}, the guarded one below {np.max(np.abs(guarded.alpha[:, 1])):.2f} rad "
            f"({1e3 * _rms_after_20s(guarded):.1f} mm RMS)")


def sensor_noise_rms() -> str:
    """RMS error (t >= 20 s) of the 40 s circle with ``test_robustness.NOISY``'s sensor: the
    tests' own run (``achieved_levels.cached_run``, made once per process)."""
    from achieved_levels import cached_run
    return f"{1e3 * _rms_after_20s(cached_run('sensor_noise_and_delay')):.1f} mm"


def central_difference_agreement() -> str:
    """Largest difference of the full closed loop's A (default controller) between Drake's
    AutoDiff and central differences of the same diagram, relative to A's largest entry,
    over the rest, tilt and rolling operating points (``analysis.linearize_closed_loop``)."""
    from spherobot_drake.analysis import linearize_closed_loop
    worst = 0.0
    for point in ("rest", "tilt", "rolling"):
        autodiff = linearize_closed_loop(operating_point=point)
        differences = linearize_closed_loop(operating_point=point,
                                            jacobian="central_difference")
        worst = max(worst, float(np.max(np.abs(differences.A - autodiff.A))
                                 / np.max(np.abs(autodiff.A))))
    return f"{worst:.0e} of A's largest entry"


def velocity_step_rise() -> str:
    """10-90 % rise time of the nonlinear velocity step (``analysis.velocity_step``, 0.1 m/s,
    default controller) against the designed second order's, and its overshoot."""
    from spherobot_drake.analysis import velocity_step
    response = velocity_step()
    nonlinear, formula = response.metrics_nonlinear, response.metrics_formula
    overshoot = ("no overshoot" if nonlinear.overshoot == 0.0
                 else f"{100 * nonlinear.overshoot:.1f} % overshoot")
    return f"{nonlinear.rise_time:.3f} s vs {formula.rise_time:.3f} s, {overshoot}"


VALUES = {
    "gimbal_lock_detection": gimbal_lock_detection,
    "gimbal_lock_peak_torque": gimbal_lock_peak_torque,
    "gimbal_guard_on_the_circle": gimbal_guard_on_the_circle,
    "alpha_p_drift_on_the_circle": alpha_p_drift_on_the_circle,
    "softer_loop_on_the_circle": softer_loop_on_the_circle,
    "sensor_noise_rms": sensor_noise_rms,
    "central_difference_agreement": central_difference_agreement,
    "velocity_step_rise": velocity_step_rise,
}


def readme_values(text: str) -> dict[str, str]:
    """``NAME -> text`` of the README's marked values."""
    return {m.group("name"): m.group("text") for m in SPAN.finditer(text)}


def computed_values() -> dict[str, str]:
    return {name: function() for name, function in VALUES.items()}


RESULTS_HEADER = "| scenario | metric | measured | target | met |"


def results_table(text: str) -> list[str]:
    """The lines of the results table (from its header to the last ``|`` line)."""
    lines = text.splitlines()
    start = lines.index(RESULTS_HEADER)
    end = start
    while end < len(lines) and lines[end].startswith("|"):
        end += 1
    return lines[start:end]


def write_readme(values: dict[str, str], path: pathlib.Path = ROOT / "README.md") -> None:
    text = path.read_text()
    text = SPAN.sub(lambda m: (f"<!-- value:{m.group('name')} -->"
                               f"{values.get(m.group('name'), m.group('text'))}"
                               "<!-- /value -->"), text)
    old = "\n".join(results_table(text))
    summary = (ROOT / "diagrams" / "figures" / "summary.md").read_text()
    path.write_text(text.replace(old, "\n".join(results_table(summary)), 1))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write-readme", action="store_true")
    args = parser.parse_args(argv)
    values = computed_values()
    for name, value in values.items():
        print(f"{name}: {value}")
    if args.write_readme:
        write_readme(values)
        print("README.md updated")
    return 0


if __name__ == "__main__":
    sys.exit(main())
