"""From parsed ``spherobot`` arguments to a run config, and running it (shared by the commands).

See :func:`run_config_from_args` for how SCENARIO, ``--duration``, ``--plant``, ``--robot``
and ``--config`` combine.
"""

from __future__ import annotations

import argparse
import math

from .cli_output import BadInput, ProgressBar, RunFailed

__all__ = ["run_config_from_args", "top_level_keys", "robot_label", "apply_robot", "run_scenario",
           "verdict_warning", "stopped_message", "optional_function"]


def run_config_from_args(args: argparse.Namespace, *, need_scenario: bool = True,
                         scenario: str | None = None):
    """The :class:`~spherobot_drake.config.RunConfig` of a command's arguments.

    Every command that runs, checks or draws the robot builds its config here, so ``--robot``
    and ``--config`` mean the same everywhere (README, "Command line"). Later wins:

    1. the defaults (the ``paper`` robot, the default gains, the circle);
    2. ``--config FILE.yaml``: the keys the file gives;
    3. SCENARIO (or ``scenario``, e.g. demo's), ``--duration`` [s], ``--plant``,
       ``--predict-state``/``--no-predict-state``, ``--fixed-rolling-steps``: those parts of
       the config;
    4. ``--robot NAME|FILE.yaml``: replaces the file's whole ``robot`` section (a robot file's
       missing keys are the defaults, not the config file's).

    Gains: a ``controller`` section in the file is used as written. Without one they are
    derived (``config.derive_gains``, the rule of ``simulate(controller=None)``): from the
    robot when one is given (``--robot`` or a ``robot`` section), with the sensor's latency;
    from the latency rule when only a ``sensor`` section is; otherwise the defaults.

    Raises:
        BadInput: no scenario where one is needed; ValueError (exit 2): a bad file, key,
            value, scenario or robot, the message naming it.
    """
    from .config import default_run_config, derive_gains, load_run_config
    from .scenarios import SCENARIO_NAMES, named_scenario
    config_file = getattr(args, "config", None)
    config = load_run_config(filename=config_file) if config_file else default_run_config()
    keys = top_level_keys(config_file) if config_file else set()
    name = scenario or getattr(args, "scenario", None)
    if name:
        config.scenario = named_scenario(name)
    elif need_scenario and not config_file:
        raise BadInput(f"give a SCENARIO ({', '.join(SCENARIO_NAMES)}) or --config FILE.yaml")
    if getattr(args, "duration", None) is not None:
        config.scenario.duration = args.duration
    if getattr(args, "plant", None):
        config.plant.kind = args.plant
    if getattr(args, "predict_state", None) is not None:
        config.predict_state = args.predict_state
        if args.predict_state and config.sensor is None:
            raise BadInput("--predict-state needs a sensor: give --config FILE.yaml with a "
                           "sensor section (sample_period, delay)")
    if getattr(args, "fixed_rolling_steps", False):
        if config.simulator is not None:
            raise BadInput("--fixed-rolling-steps needs the chosen integrator: the config's "
                           "simulator section sets one")
        config.fixed_rolling_steps = True
    config.scenario.validate()
    robot = getattr(args, "robot", None)
    if robot:
        apply_robot(config, robot)
    if "controller" not in keys:
        derive_gains(config, robot_given=bool(robot) or "robot" in keys)
    return config


def robot_label(args: argparse.Namespace) -> str:
    """How outputs name the robot of the arguments: ``--robot``'s value, the config file's
    robot, or the default."""
    if getattr(args, "robot", None):
        return str(args.robot)
    config_file = getattr(args, "config", None)
    if config_file and "robot" in top_level_keys(config_file):
        return f"the robot of {config_file}"
    return "paper (default)"


def top_level_keys(config_file) -> set[str]:
    """The top-level keys of a (valid, already loaded) YAML config file."""
    from pydrake.common.yaml import yaml_load
    document = yaml_load(filename=str(config_file))
    return set(document) if isinstance(document, dict) else set()


def apply_robot(config, argument: str) -> None:
    """``--robot NAME|FILE.yaml``: the robot replaces the config's ``robot`` section."""
    import dataclasses

    from .config import RobotParamsYaml
    from .presets import robot_from_argument
    params = robot_from_argument(argument)
    config.robot = RobotParamsYaml(**{
        name: list(value) if isinstance(value, tuple) else value
        for name, value in dataclasses.asdict(params).items()})


def run_scenario(config, *, label: str | None = None, partial_ok: bool = False,
                 progress: bool = True):
    """Simulate ``config`` (a RunConfig) with a progress bar on stderr (unless ``progress`` is
    False).

    With ``partial_ok``, a run that the monitor stopped early is returned (its logs up to the
    stop, ``completed = False``) instead of raising.

    Raises:
        RunFailed: the run stopped early (unless ``partial_ok``) or diverged.
    """
    from .config import simulate_options
    from .simulation import simulate
    from .validation import NonFiniteSignalError
    label = label or config.scenario.name
    bar = ProgressBar(label, enabled=None if progress else False)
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
        raise RunFailed(stopped_message(label, config, result))
    return result


def verdict_warning(config) -> str | None:
    """A warning line when the feasibility check finds the scenario infeasible or marginal."""
    from .config import robot_params
    from .feasibility import check_scenario
    verdict = check_scenario(robot_params(config), config.scenario, config.controller)
    if verdict.verdict == "feasible":
        return None
    return f"warning: {config.scenario.name} is {verdict.verdict} for this robot: {verdict.reason}"


def stopped_message(label: str, config, result) -> str:
    if result.status == "tracking lost":
        return f"{label}: {result.outcome.line}"
    stopped = result.statistics.get("final_time", math.nan)
    return (f"{label}: the simulation stopped at t = {stopped:.4g} s of "
            f"{config.scenario.duration:g} s: {result.message}")


def optional_function(module: str, function: str, command: str):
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
