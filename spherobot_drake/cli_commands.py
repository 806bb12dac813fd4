"""Handlers of ``spherobot simulate``, ``check``, ``robots`` and ``export-model``."""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time

from .cli_output import (
    DEFAULT_OUT,
    RunFailed,
    check_output_dir,
    file_stem,
    staged_output,
    write_csv,
    write_npz,
)
from .cli_run import (
    robot_label,
    run_config_from_args,
    run_scenario,
    stopped_message,
    verdict_warning,
)

__all__ = ["cmd_simulate", "cmd_check", "cmd_robots", "cmd_export_model", "run_summary",
           "CONFIG_HEADER"]

CONFIG_HEADER = """\
# spherobot run config: spherobot simulate [SCENARIO] --config FILE.yaml. SI units.
# Keys left out keep these defaults. controller.task_space.mode '' = the mode that matches
# scenario.reference (velocity -> velocity, circle -> trajectory, waypoints -> setpoint).
# angle_mapper.acceleration_limit, keyhole_acceleration_gain: 0 = from the robot.
# predict_state: true | false (left out: on when the sensor has a delay; needs a sensor).
# fixed_rolling_steps: true = fixed RK3 steps where the shell rolls fast (opt-in; no simulator).
# These are the gains this run uses: a controller section given is kept as written; without
# one the gains come from the robot (--robot or a robot section) and the sensor's latency.
"""

def cmd_simulate(args: argparse.Namespace) -> int:
    from .config import dump_run_config
    from .plants import describe_steps
    from .plotting import save_figures
    config = run_config_from_args(args, need_scenario=not args.print_config)
    if args.print_config:
        sys.stdout.write(CONFIG_HEADER + dump_run_config(config))
        return 0
    stem = file_stem(config.scenario.name)
    out = args.out if args.out is not None else DEFAULT_OUT / stem
    check_output_dir(out)
    warning = verdict_warning(config)
    if warning:
        print(f"spherobot simulate: {warning} (running it anyway)", file=sys.stderr)
    started = time.monotonic()
    result = run_scenario(config, partial_ok=True)
    wall = time.monotonic() - started
    with staged_output(out) as stage:
        write_csv(result, stage / f"{stem}.csv")
        write_npz(result, stage / f"{stem}.npz")
        (stage / f"{stem}_config.yaml").write_text(dump_run_config(config), encoding="utf-8")
        (stage / f"{stem}_summary.md").write_text(run_summary(config, result, wall),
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
        raise RunFailed(stopped_message(config.scenario.name, config, result)
                        + f" ({logged})")
    return 0


def run_summary(config, result, wall: float) -> str:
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


def cmd_check(args: argparse.Namespace) -> int:
    from .config import robot_params
    from .feasibility import check_scenario, envelope_lines, robot_envelope
    config = run_config_from_args(args, need_scenario=False)
    params = robot_params(config)
    envelope = robot_envelope(params, config.controller.task_space.max_tilt)
    print(f"robot: {robot_label(args)}")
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


def cmd_robots(args: argparse.Namespace) -> int:
    """``spherobot robots``: the presets; with ``--robot``, that robot's every parameter and
    its source."""
    from .feasibility import robot_envelope
    from .presets import preset_from_argument, presets
    if args.robot:
        preset = preset_from_argument(args.robot)
        print(f"{preset.name}: {preset.title}")
        if preset.description:
            print(f"  {preset.description}")
        for name, value in dataclasses.asdict(preset.params).items():
            shown = ", ".join(f"{v:g}" for v in value) if isinstance(value, tuple) \
                else f"{value:g}"
            print(f"  {name} = {shown}  [{preset.sources[name]}]")
        return 0
    print(f"{'name':<10} {'radius':>8} {'mass':>8} {'pendulum':>9} {'offset':>7} "
          f"{'torque':>8} {'a_max':>7}  title")
    for preset in presets():
        p = preset.params
        a = robot_envelope(p, 0.5).weakest_acceleration
        print(f"{preset.name:<10} {p.radius:>6.3g} m {p.total_mass:>6.3g} kg "
              f"{p.pendulum_mass:>6.3g} kg {p.pendulum_offset:>5.3g} m "
              f"{min(p.torque_limits):>5.3g} Nm {a:>5.3g}    {preset.title}")
    print("a_max: largest steady acceleration at 0.5 rad tilt along the weaker shell axis "
          "[m/s^2]; details: spherobot check --robot NAME; sources: spherobot robots "
          "--robot NAME")
    return 0


def cmd_export_model(args: argparse.Namespace) -> int:
    from .config import robot_params
    from .model_file import write_robot_sdf
    config = run_config_from_args(args, need_scenario=False)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_robot_sdf(str(args.out), robot_params(config))  # effort limits: the robot's motors
    print(f"wrote {args.out} (SDFormat; load with pydrake.multibody.parsing.Parser)")
    return 0
