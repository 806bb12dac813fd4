"""``spherobot sweep``: the command-line face of :func:`~spherobot_drake.studies.sweep`.

Exit codes as every ``spherobot`` command: 0 the study ran (whatever its runs' outcomes:
they are in the results), 2 bad input (a bad study file, an output folder holding other
results, Dask not installed: the message says how to install it).
"""

from __future__ import annotations

import argparse
import pathlib


def add_sweep_parser(commands) -> None:
    """Add the ``sweep`` sub-command to ``spherobot``'s sub-parsers."""
    from .sweep import DEFAULT_STUDY_OUT, STUDY_NAMES
    sweep = commands.add_parser(
        "sweep", help="a parameter grid or Monte Carlo study on Dask",
        description="Run a study (a grid or Monte Carlo draws over run-config keys) on a local "
        "Dask cluster or an existing scheduler; write results.csv, summary.md and plots. "
        f"Shipped studies: {', '.join(STUDY_NAMES)}.")
    sweep.add_argument("study", nargs="?", metavar="STUDY",
                       help="a STUDY.yaml file or the name of a shipped study")
    sweep.add_argument("--workers", type=int, metavar="N",
                       help="local worker processes (default: the CPU count)")
    sweep.add_argument("--scheduler", metavar="ADDRESS",
                       help="use a running Dask scheduler (tcp://host:8786) instead of a "
                       "local cluster")
    sweep.add_argument("--out", type=pathlib.Path, metavar="DIR",
                       help=f"output folder (default: {DEFAULT_STUDY_OUT}/<study name>)")
    sweep.add_argument("--resume", action="store_true",
                       help="continue the study in --out, skipping its finished runs")
    sweep.add_argument("--dashboard", action="store_true",
                       help="print the address of Dask's dashboard (on 127.0.0.1 for a "
                       "local cluster) when the cluster is up")
    sweep.add_argument("--no-plots", action="store_true", help="skip the figures")
    sweep.add_argument("--list", action="store_true",
                       help="list the shipped studies and the metrics, and exit")
    sweep.set_defaults(handler=run_sweep_command)


def _show_dashboard(link: str) -> None:
    print(f"Dask dashboard: {link}", flush=True)


def run_sweep_command(args: argparse.Namespace) -> int:
    """Handler of ``spherobot sweep`` (``ValueError``: bad input, exit code 2)."""
    from collections import Counter

    from .metric_registry import METRICS
    from .runner import DASK_MISSING, StudyProgress
    from .sweep import STUDY_NAMES, resolve_study, sweep
    if args.list:
        print("shipped studies: " + ", ".join(STUDY_NAMES))
        print("metrics (always recorded: status, reason, wall_time):")
        for name, metric in METRICS.items():
            print(f"  {name:22s} [{metric.unit or '-'}] {metric.description}")
        return 0
    if args.study is None:
        raise ValueError("give a STUDY.yaml file or a shipped study name "
                         f"({', '.join(STUDY_NAMES)})")
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers = {args.workers} is invalid; allowed: an integer >= 1")
    study = resolve_study(args.study)
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise ValueError(DASK_MISSING) from None
    bar = StudyProgress(f"study {study.name}")
    try:
        result = sweep(study, out=args.out, workers=args.workers, scheduler=args.scheduler,
                       resume=args.resume,
                       on_dashboard=_show_dashboard if args.dashboard else None,
                       plots=not args.no_plots, progress=bar)
    finally:
        bar.close()
    outcome = result.outcome
    statuses = Counter(row["status"] for row in outcome.rows)
    rate = outcome.executed / outcome.elapsed * 60 if outcome.elapsed > 0 else float("nan")
    print(f"study {study.name}: {len(outcome.rows)} runs ({outcome.executed} now, "
          f"{outcome.skipped} from the journal) on {outcome.workers or '-'} workers in "
          f"{outcome.elapsed:.1f} s ({rate:.1f} runs/min; cluster start {outcome.startup:.1f} s);"
          " " + ", ".join(f"{k} {v}" for k, v in sorted(statuses.items())))
    print(f"wrote {len(result.files)} files to {result.out}:")
    for path in result.files:
        print(f"  {path.name}")
    return 0
