"""The ``spherobot`` command line (also ``python -m spherobot_drake``).

Sub-commands: ``simulate``, ``check``, ``robots``, ``demo``, ``diagram``, ``analyze``,
``animate``, ``sweep``. Run ``spherobot <command> --help`` for the options. Exit codes: 0
success; 2 bad input (one message on stderr: unknown scenario or robot, malformed or invalid
config, bad option value or output path); 1 a run that failed (a simulation that lost
tracking, stopped early or diverged, a failing renderer or a sub-command this build does not
have) or, for ``check``, an infeasible scenario. Every output file is first written into a staging
folder inside the output folder and moved into place only when all of it is done.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import pathlib
import re
import shutil
import sys
import tempfile
import time
from collections.abc import Iterator, Sequence
from typing import IO, Any

import numpy as np

__all__ = ["main", "build_parser", "ProgressBar", "signal_columns", "write_csv", "write_npz",
           "staged_output", "BadInput", "RunFailed"]

DEFAULT_OUT = pathlib.Path("spherobot_output")
DEMO_SCENARIOS = ("direction", "circle")
_CONFIG_HEADER = """\
# spherobot run config: spherobot simulate [SCENARIO] --config FILE.yaml. SI units.
# Keys left out keep these defaults. controller.task_space.mode '' = the mode that matches
# scenario.reference (velocity -> velocity, circle -> trajectory, waypoints -> setpoint).
"""


class BadInput(ValueError):
    """Invalid command-line input (exit code 2)."""


class RunFailed(RuntimeError):
    """A run that did not finish (exit code 1)."""


# ---------------------------------------------------------------------------------------------
# Output helpers


@contextlib.contextmanager
def staged_output(out: pathlib.Path) -> Iterator[pathlib.Path]:
    """Yield an empty staging folder inside ``out``; on success move its files into ``out``.

    Each file lands with ``os.replace`` (atomic on one file system), so a reader never sees a
    half-written file, and nothing at all is written when the block raises.
    """
    _check_output_dir(out)
    out.mkdir(parents=True, exist_ok=True)
    stage = pathlib.Path(tempfile.mkdtemp(prefix=".spherobot-staging-", dir=out))
    try:
        yield stage
        for path in sorted(stage.iterdir()):
            target = out / path.name
            if path.is_dir() and target.is_dir():  # a sub-folder replaces the old one whole
                shutil.rmtree(target)
            os.replace(path, target)
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def _check_output_dir(out: pathlib.Path) -> None:
    for parent in (out, *out.parents):
        if parent.exists():
            if not parent.is_dir():
                raise BadInput(f"output folder {str(out)!r}: {str(parent)!r} is not a folder")
            if not os.access(parent, os.W_OK):
                raise BadInput(f"output folder {str(out)!r}: {str(parent)!r} is not writable")
            return


def _file_stem(name: str) -> str:
    return re.sub(r"[^\w.-]+", "_", name).strip("._") or "run"


def signal_columns(result) -> list[tuple[str, np.ndarray]]:
    """The logged signals as ``(header with unit, values (N,))`` columns, for CSV."""
    from . import signals
    reference = np.column_stack([result.p_ref, result.v_ref, result.a_ref])
    groups = [
        (signals.TIME.column_labels, result.t[:, None]),
        (signals.GAMMA.column_labels, result.gamma),
        (signals.GAMMA_DOT.column_labels, result.gamma_dot),
        (signals.TILT.column_labels, result.beta),
        (signals.ACCELERATION_DESIRED.column_labels, result.acceleration_desired),
        (signals.ALPHA_DESIRED.column_labels, result.alpha_desired),
        (signals.ACTUATION.column_labels, result.torque),
        (signals.REFERENCE.column_labels, reference),
        (tuple(f"state.{label}" for label in signals.STATE.column_labels), result.state),
    ]
    if getattr(result, "slip_velocity", None) is not None:  # the contact plant
        groups += [(signals.SLIP_VELOCITY.column_labels, result.slip_velocity),
                   (signals.NORMAL_FORCE.column_labels, result.normal_force[:, None])]
    return [(name, values[:, i]) for names, values in groups for i, name in enumerate(names)]


def write_csv(result, path: pathlib.Path) -> None:
    """All logged signals, one row per sample; the header names each column and its unit."""
    columns = signal_columns(result)
    data = np.column_stack([values for _, values in columns])
    header = ",".join(name for name, _ in columns)
    np.savetxt(path, data, delimiter=",", header=header, comments="", fmt="%.10g")


#: Arrays of a SimulationResult saved in the ``.npz``.
NPZ_ARRAYS = ("t", "state", "gamma", "gamma_dot", "beta", "acceleration_desired",
              "alpha_desired", "torque", "p_ref", "v_ref", "a_ref")


def write_npz(result, path: pathlib.Path) -> None:
    """The arrays of :data:`NPZ_ARRAYS` (SI units, as in ``SimulationResult``) and
    ``scenario``, ``completed``, ``message``."""
    with open(path, "wb") as stream:
        np.savez_compressed(stream, **{k: getattr(result, k) for k in NPZ_ARRAYS},
                            scenario=np.array(result.scenario), completed=result.completed,
                            message=np.array(result.message))


# ---------------------------------------------------------------------------------------------
# Progress bar


class ProgressBar:
    """``progress(t, total)`` callback that draws simulated time out of total on a stream.

    Nothing is drawn until the run has taken ``delay`` seconds of wall time, and only on a
    terminal unless ``enabled`` says otherwise; redraws at most every ``interval`` seconds.
    """

    def __init__(self, label: str, *, stream: IO[str] | None = None, delay: float = 1.0,
                 interval: float = 0.1, width: int = 30, enabled: bool | None = None,
                 clock=time.monotonic) -> None:
        self.label, self.stream = label, stream if stream is not None else sys.stderr
        self.delay, self.interval, self.width, self.clock = delay, interval, width, clock
        isatty = getattr(self.stream, "isatty", lambda: False)
        self.enabled = isatty() if enabled is None else enabled
        self.start = clock()
        self.last_draw = -math.inf
        self.shown = False
        self.fraction = 0.0

    def __call__(self, t: float, total: float) -> None:
        now = self.clock()
        self.fraction = min(max(t / total, 0.0), 1.0) if total > 0 else 1.0
        if not self.enabled or now - self.start < self.delay:
            return
        if now - self.last_draw < self.interval and self.fraction < 1.0:
            return
        self.last_draw, self.shown = now, True
        filled = round(self.width * self.fraction)
        bar = "#" * filled + "-" * (self.width - filled)
        self.stream.write(f"\r{self.label} [{bar}] {t:6.1f}/{total:.1f} s sim, "
                          f"{now - self.start:5.1f} s wall")
        self.stream.flush()

    def close(self) -> None:
        """End the bar's line (if one was drawn)."""
        if self.shown:
            self.stream.write("\n")
            self.stream.flush()


