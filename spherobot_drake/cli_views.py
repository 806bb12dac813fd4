"""Handlers of ``spherobot diagram``, ``demo``, ``analyze`` and ``animate`` (figures, the
block diagram, the analysis report, Meshcat)."""

from __future__ import annotations

import argparse
import math
import pathlib
import sys
from typing import Any

from .cli_output import DEFAULT_OUT, BadInput, RunFailed, check_output_dir, staged_output
from .cli_run import optional_function, robot_label, run_config_from_args, run_scenario

__all__ = ["cmd_diagram", "cmd_demo", "cmd_analyze", "cmd_animate", "write_diagram",
           "demo_summary", "config_diagram", "DEMO_SCENARIOS"]

#: The scenarios ``spherobot demo`` runs.
DEMO_SCENARIOS = ("direction", "circle")


def write_diagram(stage: pathlib.Path, diagram=None) -> list[str]:
    """closed_loop.dot (+ .svg, .png when Graphviz is there) into ``stage``; returns notes."""
    from .diagram_export import graphviz_text, render
    dot_file = stage / "closed_loop.dot"
    dot_file.write_text(graphviz_text(diagram), encoding="utf-8")
    try:
        rendered = render(dot_file)
    except RuntimeError as error:
        raise RunFailed(str(error)) from None
    if rendered is None:
        return ["Graphviz 'dot' is not on the PATH: wrote closed_loop.dot only; install "
                "Graphviz (e.g. apt-get install graphviz) to get closed_loop.svg and .png"]
    return []


def config_diagram(config):
    """The closed loop that ``simulate`` runs for a RunConfig (its scenario, robot, gains,
    sensor and predictor), for Graphviz."""
    from .config import robot_params
    from .diagram_export import closed_loop_diagram
    return closed_loop_diagram(config.scenario, params=robot_params(config),
                               controller=config.controller, log_period=config.log_period,
                               sensor=config.sensor, predict_state=config.predict_state)


def cmd_diagram(args: argparse.Namespace) -> int:
    """``spherobot diagram``: the closed loop of the run config (default: the circle)."""
    config = run_config_from_args(args, need_scenario=False)
    out = args.out if args.out is not None else DEFAULT_OUT / "diagram"
    with staged_output(out) as stage:
        notes = write_diagram(stage, config_diagram(config))
        written = sorted(p.name for p in stage.iterdir())
    for note in notes:
        print(f"spherobot diagram: {note}", file=sys.stderr)
    print(f"wrote {', '.join(written)} to {out}")
    return 0


def cmd_demo(args: argparse.Namespace) -> int:
    """``spherobot demo``: both paper scenarios with the robot and gains of the arguments."""
    from .metrics import circle_metrics, direction_metrics, summary_markdown
    from .plotting import save_figures
    if not (math.isfinite(args.duration_scale) and 0 < args.duration_scale <= 1):
        raise BadInput(f"--duration-scale = {args.duration_scale!r} is invalid; allowed: "
                       "0 < scale <= 1")
    out = args.out if args.out is not None else DEFAULT_OUT / "demo"
    check_output_dir(out)
    configs = {name: run_config_from_args(args, scenario=name) for name in DEMO_SCENARIOS}
    results = {}
    for name, config in configs.items():
        config.scenario.duration *= args.duration_scale
        results[name] = run_scenario(config)
    direction = direction_metrics(results["direction"])
    circle = circle_metrics(results["circle"])
    table = summary_markdown(direction, circle)
    with staged_output(out) as stage:
        for name, result in results.items():
            save_figures(result, stage, prefix=f"{name}_")
        notes = write_diagram(stage, config_diagram(configs["circle"]))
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


def cmd_analyze(args: argparse.Namespace) -> int:
    """``spherobot analyze``: the linear analysis of the arguments' robot and gains."""
    write_analysis_report = optional_function("analysis", "write_analysis_report", "analyze")
    from .config import robot_params
    config = run_config_from_args(args, need_scenario=False)
    out = args.out if args.out is not None else DEFAULT_OUT / "analysis"
    with staged_output(out) as stage:
        report = write_analysis_report(stage, params=robot_params(config),
                                       controller=config.controller,
                                       robot_label=robot_label(args))
        written = sorted(p.name for p in stage.iterdir())
    print(report, end="" if report.endswith("\n") else "\n")
    print(f"wrote {len(written)} files to {out}")
    return 0


def cmd_animate(args: argparse.Namespace) -> int:
    """``spherobot animate``: a Meshcat replay and/or live view."""
    from .scenarios import named_scenario
    named_scenario(args.scenario)  # an unknown name is bad input, whatever the build has
    if args.html is None and not args.live:
        raise BadInput("give --html FILE, --live or both")
    animate = optional_function("visualization", "animate", "animate")
    config = None
    if args.config or args.robot or args.predict_state is not None:
        config = run_config_from_args(args)  # robot, gains, sensor, predictor as `simulate`

    def show_url(url: str) -> None:
        print(f"Meshcat (live view, loopback only): {url}", flush=True)

    options = {"duration": args.duration, "live": args.live, "config": config}
    if args.live:
        options["on_url"] = show_url
    if args.html is None:
        path = animate(args.scenario, html=None, **options)
    else:
        html = pathlib.Path(args.html)
        with staged_output(html.parent) as stage:
            animate(args.scenario, html=stage / html.name, **options)
        path = html
    if path is not None:
        print(f"wrote {path}")
    return 0
