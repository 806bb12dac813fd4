"""Wall time of the whole ``spherobot demo`` (both scenarios, 12 figures, the diagram),
serial against parallel, and the CPU of its parts (issue 17's stretch: under 3 s).

Run from the repository root::

    python benchmarks/demo_speed.py                # 3 pairs: --jobs 1 and the default, ~1 min
    python benchmarks/demo_speed.py --pairs 5 --jobs 2
    python benchmarks/demo_speed.py --parts        # CPU of each part in one fresh process

Each run is a fresh ``python -m spherobot_drake demo`` process, the two settings alternating
(which goes first alternates too). Every line gives the wall time, the CPU of the process and
its workers (user + system), and the machine's calibration (``sum(range(1000))`` in µs, 14 µs
on the quiet 2-core development machine) measured just before, with the load average: wall
times on a shared machine are only comparable at a similar calibration and load.

``--parts`` runs the demo's steps one after the other in one fresh process and prints the
CPU [s] of each: importing the package (Drake), each simulation, importing matplotlib, each
scenario's six figures, the diagram. With N cores the parallel demo cannot take less wall than
the serial import plus the rest's CPU over N, nor less than the import, the circle and its
slowest figure in a row.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import resource
import statistics
import subprocess
import sys
import tempfile
import time
import timeit

ROOT = pathlib.Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg"}


def calibration_us() -> float:
    """Best of 5 of ``sum(range(1000))`` [µs], as ``python -m timeit`` reports it."""
    timer = timeit.Timer("sum(range(1000))")
    number, _ = timer.autorange()
    return min(timer.repeat(5, number)) / number * 1e6


def demo_run(jobs: int) -> dict[str, float]:
    """One ``spherobot demo --jobs jobs`` in a fresh process: wall [s], CPU [s] of it and
    its workers, calibration [µs] and 1-minute load average just before."""
    calibration, load = calibration_us(), os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as out:
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        start = time.perf_counter()
        subprocess.run([sys.executable, "-m", "spherobot_drake", "demo", "--out", out,
                        "--jobs", str(jobs)], check=True, capture_output=True, env=ENV,
                       cwd=ROOT)
        wall = time.perf_counter() - start
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {"wall": wall, "cpu": cpu, "calibration": calibration, "load": load}


_PARTS = """
import json, pathlib, sys, tempfile, time
clock = time.process_time
parts = {}
start = clock()
from spherobot_drake.cli import build_parser
from spherobot_drake.cli_run import run_config_from_args, run_scenario
from spherobot_drake.cli_views import config_diagram, write_diagram
args = build_parser().parse_args(["demo"])
configs = {name: run_config_from_args(args, scenario=name) for name in ("direction", "circle")}
parts["import and configs"] = clock() - start
results = {}
for name, config in configs.items():
    start = clock()
    results[name] = run_scenario(config, progress=False)
    parts[f"simulate {name}"] = clock() - start
start = clock()
import matplotlib.figure, matplotlib.backends.backend_agg
parts["import matplotlib"] = clock() - start
from spherobot_drake.plotting import FIGURES, save_figures
with tempfile.TemporaryDirectory() as out:
    for name, result in results.items():
        slowest = 0.0
        start = clock()
        for stem in FIGURES:
            figure_start = clock()
            save_figures(result, pathlib.Path(out), prefix=name, stems=[stem])
            slowest = max(slowest, clock() - figure_start)
        parts[f"{name} figures (6)"] = clock() - start
        parts[f"{name} slowest figure"] = slowest
    start = clock()
    write_diagram(pathlib.Path(out), config_diagram(configs["circle"]))
    parts["diagram (dot subprocess not counted)"] = clock() - start
print(json.dumps(parts))
"""


def print_parts() -> None:
    """CPU of the demo's parts in one fresh process (see the module docstring)."""
    calibration, load = calibration_us(), os.getloadavg()[0]
    completed = subprocess.run([sys.executable, "-c", _PARTS], check=True, capture_output=True,
                               text=True, env=ENV, cwd=ROOT)
    parts = json.loads(completed.stdout.splitlines()[-1])
    print(f"# CPU of the demo's parts, one fresh process (calibration {calibration:.1f} µs, "
          f"load {load:.2f})")
    for name, cpu in parts.items():
        print(f"  {name:40s} {cpu:6.3f} s")
    total = sum(cpu for name, cpu in parts.items() if "slowest" not in name)
    serial = parts["import and configs"]
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    path = serial + parts["simulate circle"] + parts["circle slowest figure"]
    print(f"  total {total:.3f} s; on {cores} cores at least max(import + rest / {cores}, "
          f"import + circle + its slowest figure) = "
          f"{max(serial + (total - serial) / cores, path):.3f} s")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--pairs", type=int, default=3, help="pairs of runs (default 3)")
    parser.add_argument("--jobs", type=int, default=0,
                        help="--jobs of the parallel runs (default 0: the demo's default)")
    parser.add_argument("--parts", action="store_true", help="the CPU of each part instead")
    args = parser.parse_args()
    if args.parts:
        print_parts()
        return 0
    print(f"# spherobot demo, fresh processes, --jobs 1 against --jobs {args.jobs}, "
          f"{args.pairs} pairs, alternately")
    walls: dict[int, list[float]] = {1: [], args.jobs: []}
    for k in range(args.pairs):
        for jobs in (1, args.jobs) if k % 2 == 0 else (args.jobs, 1):
            run = demo_run(jobs)
            walls[jobs].append(run["wall"])
            print(f"  --jobs {jobs}: {run['wall']:5.2f} s wall, {run['cpu']:5.2f} s CPU "
                  f"(calibration {run['calibration']:4.1f} µs, load {run['load']:.2f})",
                  flush=True)
    for jobs, values in walls.items():
        print(f"--jobs {jobs}: median {statistics.median(values):.2f} s, best "
              f"{min(values):.2f} s wall")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