# ---------------------------------------------------------------------------------------------
# Running


def _run_config(args: argparse.Namespace, *, need_scenario: bool = True):
    from .config import default_run_config, load_run_config
    from .scenarios import named_scenario
    config_file = getattr(args, "config", None)
    config = load_run_config(filename=config_file) if config_file else default_run_config()
    if getattr(args, "scenario", None):
        config.scenario = named_scenario(args.scenario)
    elif need_scenario and not config_file:
        from .scenarios import SCENARIO_NAMES
        raise BadInput(f"give a SCENARIO ({', '.join(SCENARIO_NAMES)}) or --config FILE.yaml")
    if getattr(args, "duration", None) is not None:
        config.scenario.duration = args.duration
    if getattr(args, "plant", None):
        config.plant.kind = args.plant
    config.scenario.validate()
    if getattr(args, "robot", None):
        _apply_robot(config, args.robot)
        if not (config_file and _has_key(config_file, "controller")):
            # A robot without gains: the gains from the robot (README "Gains from the robot").
            from .config import robot_params
            from .scenarios import ControllerConfig
            sensor = config.sensor
            latency = {} if sensor is None else dict(sample_period=sensor.sample_period,
                                                     delay=sensor.delay,
                                                     predicted=sensor.delay > 0.0)
            config.controller = ControllerConfig.for_robot(robot_params(config),
                                                           base=config.controller, **latency)
    return config


