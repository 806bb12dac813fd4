"""The closed loop of Fig. 3 as a Drake diagram, and ``simulate`` for the paper's scenarios.

Block diagram (subsystem names in quotes)::

    "reference" --reference--> "task_space" --tilt--> "angle_mapper" --alpha_desired,
        alpha_rate_desired--> "actuator_controller" --actuation--> "plant" --state--> (all)

``"actuator_controller"`` is the PFL block (eq. 29–33) or, if asked, the PD servo. Loggers
(``LogVectorOutput``) are named ``"<signal>_log"``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
from pydrake.systems.framework import Diagram, DiagramBuilder, System
from pydrake.systems.primitives import LogVectorOutput
from pydrake.trajectories import Trajectory

from . import signals
from .control.angle_mapper import PendulumAngleMapper
from .control.pfl import PflController
from .control.servo import ServoController
from .control.state_predictor import StatePredictor
from .control.task_space import TaskSpaceController
from .dynamics import RobotModel
from .monitor import MonitorConfig, RunMonitor
from .paper_model import gamma_from_state
from .params import RobotParams
from .plant import SphericalRobotPlant
from .plants import PlantConfig, make_plant
from .references import (
    CircleReference,
    ConstantVelocityReference,
    TrajectoryReference,
    WaypointReference,
)
from .scenarios import STAGE2_KINDS, ControllerConfig, Scenario, named_scenario
from .sensors import NoisySensor, SensorConfig
from .validation import NonFiniteSignalError

__all__ = ["build_closed_loop", "connect_loop", "simulate", "SimulationResult",
           "default_simulator_config",
           "saturation_report",
           "make_reference", "make_actuator_controller", "task_space_mode_for",
           "LOGGED_SIGNALS"]

#: Logged signals: name -> (subsystem, output port) (``signals.LOGGED``; names and units of
#: their entries in ``signals``).
LOGGED_SIGNALS = signals.LOGGED

_MODE_FOR_REFERENCE = {"velocity": "velocity", "circle": "trajectory",
                       "trajectory": "trajectory", "waypoints": "setpoint"}


def default_simulator_config() -> SimulatorConfig:
    """Integrator used by :func:`simulate`: error-controlled RK3, accuracy 1e-2, max step
    0.02 s.

    Chosen by ``benchmarks/integrator_accuracy.py`` (README, "Performance"): against an RK5
    run at accuracy 1e-8 the 60 s circle's path stays within 1e-5 m (its tracking error is
    1.8 mm RMS) and the direction run's velocity within 2e-4 m/s, at about half the
    derivative evaluations of accuracy 1e-3; every tracking target is met. Runs that sit on
    the torque and tilt limits are less accurate (millimetres); pass a tighter
    ``SimulatorConfig`` to ``simulate`` for studies that need it.
    """
    return SimulatorConfig(integration_scheme="runge_kutta3", max_step_size=0.02,
                           accuracy=1e-2, use_error_control=True)


def task_space_mode_for(reference_kind: str) -> str:
    """Stage-1 mode that matches a reference kind (velocity → velocity, waypoints →
    setpoint, circle and trajectory → trajectory)."""
    return _MODE_FOR_REFERENCE[reference_kind]


def make_reference(scenario: Scenario, trajectory: Trajectory | None = None) -> System:
    """The reference source (output ``reference`` = [p_ref, v_ref, a_ref]) of a scenario."""
    kind = scenario.reference
    if kind == "velocity":
        return ConstantVelocityReference(scenario.velocity, start_time=scenario.velocity_start_time)
    if kind == "circle":
        c = scenario.circle
        return CircleReference(c.radius, c.frequency, centre=c.centre, phase=c.phase)
    if kind == "waypoints":
        return WaypointReference(np.asarray(scenario.waypoints, float),
                                 scenario.waypoint_tolerance)
    if trajectory is None:
        raise ValueError("Scenario.reference = 'trajectory' needs a Drake Trajectory of the 2-D "
                         "position: simulate(scenario, trajectory=...)")
    return TrajectoryReference(trajectory)


def make_actuator_controller(params: RobotParams, controller: ControllerConfig) -> System:
    """Stage 2: the PFL block (own model = params scaled by ``model_scale``) or the servo."""
    if controller.stage2 == "pfl":
        model_params = params if controller.model_scale == 1.0 else params.scaled(
            controller.model_scale)
        return PflController(model_params, controller.pfl)
    if controller.stage2 == "servo":
        return ServoController(controller.servo)
    raise ValueError(f"ControllerConfig.stage2 = {controller.stage2!r} is unknown; allowed: "
                     f"{', '.join(STAGE2_KINDS)}")


def build_closed_loop(params: RobotParams | None = None, *, reference: System,
                      task_space: System | None = None, angle_mapper: System | None = None,
                      actuator_controller: System | None = None,
                      controller: ControllerConfig | None = None, log_period: float = 0.02,
                      with_loggers: bool = True,
                      add_systems: Callable[[DiagramBuilder, System], None] | None = None,
                      sensor: System | None = None,
                      state_predictor: System | None = None,
                      plant: System | None = None) -> Diagram:
    """Wire plant, reference and the three controller blocks into a Drake ``Diagram``.

    Args:
        params: the plant's parameters (defaults if None).
        reference: a system with an output ``reference`` (6); if it has an input ``state``
            (waypoints) it is fed the plant state.
        task_space, angle_mapper, actuator_controller: blocks to use instead of the defaults
            built from ``controller`` (any system with the same port names).
        controller: gains for the default blocks; ``controller.task_space.mode`` must be set
            when ``task_space`` is not given.
        log_period: logger period [s] (0 = every integrator step).
        with_loggers: add the ``LogVectorOutput`` sinks of :data:`LOGGED_SIGNALS`.
        add_systems: called as ``add_systems(builder, plant)`` before ``Build()``, to add
            blocks that watch the loop (e.g. a live viewer fed by ``plant``'s ``state``).
        sensor: a measurement block (input ``state``, output ``measured_state``, e.g.
            :class:`~spherobot_drake.sensors.NoisySensor`) between the plant and every block
            that reads the state; loggers keep the true state. Subsystem name ``sensor``.
        state_predictor: a block between the sensor and the controllers (inputs
            ``measured_state``, ``actuation``; output ``predicted_state``, e.g.
            :class:`~spherobot_drake.control.state_predictor.StatePredictor`), fed the
            torques applied to the plant. Needs ``sensor``. Subsystem name
            ``state_predictor``.
        plant: the plant (default: ``SphericalRobotPlant(params)``); any system with its
            ports, e.g. ``plants.make_plant(params, "contact")``.

    Returns:
        The diagram; subsystems by name: ``plant``, ``reference``, ``task_space``,
        ``angle_mapper``, ``actuator_controller`` and ``<signal>_log``.
    """
    params = params if params is not None else RobotParams()
    controller = controller if controller is not None else ControllerConfig()
    builder = DiagramBuilder()
    plant = builder.AddNamedSystem("plant", plant if plant is not None
                                   else SphericalRobotPlant(params))
    blocks = {
        "reference": reference,
        "task_space": task_space or TaskSpaceController(controller.task_space, params),
        "angle_mapper": angle_mapper or PendulumAngleMapper(config=controller.angle_mapper),
        "actuator_controller": actuator_controller or make_actuator_controller(params,
                                                                               controller),
    }
    for name, system in blocks.items():
        builder.AddNamedSystem(name, system)
    state = plant.GetOutputPort("state")
    if sensor is not None:
        builder.AddNamedSystem("sensor", sensor)
        builder.Connect(state, sensor.GetInputPort("state"))
        state = sensor.GetOutputPort("measured_state")
    if state_predictor is not None:
        if sensor is None:
            raise ValueError("build_closed_loop: state_predictor needs a sensor")
        builder.AddNamedSystem("state_predictor", state_predictor)
        builder.Connect(state, state_predictor.GetInputPort("measured_state"))
        builder.Connect(blocks["actuator_controller"].GetOutputPort("actuation"),
                        state_predictor.GetInputPort("actuation"))
        state = state_predictor.GetOutputPort("predicted_state")
    connect_loop(builder, plant, state, **blocks)
    if with_loggers:
        systems = {"plant": plant, **blocks}
        for signal, (system_name, port_name) in LOGGED_SIGNALS.items():
            system = systems[system_name]
            if system.HasOutputPort(port_name):
                logger = LogVectorOutput(system.GetOutputPort(port_name), builder, log_period)
                logger.set_name(f"{signal}_log")
    if add_systems is not None:
        add_systems(builder, plant)
    diagram = builder.Build()
    diagram.set_name("spherobot_closed_loop")
    return diagram


def connect_loop(builder: DiagramBuilder, plant: System, state, *, reference: System,
                 task_space: System, angle_mapper: System,
                 actuator_controller: System) -> None:
    """Wire the loop's ports (all systems already added to ``builder``): ``state`` (an output
    port, the plant's or a sensor's) to every block with a ``state`` input, reference →
    task space → mapper (``tilt_vector``) → stage 2 (``alpha_desired``,
    ``alpha_rate_desired`` and, where both blocks have it, ``alpha_acceleration_desired``)
    → plant (``actuation``)."""
    for system in (reference, task_space, angle_mapper, actuator_controller):
        if system.HasInputPort("state"):
            builder.Connect(state, system.GetInputPort("state"))
    builder.Connect(reference.GetOutputPort("reference"), task_space.GetInputPort("reference"))
    builder.Connect(task_space.GetOutputPort("tilt_vector"),
                    angle_mapper.GetInputPort("tilt_vector"))
    for port in ("alpha_desired", "alpha_rate_desired", "alpha_acceleration_desired"):
        if angle_mapper.HasOutputPort(port) and actuator_controller.HasInputPort(port):
            builder.Connect(angle_mapper.GetOutputPort(port),
                            actuator_controller.GetInputPort(port))
    builder.Connect(actuator_controller.GetOutputPort("actuation"),
                    plant.GetInputPort("actuation"))


@dataclasses.dataclass
class SimulationResult:
    """Logged signals of a closed-loop run; rows are samples at times ``t``.

    Arrays (SI units, inertial frame unless said otherwise):
        t (N,) [s]; state (N, 13) the plant state; gamma (N, 7), gamma_dot (N, 7) the paper's
        coordinates (eq. 1); beta (N, 2) tilt (β1, β2) [rad]; acceleration_desired (N, 2)
        [m/s²]; alpha_desired (N, 2) [rad]; torque (N, 2) [N·m]; p_ref, v_ref, a_ref (N, 2).
        torque_demanded (N, 2) [N·m]: stage 2's torque before saturation (None if the block
        has no ``actuation_demanded`` output).
        pointing_error (N,) [rad]: the angle mapper's pointing error (angle between the
        pendulum axis its α_d gives and the desired one; zero in the paper mode; None if the
        mapper has no such output).
    ``completed`` is False when the run stopped early; ``message`` then says why.
    ``saturation``: seconds each limit was active (:func:`saturation_report`).
    ``gimbal_lock_time``: first time α_P came near ±π/2 [s] (None if never).
    ``slip_velocity`` (N, 2) [m/s], ``normal_force`` (N,) [N]: the contact plant's slip and
    normal force (None on the no-slip plant).
    """

    scenario: str
    t: np.ndarray
    state: np.ndarray
    gamma: np.ndarray
    gamma_dot: np.ndarray
    beta: np.ndarray
    acceleration_desired: np.ndarray
    alpha_desired: np.ndarray
    torque: np.ndarray
    p_ref: np.ndarray
    v_ref: np.ndarray
    a_ref: np.ndarray
    torque_demanded: np.ndarray | None = None
    pointing_error: np.ndarray | None = None
    completed: bool = True
    message: str = ""
    statistics: dict[str, Any] = dataclasses.field(default_factory=dict)
    saturation: dict[str, float] = dataclasses.field(default_factory=dict)
    gimbal_lock_time: float | None = None
    slip_velocity: np.ndarray | None = None
    normal_force: np.ndarray | None = None

    @property
    def position(self) -> np.ndarray:
        """(N, 2) sphere-centre position [m]."""
        return self.gamma[:, 0:2]

    @property
    def velocity(self) -> np.ndarray:
        """(N, 2) sphere-centre velocity [m/s]."""
        return self.gamma_dot[:, 0:2]

    @property
    def peak_torque_demanded(self) -> np.ndarray | None:
        """(2,) largest |τ_D|, |τ_P| [N·m] that stage 2 asked for (before saturation)."""
        if self.torque_demanded is None or len(self.t) == 0:
            return None
        return np.max(np.abs(self.torque_demanded), axis=0)

    @property
    def slip_speed(self) -> np.ndarray | None:
        """(N,) |slip velocity| [m/s] (None on the no-slip plant)."""
        if self.slip_velocity is None:
            return None
        return np.linalg.norm(self.slip_velocity, axis=1)

    @property
    def alpha(self) -> np.ndarray:
        """(N, 2) actuator angles (α_D, α_P) [rad]."""
        return self.gamma[:, 5:7]


def _resolve(scenario: str | Scenario, duration: float | None) -> Scenario:
    if isinstance(scenario, str):
        scenario = named_scenario(scenario)
    elif not isinstance(scenario, Scenario):
        raise ValueError(f"scenario must be a name or a Scenario; got {type(scenario).__name__}")
    else:
        scenario = dataclasses.replace(scenario)
    if duration is not None:
        scenario.duration = duration
    return scenario.validate()


def _controller_for(scenario: Scenario, controller: ControllerConfig | None) -> ControllerConfig:
    controller = dataclasses.replace(controller) if controller else ControllerConfig()
    mode = controller.task_space.mode or task_space_mode_for(scenario.reference)
    controller.task_space = dataclasses.replace(controller.task_space, mode=mode)
    return controller


def simulate(scenario: str | Scenario = "circle", *, duration: float | None = None,
             params: RobotParams | None = None, controller: ControllerConfig | None = None,
             trajectory: Trajectory | None = None,
             simulator_config: SimulatorConfig | None = None,
             log_period: float = 0.02,
             progress: Callable[[float, float], None] | None = None,
             monitor: MonitorConfig | None = None,
             add_systems: Callable[[DiagramBuilder, System], None] | None = None,
             realtime_rate: float = 0.0,
             sensor: SensorConfig | None = None,
             predict_state: bool | None = None,
             plant: str | PlantConfig | None = None) -> SimulationResult:
    """Run a scenario in closed loop and return the logged signals.

    Args:
        scenario: ``"direction"``, ``"circle"`` or a :class:`Scenario`.
        duration: overrides the scenario's duration [s].
        params: plant parameters (defaults if None).
        controller: gains and stage-2 choice (defaults if None).
        trajectory: a Drake ``Trajectory`` of the 2-D position, for reference = trajectory.
        simulator_config: Drake integrator settings (:func:`default_simulator_config`).
        log_period: logging period [s].
        progress: if given, called after every integrator step as ``progress(t, duration)``
            (simulated time and total [s]), e.g. to drive a progress bar (a Drake simulator
            monitor; the library itself never prints).
        monitor: when to stop early (non-finite state, normalisation drift, wall-clock
            limit, gimbal lock); see :class:`~spherobot_drake.monitor.MonitorConfig`. A run
            stopped early keeps its logs up to that point, with ``completed = False`` and the
            reason in ``message``.
        add_systems: extra blocks for the diagram (see :func:`build_closed_loop`).
        realtime_rate: pace the run against the wall clock (0: as fast as possible).
        sensor: sampling, noise and delay of the state the controllers see (None: they read
            the true state); see :class:`~spherobot_drake.sensors.SensorConfig`. With a
            sensor and no ``controller``, the gains come from the latency rule
            (:meth:`ControllerConfig.for_latency`, README "Latency").
        predict_state: put a :class:`~spherobot_drake.control.state_predictor.StatePredictor`
            (the controllers' model) between the sensor and the controllers. None: only when
            the sensor has a delay.
        plant: ``"no_slip"`` (default), ``"contact"`` or a
            :class:`~spherobot_drake.plants.PlantConfig` (terrain, contact settings).

    Raises:
        ValueError: an unknown scenario name or inconsistent options (the message lists
            what is valid).
    """
    scenario = _resolve(scenario, duration)
    params = params if params is not None else RobotParams()
    if trajectory is not None and scenario.reference != "trajectory":
        raise ValueError(f"a trajectory was given but Scenario.reference = "
                         f"{scenario.reference!r}; set reference='trajectory'")
    if predict_state is None:
        predict_state = sensor is not None and sensor.validate().delay > 0.0
    if predict_state and sensor is None:
        raise ValueError("simulate: predict_state=True needs a sensor (SensorConfig)")
    if controller is None and sensor is not None:
        sensor.validate()
        controller = ControllerConfig.for_latency(sensor.sample_period, sensor.delay,
                                                  predicted=predict_state)
    controller = _controller_for(scenario, controller)
    predictor = None
    if predict_state:
        model = params if controller.model_scale == 1.0 else params.scaled(
            controller.model_scale)
        predictor = StatePredictor(model, sensor.sample_period, sensor.delay)
    diagram = build_closed_loop(params, reference=make_reference(scenario, trajectory),
                                controller=controller, log_period=log_period,
                                add_systems=add_systems,
                                sensor=NoisySensor(sensor) if sensor is not None else None,
                                state_predictor=predictor,
                                plant=make_plant(params, plant, _torque_limits(controller)))
    simulator = Simulator(diagram)
    ApplySimulatorConfig(simulator_config or default_simulator_config(), simulator)
    simulator.set_target_realtime_rate(realtime_rate)
    context = simulator.get_mutable_context()
    plant = diagram.GetSubsystemByName("plant")
    if scenario.initial.gamma:
        gamma_dot = scenario.initial.gamma_dot or [0.0] * 7
        plant.set_state_from_gamma(plant.GetMyMutableContextFromRoot(context),
                                   scenario.initial.gamma, gamma_dot)
    run_monitor = RunMonitor(plant, monitor, duration=scenario.duration, progress=progress)
    simulator.set_monitor(run_monitor)
    completed, message = True, ""
    try:
        simulator.Initialize()
        run_monitor.restart_clock()
        status = simulator.AdvanceTo(scenario.duration)
        if status.reason() == status.ReturnReason.kReachedTerminationCondition:
            completed, message = False, run_monitor.reason or status.FormatMessage()
    except RuntimeError as error:  # a NonFiniteSignalError, or Drake's wrapping of one
        if not isinstance(error, NonFiniteSignalError) and "non-finite" not in str(error):
            raise
        completed, message = False, str(error)
    result = _collect(diagram, simulator, params, scenario.name, completed, message)
    result.gimbal_lock_time = run_monitor.gimbal_lock_time
    result.saturation = saturation_report(result, controller)
    return result


def _torque_limits(controller: ControllerConfig):
    """The configured stage 2's torque limits (the contact plant's effort limits)."""
    if controller.stage2 == "servo":
        return controller.servo.torque_limits
    return controller.pfl.torque_limits


def saturation_report(result: SimulationResult, controller: ControllerConfig) -> dict[str, float]:
    """Time [s] each limit was active: ``"tilt"`` (β1 at ``max_tilt``), ``"tau_D"``,
    ``"tau_P"`` (torque at its limit). Sample-based: each logged sample counts for the time
    to the next one."""
    if controller.stage2 == "servo":
        limits = controller.servo.torque_limits.as_array()
    else:
        limits = controller.pfl.torque_limits.as_array()
    weights = np.diff(result.t, append=result.t[-1]) if len(result.t) else np.zeros(0)
    hit = {"tilt": result.beta[:, 0] >= controller.task_space.max_tilt * (1 - 1e-9),
           "tau_D": np.abs(result.torque[:, 0]) >= limits[0] * (1 - 1e-9),
           "tau_P": np.abs(result.torque[:, 1]) >= limits[1] * (1 - 1e-9)}
    return {name: float(weights[mask].sum()) for name, mask in hit.items()}


def _collect(diagram: Diagram, simulator: Simulator, params: RobotParams, name: str,
             completed: bool, message: str) -> SimulationResult:
    context = simulator.get_context()
    logs = {}
    for signal in LOGGED_SIGNALS:
        if not diagram.HasSubsystemNamed(f"{signal}_log"):
            continue
        log = diagram.GetSubsystemByName(f"{signal}_log").FindLog(context)
        logs[signal] = (log.sample_times(), log.data().T)
    # Loggers publish in one event, so they hold the same sample times; a run stopped by an
    # error inside that event can leave some a sample short: keep the common samples.
    common = min(len(times) for times, _ in logs.values())
    t, state = logs["state"][0][:common], logs["state"][1][:common]
    model = RobotModel(params)
    gamma = np.empty((len(t), 7))
    gamma_dot = np.empty((len(t), 7))
    for i, row in enumerate(state):
        gamma[i], gamma_dot[i] = gamma_from_state(model, row)
    reference = _aligned(logs["reference"], t, 6)
    integrator = simulator.get_integrator()
    statistics = {"steps": integrator.get_num_steps_taken(),
                  "derivative_evaluations": integrator.get_num_derivative_evaluations(),
                  "final_time": context.get_time()}
    return SimulationResult(
        scenario=name, t=t, state=state, gamma=gamma, gamma_dot=gamma_dot,
        beta=_aligned(logs["beta"], t, 2),
        acceleration_desired=_aligned(logs["acceleration_desired"], t, 2),
        alpha_desired=_aligned(logs["alpha_desired"], t, 2),
        torque=_aligned(logs["torque"], t, 2),
        torque_demanded=(_aligned(logs["torque_demanded"], t, 2)
                         if "torque_demanded" in logs else None),
        pointing_error=(_aligned(logs["pointing_error"], t, 1)[:, 0]
                        if "pointing_error" in logs else None), p_ref=reference[:, 0:2],
        v_ref=reference[:, 2:4], a_ref=reference[:, 4:6], completed=completed,
        message=message, statistics=statistics,
        slip_velocity=(_aligned(logs["slip_velocity"], t, 2) if "slip_velocity" in logs
                       else None),
        normal_force=(_aligned(logs["normal_force"], t, 1)[:, 0] if "normal_force" in logs
                      else None))


def _aligned(log: tuple[np.ndarray, np.ndarray], t: np.ndarray, width: int) -> np.ndarray:
    """A logger's samples at the times ``t`` (all loggers publish together; a run stopped by
    an error inside a publish event may leave one a sample behind: see ``_collect``)."""
    times, data = log
    return data[:len(t)].reshape(len(t), width)
