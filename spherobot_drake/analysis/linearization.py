"""Linearisation of the closed loop, the inner loop and the plant with Drake's tools, with
mode labels and explanations (issue 4)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder, InputPortSelection
from pydrake.systems.primitives import (
    ConstantVectorSource,
    FirstOrderTaylorApproximation,
    Linearize,
    LogVectorOutput,
)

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
from ..dynamics import QUATERNION_STABILISATION, STATE_SIZE, StateIndex
from ..params import RobotParams
from ..plant import STATE_NAMES, SphericalRobotPlant
from ..scenarios import ControllerConfig
from .models import (
    ALPHA_DESIRED_NAMES,
    DIFFERENCE_STEP,
    REFERENCE_NAMES,
    TASK_SPACE_STATE_NAMES,
    TORQUE_NAMES,
    LinearModel,
    Mode,
)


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
# Jacobians
# --------------------------------------------------------------------------------------
def _derivatives(system, x: np.ndarray, u: np.ndarray | None) -> np.ndarray:
    context = system.CreateDefaultContext()
    context.SetContinuousState(x)
    if u is not None:
        system.get_input_port(0).FixValue(context, u)
    return system.EvalTimeDerivatives(context).CopyToVector()


def _central_difference(system, x0: np.ndarray, u0: np.ndarray | None,
                        h: float = DIFFERENCE_STEP) -> tuple[np.ndarray, np.ndarray]:
    """``(∂ẋ/∂x, ∂ẋ/∂u)`` of a float Drake system by central differences (step ``h``)."""
    def column(f, z, i):
        e = np.zeros_like(z)
        e[i] = h
        return (f(z + e) - f(z - e)) / (2.0 * h)
    A = np.column_stack([column(lambda z: _derivatives(system, z, u0), x0, i)
                         for i in range(len(x0))])
    if u0 is None:
        return A, np.zeros((len(x0), 0))
    B = np.column_stack([column(lambda v: _derivatives(system, x0, v), u0, i)
                         for i in range(len(u0))])
    return A, B


def _linearize(system, x0: np.ndarray, u0: np.ndarray | None, *, jacobian: str,
               state_names, input_names, output_names, description: str) -> LinearModel:
    """Drake ``Linearize`` (equilibrium) or ``FirstOrderTaylorApproximation`` (otherwise),
    or central differences of the same diagram (``jacobian="central_difference"``)."""
    context = system.CreateDefaultContext()
    context.SetContinuousState(x0)
    if u0 is not None:
        system.get_input_port(0).FixValue(context, u0)
    f0 = system.EvalTimeDerivatives(context).CopyToVector()
    scale = max(1.0, float(np.max(np.abs(x0))))
    is_equilibrium = bool(np.max(np.abs(f0)) <= 1e-10 * scale)
    selection = {} if u0 is not None else {"input_port_index": InputPortSelection.kNoInput}
    if is_equilibrium:
        drake_model = Linearize(system, context, equilibrium_check_tolerance=1e-8, **selection)
        method = "Drake Linearize (AutoDiffXd)"
    else:
        drake_model = FirstOrderTaylorApproximation(system, context, **selection)
        method = "Drake FirstOrderTaylorApproximation (AutoDiffXd; not an equilibrium)"
    A, B = drake_model.A(), drake_model.B()
    C, D = drake_model.C(), drake_model.D()
    autodiff_A = None
    if jacobian == "central_difference":
        autodiff_A = A
        A, B = _central_difference(system, x0, u0)
        method = ("central differences of the Drake diagram (h = 1e-6), "
                  + ("an equilibrium" if is_equilibrium else "not an equilibrium")
                  + "; Drake's AutoDiff A kept as autodiff_A")
    elif jacobian != "autodiff":
        raise ValueError(f"jacobian = {jacobian!r} is invalid; allowed: 'auto', 'autodiff', "
                         "'central_difference'")
    if B.size == 0:
        B = np.zeros((len(x0), 0))
    model = LinearModel(A=A, B=B, C=C, D=D, x0=np.array(x0), u0=np.array(
        u0 if u0 is not None else []), f0=f0, state_names=tuple(state_names),
        input_names=tuple(input_names), output_names=tuple(output_names), method=method,
        is_equilibrium=is_equilibrium, autodiff_A=autodiff_A, description=description)
    model.modes = label_modes(A, model.state_names)
    return model


def label_modes(A: np.ndarray, state_names: Sequence[str], threshold: float = 0.2
                ) -> list[Mode]:
    """Eigenvalues of ``A`` with the states their eigenvectors move.

    An entry counts when ``|v_i| >= threshold · max |v|`` (eigenvector magnitudes in the
    states' SI units; angles and rates are O(1) so this is meaningful for this robot).
    Sorted by real part, then imaginary part; complex pairs appear twice (conjugates).
    """
    values, vectors = np.linalg.eig(A)
    order = np.lexsort((values.imag, values.real))
    modes = []
    for k in order:
        magnitude = np.abs(vectors[:, k])
        magnitude = magnitude / magnitude.max()
        idx = [i for i in np.argsort(-magnitude) if magnitude[i] >= threshold]
        modes.append(Mode(complex(values[k]), [(state_names[i], float(magnitude[i]))
                                               for i in idx]))
    return modes


# --------------------------------------------------------------------------------------
# Linearisations
# --------------------------------------------------------------------------------------
def designed_poles(damping_ratio: float, natural_frequency: float) -> np.ndarray:
    """``−ζωn ± j ωn sqrt(1 − ζ²)`` (real pair for ζ ≥ 1) [1/s]: roots of s² + 2ζωn s + ωn²."""
    z, w = damping_ratio, natural_frequency
    root = complex(z * z - 1.0) ** 0.5
    return np.array([-z * w - w * root, -z * w + w * root])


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
    model = _linearize(diagram, x0, reference, jacobian=jacobian,
                       state_names=STATE_NAMES + extra, input_names=REFERENCE_NAMES,
                       output_names=STATE_NAMES, description=description)
    _explain_closed_loop(model, params, controller)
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
    model = _linearize(diagram, x0, np.asarray(alpha_desired, float), jacobian="autodiff",
                       state_names=STATE_NAMES, input_names=ALPHA_DESIRED_NAMES,
                       output_names=STATE_NAMES,
                       description="inner loop: plant + stage 2 with alpha_d as input")
    _explain_actuator_loop(model, controller)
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
    model = _linearize(plant, x0, np.zeros(2), jacobian="autodiff", state_names=STATE_NAMES,
                       input_names=TORQUE_NAMES, output_names=STATE_NAMES,
                       description=description)
    return model


# --------------------------------------------------------------------------------------
# Mode explanations
# --------------------------------------------------------------------------------------
def _is(mode: Mode, *prefixes: str) -> bool:
    return any(mode.states[0].startswith(p) for p in prefixes) if mode.states else False


def _common_explanations(mode: Mode, tol: float) -> str:
    lam = mode.eigenvalue
    if abs(lam + 2.0 * QUATERNION_STABILISATION) < 1e-6 and _is(mode, "qw"):
        return ("quaternion norm direction: -2k from the stabilisation -k(|q|^2-1)q, "
                f"k = {QUATERNION_STABILISATION} 1/s (4 numbers for 3 DOF; no physics)")
    if abs(lam) < tol:
        names = set(n.split(" ")[0] for n in mode.states)
        if names & {"qz", "omega_z"} and not names & {"x", "y", "qx", "qy"}:
            return ("heading psi (yaw about the vertical): free, nothing acts on it at rest "
                    "(both actuator axes horizontal, no ground torque about the vertical); "
                    "yaw angle and yaw rate form a double zero (Jordan block)")
        if names & {"x", "y"}:
            return ("free position x, y: velocity mode has no position feedback, and "
                    "position minus r times the shell's rolling angle is a constant of the "
                    "linear model")
        if names & {"qx", "qy"}:
            return ("shell rolling angle with the pendulum's absolute attitude fixed: the "
                    "shell is a uniform sphere, gravity and the controller see only the "
                    "pendulum's attitude, so the shell's own angle is free")
        return "zero mode"
    return ""


def _explain_closed_loop(model: LinearModel, params: RobotParams,
                         controller: ControllerConfig) -> None:
    tol = 1e-5
    config = controller.task_space
    for mode in model.modes:
        text = _common_explanations(mode, tol)
        if not text:
            lam = mode.eigenvalue
            if abs(lam) < 0.5 and _is(mode, "qz", "omega_z"):
                text = ("heading coupled to the commanded tilt (slow; a Taylor model along an "
                        "accelerating motion, so not a stability statement)")
            elif abs(lam) < 10.0:
                designed = -config.damping_ratio * config.natural_frequency
                text = (f"outer (velocity) loop, designed -zeta wn = {designed:g} "
                        f"(wn = {config.natural_frequency:g} rad/s, I-P); moved by the finite "
                        "inner-loop bandwidth")
            else:
                zeta = -lam.real / abs(lam)
                text = (f"pendulum-attitude loop (PFL alpha loop closed through the angle "
                        f"mapper and the shell): |s| = {abs(lam):.2f} rad/s, zeta = "
                        f"{zeta:.3f}; designed {controller.pfl.natural_frequency:g} rad/s, "
                        f"zeta2 = {controller.pfl.damping_ratio:g}")
        mode.explanation = text


def _explain_actuator_loop(model: LinearModel, controller: ControllerConfig) -> None:
    poles = designed_poles(controller.pfl.damping_ratio, controller.pfl.natural_frequency)
    scale = controller.pfl.natural_frequency
    for mode in model.modes:
        text = _common_explanations(mode, 1e-6)
        lam = mode.eigenvalue
        if not text:
            distance = np.min(np.abs(poles - lam))
            if distance < 1e-3 * scale:
                text = (f"designed alpha-loop pole (distance {distance:.2e} 1/s), "
                        "alpha_ddot = u exactly (PFL, matched model)")
            elif abs(lam.real) < 1e-6 * scale:
                text = ("rocking of the robot with the pendulum locked to the shell (alpha "
                        "held): an undamped rolling pendulum (no rolling friction)")
        mode.explanation = text