def _has_key(config_file, key: str) -> bool:
    """Whether a (valid, already loaded) YAML config file has a top-level ``key``."""
    from pydrake.common.yaml import yaml_load
    document = yaml_load(filename=str(config_file))
    return isinstance(document, dict) and key in document


def _apply_robot(config, argument: str) -> None:
    """``--robot NAME|FILE.yaml``: the robot replaces the config's ``robot`` section."""
    import dataclasses

    from .config import RobotParamsYaml
    from .presets import robot_from_argument
    params = robot_from_argument(argument)
    config.robot = RobotParamsYaml(**{
        name: list(value) if isinstance(value, tuple) else value
        for name, value in dataclasses.asdict(params).items()})


def run_scenario(config, *, label: str | None = None, partial_ok: bool = False):
    """Simulate ``config`` (a RunConfig) with a progress bar on stderr.

    With ``partial_ok``, a run that the monitor stopped early is returned (its logs up to the
    stop, ``completed = False``) instead of raising.

    Raises:
        RunFailed: the run stopped early (unless ``partial_ok``) or diverged.
    """
    from .config import simulate_options
    from .simulation import simulate
    from .validation import NonFiniteSignalError
    label = label or config.scenario.name
    bar = ProgressBar(label)
    try:
        result = simulate(config.scenario, progress=bar, **simulate_options(config))
    except NonFiniteSignalError as error:
        raise RunFailed(f"{label}: the simulation diverged: {error}") from None
    except RuntimeError as error:  # Drake: step size too small, a failed monitor, ...
        raise RunFailed(f"{label}: the simulation failed: {' '.join(str(error).split())}") \
            from None
    finally:
        bar.close()
    if not result.completed and not partial_ok:
        raise RunFailed(_stopped_message(label, config, result))
    return result


def _verdict_warning(config) -> str | None:
    """A warning line when the feasibility check finds the scenario infeasible or marginal."""
    from .config import robot_params
    from .feasibility import check_scenario
    verdict = check_scenario(robot_params(config), config.scenario, config.controller)
    if verdict.verdict == "feasible":
        return None
    return f"warning: {config.scenario.name} is {verdict.verdict} for this robot: {verdict.reason}"


def _stopped_message(label: str, config, result) -> str:
    if result.status == "tracking lost":
        return f"{label}: {result.outcome.line}"
    stopped = result.statistics.get("final_time", math.nan)
    return (f"{label}: the simulation stopped at t = {stopped:.4g} s of "
            f"{config.scenario.duration:g} s: {result.message}")


