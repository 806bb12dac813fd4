"""Linear analysis and step responses of the robot and its cascaded controller.

What is here (issue 4):

* :func:`linearize_closed_loop`: Drake's ``Linearize`` / ``FirstOrderTaylorApproximation`` of
  the whole closed loop (plant, task-space controller eq. 17–19, angle mapper eq. 20–28, PFL
  eq. 29–33) at rest or with a tilt commanded; eigenvalues with each mode labelled by the
  states it moves.
* :func:`linearize_actuator_loop`: the inner loop alone (plant + PFL, ``α_d`` an input); with
  a matched model its α poles are exactly ``−ζ₂ωn₂ ± j ωn₂ sqrt(1 − ζ₂²)``.
* :func:`linearize_plant` and :func:`controllability`: the open-loop plant (input: the two
  torques) about rest and about steady straight rolling; rank and uncontrollable directions.
* :func:`alpha_step`, :func:`velocity_step`: nonlinear step responses simulated with Drake's
  ``Simulator`` and loggers, against the linear model (Drake ``LinearSystem`` in a Simulator)
  and the second-order formulas (:func:`step_metrics`, :func:`second_order_step_metrics`).
* :func:`write_analysis_report`: figures and a markdown report (``spherobot analyze``).

**Jacobians come from Drake's AutoDiff** (``Linearize`` at equilibria,
``FirstOrderTaylorApproximation`` elsewhere). This works at rest because the task-space block
feeds the mapper a Cartesian tilt vector ``β1 â`` (``tilt.tilt_vector_for_acceleration``),
which is smooth through zero demand; the polar pair ``(β1, β2)`` has no derivative there.
Central differences of the same diagram (``jacobian="central_difference"``) remain as an
independent cross-check (tests: they agree to ~1e-8).
"""

from __future__ import annotations

import dataclasses
import math
import pathlib
from typing import Sequence

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Diagram, DiagramBuilder, InputPortSelection
from pydrake.systems.primitives import (ConstantVectorSource, FirstOrderTaylorApproximation,
                                        Linearize, LinearSystem, LogVectorOutput)

from .closed_loop import make_actuator_controller, simulate
from .control.angle_mapper import PendulumAngleMapper, actuator_angles_for_tilt
from .control.pfl import PflConfig
from .control.task_space import TaskSpaceController
from .control.tilt import tilt_direction, tilt_for_acceleration
from .dynamics import QUATERNION_STABILISATION, STATE_SIZE, StateIndex
from .params import RobotParams
from .plant import STATE_NAMES, SphericalRobotPlant
from .rotations import skew
from .scenarios import ControllerConfig, Scenario

__all__ = [
    "LinearModel", "Mode", "StepMetrics", "StepResponse", "ControllabilityResult",
    "linearize_closed_loop", "linearize_actuator_loop", "linearize_plant",
    "make_analysis_closed_loop", "make_actuator_loop", "label_modes", "controllability",
    "tangent_space_projection", "pbh_test", "describe_uncontrollable",
    "steady_rolling_state", "TANGENT_STATE_NAMES", "step_metrics", "second_order_step_metrics",
    "second_order_step", "designed_poles", "alpha_step", "velocity_step",
    "simulate_linear_step", "write_analysis_report", "REFERENCE_NAMES",
]

#: Names of the closed loop's reference input (``references.REFERENCE_SIZE`` = 6).
REFERENCE_NAMES = ("p_ref_x [m]", "p_ref_y [m]", "v_ref_x [m/s]", "v_ref_y [m/s]",
                   "a_ref_x [m/s^2]", "a_ref_y [m/s^2]")
_TORQUE_NAMES = ("tau_D [N m]", "tau_P [N m]")
_ALPHA_DESIRED_NAMES = ("alpha_D_desired [rad]", "alpha_P_desired [rad]")

#: Central-difference step [state units] for Jacobians at non-differentiable points.
_DIFFERENCE_STEP = 1e-6


# --------------------------------------------------------------------------------------
# Data
# --------------------------------------------------------------------------------------
@dataclasses.dataclass
class Mode:
    """One eigenvalue of a linear model and the states its eigenvector moves.

    ``participation``: ``(state name, |v_i| / max |v|)`` for the entries above the labelling
    threshold, largest first (eigenvector magnitudes in the states' own SI units).
    ``explanation``: why the mode is where it is (zero / marginal / designed modes).
    """

    eigenvalue: complex
    participation: list[tuple[str, float]]
    explanation: str = ""

    @property
    def states(self) -> list[str]:
        return [name for name, _ in self.participation]

    def describe(self) -> str:
        """One line: eigenvalue, main states, explanation."""
        lam = self.eigenvalue
        text = (f"{lam.real:+.6g}" + (f" {lam.imag:+.6g}j" if abs(lam.imag) > 0 else "")
                + ": " + ", ".join(f"{n.split(' ')[0]} {w:.2f}"
                                   for n, w in self.participation[:4]))
        return text + (f"  -- {self.explanation}" if self.explanation else "")


