"""Wall time of the whole ``spherobot demo`` (both scenarios, 12 figures, the diagram),
serial against parallel, and the CPU of its parts (issue 17's stretch: under 3 s).

Run from the repository root::

    python benchmarks/demo_speed.py                # 3 pairs: --jobs 1 and the default, ~1 min
    python benchmarks/demo_speed.py --pairs 5 --jobs 2
    python benchmarks/demo_speed.py --parts        # CPU of each part in one fresh process
    python benchmarks/demo_speed.py --compare /tmp/base --idle 60   # against another tree
    python benchmarks/demo_speed.py --png          # savefig's PNG against plotting.write_png

Each run is a fresh ``python -m spherobot_drake demo`` process, the two settings alternating
(which goes first alternates too). Every line gives the wall time, the CPU of the process and
its workers (user + system), the CPU the machine gave other processes during the run
(``/proc/stat``'s busy time minus the demo's: near 0 for a run on an idle machine), and the
machine's calibration (``sum(range(1000))`` in µs, 14 µs on the quiet 2-core development
machine) measured just before, with the load average: wall times on a shared machine are
only comparable at a similar calibration and load. ``--compare TREE`` runs another tree's
demo (an older commit's, from ``git archive``) instead of ``--jobs 1``, and ``--idle S``
waits up to S seconds before each run for a second with the CPUs at least 95 % idle.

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


def cpu_times() -> tuple[float, float]:
    """The machine's busy and total CPU time so far [s], all cores (``/proc/stat``; zeros off
    Linux)."""
    try:
        with open("/proc/stat") as stat:
            fields = [int(v) for v in stat.readline().split()[1:]]
    except OSError:
        return 0.0, 0.0
    tick = os.sysconf("SC_CLK_TCK")
    total = sum(fields[:8])  # user .. steal (guest time is counted in user already)
    return (total - fields[3] - fields[4]) / tick, total / tick


def idle_fraction(seconds: float = 1.0) -> float:
    """The fraction of the machine's CPU time that was idle over the next ``seconds``
    (``/proc/stat``, all cores; 1.0 off Linux)."""
    busy0, total0 = cpu_times()
    time.sleep(seconds)
    busy1, total1 = cpu_times()
    return 1.0 - (busy1 - busy0) / (total1 - total0) if total1 > total0 else 1.0


def wait_until_idle(timeout: float, threshold: float = 0.95) -> float:
    """Wait (at most ``timeout`` s) for a second in which the CPUs were ``threshold`` idle;
    returns the last second's idle fraction."""
    deadline = time.monotonic() + timeout
    while True:
        idle = idle_fraction()
        if idle >= threshold or time.monotonic() >= deadline:
            return idle


def demo_run(jobs: int, tree: pathlib.Path = ROOT) -> dict[str, float]:
    """One ``spherobot demo --jobs jobs`` of the package in ``tree`` in a fresh process: wall
    [s], CPU [s] of it and its workers, calibration [µs] and 1-minute load average just
    before."""
    calibration, load = calibration_us(), os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as out:
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        busy_before, _ = cpu_times()
        start = time.perf_counter()
        subprocess.run([sys.executable, "-m", "spherobot_drake", "demo", "--out", out,
                        "--jobs", str(jobs)], check=True, capture_output=True,
                       env={**ENV, "PYTHONPATH": str(tree)}, cwd=tree)
        wall = time.perf_counter() - start
        busy_after, _ = cpu_times()
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    # the CPU the machine spent on other processes meanwhile (/proc/stat counts in ticks)
    others = max(0.0, busy_after - busy_before - cpu)
    return {"wall": wall, "cpu": cpu, "calibration": calibration, "load": load,
            "others": others}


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


