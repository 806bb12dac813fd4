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
import gc
import math
import os
import pathlib
import sys
from collections.abc import Sequence
from typing import NoReturn

from .cli_commands import cmd_check, cmd_export_model, cmd_robots, cmd_simulate
from .cli_demo import MAX_JOBS, cmd_demo
from .cli_output import (
    DEFAULT_OUT,
    NPZ_ARRAYS,
    BadInput,
    ProgressBar,
    RunFailed,
    signal_columns,
    staged_output,
    write_csv,
    write_npz,
)
from .cli_run import run_scenario
from .cli_views import cmd_analyze, cmd_animate, cmd_diagram

__all__ = ["main", "program", "build_parser", "ProgressBar", "signal_columns", "write_csv",
           "write_npz", "staged_output", "BadInput", "RunFailed", "NPZ_ARRAYS", "run_scenario",
           "add_robot_options", "positive_float", "ROBOT_AND_CONFIG"]


def positive_float(text: str) -> float:
    """argparse type: a finite number > 0 (``--duration``)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"{text!r} is invalid; allowed: a finite number > 0")
    return value


#: How ``--robot`` and ``--config`` combine (the same on every command; README "Command line").
ROBOT_AND_CONFIG = ("--robot replaces the --config file's robot section; a controller section "
                    "in the file is used as written, without one the gains are derived from the "
                    "robot (and the sensor's latency)")


def add_robot_options(parser: argparse.ArgumentParser, *, config: bool = True,
                      predict: bool = True, config_help: str = "run config") -> None:
    """``--robot NAME|FILE.yaml`` (every command), and ``--config FILE.yaml`` and
    ``--predict-state``/``--no-predict-state`` where the command takes a run config."""
    from .presets import PRESET_NAMES
    parser.add_argument("--robot", metavar="NAME|FILE.yaml",
                        help=f"the robot: a preset ({', '.join(PRESET_NAMES)}; see 'spherobot "
                        "robots') or a YAML file (preset format, or parameter: value lines "
                        "as under a config's robot:)" + ("; " + ROBOT_AND_CONFIG
                                                         if config else ""))
    if config:
        parser.add_argument("--config", type=pathlib.Path, metavar="FILE.yaml",
                            help=config_help)
    if predict:
        parser.add_argument("--predict-state", action=argparse.BooleanOptionalAction,
                            default=None, help="put the state predictor between the sensor "
                            "and the controllers, or not (default: the config's predict_state;"
                            " omitted there: on when the sensor has a delay; needs a sensor)")


def build_parser() -> argparse.ArgumentParser:
    """The argparse parser of ``spherobot``."""
    from .scenarios import SCENARIO_NAMES
    names = "one of " + ", ".join(SCENARIO_NAMES)
    parser = argparse.ArgumentParser(
        prog="spherobot", description="Pendulum-driven spherical robot on Drake: simulate "
        "the paper's scenarios, draw the figures and the block diagram.",
        epilog="Exit codes: 0 success, 1 a run that failed, 2 bad input.")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    duration = dict(type=positive_float, metavar="S",
                    help="simulated time [s] (overrides the scenario's)")

    def out_option(command: argparse.ArgumentParser, default: str) -> None:
        command.add_argument("--out", type=pathlib.Path, metavar="DIR",
                             help=f"output folder (default: {DEFAULT_OUT}/{default})")

    simulate = commands.add_parser(
        "simulate", help="run one scenario; write CSV, .npz and figures",
        description="Run a scenario in closed loop and write <name>.csv (header with units), "
        "<name>.npz, <name>_config.yaml and the figures (PNG) to the output folder.")
    simulate.add_argument("scenario", nargs="?", metavar="SCENARIO",
                          help=f"{names} (default: the config's scenario)")
    simulate.add_argument("--duration", **duration)
    add_robot_options(simulate, config_help="run config (see --print-config); SCENARIO, "
                      "--duration, --plant, --predict-state and --robot override it")
    out_option(simulate, "<scenario>")
    simulate.add_argument("--no-plots", action="store_true", help="skip the figures")
    simulate.add_argument("--fixed-rolling-steps", action="store_true",
                          help="fixed RK3 steps of 0.1 rad of rolling where the shell rolls "
                          "fast (opt-in: faster on a small robot's fast path, not proven "
                          "accurate on every robot; needs the chosen integrator)")
    simulate.add_argument("--plant", choices=("no_slip", "contact"),
                          help="the no-slip plant or Drake's contact engine (overrides the "
                          "config's plant.kind)")
    simulate.add_argument("--print-config", action="store_true",
                          help="print the complete config (defaults, merged with --config, "
                          "SCENARIO, --duration and --robot, with the gains used) as YAML "
                          "and exit")
    simulate.set_defaults(handler=cmd_simulate)

    check = commands.add_parser(
        "check", help="what can this robot do? envelope and a scenario's verdict",
        description="Without simulating: holding torque, usable tilt, largest accelerations, "
        "fastest circle speeds, steepest slope, distance to the keyhole; with a SCENARIO (or "
        "--config) its demand and a verdict (feasible, marginal, infeasible; exit 1 when "
        "infeasible).")
    check.add_argument("scenario", nargs="?", metavar="SCENARIO", help=names)
    add_robot_options(check)
    check.set_defaults(handler=cmd_check)

    robots = commands.add_parser(
        "robots", help="list the robot presets",
        description="The packaged robots (presets) and key figures; with --robot, every "
        "parameter of that robot and its source.")
    add_robot_options(robots, config=False, predict=False)
    robots.set_defaults(handler=cmd_robots)

    demo = commands.add_parser(
        "demo", help="both paper scenarios: figures, diagram, metrics table",
        description="Run the direction (20 s) and circle (60 s) scenarios and write all "
        "figures, the closed-loop diagram and summary.md, the measured target metrics.")
    out_option(demo, "demo")
    add_robot_options(demo, config_help="run config (its scenario is replaced by each demo "
                      "scenario)")
    demo.add_argument("--duration-scale", type=float, default=1.0, metavar="F",
                      help="multiply both durations by F in (0, 1], for a quick smoke test "
                      "(the metrics need the full durations)")
    demo.add_argument("--jobs", type=int, default=0, metavar="N",
                      help="worker processes for the two runs and the figures (forked, "
                      f"on Linux; elsewhere 1; default 0: one per CPU, at most {MAX_JOBS}); "
                      "1 runs everything in this process, one after the other")
    demo.set_defaults(handler=cmd_demo)

    diagram = commands.add_parser(
        "diagram", help="the closed-loop diagram as Graphviz .dot (+ .svg, .png)",
        description="Write Drake's Graphviz source of the closed loop (the config's scenario, "
        "default the circle; with the sensor and state predictor when the config has a "
        "sensor) as closed_loop.dot and, when Graphviz's dot is installed, closed_loop.svg "
        "and .png.")
    out_option(diagram, "diagram")
    add_robot_options(diagram)
    diagram.set_defaults(handler=cmd_diagram)

    analyze = commands.add_parser(
        "analyze", help="linearisation and step-response report",
        description="Write the analysis report and its figures for the robot and the "
        "controller gains (the linear analysis uses the true state: a sensor section is "
        "ignored).")
    out_option(analyze, "analysis")
    add_robot_options(analyze, predict=False)
    analyze.set_defaults(handler=cmd_analyze)

    animate = commands.add_parser("animate", help="3-D animation (Meshcat)",
                                  description="Animate a scenario with Meshcat: a "
                                  "self-contained HTML file and/or a live viewer.")
    animate.add_argument("scenario", metavar="SCENARIO", help=names)
    animate.add_argument("--duration", **duration)
    add_robot_options(animate)
    animate.add_argument("--html", type=pathlib.Path, metavar="FILE",
                         help="write a self-contained HTML animation")
    animate.add_argument("--live", action="store_true", help="serve a live Meshcat viewer")
    animate.set_defaults(handler=cmd_animate)

    export = commands.add_parser(
        "export-model", help="the robot as an SDFormat model file",
        description="Write the robot (bodies, inertias, joints with damping, actuators with "
        "the torque limits as effort limits, collision sphere, visuals) as SDFormat for "
        "Drake's Parser.")
    add_robot_options(export, predict=False, config_help="run config whose robot (with its "
                      "motors' torque limits) to export (default: the defaults)")
    export.add_argument("--out", type=pathlib.Path, metavar="FILE.sdf", required=True,
                        help="output file")
    export.set_defaults(handler=cmd_export_model)

    from .studies.command import add_sweep_parser
    add_sweep_parser(commands, add_robot_options)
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


#: Commands after which :func:`program` exits without the cyclic garbage collector's last
#: pass over the heap.
EXIT_WITHOUT_FINAL_COLLECTION = ("demo",)


def program(argv: Sequence[str] | None = None) -> NoReturn:
    """``python -m spherobot_drake``: :func:`main`, then exit with its code.

    After ``demo``, ``gc.freeze()`` first: the interpreter's teardown then skips the garbage
    collector's pass over every object of Drake, matplotlib and the runs (0.4-0.8 s under
    load, 0.05-0.07 s frozen; measured from the handler's return to the process's end). The
    exit is otherwise the usual one (atexit handlers run, streams are flushed); cyclic
    garbage left at exit is not collected, which Python does not promise anyway.
    """
    argv = sys.argv[1:] if argv is None else list(argv)
    code = main(argv)
    if argv[:1] and argv[0] in EXIT_WITHOUT_FINAL_COLLECTION:
        gc.freeze()
    sys.exit(code)


if __name__ == "__main__":  # pragma: no cover
    program()