@dataclasses.dataclass
class LinearModel:
    """``δẋ = A δx + B δu (+ f0)``, ``δy = C δx + D δu`` about ``(x0, u0)``.

    ``f0`` is ``ẋ(x0, u0)``: zero at an equilibrium (``Linearize``), nonzero otherwise
    (``FirstOrderTaylorApproximation``: the model is the first-order Taylor expansion along a
    moving trajectory, valid for short horizons). ``method`` names how A and B were
    computed; ``autodiff_A`` holds Drake's AutoDiff A when ``method`` is central differences.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    x0: np.ndarray
    u0: np.ndarray
    f0: np.ndarray
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    output_names: tuple[str, ...]
    method: str
    is_equilibrium: bool
    modes: list[Mode] = dataclasses.field(default_factory=list)
    autodiff_A: np.ndarray | None = None
    description: str = ""

    @property
    def eigenvalues(self) -> np.ndarray:
        """Eigenvalues of A [1/s], sorted by real part then imaginary part."""
        return np.array([m.eigenvalue for m in self.modes])

    def linear_system(self) -> LinearSystem:
        """A Drake ``LinearSystem`` (A, B, C, D) of the deviation model (f0 ignored)."""
        return LinearSystem(self.A, self.B, self.C, self.D)


@dataclasses.dataclass
class StepMetrics:
    """Step-response figures of merit, relative to the step ``target − initial``.

    rise_time [s] (10 % → 90 %), overshoot [-] (fraction of the step, ≥ 0), peak_time [s],
    settling_time [s] (last exit from the ±``band`` band around the target),
    steady_state_error [signal units] (target − final value).
    """

    rise_time: float
    overshoot: float
    peak_time: float
    settling_time: float
    steady_state_error: float
    band: float = 0.02

    def as_row(self) -> str:
        return (f"{self.rise_time:.4f} | {100 * self.overshoot:.3f} % | {self.peak_time:.4f} | "
                f"{self.settling_time:.4f} | {self.steady_state_error:.3g}")


@dataclasses.dataclass
class StepResponse:
    """A simulated step: times, nonlinear and linear responses and their metrics."""

    name: str
    t: np.ndarray
    nonlinear: np.ndarray
    linear: np.ndarray
    ideal: np.ndarray
    step: float
    metrics_nonlinear: StepMetrics
    metrics_linear: StepMetrics
    metrics_formula: StepMetrics
    damping_ratio: float
    natural_frequency: float

    @property
    def max_relative_difference(self) -> float:
        """``max |y_nonlinear − y_linear| / |step|`` [-]."""
        return float(np.max(np.abs(self.nonlinear - self.linear)) / abs(self.step))


@dataclasses.dataclass
class ControllabilityResult:
    """Rank test of ``(A, B)``: singular values of the scaled controllability matrix.

    ``uncontrollable``: orthonormal basis (columns) of the complement of the controllable
    subspace; ``labels`` names the states each basis vector moves.
    """

    rank: int
    size: int
    singular_values: np.ndarray
    tolerance: float
    uncontrollable: np.ndarray
    labels: list[str]
    pbh: list[tuple[complex, float]] = dataclasses.field(default_factory=list)


# --------------------------------------------------------------------------------------
# Diagrams
# --------------------------------------------------------------------------------------
def _velocity_controller(controller: ControllerConfig | None) -> ControllerConfig:
    controller = dataclasses.replace(controller) if controller else ControllerConfig()
    mode = controller.task_space.mode or "velocity"
    controller.task_space = dataclasses.replace(controller.task_space, mode=mode)
    return controller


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
    controller = _velocity_controller(controller)
    builder = DiagramBuilder()
    plant = builder.AddNamedSystem("plant", SphericalRobotPlant(params))
    stage1 = builder.AddNamedSystem("task_space",
                                    TaskSpaceController(controller.task_space, params))
    mapper = builder.AddNamedSystem("angle_mapper", PendulumAngleMapper())
    stage2 = builder.AddNamedSystem("actuator_controller",
                                    make_actuator_controller(params, controller))
    state = plant.GetOutputPort("state")
    for system in (stage1, mapper, stage2):
        builder.Connect(state, system.GetInputPort("state"))
    builder.Connect(stage1.GetOutputPort("tilt_vector"), mapper.GetInputPort("tilt_vector"))
    for port in ("alpha_desired", "alpha_rate_desired"):
        builder.Connect(mapper.GetOutputPort(port), stage2.GetInputPort(port))
    builder.Connect(stage2.GetOutputPort("actuation"), plant.GetInputPort("actuation"))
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
    names = ("xi_x [m]", "xi_y [m]")
    if config.velocity_derivative_gain > 0.0:
        names += ("z_vx [m/s]", "z_vy [m/s]")
    return names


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
                        h: float = _DIFFERENCE_STEP) -> tuple[np.ndarray, np.ndarray]:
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

    Args:
        jacobian: ``"auto"`` / ``"autodiff"`` (Drake's AutoDiff result) or
            ``"central_difference"`` (a cross-check).
    """
    params = params if params is not None else RobotParams()
    controller = _velocity_controller(controller)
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
    else:
        raise ValueError(f"operating_point = {operating_point!r} is invalid; allowed: "
                         "'rest', 'tilt'")
    x0 = np.concatenate([plant_state, np.zeros(len(extra))])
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
                       state_names=STATE_NAMES, input_names=_ALPHA_DESIRED_NAMES,
                       output_names=STATE_NAMES,
                       description="inner loop: plant + stage 2 with alpha_d as input")
    _explain_actuator_loop(model, controller)
    return model