def _cmd_simulate(args: argparse.Namespace) -> int:
    from .config import dump_run_config
    from .plants import describe_steps
    from .plotting import save_figures
    config = _run_config(args, need_scenario=not args.print_config)
    if args.print_config:
        sys.stdout.write(_CONFIG_HEADER + dump_run_config(config))
        return 0
    stem = _file_stem(config.scenario.name)
    out = args.out if args.out is not None else DEFAULT_OUT / stem
    _check_output_dir(out)
    warning = _verdict_warning(config)
    if warning:
        print(f"spherobot simulate: {warning} (running it anyway)", file=sys.stderr)
    started = time.monotonic()
    result = run_scenario(config, partial_ok=True)
    wall = time.monotonic() - started
    with staged_output(out) as stage:
        write_csv(result, stage / f"{stem}.csv")
        write_npz(result, stage / f"{stem}.npz")
        (stage / f"{stem}_config.yaml").write_text(dump_run_config(config), encoding="utf-8")
        (stage / f"{stem}_summary.md").write_text(_run_summary(config, result, wall),
                                                  encoding="utf-8")
        if not args.no_plots:
            save_figures(result, stage, prefix=f"{stem}_")
        written = sorted(p.name for p in stage.iterdir())
    print(f"{config.scenario.name}: {result.t[-1]:g} s simulated in {wall:.1f} s "
          f"({describe_steps(result.statistics)}); wrote {len(written)} files to {out}:")
    for name in written:
        print(f"  {name}")
    print(result.outcome.line if result.outcome is not None else "status: ok")
    if not result.completed:
        # The logs up to the stop are in the files; the run itself failed.
        logged = ("the files hold the whole run" if result.status == "tracking lost"
                  else "the files hold the signals logged up to the stop")
        raise RunFailed(_stopped_message(config.scenario.name, config, result)
                        + f" ({logged})")
    return 0


def _run_summary(config, result, wall: float) -> str:
    """``<name>_summary.md``: the feasibility verdict before the run and the status after."""
    verdict = result.verdict
    lines = [f"# spherobot simulate: {config.scenario.name}", "",
             f"- simulated: {result.t[-1]:g} s of {config.scenario.duration:g} s in "
             f"{wall:.1f} s wall",
             f"- {result.outcome.line if result.outcome is not None else 'status: ok'}"]
    if verdict is not None:
        lines.append(f"- feasibility check before the run: {verdict.verdict}: {verdict.reason}")
    lines.append("- time at a limit [s]: " + ", ".join(
        f"{name} {seconds:.3g}" for name, seconds in result.saturation.items()))
    return "\n".join(lines) + "\n"


def _cmd_check(args: argparse.Namespace) -> int:
    from .config import robot_params
    from .feasibility import check_scenario, envelope_lines, robot_envelope
    config = _run_config(args, need_scenario=False)
    params = robot_params(config)
    envelope = robot_envelope(params, config.controller.task_space.max_tilt)
    robot = args.robot or (str(args.config) if args.config else "default robot")
    print(f"robot: {robot}")
    for line in envelope_lines(envelope):
        print(f"  {line}")
    if not (args.scenario or args.config):
        return 0
    verdict = check_scenario(params, config.scenario, config.controller)
    demand = verdict.demand
    print(f"scenario: {config.scenario.name}")
    print(f"  demand: peak {demand.peak_acceleration:.3g} m/s^2, with the tracking margin "
          f"{demand.acceleration:.3g} m/s^2 ({demand.source}); peak speed "
          f"{demand.peak_speed:.3g} m/s")
    print(f"  tilt needed: {verdict.tilt_needed:.3g} rad, holding torque "
          f"{verdict.torque_needed:.3g} N*m")
    print(f"verdict: {verdict.verdict}" + (f" (limited by the {verdict.limiting_factor})"
                                          if verdict.limiting_factor else "")
          + f": {verdict.reason}")
    return 1 if verdict.verdict == "infeasible" else 0


def _cmd_robots(args: argparse.Namespace) -> int:
    from .feasibility import robot_envelope
    from .presets import presets
    print(f"{'name':<10} {'radius':>8} {'mass':>8} {'pendulum':>9} {'offset':>7} "
          f"{'torque':>8} {'a_max':>7}  title")
    for preset in presets():
        p = preset.params
        a = robot_envelope(p, 0.5).weakest_acceleration
        print(f"{preset.name:<10} {p.radius:>6.3g} m {p.total_mass:>6.3g} kg "
              f"{p.pendulum_mass:>6.3g} kg {p.pendulum_offset:>5.3g} m "
              f"{min(p.torque_limits):>5.3g} Nm {a:>5.3g}    {preset.title}")
    print("a_max: largest steady acceleration at 0.5 rad tilt along the weaker shell axis "
          "[m/s^2]; details: spherobot check --robot NAME")
    return 0


