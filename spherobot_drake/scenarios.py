"""Scenarios: what the robot is asked to do, as YAML-friendly dataclasses.

The named scenarios ship as package data, ``spherobot_drake/data/scenarios.yaml`` (read by the
project's one YAML loader). The two first reproduce the paper's simulations (Sec. IV):

* ``"direction"``: from rest, a step command of 0.15 m/s in x and in y (Fig. 4);
* ``"circle"``: a 2 m circle at 0.05 Hz, the robot starting at rest at the origin (Figs. 5–7).
  The circle passes through the origin (centre (−2, 0) m), counter-clockwise, so the reference
  starts where the robot is, heading along +y. That direction makes the shell roll about its
  own x axis (the spar axis), the posture that keeps the mechanism far from gimbal lock
  (MODEL.md, "Gimbal lock of the mechanism").

A third, ``"gimbal_lock"``, is the worst case of MODEL.md: from rest, 0.15 m/s straight along
the shell's x axis (= inertial x at the start). The shell rolls about its y axis, so the spar
axis turns vertical after ``r·π/2 ≈ 0.31 m`` and ``α_P`` reaches ``±π/2``. Use it with the
monitor (``MonitorConfig.stop_at_gimbal_lock``) or the gimbal guard
(``TaskSpaceConfig.gimbal_guard_gain``).
"""

import copy
import dataclasses
import functools

from .control.gains import DEFAULT_SEPARATION, gains_for_latency
from .control.pfl import PflConfig
from .control.pointing import AngleMapperConfig
from .control.robot_gains import (
    DEFAULT_DESIGN_STEP,
    inverse_response_gains,
    nominal_outer_gains,
    torque_limited_stage2_frequency,
)
from .control.servo import ServoConfig
from .control.task_space import TaskSpaceConfig
from .validation import require_finite_vector, require_positive_finite
from .yaml_loader import load_typed, package_data

__all__ = ["Scenario", "CircleSpec", "InitialState", "ControllerConfig", "SCENARIO_NAMES",
           "named_scenario", "ScenarioFile", "REFERENCE_KINDS", "STAGE2_KINDS"]

REFERENCE_KINDS = ("velocity", "circle", "waypoints", "trajectory")
STAGE2_KINDS = ("pfl", "servo")


@dataclasses.dataclass
class CircleSpec:
    """Circle reference: ``p = centre + radius (cos(2π f t + phase), sin(2π f t + phase))``.

    radius [m] > 0, frequency f [Hz] > 0, centre [m] (inertial frame), phase [rad].
    """

    radius: float = 2.0
    frequency: float = 0.05
    centre: list[float] = dataclasses.field(default_factory=lambda: [-2.0, 0.0])
    phase: float = 0.0


@dataclasses.dataclass
class InitialState:
    """Initial condition in the paper's coordinates (eq. 1): γ (7) and γ̇ (7), SI units.

    Empty lists mean "at rest at the origin, upright, pendulum hanging down". ``gamma_dot``
    must satisfy the rolling constraint (ẋ = r ω_y, ẏ = −r ω_x).
    """

    gamma: list[float] = dataclasses.field(default_factory=list)
    gamma_dot: list[float] = dataclasses.field(default_factory=list)


