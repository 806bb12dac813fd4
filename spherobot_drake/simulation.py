"""Running the closed loop: ``simulate`` a scenario and return its logs as a
``SimulationResult`` (the diagram itself is built by ``closed_loop.py``).

``simulate`` builds the loop for a scenario, runs it with Drake's ``Simulator`` (integrator
chosen from the robot's time scales, ``integrator_choice.py``, or the caller's
``SimulatorConfig``) under the run monitor,
and collects the loggers. A run that stops early (the monitor, or a non-finite signal anywhere
in the loop: ``validation.NonFiniteSignalError``) keeps its logs up to the stop, with
``completed = False`` and the reason in ``message``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
from pydrake.systems.framework import Diagram, DiagramBuilder, System
from pydrake.trajectories import Trajectory

from . import closed_loop
from .closed_loop import (
    controller_with_mode,
    make_reference,
    stage2_torque_limits,
    task_space_mode_for,
)
from .context_views import hold_context_views
from .control.actuator_loop import TorqueLimits
from .control.state_predictor import predictor_for, resolve_predict_state
from .feasibility import check_scenario
from .integrator_choice import (
    IntegratorChoice,
    advance_watching_rate,
    choose_integrator,
    explicit_config,
    given_integrator,
    watch_statistics,
)
from .monitor import MonitorConfig, RunMonitor
from .outcome import OutcomeConfig, classify_outcome
from .params import RobotParams
from .plants import (
    PlantConfig,
    controller_sample_period,
    make_plant,
    plant_config,
    plant_time_step,
    samples_on_updates,
)
from .run_result import LOG_SCHEMES, SimulationResult, collect_logs, resample_logs
from .scenarios import ControllerConfig, Scenario, named_scenario
from .sensors import NoisySensor, SensorConfig
from .step_log import RECORDER_NAME, records_at_first_stage
from .validation import NonFiniteSignalError

# SimulationResult, collect_logs, resample_logs and LOG_SCHEMES live in run_result.py and
# are re-exported here (their import path before the split).
__all__ = ["simulate", "SimulationResult", "default_simulator_config", "saturation_report",
           "resolve_scenario", "collect_logs", "integrator_for_run", "loop_simulator",
           "resample_logs", "LOG_SCHEMES"]


def default_simulator_config() -> SimulatorConfig:
    """The explicit integrator before any rate is measured: error-controlled RK3, accuracy
    1e-2, max step ``integrator_choice.MAX_STEP`` (0.022 s; ``explicit_config``).
    :func:`simulate` starts from it with the max step of the loop's fastest rate at the
    start, and re-measures that rate during the run (``integrator_choice.
    advance_watching_rate``: 0.55 of RK3's stability bound, at most the cap: 22 ms on the
    paper robot, whose fastest modes are stage 2's 50 1/s); a stiff robot gets ``radau3`` (see
    :mod:`~spherobot_drake.integrator_choice`).

    Accuracy 1e-2 was chosen by ``benchmarks/integrator_accuracy.py``, the max step by
    ``benchmarks/step_limit.py`` and ``benchmarks/speed_table.py`` (README, "Performance"):
    against an RK5 run at accuracy 1e-8 the 60 s circle's path stays within 0.05 mm and every
    metric of the circle and direction runs within 2 %. Runs that sit on the torque and tilt
    limits are less accurate (millimetres); pass a tighter ``SimulatorConfig`` to
    ``simulate`` for studies that need it.
    """
    return explicit_config()


def resolve_scenario(scenario: str | Scenario, duration: float | None = None) -> Scenario:
    """A validated copy of ``scenario`` (a name, see ``scenarios.SCENARIO_NAMES``, or a
    :class:`Scenario`) with ``duration`` [s] instead of its own when given.

    Raises:
        ValueError: an unknown name, another type, or an invalid scenario (naming the field).
    """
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
    """``controller`` with the task-space mode that matches the scenario's reference (when
    it sets none)."""
    return controller_with_mode(controller, task_space_mode_for(scenario.reference))


def simulate(scenario: str | Scenario = "circle", *, duration: float | None = None,
             params: RobotParams | None = None, controller: ControllerConfig | None = None,
             trajectory: Trajectory | None = None,
             simulator_config: SimulatorConfig | None = None,
             log_period: float = 0.02,
             log_scheme: str = "resample",
             progress: Callable[[float, float], None] | None = None,
             monitor: MonitorConfig | None = None,
             add_systems: Callable[[DiagramBuilder, System], None] | None = None,
             realtime_rate: float = 0.0,
             sensor: SensorConfig | None = None,
             predict_state: bool | None = None,
             plant: str | PlantConfig | None = None,
             outcome: OutcomeConfig | None = None,
             fixed_rolling_steps: bool = False) -> SimulationResult:
    """Run a scenario in closed loop and return the logged signals.

    Args:
        scenario: ``"direction"``, ``"circle"`` or a :class:`Scenario`.
        duration: overrides the scenario's duration [s].
        params: plant parameters (defaults if None).
        controller: gains and stage-2 choice. None: with ``params`` given, the gains from the
            robot (:meth:`ControllerConfig.for_robot`, with the sensor's latency if any);
            without, the defaults (or the latency rule when a sensor is given).
        trajectory: a Drake ``Trajectory`` of the 2-D position, for reference = trajectory.
        simulator_config: Drake integrator settings; None: chosen from the robot's time
            scales (:mod:`~spherobot_drake.integrator_choice`: RK3 as in
            :func:`default_simulator_config`, or ``radau3`` for a stiff robot). The choice is
            in ``result.statistics`` (``"integrator"``, ``"integrator_reason"``, ...).
        fixed_rolling_steps: opt-in, with the chosen RK3 only (``simulator_config`` None):
            where the shell rolls fast, run pieces at fixed steps of 0.1 rad of rolling
            (:mod:`~spherobot_drake.fixed_steps`; ``statistics["fixed_step_from"]``). About
            half the evaluations on the desk toy's paper circle (20x), but on other small
            robots' fast circles it can end further from the reference than error control
            alone (README, issue 17), so it is off by default.
        log_period: logging period [s]: the spacing of the result's samples (0: every
            integrator step).
        log_scheme: how the samples are taken (:data:`LOG_SCHEMES`): ``"resample"``
            (default) logs every integrator step and interpolates onto the ``log_period``
            grid (:func:`~spherobot_drake.run_result.resample_logs`), so logging does not
            cut the integrator's steps (24 % fewer evaluations on the circle, README
            "Performance"); the last sample is the last grid point at or before the end of
            the run (a run stopped early ends on the grid point before the stop). The
            samples at every step are taken at each step's first stage where that gives
            the loggers' samples bit for bit (an explicit scheme, a continuous loop, no
            sensor or ``add_systems``: :mod:`~spherobot_drake.step_log`), by loggers at
            every step otherwise (``statistics["step_log"]``).
            ``"periodic"``: Drake's loggers publish every ``log_period``, each publish
            ending a step, so the samples are the integrator's own states (a run stopped
            early also keeps the last published sample). A discrete plant (the contact
            plant) whose time step divides ``log_period`` is logged periodically under
            either scheme: its integrator steps end at the plant's updates anyway, so the
            samples are the same states and the logged outputs are evaluated only at the
            samples, not at every update (``plants.samples_on_updates``;
            ``statistics["log_scheme"]`` says which was used).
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
        outcome: when tracking counts as lost (:class:`~spherobot_drake.outcome.OutcomeConfig`).

    The result carries ``verdict`` (``feasibility.check_scenario`` before the run) and
    ``outcome`` (``outcome.classify_outcome`` after it: ok, tracking lost, diverged, stopped,
    with the reason). A run that lost tracking has ``completed = False``.

    Raises:
        ValueError: an unknown scenario name or inconsistent options (the message lists
            what is valid).
    """
    scenario = resolve_scenario(scenario, duration)
    robot_given = params is not None
    params = params if params is not None else RobotParams()
    if trajectory is not None and scenario.reference != "trajectory":
        raise ValueError(f"a trajectory was given but Scenario.reference = "
                         f"{scenario.reference!r}; set reference='trajectory'")
    try:
        predict_state = resolve_predict_state(predict_state, sensor)
    except ValueError as error:
        raise ValueError(f"simulate: {error}") from None
    if controller is None:
        # No gains: from the robot if one is given, else the latency rule or the defaults.
        controller = ControllerConfig.for_run(params if robot_given else None, sensor=sensor,
                                              predicted=predict_state)
    controller = _controller_for(scenario, controller)
    if log_scheme not in LOG_SCHEMES:
        raise ValueError(f"simulate: log_scheme = {log_scheme!r} is unknown; allowed: "
                         f"{', '.join(LOG_SCHEMES)}")
    plant_system = make_plant(params, plant, TorqueLimits(*params.torque_limits))
    resampled = (log_scheme == "resample" and log_period > 0.0
                 and not samples_on_updates(plant_system, log_period))
    if fixed_rolling_steps and simulator_config is not None:
        raise ValueError("simulate: fixed_rolling_steps = True needs the chosen integrator "
                         "(simulator_config = None); a given SimulatorConfig runs unchanged")
    choice = (given_integrator(simulator_config) if simulator_config is not None
              else integrator_for_run(params, scenario, trajectory, controller, plant))
    if fixed_rolling_steps:
        choice = dataclasses.replace(choice, fixed_rolling_steps=True)
    reference = make_reference(scenario, trajectory)
    # Logged at every step's first stage (step_log.py) where that is the loggers' samples:
    # an explicit scheme and a continuous loop (no sensor's samples, no discrete plant or
    # reference, no caller's blocks).
    first_stage = resampled and records_at_first_stage(
        choice.config, continuous_only=(sensor is None and add_systems is None
                                        and plant_time_step(plant_system) == 0.0
                                        and _continuous(reference)))
    # The controllers' model is on the plant's ground (stage 2: build_closed_loop).
    # A discrete plant samples the predictor's model state with the controllers' states.
    predictor = predictor_for(params, sensor, model_scale=controller.model_scale,
                              predict_state=predict_state, terrain=plant_system.terrain,
                              update_period=controller_sample_period(plant_system))
    # Looked up on closed_loop at call time: a study or test may substitute it there.
    diagram = closed_loop.build_closed_loop(
        params, reference=reference, controller=controller,
        log_period=0.0 if resampled else log_period, add_systems=add_systems,
        sensor=NoisySensor(sensor) if sensor is not None else None,
        state_predictor=predictor, plant=plant_system, step_recorder=first_stage,
        single_logger=True)
    simulator = Simulator(diagram)
    ApplySimulatorConfig(choice.config, simulator)
    simulator.set_target_realtime_rate(realtime_rate)
    context = simulator.get_mutable_context()
    plant = _set_initial_state(diagram, context, scenario)
    recorder = None
    if first_stage:
        if not context.has_only_continuous_state():
            raise RuntimeError("simulate: the loop logged at first stages has discrete or "
                               "abstract state (step_log.records_at_first_stage)")
        recorder = diagram.GetSubsystemByName(RECORDER_NAME)
        recorder.start(diagram, context)
    run_monitor = RunMonitor(plant, monitor, duration=scenario.duration, progress=progress,
                             recorder=recorder)
    simulator.set_monitor(run_monitor)
    completed, message = True, ""
    initial_updates = 0
    rate_watch = {}
    # One Python wrapper of each subcontext, state vector and output value for the whole
    # run, not one per call into a block (context_views.py): the same run, fewer instructions.
    views = hold_context_views(diagram, context)
    try:
        simulator.Initialize()
        initial_updates = simulator.get_num_discrete_updates()
        run_monitor.restart_clock()
        # The run monitor is Python and runs at every step, where Python handles Ctrl-C:
        # pydrake's own check a step is not needed (tests/test_simulation_interrupt.py).
        status, rate_watch = advance_watching_rate(
            simulator, diagram, choice, scenario.duration,
            piece_end=recorder.take_now if recorder is not None else None,
            interruptible=False)
        if recorder is not None:
            recorder.take_now()  # the run's last state (as the loggers' last publish)
        if status.reason() == status.ReturnReason.kReachedTerminationCondition:
            completed, message = False, run_monitor.reason or status.FormatMessage()
    except RuntimeError as error:  # a NonFiniteSignalError, or Drake's wrapping of one
        if not isinstance(error, NonFiniteSignalError) and "non-finite" not in str(error):
            raise
        completed, message = False, str(error)
    finally:
        views.release()
    result = collect_logs(diagram, simulator, params, scenario.name, completed, message,
                          resample_period=log_period if resampled else 0.0)
    result.statistics.update(choice.statistics())
    result.statistics["rate_watch"] = rate_watch
    result.statistics.update(watch_statistics(choice, rate_watch))
    # Chosen to follow the rate, but the run's own loop may not allow it (a sensor, a viewer).
    result.statistics["max_step_follows_rate"] = bool(rate_watch) and not rate_watch["note"]
    if rate_watch.get("max_steps"):
        result.statistics["max_step_size_final"] = rate_watch["max_steps"][-1]
    result.statistics["log_scheme"] = "resample" if resampled else "periodic"
    # How the samples were taken: the loggers' publishes or the first stages (step_log.py),
    # with the samples computed apart (zero unless a first stage was not at a step's end).
    result.statistics["step_log"] = "first stage" if recorder is not None else "loggers"
    result.statistics["step_log_fallbacks"] = recorder.fallbacks if recorder is not None else 0
    # A discrete plant's steps (MultibodyPlant's step is an unrestricted update in drake
    # 1.51), not counting initialisation events.
    result.statistics["plant_time_step"] = plant_time_step(plant)
    result.statistics["discrete_updates"] = simulator.get_num_discrete_updates()
    result.statistics["unrestricted_updates"] = simulator.get_num_unrestricted_updates()
    result.statistics["plant_updates"] = (
        simulator.get_num_discrete_updates() - initial_updates
        if result.statistics["plant_time_step"] > 0.0 else 0)
    result.gimbal_lock_time = run_monitor.gimbal_lock_time
    result.keyhole_pass_times = list(run_monitor.keyhole.times)
    result.saturation = saturation_report(result, controller, params)
    result.verdict = check_scenario(params, scenario, controller, trajectory=trajectory)
    result.outcome = classify_outcome(
        result, completed=completed, message=message,
        torque_limits=stage2_torque_limits(params, controller),
        max_tilt=controller.task_space.max_tilt, mode=controller.task_space.mode,
        config=outcome)
    # A run that lost tracking reached the end but did not do its job: not "completed".
    if result.outcome.status == "tracking lost":
        result.completed, result.message = False, f"tracking lost {result.outcome.reason}"
    return result


def _continuous(system: System) -> bool:
    """Whether ``system`` has no discrete or abstract state."""
    context = system.CreateDefaultContext()
    return context.is_stateless() or context.has_only_continuous_state()


def _set_initial_state(diagram: Diagram, context, scenario: Scenario) -> System:
    """Put the scenario's initial state (if any) into the plant of ``diagram``; return the
    plant."""
    plant = diagram.GetSubsystemByName("plant")
    if scenario.initial.gamma:
        gamma_dot = scenario.initial.gamma_dot or [0.0] * 7
        plant.set_state_from_gamma(plant.GetMyMutableContextFromRoot(context),
                                   scenario.initial.gamma, gamma_dot)
    return plant


def integrator_for_run(params: RobotParams, scenario: Scenario,
                       trajectory: Trajectory | None, controller: ControllerConfig,
                       plant: str | PlantConfig | None = None) -> IntegratorChoice:
    """:func:`~spherobot_drake.integrator_choice.choose_integrator` for a run's loop (built
    without loggers and sensors) at its initial state, after the initialisation events.
    ``controller`` must have its task-space mode set (``closed_loop.controller_with_mode``).
    The contact plant steps itself (discrete, ``time_step``): its loop keeps the explicit
    default (for a sensor's predictor, or the controllers when ``sample_controllers`` is
    off)."""
    config = plant_config(plant)
    if config.kind == "contact":
        carried = ("the continuous states left (the controllers' are sampled at the "
                   "plant's step)" if config.contact.sample_controllers
                   else "the controllers' continuous states")
        return IntegratorChoice(explicit_config(), math.nan, math.nan,
                                f"explicit RK3 for {carried}: the contact plant is "
                                f"discrete (time step {config.contact.time_step:g} s)")
    diagram, simulator, plant_system = loop_simulator(params, scenario, trajectory,
                                                      controller, config)
    simulator.Initialize()
    context = simulator.get_context()
    plant_state = plant_system.GetMyContextFromRoot(context).get_continuous_state_vector()
    return choose_integrator(diagram, context, params, plant_state.CopyToVector())


def loop_simulator(params: RobotParams, scenario: Scenario, trajectory: Trajectory | None,
                   controller: ControllerConfig, plant: str | PlantConfig | None = None
                   ) -> tuple[Diagram, Simulator, System]:
    """``(diagram, simulator, plant)``: a run's loop without loggers and sensors in a
    ``Simulator`` (Drake's default integrator, not initialised) at the scenario's initial
    state. ``controller`` must have its task-space mode set
    (``closed_loop.controller_with_mode``)."""
    diagram = closed_loop.build_closed_loop(
        params, reference=make_reference(scenario, trajectory), controller=controller,
        with_loggers=False,
        plant=make_plant(params, plant_config(plant), TorqueLimits(*params.torque_limits)))
    simulator = Simulator(diagram)
    return diagram, simulator, _set_initial_state(diagram, simulator.get_mutable_context(),
                                                  scenario)


def saturation_report(result: SimulationResult, controller: ControllerConfig,
                      params: RobotParams | None = None) -> dict[str, float]:
    """Time [s] each limit was active: ``"tilt"`` (β1 at ``max_tilt``), ``"tau_D"``,
    ``"tau_P"`` (torque at stage 2's limit, ``closed_loop.stage2_torque_limits`` of
    ``params``, the defaults if None). Sample-based: each sample counts for the time to the
    next one; the samples are the integrator's steps when the run was logged at every step
    and resampled (``result.step_samples``: interpolating onto the grid would put samples
    just short of a limit where it is reached or left), else the logged samples."""
    limits = stage2_torque_limits(params if params is not None else RobotParams(), controller)
    samples = result.step_samples if result.step_samples is not None else {
        "t": result.t, "beta": result.beta, "torque": result.torque}
    t, beta, torque = samples["t"], samples["beta"], samples["torque"]
    weights = np.diff(t, append=t[-1]) if len(t) else np.zeros(0)
    hit = {"tilt": beta[:, 0] >= controller.task_space.max_tilt * (1 - 1e-9),
           "tau_D": np.abs(torque[:, 0]) >= limits[0] * (1 - 1e-9),
           "tau_P": np.abs(torque[:, 1]) >= limits[1] * (1 - 1e-9)}
    return {name: float(weights[mask].sum()) for name, mask in hit.items()}