def _write_diagram(stage: pathlib.Path, diagram=None) -> list[str]:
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


def _cmd_diagram(args: argparse.Namespace) -> int:
    out = args.out if args.out is not None else DEFAULT_OUT / "diagram"
    with staged_output(out) as stage:
        notes = _write_diagram(stage)
        written = sorted(p.name for p in stage.iterdir())
    for note in notes:
        print(f"spherobot diagram: {note}", file=sys.stderr)
    print(f"wrote {', '.join(written)} to {out}")
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
    from .config import default_run_config
    from .diagram_export import closed_loop_diagram
    from .metrics import circle_metrics, direction_metrics, summary_markdown
    from .plotting import save_figures
    if not (math.isfinite(args.duration_scale) and 0 < args.duration_scale <= 1):
        raise BadInput(f"--duration-scale = {args.duration_scale!r} is invalid; allowed: "
                       "0 < scale <= 1")
    out = args.out if args.out is not None else DEFAULT_OUT / "demo"
    _check_output_dir(out)
    results, configs = {}, {}
    for name in DEMO_SCENARIOS:
        config = default_run_config(name)
        if args.robot:
            _apply_robot(config, args.robot)
        config.scenario.duration *= args.duration_scale
        configs[name], results[name] = config, run_scenario(config)
    direction = direction_metrics(results["direction"])
    circle = circle_metrics(results["circle"])
    table = summary_markdown(direction, circle)
    with staged_output(out) as stage:
        for name, result in results.items():
            save_figures(result, stage, prefix=f"{name}_")
        circle_config = configs["circle"]
        notes = _write_diagram(stage, closed_loop_diagram(
            circle_config.scenario, controller=circle_config.controller))
        figures = sorted(p.name for p in stage.iterdir())
        (stage / "summary.md").write_text(
            _demo_summary(table, configs, args.duration_scale, figures), encoding="utf-8")
    for note in notes:
        print(f"spherobot demo: {note}", file=sys.stderr)
    print(table, end="")
    met = direction.passed and circle.passed
    print(f"\nall targets met: {'yes' if met else 'NO'}; wrote {len(figures) + 1} files "
          f"(figures, diagram, summary.md) to {out}")
    return 0


def _demo_summary(table: str, configs: dict[str, Any], scale: float,
                  files: list[str]) -> str:
    simulator = next(iter(configs.values())).simulator
    lines = ["# spherobot demo: the paper's two scenarios, measured", "",
             "Default robot parameters and controller gains; "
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


def _optional(module: str, function: str, command: str):
    """``spherobot_drake.<module>.<function>``, or RunFailed naming what is missing."""
    import importlib
    try:
        found = getattr(importlib.import_module(f"spherobot_drake.{module}"), function)
    except ImportError as error:
        if error.name == f"spherobot_drake.{module}":
            raise RunFailed(f"'{command}' is not available in this build "
                            f"(spherobot_drake.{module} is missing)") from None
        raise RunFailed(f"'{command}' is not available in this build: {error}") from None
    except AttributeError:
        raise RunFailed(f"'{command}' is not available in this build "
                        f"(spherobot_drake.{module}.{function} is missing)") from None
    return found


def _cmd_analyze(args: argparse.Namespace) -> int:
    write_analysis_report = _optional("analysis", "write_analysis_report", "analyze")
    out = args.out if args.out is not None else DEFAULT_OUT / "analysis"
    with staged_output(out) as stage:
        report = write_analysis_report(stage)
        written = sorted(p.name for p in stage.iterdir())
    print(report, end="" if report.endswith("\n") else "\n")
    print(f"wrote {len(written)} files to {out}")
    return 0


def _cmd_animate(args: argparse.Namespace) -> int:
    from .scenarios import named_scenario
    named_scenario(args.scenario)  # an unknown name is bad input, whatever the build has
    if args.html is None and not args.live:
        raise BadInput("give --html FILE, --live or both")
    animate = _optional("visualization", "animate", "animate")
    config = None
    if args.config or args.robot:
        from .config import default_run_config, load_run_config
        config = load_run_config(filename=args.config) if args.config else (
            default_run_config())
        if args.robot:
            _apply_robot(config, args.robot)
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


# ---------------------------------------------------------------------------------------------
# Parser and entry point


def _cmd_export_model(args: argparse.Namespace) -> int:
    from .config import robot_params
    from .model_file import write_robot_sdf
    config = _run_config(args, need_scenario=False)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_robot_sdf(str(args.out), robot_params(config))  # effort limits: the robot's motors
    print(f"wrote {args.out} (SDFormat; load with pydrake.multibody.parsing.Parser)")
    return 0


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"{text!r} is invalid; allowed: a finite number > 0")
    return value


