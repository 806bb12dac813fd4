"""Handlers of ``spherobot diagram``, ``analyze`` and ``animate`` (the block diagram, the
analysis report, Meshcat); ``demo``'s is in :mod:`~spherobot_drake.cli_demo`."""

from __future__ import annotations

import argparse
import pathlib
import sys

# ``spherobot demo`` is in cli_demo.py; its names are re-exported (their path before the split)
from .cli_demo import DEMO_SCENARIOS, cmd_demo, demo_summary
from .cli_output import DEFAULT_OUT, BadInput, RunFailed, staged_output
from .cli_run import optional_function, robot_label, run_config_from_args

__all__ = ["cmd_diagram", "cmd_demo", "cmd_analyze", "cmd_animate", "write_diagram",
           "start_diagram", "DiagramExport",
           "demo_summary", "config_diagram", "DEMO_SCENARIOS"]


def write_diagram(stage: pathlib.Path, diagram=None) -> list[str]:
    """closed_loop.dot (+ .svg, .png when Graphviz is there) into ``stage``; returns notes."""
    return start_diagram(stage, diagram).finish()


def start_diagram(stage: pathlib.Path, diagram=None) -> DiagramExport:
    """Write closed_loop.dot into ``stage`` and start Graphviz rendering the .svg and .png in
    the background; :meth:`DiagramExport.finish` waits for it."""
    from .diagram_export import graphviz_text, start_render
    dot_file = stage / "closed_loop.dot"
    dot_file.write_text(graphviz_text(diagram), encoding="utf-8")
    try:
        return DiagramExport(dot_file, start_render(dot_file))
    except OSError as error:  # dot on the PATH but not runnable: reported by finish()
        return DiagramExport(dot_file, None, RunFailed(f"Graphviz 'dot' did not start: {error}"))


class DiagramExport:
    """The diagram files of :func:`start_diagram`: the .dot written, ``dot`` running."""

    def __init__(self, dot_file: pathlib.Path, process, error: RunFailed | None = None):
        self.dot_file, self.process, self.error = dot_file, process, error

    def finish(self) -> list[str]:
        """Wait for ``dot``; the notes for the user (no Graphviz: only the .dot).

        Raises:
            RunFailed: ``dot`` failed or did not start.
        """
        from .diagram_export import finish_render
        if self.error is not None:
            raise self.error
        try:
            rendered = finish_render(self.process, self.dot_file)
        except RuntimeError as error:
            raise RunFailed(str(error)) from None
        if rendered is None:
            return ["Graphviz 'dot' is not on the PATH: wrote closed_loop.dot only; install "
                    "Graphviz (e.g. apt-get install graphviz) to get closed_loop.svg and .png"]
        return []

    def cancel(self) -> None:
        """Stop ``dot`` (when the files will not be used) and reap it."""
        if self.process is not None and self.process.poll() is None:
            self.process.kill()
        if self.process is not None:
            self.process.communicate()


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
