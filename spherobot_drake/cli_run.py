"""From parsed ``spherobot`` arguments to a run config, and running it (shared by the commands).

See :func:`run_config_from_args` for how SCENARIO, ``--duration``, ``--plant``, ``--robot``
and ``--config`` combine.
"""

from __future__ import annotations

import argparse
import math

from .cli_output import BadInput, ProgressBar, RunFailed

__all__ = ["run_config_from_args", "has_key", "apply_robot", "run_scenario",
           "verdict_warning", "stopped_message", "optional_function"]


def run_config_from_args(args: argparse.Namespace, *, need_scenario: bool = True):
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
        apply_robot(config, args.robot)
        if not (config_file and has_key(config_file, "controller")):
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


def has_key(config_file, key: str) -> bool:
    """Whether a (valid, already loaded) YAML config file has a top-level ``key``."""
    from pydrake.common.yaml import yaml_load
    document = yaml_load(filename=str(config_file))
    return isinstance(document, dict) and key in document


def apply_robot(config, argument: str) -> None:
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
