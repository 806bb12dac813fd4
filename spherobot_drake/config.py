"""Run configuration: one YAML file for the robot, the controller, the scenario and the integrator.

Loaded into dataclasses with Drake's ``yaml_load_typed``; partial files are merged onto the
defaults (:class:`RunConfig`). Before Drake sees the text, the document is checked against the
schema so that an unknown key, a wrong type or a non-finite number is a ``ValueError`` naming
the full key (``scenario.circle.radius``) instead of Drake's bare field name.
"""

# No `from __future__ import annotations`: yaml_load_typed needs real (not string) field types.
import dataclasses
import math
import pathlib
import typing
from typing import Any

from pydrake.common.yaml import yaml_dump_typed, yaml_load, yaml_load_typed
from pydrake.systems.analysis import GetIntegrationSchemes, SimulatorConfig

from .closed_loop import default_simulator_config
from .control.gains import require_positive_finite, second_order_gains
from .monitor import MonitorConfig
from .params import RobotParams, params_yaml_schema
from .scenarios import STAGE2_KINDS, ControllerConfig, Scenario, named_scenario
from .sensors import SensorConfig

__all__ = ["RunConfig", "RobotParamsYaml", "load_run_config", "dump_run_config",
           "default_run_config", "robot_params"]

#: The YAML mirror of :class:`RobotParams` (inertias as lists).
RobotParamsYaml = params_yaml_schema()


@dataclasses.dataclass
class RunConfig:
    """Everything a run needs (SI units).

    Fields:
        robot: plant parameters (see :class:`RobotParams`).
        controller: gains of both stages; ``controller.task_space.mode = ''`` picks the mode
            that matches ``scenario.reference``.
        scenario: reference, initial state and duration [s] (default: the paper's circle).
        simulator: Drake's integrator settings (scheme, accuracy, max step [s]).
        log_period: logging period [s], >= 0 (0 = every integrator step).
        monitor: when a run stops early (non-finite state, normalisation drift, wall-clock
            limit, gimbal lock).
        sensor: sampling, noise and delay of the state the controllers see (omitted: the
            true state).
    """

    robot: RobotParamsYaml = dataclasses.field(default_factory=RobotParamsYaml)
    controller: ControllerConfig = dataclasses.field(default_factory=ControllerConfig)
    scenario: Scenario = dataclasses.field(default_factory=lambda: named_scenario("circle"))
    simulator: SimulatorConfig = dataclasses.field(default_factory=default_simulator_config)
    log_period: float = 0.02
    monitor: MonitorConfig = dataclasses.field(default_factory=MonitorConfig)
    sensor: SensorConfig | None = None


def default_run_config(scenario: str | None = None) -> RunConfig:
    """The defaults, with the named scenario (``"direction"``, ``"circle"``) if given."""
    config = RunConfig()
    if scenario is not None:
        config.scenario = named_scenario(scenario)
    return config


def robot_params(config: RunConfig) -> RobotParams:
    """The validated :class:`RobotParams` of ``config.robot`` (``ValueError`` names the field)."""
    return RobotParams(**dataclasses.asdict(config.robot))


def dump_run_config(config: RunConfig) -> str:
    """YAML text of a config (Drake's ``yaml_dump_typed``); loads back to the same config."""
    return yaml_dump_typed(config)


def load_run_config(*, text: str | None = None,
                    filename: str | pathlib.Path | None = None) -> RunConfig:
    """Load and validate a config from YAML text or a file; missing keys keep their defaults.

    Raises:
        ValueError: unreadable file, malformed YAML, an unknown key, a wrong type, a
            non-finite number or an invalid value; the message names the key.
    """
    if (text is None) == (filename is None):
        raise ValueError("give exactly one of text= or filename=")
    source = "config" if filename is None else str(filename)
    if filename is not None:
        try:
            text = pathlib.Path(filename).read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as error:
            raise ValueError(f"{source}: cannot read: {error}") from None
    if not text.strip():
        return validate_run_config(RunConfig(), source)
    try:
        document = yaml_load(data=text)
    except Exception as error:  # PyYAML's parser and scanner errors
        raise ValueError(f"{source}: malformed YAML: {_yaml_error(error)}") from None
    if document is None:
        document = {}
    problem = _schema_problem(document, RunConfig, "")
    if problem:
        raise ValueError(f"{source}: {problem}")
    try:
        config = yaml_load_typed(schema=RunConfig, data=text)
    except (RuntimeError, TypeError, ValueError, AssertionError) as error:
        raise ValueError(f"{source}: {_one_line(error)}") from None
    return validate_run_config(config, source)