def steady_rolling_state(params: RobotParams, speed: float = 0.1) -> np.ndarray:
    """Steady straight rolling along +y [m/s] about the spar axis, pendulum hanging down.

    ``ω_S = (−v/r, 0, 0)`` in I, ``α̇_D = −ω_x`` (spar and pendulum do not turn, only the
    shell). With zero joint friction and zero torque this motion is steady (a relative
    equilibrium); the state itself moves (y, q, α_D), so it is not an equilibrium point.
    """
    state = _rest_state()
    state[StateIndex.OMEGA] = [-speed / params.radius, 0.0, 0.0]
    state[StateIndex.ALPHA_D_DOT] = speed / params.radius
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
                       input_names=_TORQUE_NAMES, output_names=STATE_NAMES,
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
                text = (f"outer (velocity) loop, designed -zeta wn = {-config.damping_ratio * config.natural_frequency:g} "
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


# --------------------------------------------------------------------------------------
# Controllability
# --------------------------------------------------------------------------------------
def tangent_space_projection(quaternion: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """``(T, T⁺)`` with ``δx = T δz``, ``δz = T⁺ δx`` (13 → 12 coordinates).

    ``δz`` replaces ``δq`` (4) by a small rotation vector ``δθ`` (3) in the inertial frame:
    ``δq = ½ (0, δθ) ⊗ q``; ``T⁺`` drops the norm direction ``δq ∥ q``. The columns
    ``E = ½ [−vᵀ; w I − [v]×]`` of the quaternion block are orthogonal to ``q`` and of
    length ½, so ``T⁺ = 4 Eᵀ`` there.
    """
    w, v = float(quaternion[0]), np.asarray(quaternion[1:], float)
    E = 0.5 * np.vstack([-v[None, :], w * np.eye(3) - skew(v)])
    T = np.zeros((STATE_SIZE, STATE_SIZE - 1))
    T[0:2, 0:2] = np.eye(2)
    T[2:6, 2:5] = E
    T[6:, 5:] = np.eye(STATE_SIZE - 6)
    T_plus = np.zeros((STATE_SIZE - 1, STATE_SIZE))
    T_plus[0:2, 0:2] = np.eye(2)
    T_plus[2:5, 2:6] = 4.0 * E.T
    T_plus[5:, 6:] = np.eye(STATE_SIZE - 6)
    return T, T_plus


TANGENT_STATE_NAMES = ("x [m]", "y [m]", "theta_x [rad]", "theta_y [rad]", "theta_z [rad]",
                       *STATE_NAMES[6:])


def controllability(A: np.ndarray, B: np.ndarray, state_names: Sequence[str],
                    relative_tolerance: float = 1e-14) -> ControllabilityResult:
    """Rank of ``[B, AB, …, Aⁿ⁻¹B]`` by SVD, with A and B scaled to unit norm first.

    Scaling ``A → A/‖A‖`` (and ``B → B/‖B‖``) leaves the controllable subspace unchanged
    but keeps the columns ``(A/‖A‖)ᵏ B`` from growing like ``|λ|ᵏ`` (here ‖A‖ ≈ 1e2, n = 13:
    unscaled, the last columns would be ~1e26 times the first). Tolerance: singular values
    below ``relative_tolerance · σ_max`` count as zero; the AutoDiff Jacobians are exact to
    ~1e-13 relative, and the report shows the gap between the kept and dropped values.
    """
    n = A.shape[0]
    a = A / max(np.linalg.norm(A, 2), 1e-300)
    b = B / max(np.linalg.norm(B, 2), 1e-300)
    blocks, column = [], b
    for _ in range(n):
        blocks.append(column)
        column = a @ column
    matrix = np.hstack(blocks)
    U, s, _ = np.linalg.svd(matrix)
    tolerance = relative_tolerance * s[0]
    rank = int(np.sum(s > tolerance))
    null = U[:, rank:]
    labels = []
    for k in range(null.shape[1]):
        # Rotate the basis so each vector is as sparse as possible is not unique; label by
        # the largest entries.
        vector = np.abs(null[:, k])
        idx = [i for i in np.argsort(-vector) if vector[i] >= 0.2 * vector.max()]
        labels.append(" + ".join(f"{state_names[i].split(' ')[0]}({null[i, k]:+.2f})"
                                 for i in idx))
    return ControllabilityResult(rank, n, s, tolerance, null, labels, pbh_test(A, B))


def pbh_test(A: np.ndarray, B: np.ndarray) -> list[tuple[complex, float]]:
    """Popov–Belevitch–Hautus test: for each eigenvalue λ of A, the smallest singular value of
    ``[A − λI, B]`` divided by ``‖[A, B]‖`` (≈ 0: the mode at λ is uncontrollable).

    Better conditioned than the Krylov rank when eigenvalues are spread over decades; for a
    repeated λ only one number is given (it tests rank ``n`` of the stacked matrix).
    """
    n = A.shape[0]
    scale = np.linalg.norm(np.hstack([A, B]), 2)
    out = []
    for lam in np.linalg.eigvals(A):
        s = np.linalg.svd(np.hstack([A - lam * np.eye(n), B]), compute_uv=False)
        out.append((complex(lam), float(s[-1] / scale)))
    out.sort(key=lambda item: (item[0].real, item[0].imag))
    return out


def _sparse_basis(null: np.ndarray) -> np.ndarray:
    """A basis of span(null) in reduced row-echelon form (readable uncontrollable directions)."""
    if null.shape[1] == 0:
        return null
    M = null.T.copy()
    rows, cols = M.shape
    r = 0
    for c in range(cols):
        if r == rows:
            break
        pivot = r + int(np.argmax(np.abs(M[r:, c])))
        if abs(M[pivot, c]) < 1e-9:
            continue
        M[[r, pivot]] = M[[pivot, r]]
        M[r] = M[r] / M[r, c]
        for i in range(rows):
            if i != r:
                M[i] = M[i] - M[i, c] * M[r]
        r += 1
    M[np.abs(M) < 1e-12] = 0.0
    return M.T


def describe_uncontrollable(result: ControllabilityResult, state_names: Sequence[str]
                            ) -> list[str]:
    """Readable uncontrollable directions: a row-echelon basis of the complement."""
    basis = _sparse_basis(result.uncontrollable)
    lines = []
    for k in range(basis.shape[1]):
        v = basis[:, k]
        terms = [f"{v[i]:+.4g}*{state_names[i].split(' ')[0]}" for i in range(len(v))
                 if abs(v[i]) > 1e-9]
        lines.append(" ".join(terms))
    return lines


# --------------------------------------------------------------------------------------
# Step metrics
# --------------------------------------------------------------------------------------
def _crossing(t: np.ndarray, y: np.ndarray, level: float, start: int = 0) -> float:
    """First time at or after sample ``start`` where ``y`` reaches ``level`` (rising),
    linearly interpolated; NaN if never."""
    above = np.flatnonzero(y[start:] >= level)
    if len(above) == 0:
        return math.nan
    k = start + int(above[0])
    if k == 0:
        return float(t[0])
    y0, y1 = y[k - 1], y[k]
    return float(t[k - 1] + (level - y0) / (y1 - y0) * (t[k] - t[k - 1]))


def step_metrics(t: Sequence[float], y: Sequence[float], *, target: float,
                 initial: float | None = None, band: float = 0.02) -> StepMetrics:
    """Rise time (10–90 %), overshoot, peak time, settling time (±band) and steady error.

    Args:
        t: sample times [s], increasing; y: the response (any unit).
        target: the commanded final value; initial: the value before the step (``y[0]``).
        band: settling band as a fraction of the step (0.02 = 2 %).

    Levels are fractions of the step ``target − initial``; the response is normalised so
    the step is positive. Crossing times are linearly interpolated between samples (error
    O(Δt²) for a smooth response). Overshoot is ``(max y − target) / step`` (0 if the
    response never passes the target); the steady-state error is ``target − y[-1]``.
    """
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    initial = float(y[0]) if initial is None else float(initial)
    step = target - initial
    if step == 0.0:
        raise ValueError("step_metrics: target equals the initial value; no step to measure")
    s = (y - initial) / step   # normalised: 0 -> 1
    rise = _crossing(t, s, 0.9) - _crossing(t, s, 0.1)
    k_peak = int(np.argmax(s))
    if 0 < k_peak < len(s) - 1:   # parabolic refinement of the peak
        y0, y1, y2 = s[k_peak - 1], s[k_peak], s[k_peak + 1]
        denominator = y0 - 2 * y1 + y2
        offset = 0.5 * (y0 - y2) / denominator if denominator != 0 else 0.0
        dt = t[k_peak + 1] - t[k_peak]
        peak_time = float(t[k_peak] + offset * dt)
        peak = float(y1 - 0.25 * (y0 - y2) * offset)
    else:
        peak_time, peak = float(t[k_peak]), float(s[k_peak])
    overshoot = max(0.0, peak - 1.0)
    outside = np.flatnonzero(np.abs(s - 1.0) > band)
    if len(outside) == 0:
        settling = float(t[0])
    elif outside[-1] == len(s) - 1:
        settling = math.nan
    else:
        k = int(outside[-1])
        e0, e1 = abs(s[k] - 1.0) - band, abs(s[k + 1] - 1.0) - band
        settling = float(t[k] + e0 / (e0 - e1) * (t[k + 1] - t[k]))
    return StepMetrics(rise, overshoot, peak_time, settling, float(target - y[-1]), band)


def second_order_step(t: np.ndarray, damping_ratio: float, natural_frequency: float
                      ) -> np.ndarray:
    """Unit step response of ``ωn² / (s² + 2ζωn s + ωn²)`` (exact, any ζ > 0)."""
    z, w = damping_ratio, natural_frequency
    t = np.asarray(t, float)
    if abs(z - 1.0) < 1e-12:
        return 1.0 - (1.0 + w * t) * np.exp(-w * t)
    if z < 1.0:
        wd = w * math.sqrt(1.0 - z * z)
        phase = math.acos(z)
        return 1.0 - np.exp(-z * w * t) * np.sin(wd * t + phase) / math.sqrt(1.0 - z * z)
    root = math.sqrt(z * z - 1.0)
    p1, p2 = w * (z - root), w * (z + root)   # the two real poles are -p1, -p2
    return 1.0 - (p2 * np.exp(-p1 * t) - p1 * np.exp(-p2 * t)) / (p2 - p1)


def _bisect(f, lo: float, hi: float, iterations: int = 200) -> float:
    f_lo = f(lo)
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        if (f(mid) > 0) == (f_lo > 0):
            lo, f_lo = mid, f(mid)
        else:
            hi = mid
    return 0.5 * (lo + hi)


def second_order_step_metrics(damping_ratio: float, natural_frequency: float,
                              band: float = 0.02) -> StepMetrics:
    """Exact step metrics of ``ωn² / (s² + 2ζωn s + ωn²)`` (the designed loops).

    Overshoot ``exp(−ζπ / sqrt(1 − ζ²))`` and peak time ``π / (ωn sqrt(1 − ζ²))`` for ζ < 1
    (0 and ∞ otherwise); rise time and settling time by bisection on the analytic response
    (no closed form; ``≈ 4/(ζωn)`` is only the envelope estimate). Steady error 0.
    """
    z, w = damping_ratio, natural_frequency
    y = lambda t: float(second_order_step(np.array([t]), z, w)[0])  # noqa: E731
    horizon = 40.0 / (z * w) + 40.0 / w
    grid = np.linspace(0.0, horizon, 200001)
    values = second_order_step(grid, z, w)

    def first_crossing(level: float) -> float:
        k = int(np.flatnonzero(values >= level)[0])
        return _bisect(lambda t: y(t) - level, grid[k - 1], grid[k])

    rise = first_crossing(0.9) - first_crossing(0.1)
    if z < 1.0:
        overshoot = math.exp(-z * math.pi / math.sqrt(1.0 - z * z))
        peak_time = math.pi / (w * math.sqrt(1.0 - z * z))
    else:
        overshoot, peak_time = 0.0, math.inf
    outside = np.flatnonzero(np.abs(values - 1.0) > band)
    k = int(outside[-1])
    settling = _bisect(lambda t: abs(y(t) - 1.0) - band, grid[k], grid[k + 1])
    return StepMetrics(rise, overshoot, peak_time, settling, 0.0, band)


# --------------------------------------------------------------------------------------
# Step responses
# --------------------------------------------------------------------------------------
def simulate_linear_step(model: LinearModel, u_step: np.ndarray, times: np.ndarray,
                         accuracy: float = 1e-10) -> np.ndarray:
    """Deviation state ``δx(t)`` of ``δẋ = A δx + B δu`` from ``δx(0) = 0`` for a constant
    ``δu = u_step``, simulated as a Drake ``LinearSystem`` (RK5, error-controlled) and
    sampled at ``times`` [s] (rows). ``f0`` is ignored (equilibrium models)."""
    n = model.A.shape[0]
    builder = DiagramBuilder()
    system = builder.AddSystem(LinearSystem(model.A, model.B, np.eye(n), np.zeros(
        (n, model.B.shape[1]))))
    source = builder.AddSystem(ConstantVectorSource(np.asarray(u_step, float)))
    builder.Connect(source.get_output_port(), system.get_input_port())
    diagram = builder.Build()
    simulator = Simulator(diagram)
    integrator = simulator.get_mutable_integrator()
    integrator.set_target_accuracy(accuracy)
    context = simulator.get_mutable_context()
    out = np.empty((len(times), n))
    for i, time in enumerate(times):
        if time > context.get_time():
            simulator.AdvanceTo(float(time))
        out[i] = context.get_continuous_state_vector().CopyToVector()
    return out


def alpha_step(params: RobotParams | None = None, controller: ControllerConfig | None = None,
               *, step: float = 0.01, joint: int = 1, duration: float = 0.3,
               log_period: float = 1e-3, accuracy: float = 1e-9) -> StepResponse:
    """Inner-loop step: ``α_d`` of one joint (0 = αD, 1 = αP) steps by ``step`` [rad] at
    t = 0 from rest; nonlinear plant + PFL simulated with Drake's Simulator (RK3 with error
    control at ``accuracy``, logger every ``log_period`` s), against the linear model
    (:func:`linearize_actuator_loop`) and the designed second order (ζ₂, ωn₂).
    """
    params = params if params is not None else RobotParams()
    controller = controller if controller is not None else ControllerConfig()
    diagram = make_actuator_loop(params, controller, with_logger=True, log_period=log_period)
    simulator = Simulator(diagram)
    integrator = simulator.get_mutable_integrator()
    integrator.set_target_accuracy(accuracy)
    integrator.set_maximum_step_size(log_period)
    context = simulator.get_mutable_context()
    command = np.zeros(2)
    command[joint] = step
    diagram.get_input_port(0).FixValue(context, command)
    simulator.AdvanceTo(duration)
    log = diagram.GetSubsystemByName("state_log").FindLog(context)
    t, states = log.sample_times(), log.data().T
    index = StateIndex.ALPHA_D + joint
    model = linearize_actuator_loop(params, controller)
    linear = simulate_linear_step(model, command, t)[:, index]
    z, w = controller.pfl.damping_ratio, controller.pfl.natural_frequency
    ideal = step * second_order_step(t, z, w)
    nonlinear = states[:, index]
    return StepResponse(
        name=f"alpha step ({'alpha_D' if joint == 0 else 'alpha_P'}, {step} rad)", t=t,
        nonlinear=nonlinear, linear=linear, ideal=ideal, step=step,
        metrics_nonlinear=step_metrics(t, nonlinear, target=step, initial=0.0),
        metrics_linear=step_metrics(t, linear, target=step, initial=0.0),
        metrics_formula=second_order_step_metrics(z, w), damping_ratio=z,
        natural_frequency=w)


def velocity_step(params: RobotParams | None = None,
                  controller: ControllerConfig | None = None, *,
                  command: Sequence[float] = (0.0, 0.1), duration: float = 6.0,
                  log_period: float = 0.01) -> StepResponse:
    """Outer-loop step: scenario ``reference = "velocity"``, a step to ``command`` [m/s]
    (frame I) at t = 0 from rest, simulated with ``closed_loop.simulate`` (Drake Simulator,
    default integrator, loggers). The component along the command is compared with the
    linear closed loop at rest (:func:`linearize_closed_loop`, reference input ``v_ref``)
    and with the designed second order: I-P (setpoint weight b = 0) gives
    ``ωn² / (s² + 2ζωn s + ωn²)``; for b > 0 the formula column is the b = 0 one (the
    zero at ``−Ki/(b Kp)`` adds overshoot).
    """
    params = params if params is not None else RobotParams()
    controller = _velocity_controller(controller)
    command = np.asarray(command, float)
    speed = float(np.linalg.norm(command))
    direction = command / speed
    scenario = Scenario(name="velocity step", reference="velocity", velocity=command.tolist(),
                        duration=duration)
    result = simulate(scenario, params=params, controller=controller, log_period=log_period)
    t = result.t
    nonlinear = result.velocity @ direction
    model = linearize_closed_loop(params, controller, operating_point="rest")
    u = np.zeros(6)
    u[2:4] = command
    states = simulate_linear_step(model, u, t)
    r = params.radius
    linear = (r * states[:, StateIndex.OMEGA.start + 1] * direction[0]
              - r * states[:, StateIndex.OMEGA.start] * direction[1])
    z, w = controller.task_space.damping_ratio, controller.task_space.natural_frequency
    ideal = speed * second_order_step(t, z, w)
    return StepResponse(
        name=f"velocity step ({command.tolist()} m/s)", t=t, nonlinear=nonlinear,
        linear=linear, ideal=ideal, step=speed,
        metrics_nonlinear=step_metrics(t, nonlinear, target=speed, initial=0.0),
        metrics_linear=step_metrics(t, linear, target=speed, initial=0.0),
        metrics_formula=second_order_step_metrics(z, w), damping_ratio=z,
        natural_frequency=w)


# --------------------------------------------------------------------------------------
# Figures and report
# --------------------------------------------------------------------------------------
def _plot_poles(path: pathlib.Path, models: dict[str, LinearModel],
                designed: dict[str, np.ndarray]) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    markers = ["x", "+", "1", "2"]
    for ax, limit in zip(axes, (None, 3.0)):
        for (name, model), marker in zip(models.items(), markers):
            ev = model.eigenvalues
            ax.plot(ev.real, ev.imag, marker, ms=9, label=name)
        for name, poles in designed.items():
            ax.plot(poles.real, poles.imag, "o", mfc="none", ms=11, label=name)
        ax.axvline(0.0, color="k", lw=0.5)
        ax.axhline(0.0, color="k", lw=0.5)
        ax.set_xlabel("Re s [1/s]")
        ax.set_ylabel("Im s [rad/s]")
        ax.grid(True, alpha=0.3)
        if limit:
            ax.set_xlim(-limit, 0.5)
            ax.set_ylim(-limit, limit)
            ax.set_title("zoom: outer loop and zero modes")
        else:
            ax.set_title("pole map")
            ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _plot_step(path: pathlib.Path, response: StepResponse, unit: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(7, 6), sharex=True,
                                  gridspec_kw={"height_ratios": [3, 1]})
    ax.plot(response.t, response.nonlinear, label="nonlinear (Drake Simulator)")
    ax.plot(response.t, response.linear, "--", label="linear model")
    ax.plot(response.t, response.ideal, ":", label=(
        f"designed 2nd order (zeta = {response.damping_ratio:g}, "
        f"wn = {response.natural_frequency:g} rad/s)"))
    for level in (0.98, 1.02):
        ax.axhline(level * response.step, color="grey", lw=0.5)
    ax.set_ylabel(unit)
    ax.set_title(response.name)
    ax.legend(fontsize=8)
    ax.grid(True, alpha=0.3)
    ax2.plot(response.t, (response.nonlinear - response.linear) / response.step)
    ax2.set_ylabel("(nonlin - lin) / step")
    ax2.set_xlabel("t [s]")
    ax2.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _mode_table(model: LinearModel) -> list[str]:
    lines = ["| eigenvalue [1/s] | states moved (|v_i|/max) | explanation |", "|---|---|---|"]
    for mode in model.modes:
        lam = mode.eigenvalue
        value = f"{lam.real:.6g}" + (f" {lam.imag:+.6g}j" if abs(lam.imag) > 1e-12 else "")
        states = ", ".join(f"{n.split(' ')[0]} {w:.2f}" for n, w in mode.participation[:4])
        lines.append(f"| {value} | {states} | {mode.explanation} |")
    return lines


def _metrics_table(response: StepResponse, unit: str) -> list[str]:
    lines = ["| | rise 10-90 % [s] | overshoot | peak [s] | settling 2 % [s] | "
             f"steady error [{unit}] |", "|---|---|---|---|---|---|"]
    for name, m in (("nonlinear", response.metrics_nonlinear),
                    ("linear model", response.metrics_linear),
                    ("2nd-order formula", response.metrics_formula)):
        peak = f"{m.peak_time:.4f}" if m.overshoot > 0 else "-"
        lines.append(f"| {name} | {m.rise_time:.4f} | {100 * m.overshoot:.3f} % | {peak} | "
                     f"{m.settling_time:.4f} | {m.steady_state_error:.3g} |")
    return lines


def write_analysis_report(out_dir: pathlib.Path) -> str:
    """Run the whole analysis with the default robot and controller; write the figures
    (``pole_map.png``, ``step_alpha.png``, ``step_velocity.png``) and ``analysis_report.md``
    into ``out_dir`` (created if missing); return the report text (markdown).

    Takes about 10 s (two nonlinear simulations and a few linearisations).
    """
    out_dir = pathlib.Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    params, controller = RobotParams(), _velocity_controller(None)
    rest = linearize_closed_loop(params, controller, operating_point="rest")
    tilt = linearize_closed_loop(params, controller, operating_point="tilt")
    inner = linearize_actuator_loop(params, controller)
    underdamped = dataclasses.replace(controller,
                                      pfl=dataclasses.replace(controller.pfl,
                                                              damping_ratio=0.7))
    inner07 = linearize_actuator_loop(params, underdamped)
    pfl = controller.pfl
    designed_inner = designed_poles(pfl.damping_ratio, pfl.natural_frequency)
    designed07 = designed_poles(0.7, pfl.natural_frequency)
    ts = controller.task_space
    designed_outer = designed_poles(ts.damping_ratio, ts.natural_frequency)

    alpha = alpha_step(params, controller)
    velocity = velocity_step(params, controller)
    _plot_poles(out_dir / "pole_map.png",
                {"closed loop, rest": rest, "closed loop, tilt (Taylor)": tilt,
                 "inner loop (plant + PFL)": inner},
                {"designed PFL (zeta2, wn2)": designed_inner,
                 "designed outer (zeta, wn)": designed_outer})
    _plot_step(out_dir / "step_alpha.png", alpha, "alpha_P [rad]")
    _plot_step(out_dir / "step_velocity.png", velocity, "velocity along command [m/s]")

    lines = ["# Linear analysis and step responses", "",
             f"Robot: default `RobotParams`; controller: velocity mode (zeta = "
             f"{ts.damping_ratio:g}, wn = {ts.natural_frequency:g} rad/s, setpoint weight "
             f"b = {ts.velocity_setpoint_weight:g}), PFL zeta2 = {pfl.damping_ratio:g}, "
             f"wn2 = {pfl.natural_frequency:g} rad/s, matched model.", "",
             "## Inner loop (plant + PFL, alpha_d as input)", ""]
    errors = _designed_pole_errors(inner07, designed07)
    lines += [f"zeta2 = 0.7: designed {designed07[1]:.6g}; found (both joints) max error "
              f"{max(errors):.2e} 1/s.",
              f"zeta2 = 1 (default, double pole at {designed_inner[0].real:g}): "
              f"{_double_pole_summary(inner, pfl)}", ""]
    lines += _mode_table(inner) + [""]
    lines += ["## Closed loop at rest (equilibrium)", "", rest.method + ".", "",
              "The task-space block feeds the mapper the tilt as a Cartesian vector "
              "beta1 * a_d/|a_d|, smooth through zero demand, so Drake's AutoDiff `Linearize` "
              "sees the outer loop here (the polar pair (beta1, beta2) has no derivative at "
              "a_d = 0).", ""]
    lines += _mode_table(rest) + [""]
    lines += ["Note: in the full loop the 'alpha loop' is not the designed one. The angle mapper "
              "makes alpha_d follow the shell's orientation (it holds the pendulum's absolute "
              "attitude), and the velocity feedback (Kp = 2 zeta wn on v, which the shell's "
              "reaction to the pendulum's acceleration moves at the fast time scale) feeds "
              "back into alpha_d: the pendulum-attitude loop ends near |s| = 51 rad/s with "
              "zeta about 0.23-0.30 instead of the designed critically damped -50.", ""]
    lines += ["## Closed loop with a tilt commanded (not an equilibrium)", "",
              tilt.description + ". " + tilt.method + f"; |f0| = "
              f"{np.linalg.norm(tilt.f0):.4g} (the acceleration).", ""]
    lines += _mode_table(tilt) + [""]
    lines += ["## Open-loop plant: controllability from (tau_D, tau_P)", ""]
    for op in ("rest", "rolling"):
        model = linearize_plant(params, operating_point=op)
        full = controllability(model.A, model.B, model.state_names)
        T, T_plus = tangent_space_projection(model.x0[StateIndex.QUATERNION])
        tangent = controllability(T_plus @ model.A @ T, T_plus @ model.B,
                                  TANGENT_STATE_NAMES)
        lines += [f"### {model.description}", "", model.method + ".", "",
                  f"13 quaternion coordinates: rank {full.rank}/13; tangent space (rotation "
                  f"vector, norm direction dropped): rank {tangent.rank}/12. Singular values "
                  "of the scaled controllability matrix (tangent): "
                  + ", ".join(f"{v:.2g}" for v in tangent.singular_values)
                  + f" (tolerance {tangent.tolerance:.1g}).", "",
                  "Uncontrollable directions (tangent coordinates, row-echelon basis):", ""]
        lines += [f"- {d}" for d in describe_uncontrollable(tangent, TANGENT_STATE_NAMES)]
        lines += [""]
    lines += ["At rest: x - r theta_y and y + r theta_x are constants of the linear model (the "
              "rolling constraint integrates the same omega into position and shell angle: "
              "linearly, position and shell orientation cannot be set independently; the "
              "nonlinear, nonholonomic system can), and the heading theta_z and yaw rate "
              "omega_z are untouched (both motor axes horizontal, contact force through the "
              "contact point). The quaternion norm direction (13th coordinate) is "
              "uncontrollable by construction (mode -2k). Rolling: the heading becomes "
              "weakly controllable (singular values growing like v and v^2), leaving the "
              "rolling integral and one conserved mix of lateral position, pitch and yaw "
              "rate.", ""]
    lines += ["## Step responses (nonlinear simulation vs linear model vs formula)", "",
              f"### {alpha.name}", "",
              f"max |nonlinear - linear| / step = {alpha.max_relative_difference:.2e}", ""]
    lines += _metrics_table(alpha, "rad") + [""]
    lines += [f"### {velocity.name}", "",
              f"max |nonlinear - linear| / step = {velocity.max_relative_difference:.2e}", ""]
    lines += _metrics_table(velocity, "m/s") + [""]
    lines += ["Figures: pole_map.png, step_alpha.png, step_velocity.png.", ""]
    text = "\n".join(lines)
    (out_dir / "analysis_report.md").write_text(text)
    return text


def _designed_pole_errors(model: LinearModel, designed: np.ndarray) -> list[float]:
    """Distance of each designed pole (each twice: two joints) to the nearest unused
    eigenvalue [1/s]."""
    remaining = list(model.eigenvalues)
    errors = []
    for pole in list(designed) * 2:
        k = int(np.argmin([abs(v - pole) for v in remaining]))
        errors.append(abs(remaining.pop(k) - pole))
    return errors


def _double_pole_summary(model: LinearModel, pfl: PflConfig) -> str:
    kp, kd = pfl.gains()
    cluster = sorted(model.eigenvalues, key=lambda v: abs(v + pfl.natural_frequency))[:4]
    mean = np.mean(cluster)
    spread = max(abs(v - mean) for v in cluster)
    return (f"the four eigenvalues nearest split by {spread:.1e} 1/s (a defective double "
            f"root: eigenvalue error ~ sqrt(eps)·wn2); their mean {mean.real:.12g} and the "
            f"alpha rows of A equal [0 I; -{kp:g} I -{kd:g} I] (see tests).")
