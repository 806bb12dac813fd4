"""``spherobot demo``: both paper scenarios, their figures, the block diagram and ``summary.md``,
run one after the other (``--jobs 1``) or spread over forked worker processes.

In parallel (:mod:`~spherobot_drake.cli_demo_workers`) the circle runs in a process forked from
this one, which starts with Drake and the package imported and with the configs as they are
here (a RunConfig does not pickle); this process runs the direction run, imports matplotlib,
and shares the twelve figures with ``jobs - 1`` figure workers forked then. No thread is
started, so no fork happens in a multi-threaded process. Graphviz renders the diagram in the
background meanwhile, in both modes. A task's exception is raised here as it was raised in the
worker (``RunFailed`` with the run's own message, a ``ValueError``, ...), so both paths fail
with the same one-line error; a worker that dies (a crash in native code) is reported as such.
The outputs are the same either way: the runs are deterministic and each figure is drawn from
the same arrays (``tests/test_demo_jobs.py`` compares summary.md and every file byte for byte).
"""

from __future__ import annotations

import argparse
import gc
import math
import multiprocessing
import os
import pathlib
import sys
from typing import Any

from .cli_output import DEFAULT_OUT, BadInput, check_output_dir, staged_output
from .cli_run import robot_label, run_config_from_args, run_scenario

__all__ = ["cmd_demo", "demo_summary", "demo_jobs", "run_demo", "DEMO_SCENARIOS", "MAX_JOBS"]

#: The scenarios ``spherobot demo`` runs.
DEMO_SCENARIOS = ("direction", "circle")

#: Most worker processes ``--jobs 0`` (the default) uses: two runs and twelve figures do not
#: keep more busy, and each worker imports matplotlib once (about 0.5 s of CPU).
MAX_JOBS = 4


def demo_jobs(requested: int) -> int:
    """The number of processes for ``--jobs``: ``requested``, or for 0 the usable CPUs (at
    most :data:`MAX_JOBS`); 1 (serial) off Linux: the workers are forked, which Windows
    cannot do and macOS does not do safely (its system libraries; Python's own default
    there is spawn, which would import Drake again in every worker)."""
    if requested < 0:
        raise BadInput(f"--jobs = {requested} is invalid; allowed: 0 (one per CPU, at most "
                       f"{MAX_JOBS}) or a number of processes >= 1")
    if not sys.platform.startswith("linux") or \
            "fork" not in multiprocessing.get_all_start_methods():
        return 1
    if requested == 0:
        cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else \
            (os.cpu_count() or 1)
        return max(1, min(cpus, MAX_JOBS))
    return requested


def cmd_demo(args: argparse.Namespace) -> int:
    """``spherobot demo``: both paper scenarios with the robot and gains of the arguments."""
    from .metrics import circle_metrics, direction_metrics, summary_markdown
    if not (math.isfinite(args.duration_scale) and 0 < args.duration_scale <= 1):
        raise BadInput(f"--duration-scale = {args.duration_scale!r} is invalid; allowed: "
                       "0 < scale <= 1")
    jobs = demo_jobs(getattr(args, "jobs", 1))
    out = args.out if args.out is not None else DEFAULT_OUT / "demo"
    check_output_dir(out)
    configs = {name: run_config_from_args(args, scenario=name) for name in DEMO_SCENARIOS}
    for config in configs.values():
        config.scenario.duration *= args.duration_scale
    with staged_output(out) as stage:
        results, notes = run_demo(configs, stage, jobs=jobs)
        direction = direction_metrics(results["direction"])
        circle = circle_metrics(results["circle"])
        table = summary_markdown(direction, circle)
        figures = sorted(p.name for p in stage.iterdir())
        (stage / "summary.md").write_text(
            demo_summary(table, configs, args.duration_scale, figures,
                         robot=robot_label(args)), encoding="utf-8")
    for note in notes:
        print(f"spherobot demo: {note}", file=sys.stderr)
    print(table, end="")
    met = direction.passed and circle.passed
    print(f"\nall targets met: {'yes' if met else 'NO'}; wrote {len(figures) + 1} files "
          f"(figures, diagram, summary.md) to {out}")
    return 0


def run_demo(configs: dict[str, Any], stage: pathlib.Path, *,
             jobs: int = 1) -> tuple[dict[str, Any], list[str]]:
    """Run each config (a RunConfig per scenario name), write its figures
    (``<name>_<stem>.png``) and the circle's closed-loop diagram into ``stage``; with
    ``jobs`` >= 2 over forked processes (:mod:`~spherobot_drake.cli_demo_workers`).

    Graphviz renders the diagram in the background from the start; its errors come last, as
    when it is drawn last.

    Returns:
        The SimulationResults by name, and the diagram's notes (:meth:`DiagramExport.finish`).

    Raises:
        RunFailed: a run failed (its message, as :func:`run_scenario` gives it) or a worker
            process died.
    """
    from .cli_views import config_diagram, start_diagram
    from .plotting import FIGURES, save_figures
    diagram = start_diagram(stage, config_diagram(configs["circle"]))
    # The heap so far (Drake, the package, the configs) is never garbage: the collector
    # skips it (about 0.06 s less CPU in the serial demo), and forked workers do not copy
    # its pages by touching it.
    gc.freeze()
    try:
        if jobs <= 1:
            results = {name: run_scenario(config) for name, config in configs.items()}
            for name, result in results.items():
                save_figures(result, stage, prefix=f"{name}_")
        else:
            from .cli_demo_workers import run_in_workers
            results = run_in_workers(
                configs, jobs, run=run_scenario, stems=list(FIGURES),
                slowest_stem="fig6_position_velocity",  # four axes: about twice the others
                draw=lambda result, name, stem: save_figures(result, stage, prefix=f"{name}_",
                                                             stems=[stem]))
    except BaseException:
        diagram.cancel()
        raise
    finally:
        gc.unfreeze()
    return results, diagram.finish()


def demo_summary(table: str, configs: dict[str, Any], scale: float,
                 files: list[str], *, robot: str = "paper (default)") -> str:
    """``summary.md`` of ``spherobot demo``: the settings, the metrics table, the files."""
    first = next(iter(configs.values()))
    simulator = first.simulator
    pfl, ts = first.controller.pfl, first.controller.task_space
    lines = ["# spherobot demo: the paper's two scenarios, measured", "",
             f"Robot: {robot}; gains: stage 2 wn2 = {pfl.natural_frequency:.4g} rad/s, "
             f"stage 1 wn = {ts.natural_frequency:.4g} rad/s, max tilt "
             f"{ts.max_tilt:.3g} rad; "
             + ", ".join(f"{name} {c.scenario.duration:g} s" for name, c in configs.items())
             + "; " + (f"integrator {simulator.integration_scheme}, accuracy "
                       f"{simulator.accuracy:g}, max step {simulator.max_step_size:g} s."
                       if simulator is not None else
                       "integrator chosen from the robot's time scales."), ""]
    if scale != 1.0:
        lines += [f"**Durations scaled by {scale:g}:** windows the runs do not reach give NaN "
                  "and an unmet target.", ""]
    lines += [table, "Files: " + ", ".join(f"`{f}`" for f in files), ""]
    return "\n".join(lines)