@dataclasses.dataclass
class ControllerConfig:
    """Gains of both controller stages and the stage-2 choice.

    Fields:
        task_space: stage 1 (its ``mode`` is set from the scenario's reference when empty).
        angle_mapper: the β → α stage (``"robust"`` by default, ``"paper"`` for eq. 27–28).
        stage2: ``"pfl"`` (exact partial feedback linearisation) or ``"servo"`` (PD).
        pfl, servo: the two stage-2 configurations.
        model_scale: the PFL block's model is the plant's parameters with every mass and
            inertia times this factor (1.0 = matched model; 1.2 = 20 % mismatch).
    """

    task_space: TaskSpaceConfig = dataclasses.field(
        default_factory=lambda: TaskSpaceConfig(mode=""))
    angle_mapper: AngleMapperConfig = dataclasses.field(default_factory=AngleMapperConfig)
    stage2: str = "pfl"
    pfl: PflConfig = dataclasses.field(default_factory=PflConfig)
    servo: ServoConfig = dataclasses.field(default_factory=ServoConfig)
    model_scale: float = 1.0

    @classmethod
    def for_latency(cls, sample_period: float, delay: float, *, predicted: bool = False,
                    base: "ControllerConfig | None" = None,
                    max_stage2_frequency: float | None = None) -> "ControllerConfig":
        """``base`` (defaults if None) with both stages' bandwidths from the latency rule.

        :func:`~spherobot_drake.control.gains.gains_for_latency` (SIMC: crossover 1/(2θ),
        θ = delay + sample_period/2 [s]) sets the PFL's ωn₂ and the task-space ωn₁ (kept
        5× slower), never above ``base``'s own values; the servo's ωn is capped the same way.
        The angle mapper's gains are kept (README "Through the keyhole": scaling them down
        with ωn₂ was measured to cost tracking at every latency).
        ``max_stage2_frequency`` [rad/s] adds another bound on ωn₂ (e.g. from the torque
        limits). ``predicted``: a state predictor compensates the delay (θ = sample_period/2).
        """
        config = dataclasses.replace(base) if base is not None else cls()
        stage2_max = config.pfl.natural_frequency
        if max_stage2_frequency is not None:
            stage2_max = min(stage2_max, max_stage2_frequency)
        rule = gains_for_latency(sample_period, delay, predicted=predicted,
                                 damping_ratio=config.pfl.damping_ratio,
                                 max_stage2_frequency=stage2_max,
                                 max_stage1_frequency=config.task_space.natural_frequency)
        servo = gains_for_latency(sample_period, delay, predicted=predicted,
                                  damping_ratio=config.servo.damping_ratio,
                                  max_stage2_frequency=min(stage2_max,
                                                           config.servo.natural_frequency))
        config.pfl = dataclasses.replace(config.pfl,
                                         natural_frequency=rule.stage2_natural_frequency)
        config.servo = dataclasses.replace(config.servo,
                                           natural_frequency=servo.stage2_natural_frequency)
        stage1 = rule if config.stage2 == "pfl" else servo
        config.task_space = dataclasses.replace(
            config.task_space, natural_frequency=min(config.task_space.natural_frequency,
                                                     stage1.stage1_natural_frequency))
        return config

    @property
    def stage2_natural_frequency(self) -> float:
        """ωn₂ [rad/s] of the stage 2 in use (``pfl`` or ``servo``)."""
        return self.servo.natural_frequency if self.stage2 == "servo" \
            else self.pfl.natural_frequency

    @classmethod
    def for_run(cls, params=None, *, sensor=None,
                predicted: bool = False) -> "ControllerConfig":
        """The gains of a run whose caller gives none (``simulate`` and the CLI both use it).

        A robot given (``params``, a ``RobotParams``): :meth:`for_robot`, with the sensor's
        sampling period and delay [s] when there is a ``sensor`` (a ``SensorConfig``); only a
        sensor: :meth:`for_latency` on the defaults; neither: the defaults.
        ``predicted``: a state predictor compensates the sensor's delay.
        """
        latency = {} if sensor is None else dict(
            sample_period=sensor.validate().sample_period, delay=sensor.delay,
            predicted=predicted)
        if params is not None:
            return cls.for_robot(params, **latency)
        if sensor is not None:
            return cls.for_latency(**latency)
        return cls()

    @classmethod
    def for_robot(cls, params, *, sample_period: float | None = None, delay: float = 0.0,
                  predicted: bool = False, base: "ControllerConfig | None" = None,
                  design_step: float = DEFAULT_DESIGN_STEP) -> "ControllerConfig":
        """Gains from the robot (README, "Gains from the robot"; ``control/robot_gains.py``).

        The maximum tilt from the holding torque, the stage-2 bandwidth bounded by the torque
        left after holding (a step of ``design_step`` [rad] at ωn₂ needs ``S ωn₂² Δα``) and,
        when a ``sample_period`` [s] is given, by the latency rule of :meth:`for_latency`
        (``delay`` [s], ``predicted``), stage 1 five times slower; then stage 1 and the
        mapper's ``K_e`` bounded by the robot's inverse response
        (``robot_gains.inverse_response_gains``: gain margin 2 on the shell's reaction to
        the pendulum); none above ``base``'s values. Without a ``base``, the defaults with
        stage 1's ωn₁ and the mapper's K_e transported to the robot's time scale
        (``robot_gains.nominal_outer_gains``: times ``max(1, sqrt((g/9.81)(0.2 m/r)))``, rule
        step 0; the paper robot keeps 2 rad/s and 15 1/s). The servo's gains
        use the robot's actuator inertia. This is what ``simulate`` and the CLI use when a
        robot is given without gains.
        """
        bound = torque_limited_stage2_frequency(params, design_step=design_step)
        config = dataclasses.replace(base) if base is not None else cls()
        if base is None:
            # Rule step 0 (robot_gains): the nominal outer gains at the robot's time scale.
            stage1, error_gain = nominal_outer_gains(
                params, config.task_space.natural_frequency, config.angle_mapper.error_gain,
                config.angle_mapper.rate_gain, config.angle_mapper.rate_feed_forward)
            config.task_space = dataclasses.replace(config.task_space,
                                                    natural_frequency=stage1)
            config.angle_mapper = dataclasses.replace(config.angle_mapper,
                                                      error_gain=error_gain)
        config.task_space = dataclasses.replace(
            config.task_space, max_tilt=min(config.task_space.max_tilt, bound.max_tilt))
        config.servo = dataclasses.replace(config.servo, nominal_inertia=bound.actuator_inertia)
        if sample_period is not None:
            config = cls.for_latency(sample_period, delay, predicted=predicted, base=config,
                                     max_stage2_frequency=bound.stage2_frequency_bound)
        else:
            stage2 = min(config.pfl.natural_frequency, bound.stage2_frequency_bound)
            servo = min(config.servo.natural_frequency, bound.stage2_frequency_bound)
            config.pfl = dataclasses.replace(config.pfl, natural_frequency=stage2)
            config.servo = dataclasses.replace(config.servo, natural_frequency=servo)
            inner = stage2 if config.stage2 == "pfl" else servo
            config.task_space = dataclasses.replace(
                config.task_space, natural_frequency=min(config.task_space.natural_frequency,
                                                         inner / DEFAULT_SEPARATION))
        # Rule step 4 (robot_gains): stage 1 and the mapper's K_e against the inverse response.
        stage1, error_gain = inverse_response_gains(params, config)
        config.task_space = dataclasses.replace(config.task_space, natural_frequency=stage1)
        config.angle_mapper = dataclasses.replace(config.angle_mapper, error_gain=error_gain)
        return config


