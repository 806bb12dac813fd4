"""``spherobot sweep``: the command-line face of :func:`~spherobot_drake.studies.sweep`.

Exit codes as every ``spherobot`` command: 0 the study ran (whatever its runs' outcomes:
they are in the results), 2 bad input (a bad study file, an output folder holding other
results, Dask not installed: the message says how to install it).
"""

from __future__ import annotations

import argparse
import pathlib


def add_sweep_parser(commands, add_robot_options=None) -> None:
    """Add the ``sweep`` sub-command to ``spherobot``'s sub-parsers (with ``--robot`` when
    ``add_robot_options``, ``cli.add_robot_options``, is given)."""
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
    if add_robot_options is not None:
        add_robot_options(sweep, config=False, predict=False)
    sweep.set_defaults(handler=run_sweep_command)


def _study_file(argument: str) -> pathlib.Path:
    from .sweep import STUDY_NAMES, named_study_path
    path = pathlib.Path(argument)
    return named_study_path(argument) if argument in STUDY_NAMES and not path.exists() else path


def study_with_robot(study, argument: str, study_file: pathlib.Path | None = None):
    """``spherobot sweep --robot NAME|FILE.yaml``: ``study`` with its base config's robot
    replaced by that robot, as ``--robot`` does on every command: when the study's ``base``
    has no ``controller`` section (read from ``study_file``), the base's gains are derived
    from the robot (``config.derive_gains``); a ``controller`` section is kept as written.
    The study's grid, draws and family then apply on top. The fingerprint changes with the
    robot, so ``--resume`` never mixes the runs of two robots."""
    import copy
    import dataclasses
    import hashlib

    from ..config import derive_gains, validate_run_config
    from ..presets import robot_from_argument
    from ..yaml_loader import load_document
    from .config_keys import set_key
    params = robot_from_argument(argument)
    base = copy.deepcopy(study.base)
    for name, value in dataclasses.asdict(params).items():
        set_key(base, f"robot.{name}", list(value) if isinstance(value, tuple) else value)
    document = load_document(filename=study_file)[1] if study_file is not None else None
    base_document = document.get("base") if isinstance(document, dict) else None
    if not (isinstance(base_document, dict) and "controller" in base_document):
        derive_gains(base, robot_given=True)
    validate_run_config(base, f"--robot {argument}")
    fingerprint = hashlib.sha256(f"{study.fingerprint} robot {params!r}".encode()
                                 ).hexdigest()[:16]
    return dataclasses.replace(study, base=base, fingerprint=fingerprint)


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
    if getattr(args, "robot", None):
        study = study_with_robot(study, args.robot, _study_file(args.study))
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