def validate_run_config(config: RunConfig, source: str = "config") -> RunConfig:
    """Check values the schema cannot (ranges, names); return ``config``.

    Raises:
        ValueError: ``"<source>: [<section>:] <the field, its value, what is allowed>"``.
    """
    controller = config.controller
    checks = [
        ("robot", lambda: robot_params(config)),
        ("scenario", config.scenario.validate),
        ("monitor", config.monitor.validate),
        ("sensor", lambda: config.sensor is None or config.sensor.validate()),
        ("controller.task_space", lambda: controller.task_space.mode
         and controller.task_space.validate()),
        ("", lambda: _check_choice("controller.stage2", controller.stage2,
                                             STAGE2_KINDS)),
        ("controller.pfl", controller.pfl.gains),
        ("controller.servo", lambda: second_order_gains(controller.servo.damping_ratio,
                                                        controller.servo.natural_frequency)),
        ("", lambda: require_positive_finite("controller.model_scale",
                                                       controller.model_scale)),
        ("", lambda: _check_simulator(config.simulator)),
        ("", lambda: require_positive_finite("log_period", config.log_period,
                                                       allow_zero=True)),
    ]
    for section, check in checks:
        try:
            check()
        except ValueError as error:
            where = f"{section}: " if section else ""
            raise ValueError(f"{source}: {where}{error}") from None
    return config


def _check_choice(name: str, value: str, allowed: tuple[str, ...]) -> None:
    if value not in allowed:
        raise ValueError(f"{name} = {value!r} is unknown; allowed: {', '.join(allowed)}")


def _check_simulator(simulator: SimulatorConfig) -> None:
    schemes = GetIntegrationSchemes()
    _check_choice("simulator.integration_scheme", simulator.integration_scheme, schemes)
    for name in ("max_step_size", "accuracy"):
        value = getattr(simulator, name)
        if not value > 0:
            raise ValueError(f"simulator.{name} = {value!r} is invalid; allowed: > 0")
    if not simulator.target_realtime_rate >= 0:
        raise ValueError(f"simulator.target_realtime_rate = {simulator.target_realtime_rate!r} "
                         "is invalid; allowed: >= 0")


def _yaml_error(error: BaseException) -> str:
    """PyYAML's problem and its line and column, on one line."""
    problem, mark = getattr(error, "problem", None), getattr(error, "problem_mark", None)
    if problem and mark is not None:
        return f"{problem} (line {mark.line + 1}, column {mark.column + 1})"
    return _one_line(error)


def _one_line(error: BaseException) -> str:
    return " ".join(str(error).split())


def _fields(schema: type) -> dict[str, Any] | None:
    """Field name -> type of a dataclass or a bound Drake struct (``__fields__``)."""
    if dataclasses.is_dataclass(schema):
        hints = typing.get_type_hints(schema)
        return {f.name: hints[f.name] for f in dataclasses.fields(schema)}
    fields = getattr(schema, "__fields__", None)
    if fields is not None:
        return {f.name: f.type for f in fields}
    return None


def _schema_problem(value: Any, schema: Any, path: str) -> str:
    """A message for the first part of ``value`` that does not fit ``schema``, else ``""``."""
    where = path or "the top level"
    fields = _fields(schema) if isinstance(schema, type) else None
    if fields is not None:
        if not isinstance(value, dict):
            return f"{where} must be a mapping of keys to values; got {value!r}"
        for key, item in value.items():
            if key not in fields:
                return (f"unknown key {_join(path, str(key))!r}; allowed keys"
                        f"{' of ' + path if path else ''}: {', '.join(fields)}")
            problem = _schema_problem(item, fields[key], _join(path, key))
            if problem:
                return problem
        return ""
    origin, args = typing.get_origin(schema), typing.get_args(schema)
    if origin is typing.Union:  # Optional[X]
        if value is None:
            return ""
        return _schema_problem(value, next(a for a in args if a is not type(None)), path)
    if origin is list:
        if not isinstance(value, list):
            return f"{where} = {value!r}: expected a list"
        for i, item in enumerate(value):
            problem = _schema_problem(item, args[0], f"{path}[{i}]")
            if problem:
                return problem
        return ""
    if schema is float:
        number = _as_number(value)
        if number is None:
            return f"{where} = {value!r}: expected a number"
        if not math.isfinite(number):
            return f"{where} = {value!r}: expected a finite number"
        return ""
    if schema is int and (isinstance(value, bool) or not isinstance(value, int)):
        return f"{where} = {value!r}: expected an integer"
    if schema is bool and not isinstance(value, bool):
        return f"{where} = {value!r}: expected true or false"
    if schema is str and not isinstance(value, str):
        return f"{where} = {value!r}: expected a string"
    return ""


def _as_number(value: Any) -> float | None:
    """The number Drake would read (it also converts numeric strings such as ``1e3``)."""
    if isinstance(value, bool):
        return None
    if isinstance(value, (int, float)):
        return float(value)
    if isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            return None
    return None


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key
