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


VALUES = {
    "gimbal_lock_detection": gimbal_lock_detection,
    "gimbal_lock_peak_torque": gimbal_lock_peak_torque,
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