@dataclasses.dataclass
class Scenario:
    """A complete run: the reference, the initial state and the duration.

    Fields:
        name: a label for outputs.
        reference: ``"velocity"``, ``"circle"``, ``"waypoints"`` or ``"trajectory"`` (the last
            only from Python: pass a Drake ``Trajectory`` of the 2-D position to ``simulate``).
        velocity: commanded velocity [m/s], inertial frame (reference = velocity).
        velocity_start_time: time of the velocity step [s].
        circle: the circle (reference = circle).
        waypoints: list of (x, y) targets [m] for set-point control (reference = waypoints).
        waypoint_tolerance: distance at which a waypoint counts as reached [m].
        initial: initial state.
        duration: simulated time [s].
    """

    name: str = "custom"
    reference: str = "velocity"
    velocity: list[float] = dataclasses.field(default_factory=lambda: [0.15, 0.15])
    velocity_start_time: float = 0.0
    circle: CircleSpec = dataclasses.field(default_factory=CircleSpec)
    waypoints: list[list[float]] = dataclasses.field(default_factory=list)
    waypoint_tolerance: float = 0.05
    initial: InitialState = dataclasses.field(default_factory=InitialState)
    duration: float = 20.0

    def validate(self) -> "Scenario":
        """Check the fields; raise ``ValueError`` naming the bad one and what is allowed."""
        if self.reference not in REFERENCE_KINDS:
            raise ValueError(f"Scenario.reference = {self.reference!r} is unknown; allowed: "
                             f"{', '.join(REFERENCE_KINDS)}")
        require_positive_finite("Scenario.duration", self.duration)
        require_finite_vector("Scenario.velocity", self.velocity, 2)
        require_positive_finite("Scenario.velocity_start_time", self.velocity_start_time,
                                allow_zero=True)
        require_positive_finite("Scenario.circle.radius", self.circle.radius)
        require_positive_finite("Scenario.circle.frequency", self.circle.frequency)
        require_finite_vector("Scenario.circle.centre", self.circle.centre, 2)
        require_finite_vector("Scenario.circle.phase", [self.circle.phase], 1)
        if self.reference == "waypoints":
            if len(self.waypoints) == 0:
                raise ValueError("Scenario.waypoints is empty; reference 'waypoints' needs at "
                                 "least one (x, y) point [m]")
            for i, point in enumerate(self.waypoints):
                require_finite_vector(f"Scenario.waypoints[{i}]", point, 2)
        require_positive_finite("Scenario.waypoint_tolerance", self.waypoint_tolerance)
        for name in ("gamma", "gamma_dot"):
            value = getattr(self.initial, name)
            if len(value) not in (0, 7):
                raise ValueError(f"Scenario.initial.{name} has {len(value)} entries; allowed: "
                                 "0 (default) or 7 [x, y, phi, theta, psi, alpha_D, alpha_P]")
            if value:
                require_finite_vector(f"Scenario.initial.{name}", value, 7)
        return self


@dataclasses.dataclass
class ScenarioFile:
    """Schema of ``data/scenarios.yaml``: scenario name -> :class:`Scenario`."""

    scenarios: dict[str, Scenario] = dataclasses.field(default_factory=dict)


@functools.cache
def _named() -> dict[str, Scenario]:
    """The packaged named scenarios, in file order (loaded once; copies are handed out)."""
    loaded = load_typed(ScenarioFile, filename=package_data("scenarios.yaml")).scenarios
    return {name: scenario.validate() for name, scenario in loaded.items()}


SCENARIO_NAMES = tuple(_named())


def named_scenario(name: str) -> Scenario:
    """A fresh copy of a packaged scenario (``data/scenarios.yaml``): ``"direction"``
    (Fig. 4), ``"circle"`` (Figs. 5–7) or ``"gimbal_lock"`` (the mechanism's worst case).

    Raises:
        ValueError: an unknown name; the message lists the valid ones.
    """
    try:
        return copy.deepcopy(_named()[name])
    except (KeyError, TypeError):
        raise ValueError(f"unknown scenario {name!r}; valid names: "
                         f"{', '.join(SCENARIO_NAMES)}") from None