def build_parser() -> argparse.ArgumentParser:
    """The argparse parser of ``spherobot``."""
    from .scenarios import SCENARIO_NAMES
    names = "one of " + ", ".join(SCENARIO_NAMES)
    parser = argparse.ArgumentParser(
        prog="spherobot", description="Pendulum-driven spherical robot on Drake: simulate "
        "the paper's scenarios, draw the figures and the block diagram.",
        epilog="Exit codes: 0 success, 1 a run that failed, 2 bad input.")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    duration = dict(type=_positive_float, metavar="S",
                    help="simulated time [s] (overrides the scenario's)")
    from .presets import PRESET_NAMES
    robot = dict(metavar="NAME|FILE.yaml", help=f"the robot: a preset ({', '.join(PRESET_NAMES)};"
                 " see 'spherobot robots') or a YAML file; replaces the config's robot")

    simulate = commands.add_parser(
        "simulate", help="run one scenario; write CSV, .npz and figures",
        description="Run a scenario in closed loop and write <name>.csv (header with units), "
        "<name>.npz, <name>_config.yaml and the figures (PNG) to the output folder.")
    simulate.add_argument("scenario", nargs="?", metavar="SCENARIO",
                          help=f"{names} (default: the config's scenario)")
    simulate.add_argument("--duration", **duration)
    simulate.add_argument("--config", type=pathlib.Path, metavar="FILE.yaml",
                          help="run config (see --print-config); SCENARIO and --duration "
                          "override it")
    simulate.add_argument("--out", type=pathlib.Path, metavar="DIR",
                          help=f"output folder (default: {DEFAULT_OUT}/<scenario>)")
    simulate.add_argument("--robot", **robot)
    simulate.add_argument("--no-plots", action="store_true", help="skip the figures")
    simulate.add_argument("--plant", choices=("no_slip", "contact"),
                          help="the no-slip plant or Drake's contact engine (overrides the "
                          "config's plant.kind)")
    simulate.add_argument("--print-config", action="store_true",
                          help="print the complete config (defaults, merged with --config, "
                          "SCENARIO and --duration) as YAML and exit")
    simulate.set_defaults(handler=_cmd_simulate)

    check = commands.add_parser(
        "check", help="what can this robot do? envelope and a scenario's verdict",
        description="Without simulating: holding torque, usable tilt, largest accelerations, "
        "fastest circle speeds, steepest slope, distance to the keyhole; with a SCENARIO (or "
        "--config) its demand and a verdict (feasible, marginal, infeasible; exit 1 when "
        "infeasible).")
    check.add_argument("scenario", nargs="?", metavar="SCENARIO", help=names)
    check.add_argument("--robot", **robot)
    check.add_argument("--config", type=pathlib.Path, metavar="FILE.yaml", help="run config")
    check.set_defaults(handler=_cmd_check)

    robots = commands.add_parser("robots", help="list the robot presets",
                                 description="The packaged robots (presets) and key figures.")
    robots.set_defaults(handler=_cmd_robots)

    demo = commands.add_parser(
        "demo", help="both paper scenarios: figures, diagram, metrics table",
        description="Run the direction (20 s) and circle (60 s) scenarios and write all "
        "figures, the closed-loop diagram and summary.md, the measured target metrics.")
    demo.add_argument("--out", type=pathlib.Path, metavar="DIR",
                      help=f"output folder (default: {DEFAULT_OUT}/demo)")
    demo.add_argument("--robot", **robot)
    demo.add_argument("--duration-scale", type=float, default=1.0, metavar="F",
                      help="multiply both durations by F in (0, 1], for a quick smoke test "
                      "(the metrics need the full durations)")
    demo.set_defaults(handler=_cmd_demo)

    diagram = commands.add_parser(
        "diagram", help="the closed-loop diagram as Graphviz .dot (+ .svg, .png)",
        description="Write Drake's Graphviz source of the closed loop (circle scenario) as "
        "closed_loop.dot and, when Graphviz's dot is installed, closed_loop.svg and .png.")
    diagram.add_argument("--out", type=pathlib.Path, metavar="DIR",
                         help=f"output folder (default: {DEFAULT_OUT}/diagram)")
    diagram.set_defaults(handler=_cmd_diagram)

    analyze = commands.add_parser("analyze", help="linearisation and step-response report",
                                  description="Write the analysis report and its figures.")
    analyze.add_argument("--out", type=pathlib.Path, metavar="DIR",
                         help=f"output folder (default: {DEFAULT_OUT}/analysis)")
    analyze.set_defaults(handler=_cmd_analyze)

    animate = commands.add_parser("animate", help="3-D animation (Meshcat)",
                                  description="Animate a scenario with Meshcat: a "
                                  "self-contained HTML file and/or a live viewer.")
    animate.add_argument("scenario", metavar="SCENARIO", help=names)
    animate.add_argument("--duration", **duration)
    animate.add_argument("--config", type=pathlib.Path, metavar="FILE.yaml", help="run config")
    animate.add_argument("--robot", **robot)
    animate.add_argument("--html", type=pathlib.Path, metavar="FILE",
                         help="write a self-contained HTML animation")
    animate.add_argument("--live", action="store_true", help="serve a live Meshcat viewer")
    animate.set_defaults(handler=_cmd_animate)

    export = commands.add_parser(
        "export-model", help="the robot as an SDFormat model file",
        description="Write the robot (bodies, inertias, joints with damping, actuators with "
        "the torque limits as effort limits, collision sphere, visuals) as SDFormat for "
        "Drake's Parser.")
    export.add_argument("--config", type=pathlib.Path, metavar="FILE.yaml",
                        help="run config whose robot (with its motors' torque limits) to export "
                        "(default: the defaults)")
    export.add_argument("--robot", **robot)
    export.add_argument("--out", type=pathlib.Path, metavar="FILE.sdf", required=True,
                        help="output file")
    export.set_defaults(handler=_cmd_export_model)

    from .studies.command import add_sweep_parser
    add_sweep_parser(commands)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``spherobot``; returns the exit code (0, 1 or 2)."""
    os.environ.setdefault("MPLBACKEND", "Agg")
    args = build_parser().parse_args(argv)
    try:
        return args.handler(args)
    except RunFailed as error:
        print(f"spherobot {args.command}: failed: {error}", file=sys.stderr)
        return 1
    except ValueError as error:  # BadInput, and the library's ValueErrors: bad input
        print(f"spherobot {args.command}: error: {error}", file=sys.stderr)
        return 2
    except OSError as error:
        print(f"spherobot {args.command}: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"spherobot {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