_PNG = """
import io, json, sys, time
from spherobot_drake.cli import build_parser
from spherobot_drake.cli_run import run_config_from_args, run_scenario
from spherobot_drake.plotting import FIGURES, write_png
args = build_parser().parse_args(["demo"])
figures = []
for name in ("direction", "circle"):
    result = run_scenario(run_config_from_args(args, scenario=name), progress=False)
    for stem, draw in FIGURES.items():
        figure = draw(result)
        figure.set_dpi(110)
        figure.canvas.draw()
        figures.append(figure)
def savefig_png(figure, out):  # what savefig writes: the RGBA buffer at PIL's default level
    figure.savefig(out, format="png", dpi=110)
def written(save):
    sizes, best = [], float("inf")
    for _ in range(int(sys.argv[1])):
        start, sizes = time.process_time(), []
        for figure in figures:
            out = io.BytesIO()
            save(figure, out)
            sizes.append(out.tell())
        best = min(best, time.process_time() - start)
    return best, sum(sizes)
savefig = written(savefig_png)
mine = written(write_png)
draw = written(lambda figure, out: figure.canvas.draw())
print(json.dumps({"savefig": savefig, "write_png": mine, "draw": draw}))
"""


def print_png(repeats: int = 5) -> None:
    """CPU of writing the demo's 12 figures as PNG: savefig's RGBA at PIL's default level
    against :func:`plotting.write_png`, each including a draw, best of ``repeats``."""
    calibration, load = calibration_us(), os.getloadavg()[0]
    completed = subprocess.run([sys.executable, "-c", _PNG, str(repeats)], check=True,
                               capture_output=True, text=True, env=ENV, cwd=ROOT)
    cpu = json.loads(completed.stdout.splitlines()[-1])
    print(f"# the demo's 12 figures written as PNG, best of {repeats} (calibration "
          f"{calibration:.1f} µs, load {load:.2f})")
    draw = cpu["draw"][0]
    for name in ("savefig", "write_png"):
        seconds, size = cpu[name]
        print(f"  {name:10s} {seconds:6.3f} s CPU ({seconds - draw:6.3f} s beyond the draw "
              f"alone), {size / 1024:5.0f} kB")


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
    parser.add_argument("--png", action="store_true",
                        help="the CPU of writing the 12 figures as PNG, savefig's against "
                        "plotting.write_png, instead")
    parser.add_argument("--compare", type=pathlib.Path, metavar="TREE",
                        help="against the demo of another tree (e.g. `git archive <commit> | "
                        "tar -x -C TREE`) at the same --jobs, instead of --jobs 1")
    parser.add_argument("--idle", type=float, default=0.0, metavar="SECONDS",
                        help="before each run wait up to SECONDS for a second with the CPUs "
                        ">= 95 %% idle (default 0: do not wait)")
    args = parser.parse_args()
    if args.parts:
        print_parts()
        return 0
    if args.png:
        print_png()
        return 0
    other = (f"{args.compare} --jobs {args.jobs}", args.compare.resolve(), args.jobs) \
        if args.compare else ("--jobs 1", ROOT, 1)
    variants = [other, (f"--jobs {args.jobs}", ROOT, args.jobs)]
    print(f"# spherobot demo, fresh processes, {variants[1][0]} against {variants[0][0]}, "
          f"{args.pairs} pairs, alternately")
    walls: dict[str, list[float]] = {label: [] for label, _, _ in variants}
    for k in range(args.pairs):
        for label, tree, jobs in variants if k % 2 == 0 else variants[::-1]:
            idle = wait_until_idle(args.idle) if args.idle > 0 else None
            run = demo_run(jobs, tree)
            walls[label].append(run["wall"])
            print(f"  {label}: {run['wall']:5.2f} s wall, {run['cpu']:5.2f} s CPU, others' "
                  f"CPU meanwhile {run['others']:4.2f} s (calibration "
                  f"{run['calibration']:4.1f} µs, load {run['load']:.2f}"
                  + (f", idle {idle:.0%} the second before" if idle is not None else "")
                  + ")", flush=True)
    for label, values in walls.items():
        print(f"{label}: median {statistics.median(values):.2f} s, best "
              f"{min(values):.2f} s wall")
    first, second = (walls[label] for label, _, _ in variants)
    print(f"ratio of the medians {variants[1][0]} / {variants[0][0]}: "
          f"{statistics.median(second) / statistics.median(first):.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
