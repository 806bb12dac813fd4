"""Studies on Dask (issue 15): runs per minute with 1 and 2 workers, the scheduler's overhead
per run, and the wall time of a 1000-run Monte Carlo of 20 s circles.

Run from the repository root::

    python benchmarks/studies.py              # 24 runs per measurement, ~1 min
    python benchmarks/studies.py --runs 40    # more runs, steadier numbers
    python benchmarks/studies.py --full       # also the 1000-run Monte Carlo (~5 min)

The study: the paper's circle cut to 20 s, the PFL model scaled by U(0.8, 1.2) (so every run
is different). Prints:

* serial: the runs executed one after another in this process (no Dask): s per run;
* 1 and 2 local workers (processes, one thread each): runs per minute from the first
  submission to the last result (cluster start excluded, printed apart), and the speed-up;
* the scheduler's overhead per run: with 1 worker, (wall time − the runs' own wall time) /
  runs, against a run's wall time;
* the 1000-run Monte Carlo: measured with ``--full``, else extrapolated from the 2-worker rate
  (said so in the output).

The load average is printed before and after: the numbers are only meaningful on a quiet
machine (this one is shared).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time

import numpy as np

from spherobot_drake.studies import load_study, run_study, study_runs
from spherobot_drake.studies.execute import execute_run, warm_up

STUDY = """
name: benchmark
seed: 15
base: {{scenario: {{name: circle, reference: circle, duration: 20}}}}
monte_carlo:
  count: {count}
  draws:
    controller.model_scale: {{uniform: [0.8, 1.2]}}
metrics: [rms_error, max_error, peak_tau_P]
window: [5, 20]
"""


def study(count: int):
    return load_study(text=STUDY.format(count=count))


def serial(count: int) -> float:
    """Seconds per run, executed one after another in this process."""
    benchmark = study(count)
    runs = study_runs(benchmark)
    warm_up()
    # the first run pays one-off costs (imports, parsing the base config)
    execute_run(benchmark.base_yaml, runs[0].settings, benchmark.metrics, benchmark.window)
    start = time.perf_counter()
    for run in runs:
        row = execute_run(benchmark.base_yaml, run.settings, benchmark.metrics,
                          benchmark.window)
        assert row["status"] == "ok", row
    return (time.perf_counter() - start) / count


def on_cluster(count: int, workers: int):
    """(runs per minute, cluster start [s], outcome) of ``count`` runs on ``workers``."""
    with tempfile.TemporaryDirectory() as out:
        outcome = run_study(study(count), out, workers=workers)
    assert all(row["status"] == "ok" for row in outcome.rows)
    return count / outcome.elapsed * 60.0, outcome.startup, outcome


def load() -> str:
    return " ".join(f"{v:.2f}" for v in os.getloadavg())


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=24, help="runs per measurement")
    parser.add_argument("--full", action="store_true", help="run the 1000-run Monte Carlo")
    args = parser.parse_args(argv)
    print(f"cores {os.cpu_count()}; load average before (1, 5, 15 min): {load()}")
    per_run = serial(args.runs)
    print(f"serial (this process, no Dask): {per_run:.3f} s per 20 s circle "
          f"({60.0 / per_run:.1f} runs/min)")
    rates = {}
    for workers in (1, 2):
        rate, startup, outcome = on_cluster(args.runs, workers)
        rates[workers] = rate
        walls = np.array([row["wall_time"] for row in outcome.rows])
        print(f"{workers} worker(s): {rate:.1f} runs/min over {args.runs} runs "
              f"(cluster start {startup:.1f} s; a run's own wall time: median "
              f"{np.median(walls):.3f} s)")
        if workers == 1:
            overhead = (outcome.elapsed - walls.sum()) / args.runs
            print(f"scheduler overhead per run (1 worker): {1e3 * overhead:.1f} ms = "
                  f"{100 * overhead / np.mean(walls):.2f} % of a run")
    print(f"speed-up 2 workers / 1 worker: {rates[2] / rates[1]:.2f}x")
    if args.full:
        rate, startup, outcome = on_cluster(1000, 2)
        print(f"1000-run Monte Carlo of 20 s circles, 2 workers (measured): "
              f"{outcome.elapsed:.0f} s + cluster start {startup:.1f} s")
    else:
        print(f"1000-run Monte Carlo of 20 s circles, 2 workers (EXTRAPOLATED from the rate "
              f"above, not run): {1000 / rates[2] * 60:.0f} s + cluster start")
    print(f"load average after: {load()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
