"""Run configuration: one YAML file for the robot, the controller, the scenario and the integrator.

Loaded into dataclasses by the project's one YAML loader (:func:`~spherobot_drake.yaml_loader.
load_typed`, on Drake's ``yaml_load_typed``); partial files are merged onto the defaults
(:class:`RunConfig`). An unknown key, a wrong type, a non-finite number or an invalid value is a
:class:`~spherobot_drake.yaml_loader.ConfigError` (a ``ValueError``) naming the full key
(``scenario.circle.radius``).
"""

# No `from __future__ import annotations`: yaml_load_typed needs real (not string) field types.
import dataclasses
import pathlib
import typing

from pydrake.common.yaml import yaml_dump_typed
from pydrake.systems.analysis import GetIntegrationSchemes, SimulatorConfig

from .control.gains import second_order_gains
from .control.state_predictor import resolve_predict_state
from .integrator_choice import explicit_config
from .monitor import MonitorConfig
from .params import RobotParams, params_yaml_schema
from .plants import PlantConfig
from .scenarios import STAGE2_KINDS, ControllerConfig, Scenario, named_scenario
from .sensors import SensorConfig
from .validation import require_positive_finite
from .yaml_loader import ConfigError, load_typed

__all__ = ["RunConfig", "RobotParamsYaml", "load_run_config", "dump_run_config",
           "default_run_config", "robot_params", "simulate_options", "derive_gains"]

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
        simulator: Drake's integrator settings (scheme, accuracy, max step [s]); omitted
            (None): chosen from the robot's time scales (``integrator_choice``).
        log_period: logging period [s], >= 0 (0 = every integrator step).
        monitor: when a run stops early (non-finite state, normalisation drift, wall-clock
            limit, gimbal lock).
        sensor: sampling, noise and delay of the state the controllers see (omitted: the
            true state).
        plant: which plant (no-slip or contact), the terrain (slope, friction) and the
            contact plant's settings (see :class:`~spherobot_drake.plants.PlantConfig`).
        predict_state: a state predictor between the sensor and the controllers
            (``control/state_predictor.py``): true, false, or omitted (None): on exactly
            when the sensor has a delay. True needs a ``sensor`` section.
        fixed_rolling_steps: ``simulate``'s opt-in fixed RK3 steps where the shell rolls fast
            (``fixed_steps.py``; default false). True needs the chosen integrator: no
            ``simulator`` section.
    """

    robot: RobotParamsYaml = dataclasses.field(default_factory=RobotParamsYaml)
    controller: ControllerConfig = dataclasses.field(default_factory=ControllerConfig)
    scenario: Scenario = dataclasses.field(default_factory=lambda: named_scenario("circle"))
    simulator: SimulatorConfig | None = None
    log_period: float = 0.02
    monitor: MonitorConfig = dataclasses.field(default_factory=MonitorConfig)
    sensor: SensorConfig | None = None
    plant: PlantConfig = dataclasses.field(default_factory=PlantConfig)
    predict_state: bool | None = None
    fixed_rolling_steps: bool = False


def default_run_config(scenario: str | None = None) -> RunConfig:
    """The defaults, with the named scenario (``"direction"``, ``"circle"``) if given."""
    config = RunConfig()
    if scenario is not None:
        config.scenario = named_scenario(scenario)
    return config


def robot_params(config: RunConfig) -> RobotParams:
    """The validated :class:`RobotParams` of ``config.robot`` (``ValueError`` names the field)."""
    return RobotParams(**dataclasses.asdict(config.robot))


def simulate_options(config: RunConfig) -> dict[str, typing.Any]:
    """``simulate``'s keyword arguments for ``config`` (all but the scenario and progress):
    one mapping from a RunConfig to a run, for the CLI and the studies."""
    return {"params": robot_params(config), "controller": config.controller,
            "simulator_config": config.simulator, "log_period": config.log_period,
            "monitor": config.monitor, "sensor": config.sensor, "plant": config.plant,
            "predict_state": config.predict_state,
            "fixed_rolling_steps": config.fixed_rolling_steps}


def derive_gains(config: RunConfig, *, robot_given: bool) -> RunConfig:
    """Set ``config.controller`` to the gains of a run that gives none
    (:meth:`ControllerConfig.for_run`, the rule ``simulate`` applies to ``controller=None``):
    with ``robot_given``, from ``config.robot`` (and the sensor's latency); else from the
    sensor's latency, or the defaults. The predictor setting (``predict_state``) decides
    whether the latency rule sees the delay. Returns ``config`` (changed in place)."""
    predicted = resolve_predict_state(config.predict_state, config.sensor)
    config.controller = ControllerConfig.for_run(robot_params(config) if robot_given else None,
                                                 sensor=config.sensor, predicted=predicted)
    return config


def dump_run_config(config: RunConfig) -> str:
    """YAML text of a config (Drake's ``yaml_dump_typed``); loads back to the same config."""
    return yaml_dump_typed(config)


def load_run_config(*, text: str | None = None,
                    filename: str | pathlib.Path | None = None) -> RunConfig:
    """Load and validate a config from YAML text or a file; missing keys keep their defaults
    (an empty document is the defaults).

    Raises:
        ConfigError: (a ``ValueError``) unreadable file, malformed YAML, an unknown key, a wrong
            type, a non-finite number or an invalid value; the message names the key.
    """
    source = "config" if filename is None else str(filename)
    config = load_typed(RunConfig, text=text, filename=filename, source=source,
                        allow_empty=True)
    if config.simulator is not None:
        # A partial `simulator:` section fills in from the project's explicit default, not
        # from Drake's SimulatorConfig() (max step 0.1 s, accuracy 1e-4).
        config.simulator = _onto_explicit_default(config.simulator, text, filename)
    return validate_run_config(config, source)


def _onto_explicit_default(loaded: SimulatorConfig, text: str | None,
                           filename: str | pathlib.Path | None) -> SimulatorConfig:
    """``explicit_config()`` with the keys the YAML's ``simulator:`` section gives."""
    from pydrake.common.yaml import yaml_load

    document = yaml_load(data=text if text is not None
                         else pathlib.Path(filename).read_text(encoding="utf-8"))
    merged = explicit_config()
    for key in (document or {}).get("simulator") or {}:
        setattr(merged, key, getattr(loaded, key))
    return merged


def validate_run_config(config: RunConfig, source: str = "config") -> RunConfig:
    """Check values the schema cannot (ranges, names); return ``config``.

    Raises:
        ConfigError: ``"<source>: [<section>:] <the field, its value, what is allowed>"``.
    """
    controller = config.controller
    checks = [
        ("robot", lambda: robot_params(config)),
        ("scenario", config.scenario.validate),
        ("monitor", config.monitor.validate),
        ("sensor", lambda: config.sensor is None or config.sensor.validate()),
        ("plant", config.plant.validate),
        ("", lambda: resolve_predict_state(config.predict_state, config.sensor)),
        ("controller.task_space", lambda: controller.task_space.mode
         and controller.task_space.validate()),
        ("", lambda: _check_choice("controller.stage2", controller.stage2,
                                             STAGE2_KINDS)),
        ("controller.pfl", controller.pfl.gains),
        ("controller.servo", lambda: second_order_gains(controller.servo.damping_ratio,
                                                        controller.servo.natural_frequency)),
        ("", lambda: require_positive_finite("controller.model_scale",
                                                       controller.model_scale)),
        ("", lambda: config.simulator is None or _check_simulator(config.simulator)),
        ("", lambda: _check_fixed_rolling_steps(config)),
        ("", lambda: require_positive_finite("log_period", config.log_period,
                                                       allow_zero=True)),
    ]
    for section, check in checks:
        try:
            check()
        except ValueError as error:
            where = f"{section}: " if section else ""
            raise ConfigError(f"{source}: {where}{error}") from None
    return config


def _check_choice(name: str, value: str, allowed: tuple[str, ...]) -> None:
    if value not in allowed:
        raise ValueError(f"{name} = {value!r} is unknown; allowed: {', '.join(allowed)}")


def _check_fixed_rolling_steps(config: RunConfig) -> None:
    if config.fixed_rolling_steps and config.simulator is not None:
        raise ValueError("fixed_rolling_steps = true needs the chosen integrator; allowed: "
                         "leave out the simulator section, or fixed_rolling_steps: false")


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
