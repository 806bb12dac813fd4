"""Linearisation of the closed loop, the inner loop and the plant (issue 4): the diagrams,
the operating points (rest, a commanded tilt, steady rolling) and their linear models, via
``jacobians.linearize_system``; the modes are explained by ``modes.py``."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

from .. import signals
from ..closed_loop import (
    connect_loop,
    controller_with_mode,
    make_actuator_controller,
    make_angle_mapper,
)
from ..control.angle_mapper import actuator_angles_for_tilt
from ..control.gains import second_order_gains
from ..control.task_space import TaskSpaceController
from ..control.tilt import tilt_direction, tilt_for_acceleration
from ..dynamics import STATE_SIZE, StateIndex
from ..params import RobotParams
from ..plant import STATE_NAMES, SphericalRobotPlant
from ..scenarios import ControllerConfig
from .jacobians import linearize_system
from .models import (
    ALPHA_DESIRED_NAMES,
    REFERENCE_NAMES,
    TASK_SPACE_STATE_NAMES,
    TORQUE_NAMES,
    LinearModel,
)
from .modes import explain_actuator_loop_modes, explain_closed_loop_modes


# --------------------------------------------------------------------------------------
# Diagrams
# --------------------------------------------------------------------------------------
def make_analysis_closed_loop(params: RobotParams | None = None,
                              controller: ControllerConfig | None = None) -> Diagram:
    """The closed loop of ``closed_loop.build_closed_loop`` with the reference as an input.

    Same blocks and wiring (plant, ``task_space``, ``angle_mapper``,
    ``actuator_controller``), but no reference source: the task-space block's ``reference``
    input (6: ``[p_ref m, v_ref m/s, a_ref m/s²]``, frame I) is exported as the diagram's
    input ``reference`` and the plant's ``state`` (13) as its output ``state``, so that
    ``Linearize`` gives a B (reference → state derivatives) and a C. Default task-space mode:
    velocity. (``build_closed_loop`` has no hook to export the reference port.)
    """
    params = params if params is not None else RobotParams()
    controller = controller_with_mode(controller, "velocity")
    builder = DiagramBuilder()
    plant = builder.AddNamedSystem("plant", SphericalRobotPlant(params))
    stage1 = builder.AddNamedSystem("task_space",
                                    TaskSpaceController(controller.task_space, params))
    mapper = builder.AddNamedSystem("angle_mapper", make_angle_mapper(params, controller))
    stage2 = builder.AddNamedSystem("actuator_controller",
                                    make_actuator_controller(params, controller))
    state = plant.GetOutputPort("state")
    connect_loop(builder, plant, state, reference=None, task_space=stage1, angle_mapper=mapper,
                 actuator_controller=stage2)
    builder.ExportInput(stage1.GetInputPort("reference"), "reference")
    builder.ExportOutput(state, "state")
    diagram = builder.Build()
    diagram.set_name("spherobot_closed_loop_analysis")
    return diagram


def make_actuator_loop(params: RobotParams | None = None,
                       controller: ControllerConfig | None = None, *,
                       with_logger: bool = False, log_period: float = 0.0) -> Diagram:
    """Inner loop alone: plant + stage-2 block (PFL by default) with ``α_d`` an input.

    Input ``alpha_desired`` (2) [rad]; ``alpha_rate_desired`` is a constant zero source.
    Output ``state`` (13). With ``with_logger`` a ``LogVectorOutput`` named ``state_log``
    records the plant state (``log_period`` [s], 0 = every step).
    """
    params = params if params is not None else RobotParams()
    controller = controller if controller is not None else ControllerConfig()
    builder = DiagramBuilder()
    plant = builder.AddNamedSystem("plant", SphericalRobotPlant(params))
    stage2 = builder.AddNamedSystem("actuator_controller",
                                    make_actuator_controller(params, controller))
    rate = builder.AddNamedSystem("alpha_rate_desired", ConstantVectorSource(np.zeros(2)))
    builder.Connect(rate.get_output_port(), stage2.GetInputPort("alpha_rate_desired"))
    builder.Connect(plant.GetOutputPort("state"), stage2.GetInputPort("state"))
    builder.Connect(stage2.GetOutputPort("actuation"), plant.GetInputPort("actuation"))
    builder.ExportInput(stage2.GetInputPort("alpha_desired"), "alpha_desired")
    builder.ExportOutput(plant.GetOutputPort("state"), "state")
    if with_logger:
        LogVectorOutput(plant.GetOutputPort("state"), builder, log_period).set_name("state_log")
    diagram = builder.Build()
    diagram.set_name("spherobot_actuator_loop")
    return diagram


def _controller_state_names(controller: ControllerConfig) -> tuple[str, ...]:
    config = controller.task_space
    if config.mode != "velocity":
        return ()
    return TASK_SPACE_STATE_NAMES[:4 if config.velocity_derivative_gain > 0.0 else 2]


_MAPPER_STATE_NAMES = signals.ANGLE_MAPPER_STATE.labels


def _rest_state() -> np.ndarray:
    state = np.zeros(STATE_SIZE)
    state[StateIndex.QUATERNION] = [1.0, 0.0, 0.0, 0.0]
    return state


# --------------------------------------------------------------------------------------
# Linearisations
# --------------------------------------------------------------------------------------
def _tilted_rest_state(params: RobotParams, acceleration: np.ndarray,
                       max_tilt: float) -> tuple[np.ndarray, np.ndarray]:
    """Rest state with the pendulum at the tilt that the demand ``acceleration`` asks for
    (eq. 17–18, 20–28), and that tilt ``(β1, β2)``."""
    beta1, _ = tilt_for_acceleration(params, float(np.hypot(*acceleration)), max_tilt)
    beta2 = tilt_direction(float(acceleration[0]), float(acceleration[1]))
    state = _rest_state()
    alpha, _ = actuator_angles_for_tilt(np.eye(3), np.zeros(3), beta1, beta2, np.zeros(2))
    state[StateIndex.ALPHA] = alpha
    return state, np.array([beta1, beta2])


def linearize_closed_loop(params: RobotParams | None = None,
                          controller: ControllerConfig | None = None, *,
                          operating_point: str = "rest",
                          acceleration_demand: Sequence[float] = (0.0, 0.5),
                          rolling_velocity: Sequence[float] = (0.0, 0.3),
                          jacobian: str = "auto") -> LinearModel:
    """Linearise the whole closed loop (plant + eq. 17–19 + eq. 20–28 + eq. 29–33).

    Diagram: :func:`make_analysis_closed_loop` (velocity mode unless ``controller`` says
    otherwise). Input ``u`` = the reference (6, :data:`REFERENCE_NAMES`); output = the plant
    state (13, ``C = [I 0]``, ``D = 0``). States: the plant's 13 (``plant.STATE_NAMES``) and
    the task-space integrator ``ξ`` (2) [m] (and the derivative filter if Kd > 0).

    Operating points:
        ``"rest"``: upright, pendulum down, zero velocity, ``ξ = 0`` and a zero reference: an
            equilibrium (Drake ``Linearize``).
        ``"tilt"``: at rest with the pendulum already at the tilt for a constant acceleration
            demand ``a_ref = acceleration_demand`` [m/s², frame I] (``v_ref = 0``, ``ξ = 0``):
            the robot accelerates, so this is **not** an equilibrium and Drake's
            ``FirstOrderTaylorApproximation`` is used (``f0`` = the acceleration).
        ``"rolling"``: steady rolling at ``rolling_velocity`` [m/s, frame I] with the pendulum
            hanging (:func:`steady_rolling_state`), the joint friction of ``params`` set to
            zero so that zero torque keeps it rolling, ``v_ref`` = that velocity and ``ξ``
            set so that ``a_d = 0``: a steady motion (a relative equilibrium), not an
            equilibrium point, so ``FirstOrderTaylorApproximation``. Along +y the shell rolls
            about its spar axis; along +x about its y axis, the motion that leads to the
            keyhole.

    Args:
        jacobian: ``"auto"`` / ``"autodiff"`` (Drake's AutoDiff result) or
            ``"central_difference"`` (a cross-check).
    """
    params = params if params is not None else RobotParams()
    controller = controller_with_mode(controller, "velocity")
    diagram = make_analysis_closed_loop(params, controller)
    extra = _controller_state_names(controller)
    reference = np.zeros(6)
    if operating_point == "rest":
        plant_state = _rest_state()
        description = "closed loop at rest, pendulum down, zero reference"
    elif operating_point == "tilt":
        demand = np.asarray(acceleration_demand, float)
        if demand.shape != (2,) or not np.all(np.isfinite(demand)) or not np.any(demand):
            raise ValueError(f"acceleration_demand = {acceleration_demand!r} is invalid; "
                             "allowed: 2 finite numbers [m/s^2], not both zero")
        plant_state, beta = _tilted_rest_state(params, demand,
                                               controller.task_space.max_tilt)
        reference[4:6] = demand
        description = (f"closed loop at rest with a constant acceleration demand a_ref = "
                       f"{demand.tolist()} m/s^2 (tilt beta1 = {beta[0]:.4f} rad, beta2 = "
                       f"{beta[1]:.4f} rad), pendulum at that tilt")
    elif operating_point == "rolling":
        velocity = np.asarray(rolling_velocity, float)
        if velocity.shape != (2,) or not np.all(np.isfinite(velocity)):
            raise ValueError(f"rolling_velocity = {rolling_velocity!r} is invalid; allowed: "
                             "2 finite numbers [m/s]")
        params = params.replace(spar_viscous=0.0, pendulum_viscous=0.0, spar_coulomb=0.0,
                                pendulum_coulomb=0.0)
        diagram = make_analysis_closed_loop(params, controller)
        plant_state = steady_rolling_state(params, velocity)
        reference[2:4] = velocity
        description = (f"closed loop rolling steadily at {velocity.tolist()} m/s, pendulum "
                       "hanging, zero joint friction")
    else:
        raise ValueError(f"operating_point = {operating_point!r} is invalid; allowed: "
                         "'rest', 'tilt', 'rolling'")
    x0 = np.concatenate([plant_state, np.zeros(len(extra))])
    if operating_point == "rolling" and controller.task_space.mode == "velocity":
        # I-P: a_d = Kp (b v_ref − v) + Ki ξ = 0 at v = v_ref; a derivative filter's z = v.
        ts = controller.task_space
        ki, kp = second_order_gains(ts.damping_ratio, ts.natural_frequency)
        x0[STATE_SIZE:STATE_SIZE + 2] = kp * (1.0 - ts.velocity_setpoint_weight) * velocity / ki
        if len(extra) == 4:
            x0[STATE_SIZE + 2:STATE_SIZE + 4] = velocity
    if controller.angle_mapper.mode == "robust":
        # The mapper's state (α_d, α̇_d) sits on the plant's (α, α̇): zero pointing error.
        extra = extra + _MAPPER_STATE_NAMES
        x0 = np.concatenate([x0, plant_state[StateIndex.ALPHA],
                             plant_state[StateIndex.ALPHA_DOT]])
    if jacobian == "auto":
        jacobian = "autodiff"
    model = linearize_system(diagram, x0, reference, jacobian=jacobian,
                       state_names=STATE_NAMES + extra, input_names=REFERENCE_NAMES,
                       output_names=STATE_NAMES, description=description)
    explain_closed_loop_modes(model, params, controller)
    return model


def linearize_actuator_loop(params: RobotParams | None = None,
                            controller: ControllerConfig | None = None, *,
                            alpha_desired: Sequence[float] = (0.0, 0.0)) -> LinearModel:
    """Drake ``Linearize`` of the inner loop (:func:`make_actuator_loop`) at rest.

    Input ``α_d`` (2) [rad], output the plant state. The state is the rest state with
    ``α = α_d`` (an equilibrium only for ``α_d = 0``; otherwise the pendulum's offset makes
    the robot roll and ``FirstOrderTaylorApproximation`` is used). With a matched PFL model
    ``α̈ = u`` exactly, the α rows of A are ``[0 I; −Kp2 I −Kd2 I]`` and the α poles are
    the designed ``−ζ₂ωn₂ ± j ωn₂ sqrt(1 − ζ₂²)`` (eq. 33), each pair twice (αD and αP).
    """
    params = params if params is not None else RobotParams()
    controller = controller if controller is not None else ControllerConfig()
    diagram = make_actuator_loop(params, controller)
    x0 = _rest_state()
    x0[StateIndex.ALPHA] = alpha_desired
    model = linearize_system(diagram, x0, np.asarray(alpha_desired, float), jacobian="autodiff",
                       state_names=STATE_NAMES, input_names=ALPHA_DESIRED_NAMES,
                       output_names=STATE_NAMES,
                       description="inner loop: plant + stage 2 with alpha_d as input")
    explain_actuator_loop_modes(model, controller)
    return model


def steady_rolling_state(params: RobotParams, speed: float | Sequence[float] = 0.1
                         ) -> np.ndarray:
    """Steady straight rolling with the pendulum hanging down, upright at the origin.

    ``speed``: a number [m/s] means rolling along +y about the spar axis; a pair ``(v_x,
    v_y)`` [m/s, frame I] any direction. ``ω_S = (−v_y/r, v_x/r, 0)`` in I (no slip, eq. 9)
    and ``α̇ = −(ω_x, ω_y)``: the pendulum does not turn, only the shell (and, for motion along
    x, the spar with it). Along the shell's x or y axis, with zero joint friction and zero
    torque, this motion is steady (a relative equilibrium: the spar spins about a principal
    axis); the state itself moves (position, q, α), so it is not an equilibrium point. A
    diagonal direction is not steady.
    """
    velocity = (np.array([0.0, float(speed)]) if np.ndim(speed) == 0
                else np.asarray(speed, float))
    r = params.radius
    state = _rest_state()
    state[StateIndex.OMEGA] = [-velocity[1] / r, velocity[0] / r, 0.0]
    state[StateIndex.ALPHA_DOT] = [velocity[1] / r, -velocity[0] / r]
    return state


def linearize_plant(params: RobotParams | None = None, *, operating_point: str = "rest",
                    speed: float = 0.1) -> LinearModel:
    """The open-loop plant (input: ``(τ_D, τ_P)`` [N·m], output: the state) linearised.

    ``"rest"``: upright, pendulum down, zero torque: Drake ``Linearize`` (an equilibrium).
    ``"rolling"``: :func:`steady_rolling_state` at ``speed`` [m/s] with the joint friction set
    to zero (so zero torque keeps it rolling): ``FirstOrderTaylorApproximation`` (not an
    equilibrium point; ``f0`` holds ``ẏ``, ``q̇`` and ``α̇_D``).
    """
    params = params if params is not None else RobotParams()
    if operating_point == "rest":
        x0, description = _rest_state(), "open-loop plant at rest, pendulum down"
    elif operating_point == "rolling":
        params = params.replace(spar_viscous=0.0, pendulum_viscous=0.0, spar_coulomb=0.0,
                                pendulum_coulomb=0.0)
        x0 = steady_rolling_state(params, speed)
        description = (f"open-loop plant rolling straight along +y at {speed} m/s, "
                       "zero torque, zero friction")
    else:
        raise ValueError(f"operating_point = {operating_point!r} is invalid; allowed: "
                         "'rest', 'rolling'")
    plant = SphericalRobotPlant(params)
    model = linearize_system(plant, x0, np.zeros(2), jacobian="autodiff", state_names=STATE_NAMES,
                       input_names=TORQUE_NAMES, output_names=STATE_NAMES,
                       description=description)
    return model


