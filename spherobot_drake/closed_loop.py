"""The closed loop of Fig. 3 as a Drake diagram: the blocks and their wiring.

Block diagram (subsystem names in quotes)::

    "reference" --reference--> "task_space" --tilt--> "angle_mapper" --alpha_desired,
        alpha_rate_desired--> "actuator_controller" --actuation--> "plant" --state--> (all)

``"actuator_controller"`` is the PFL block (eq. 29–33) or, if asked, the PD servo. With the
robust angle mapper, ``alpha_desired`` and ``alpha_rate_desired`` come from its state output
``angle_mapper_state`` through a ``Demultiplexer`` named ``"angle_mapper_state_split"`` (no
Python call), which the ``alpha_desired`` logger reads too. Loggers (``LogVectorOutput``) are
named ``"<signal>_log"``. Running the diagram
(``simulate``, ``SimulationResult``) is ``simulation.py``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder, System
from pydrake.systems.primitives import Demultiplexer, LogVectorOutput, Multiplexer
from pydrake.trajectories import Trajectory

from . import signals
from .control.actuator_loop import TorqueLimits, effective_torque_limits
from .control.angle_mapper import PendulumAngleMapper
from .control.pfl import PflController
from .control.servo import ServoController
from .control.task_space import TaskSpaceController
from .params import RobotParams
from .plant import SphericalRobotPlant
from .plants import controller_sample_period as plant_sample_period
from .references import (
    CircleReference,
    ConstantVelocityReference,
    TrajectoryReference,
    WaypointReference,
)
from .scenarios import STAGE2_KINDS, ControllerConfig, Scenario
from .step_log import RECORDER_NAME, StepRecorder
from .terrain import Terrain

# simulate, SimulationResult, default_simulator_config, saturation_report, resolve_scenario
# and collect_logs are still importable from here (see the end of the module).
__all__ = ["build_closed_loop", "connect_loop", "make_reference", "make_actuator_controller",
           "task_space_mode_for", "controller_with_mode", "LOGGED_SIGNALS",
           "stage2_torque_limits", "make_angle_mapper", "LOOP_LOG_NAME", "logged_layout"]

#: Logged signals: name -> (subsystem, output port) (``signals.LOGGED``; names and units of
#: their entries in ``signals``).
LOGGED_SIGNALS = signals.LOGGED

#: The ``Demultiplexer`` of the robust mapper's state ``(α_d, α̇_d)`` (:func:`connect_loop`)
#: and the mapper outputs its two outputs equal, in order.
_STATE_SPLIT = "angle_mapper_state_split"

#: Subsystem name of ``build_closed_loop(single_logger=True)``'s one logger (its Multiplexer:
#: ``loop_log_inputs``).
LOOP_LOG_NAME = "loop_log"
_SPLIT_OUTPUTS = ("alpha_desired", "alpha_rate_desired")

_MODE_FOR_REFERENCE = {"velocity": "velocity", "circle": "trajectory",
                       "trajectory": "trajectory", "waypoints": "setpoint"}


def task_space_mode_for(reference_kind: str) -> str:
    """Stage-1 mode that matches a reference kind (velocity → velocity, waypoints →
    setpoint, circle and trajectory → trajectory)."""
    return _MODE_FOR_REFERENCE[reference_kind]


def controller_with_mode(controller: ControllerConfig | None,
                         default_mode: str) -> ControllerConfig:
    """A copy of ``controller`` (defaults if None) whose task-space mode is ``default_mode``
    when it has none (``TaskSpaceConfig.mode == ""``); the original is not changed."""
    controller = dataclasses.replace(controller) if controller else ControllerConfig()
    mode = controller.task_space.mode or default_mode
    controller.task_space = dataclasses.replace(controller.task_space, mode=mode)
    return controller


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


def stage2_torque_limits(params: RobotParams, controller: ControllerConfig) -> np.ndarray:
    """(2,) the torque limits [N·m] stage 2 clips to: the robot's motors', or lower if the
    controller config says so (``PflConfig/ServoConfig.torque_limits``)."""
    told = controller.servo.torque_limits if controller.stage2 == "servo" else (
        controller.pfl.torque_limits)
    return effective_torque_limits(params.torque_limits, told)


def make_actuator_controller(params: RobotParams, controller: ControllerConfig,
                             terrain: Terrain | None = None) -> System:
    """Stage 2: the PFL block (own model = params scaled by ``model_scale``, on ``terrain``:
    flat if None) or the servo (no model)."""
    if controller.stage2 == "pfl":
        model_params = params if controller.model_scale == 1.0 else params.scaled(
            controller.model_scale)
        return PflController(model_params, controller.pfl, terrain)
    if controller.stage2 == "servo":
        limits = stage2_torque_limits(params, controller)
        return ServoController(dataclasses.replace(
            controller.servo, torque_limits=TorqueLimits(float(limits[0]), float(limits[1]))))
    raise ValueError(f"ControllerConfig.stage2 = {controller.stage2!r} is unknown; allowed: "
                     f"{', '.join(STAGE2_KINDS)}")


def make_angle_mapper(params: RobotParams, controller: ControllerConfig,
                      sample_period: float = 0.0) -> System:
    """The β → α stage of ``controller.angle_mapper`` for this robot (an automatic
    acceleration limit comes from ``params``, stage 2's torque limits and the largest tilt);
    ``sample_period`` [s]: 0 for a continuous state, > 0 sampled with a discrete plant (the
    robust mode's state then held by Drake: ``held_state``, wired by :func:`connect_loop`)."""
    return PendulumAngleMapper(config=controller.angle_mapper, params=params,
                               torque_limits=stage2_torque_limits(params, controller).tolist(),
                               max_tilt=controller.task_space.max_tilt,
                               sample_period=sample_period,
                               held_state=sample_period > 0.0 and (
                                   controller.angle_mapper.mode == "robust"))


def build_closed_loop(params: RobotParams | None = None, *, reference: System,
                      task_space: System | None = None, angle_mapper: System | None = None,
                      actuator_controller: System | None = None,
                      controller: ControllerConfig | None = None, log_period: float = 0.02,
                      with_loggers: bool = True,
                      add_systems: Callable[[DiagramBuilder, System], None] | None = None,
                      sensor: System | None = None,
                      state_predictor: System | None = None,
                      plant: System | None = None,
                      terrain: Terrain | None = None,
                      controller_sample_period: float | None = None,
                      step_recorder: bool = False, single_logger: bool = False) -> Diagram:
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
        terrain: the ground the default stage 2's model assumes (PFL: its gravity on a
            slope, ``terrain.py``). None: the plant's own ``terrain`` (both plants have
            one), flat ground for a plant without one.
        controller_sample_period: the default task-space and mapper blocks' states [s]: 0
            continuous (integrated by the simulator), > 0 sampled every that long
            (``control/sampled_state.py``). None: the plant's
            (``plants.controller_sample_period``: 0 for the no-slip plant, the contact
            plant's time step unless its ``sample_controllers`` is off), so a discrete
            plant's loop is a controller sampled at the plant's rate.
        step_recorder: with ``with_loggers``, log through a
            :class:`~spherobot_drake.step_log.StepRecorder` (subsystem ``step_recorder``,
            fed by a ``Multiplexer`` ``step_recorder_inputs`` of the same ports) instead of
            the loggers: the samples of loggers at every step, taken at each step's first
            stage once a run monitor arms it (``simulate``'s default logging, where
            ``step_log.records_at_first_stage`` allows it); ``log_period`` is then unused.
        single_logger: with ``with_loggers`` and no ``step_recorder``, one
            ``LogVectorOutput`` (subsystem ``loop_log``) of a ``Multiplexer``
            (``loop_log_inputs``) of the same ports, in the order of :func:`logged_layout`,
            instead of one logger per signal: the same samples, one periodic event instead of
            ten (a discrete plant pays every logger's event at each of its updates:
            ``benchmarks/contact_speed.py``). ``simulate`` uses it; ``run_result.collect_logs``
            takes it apart.

    Returns:
        The diagram; subsystems by name: ``plant``, ``reference``, ``task_space``,
        ``angle_mapper``, ``actuator_controller`` and ``<signal>_log`` (or the step
        recorder, or ``loop_log``).
    """
    params = params if params is not None else RobotParams()
    controller = controller if controller is not None else ControllerConfig()
    builder = DiagramBuilder()
    plant = plant if plant is not None else SphericalRobotPlant(params)
    terrain = terrain if terrain is not None else getattr(plant, "terrain", None)
    period = (plant_sample_period(plant) if controller_sample_period is None
              else controller_sample_period)
    blocks = {
        "reference": reference,
        "task_space": task_space or TaskSpaceController(controller.task_space, params, period),
        "angle_mapper": angle_mapper or make_angle_mapper(params, controller, period),
        "actuator_controller": actuator_controller or make_actuator_controller(
            params, controller, terrain),
    }
    logged = _logged_ports({"plant": plant, **blocks}) if with_loggers else {}
    recorder = None
    if logged and step_recorder:
        # First of all subsystems: its derivative callback runs before every other block's
        # (step_log.py: the sample is taken before the plant's derivative is evaluated).
        recorder = builder.AddNamedSystem(RECORDER_NAME, StepRecorder(
            tuple((signal, port.size()) for signal, port in logged.items())))
    builder.AddNamedSystem("plant", plant)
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
    if builder.HasSubsystemNamed(_STATE_SPLIT):
        split = builder.GetSubsystemByName(_STATE_SPLIT)
        for signal in logged:
            system_name, port_name = LOGGED_SIGNALS[signal]
            if system_name == "angle_mapper" and port_name in _SPLIT_OUTPUTS:
                # The same values, copied by Drake from the mapper's state: no Python call
                # at each publish (benchmarks/evaluation_cost.py, "step").
                logged[signal] = split.get_output_port(_SPLIT_OUTPUTS.index(port_name))
    if recorder is not None:
        builder.Connect(_stacked(builder, f"{RECORDER_NAME}_inputs", logged),
                        recorder.get_input_port())
    elif logged and single_logger:
        LogVectorOutput(_stacked(builder, f"{LOOP_LOG_NAME}_inputs", logged), builder,
                        log_period).set_name(LOOP_LOG_NAME)
    else:
        for signal, port in logged.items():
            LogVectorOutput(port, builder, log_period).set_name(f"{signal}_log")
    if add_systems is not None:
        add_systems(builder, plant)
    diagram = builder.Build()
    diagram.set_name("spherobot_closed_loop")
    return diagram


def _stacked(builder: DiagramBuilder, name: str, ports: dict):
    """A ``Multiplexer`` called ``name`` of ``ports`` (in their order): its output port."""
    stacked = builder.AddNamedSystem(name, Multiplexer([port.size() for port in ports.values()]))
    for i, port in enumerate(ports.values()):
        builder.Connect(port, stacked.get_input_port(i))
    return stacked.get_output_port()


def logged_layout(diagram: Diagram) -> tuple[tuple[str, int], ...]:
    """``(signal, size)`` of each signal a :func:`build_closed_loop` diagram logs, in the order
    its step recorder or ``loop_log`` stacks them (:data:`LOGGED_SIGNALS` whose block has the
    port)."""
    systems = {name: diagram.GetSubsystemByName(name)
               for name in {source for source, _ in LOGGED_SIGNALS.values()}
               if diagram.HasSubsystemNamed(name)}
    return tuple((signal, port.size()) for signal, port in _logged_ports(systems).items())


def _logged_ports(systems: dict[str, System]) -> dict:
    """Signal name -> the output port its logger reads (:data:`LOGGED_SIGNALS`, in that
    order), for the signals whose block has the port."""
    return {signal: systems[name].GetOutputPort(port)
            for signal, (name, port) in LOGGED_SIGNALS.items()
            if name in systems and systems[name].HasOutputPort(port)}


def connect_loop(builder: DiagramBuilder, plant: System, state, *, reference: System | None,
                 task_space: System, angle_mapper: System,
                 actuator_controller: System) -> None:
    """Wire the loop's ports (all systems already added to ``builder``): ``state`` (an output
    port, the plant's or a sensor's) to every block with a ``state`` input, reference →
    task space → mapper (``tilt_vector``) → stage 2 (``alpha_desired``,
    ``alpha_rate_desired`` and, where both blocks have it, ``alpha_acceleration_desired``)
    → plant (``actuation``). A mapper with a state output ``angle_mapper_state``
    (``(α_d, α̇_d)``, the robust mode) feeds the first two through a ``Demultiplexer``
    (subsystem ``"angle_mapper_state_split"``): Drake copies the state, where the mapper's
    Python outputs of the same values would cost a callback each per evaluation. A mapper
    with that state as an input instead (``held_state``, sampled) gets its Drake holder
    (``add_state_holder``: subsystem ``"angle_mapper_state"``), which feeds both.

    With ``reference=None`` the task-space block's ``reference`` input is left open (for the
    caller to export, as ``analysis.linearization.make_analysis_closed_loop`` does)."""
    blocks = (task_space, angle_mapper, actuator_controller)
    for system in (blocks if reference is None else (reference, *blocks)):
        if system.HasInputPort("state"):
            builder.Connect(state, system.GetInputPort("state"))
    if reference is not None:
        builder.Connect(reference.GetOutputPort("reference"),
                        task_space.GetInputPort("reference"))
    builder.Connect(task_space.GetOutputPort("tilt_vector"),
                    angle_mapper.GetInputPort("tilt_vector"))
    ports = [*_SPLIT_OUTPUTS, "alpha_acceleration_desired"]
    mapper_state = signals.ANGLE_MAPPER_STATE
    if angle_mapper.HasInputPort(mapper_state.name):  # a sampled state Drake holds
        mapper_state_port = angle_mapper.add_state_holder(builder)
    elif angle_mapper.HasOutputPort(mapper_state.name):
        mapper_state_port = angle_mapper.GetOutputPort(mapper_state.name)
    else:
        mapper_state_port = None
    if mapper_state_port is not None and all(
            actuator_controller.HasInputPort(port) for port in _SPLIT_OUTPUTS):
        split = builder.AddNamedSystem(_STATE_SPLIT, Demultiplexer(mapper_state.size, 2))
        builder.Connect(mapper_state_port, split.get_input_port())
        for i, port in enumerate(_SPLIT_OUTPUTS):
            builder.Connect(split.get_output_port(i), actuator_controller.GetInputPort(port))
        ports = ports[2:]
    for port in ports:
        if angle_mapper.HasOutputPort(port) and actuator_controller.HasInputPort(port):
            builder.Connect(angle_mapper.GetOutputPort(port),
                            actuator_controller.GetInputPort(port))
    builder.Connect(actuator_controller.GetOutputPort("actuation"),
                    plant.GetInputPort("actuation"))

