"""The closed loop's modes about steady rolling, in the frame that rolls with the shell.

Steady straight rolling about the spar axis (:func:`~.linearization.steady_rolling_state`:
shell frame S = I at ``t = 0``, ``ω_S = (−w, 0, 0)`` [1/s] in I, the spar and pendulum not
turning, ``α̇_D = w``) is a relative equilibrium, not an equilibrium point: the state moves
along ``x(t) = Φ_t(x0)`` with ``Φ_t`` the symmetry "turn the shell by ``−w t`` about its own x
axis, move the spar angle by ``+w t``, move the robot and its reference by ``v t`` along +y"
(the shell is a uniform sphere centred at O, so turning it about O changes nothing the
dynamics or the controller see). Drake's ``FirstOrderTaylorApproximation`` at ``x0`` gives
``A0 = ∂f/∂x``; along the motion ``A(t) = G(t) A0 G(t)⁻¹`` with ``G(t) = ∂Φ_t/∂x``, so the
snapshot matrices all have ``A0``'s eigenvalues, but a perturbation ``δx = G(t) y`` obeys

    ``ẏ = (A0 − G⁻¹ Ġ) y``,

constant coefficients. ``G`` acts on the quaternion only (the rest of ``Φ_t`` is a
translation): ``q → q ⊗ exp(½ ω_b t)`` with the body rate ``ω_b = (−w, 0, 0)`` (``q̇ = ½ q ⊗
ω_b``), so ``G⁻¹Ġ`` is right multiplication by the pure quaternion ``½ ω_b``
(:func:`comoving_generator`). The eigenvalues of ``A0 − G⁻¹Ġ`` are the motion's
characteristic exponents [1/s]; the snapshot's (``A0``'s) are not (README, "Fast rolling":
at 6 1/s the snapshot's least-damped pair has Re ≈ −0.07 1/s while the misalignment grows at
+0.12 1/s, which the co-moving exponent gives to 1 %).

The unstable mode is the spar axis's misalignment ``δ`` with the rolling axis (a wobble of
the shell about the vertical, ``ω_z``, with ``α_P`` taking up the shell's turn about the
misaligned axis at the rolling rate): the open-loop plant has it neutral (a conservative
system: every exponent on the imaginary axis), the closed loop makes it grow.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, SimulatorConfig
from pydrake.systems.framework import InputPortSelection, OutputPortSelection
from pydrake.systems.primitives import FirstOrderTaylorApproximation
from pydrake.trajectories import PiecewisePolynomial

from ..closed_loop import controller_with_mode
from ..dynamics import STATE_SIZE, StateIndex
from ..integrator_diagnosis import StepRecord, record_steps
from ..params import RobotParams
from ..plant import STATE_NAMES
from ..rotations import quaternion_from_rotation, rot_z, rotation_from_quaternion
from ..scenarios import ControllerConfig, Scenario
from ..signals import ANGLE_MAPPER_STATE
from ..simulation import loop_simulator
from .jacobians import label_modes, linearize_system
from .linearization import make_analysis_closed_loop, steady_rolling_state
from .models import REFERENCE_NAMES, Mode

#: Eigenvalues smaller than this [1/s] are the motion's free directions (position along the
#: path, the spar angle, the shell's own angle), not modes.
FREE_MODE = 1e-4
#: Where :func:`envelope_growth` stops fitting: ``sin δ`` this large [-] is no longer a
#: small perturbation.
LINEAR_LIMIT = 0.3


def comoving_generator(body_rate: np.ndarray, size: int) -> np.ndarray:
    """``G⁻¹ Ġ`` (``size`` × ``size``): right multiplication of the quaternion entries
    ``(qw, qx, qy, qz)`` by the pure quaternion ``½ body_rate`` (``body_rate`` [1/s], frame
    S), zero elsewhere (module docstring)."""
    a, b, c = 0.5 * np.asarray(body_rate, float)
    generator = np.zeros((size, size))
    start = StateIndex.QUATERNION.start
    # q ⊗ (0, a, b, c) for q = (w, x, y, z): (−ax − by − cz, aw + cy − bz, bw + az − cx,
    # cw + bx − ay).
    generator[start:start + 4, start:start + 4] = [[0.0, -a, -b, -c], [a, 0.0, c, -b],
                                                   [b, -c, 0.0, a], [c, b, -a, 0.0]]
    return generator


@dataclasses.dataclass
class RollingModes:
    """Modes of the closed loop rolling steadily at ``rolling_rate`` = ``w`` [1/s].

    ``snapshot``: the eigenvalues of Drake's Taylor ``A0`` [1/s]; ``modes``: the co-moving
    exponents (``A0 − G⁻¹Ġ``, :class:`~.models.Mode` with the states they move), free
    directions (``|λ| < FREE_MODE``) dropped, sorted by real part, largest first;
    ``residual``: the largest ``|ẋ − Φ̇|`` at ``x0`` [state units/s] (zero for a relative
    equilibrium: the acceleration entries and the controller's states stay put)."""

    rolling_rate: float
    snapshot: np.ndarray
    modes: list[Mode]
    residual: float

    @property
    def least_damped(self) -> complex:
        """The co-moving exponent with the largest real part [1/s] (the growth rate σ)."""
        return self.modes[0].eigenvalue


def rolling_modes(params: RobotParams, rolling_rate: float,
                  controller: ControllerConfig | None = None) -> RollingModes:
    """The trajectory-mode closed loop (``make_analysis_closed_loop``; ``controller`` default
    ``ControllerConfig.for_robot(params)``) rolling straight along +y about the spar axis at
    ``rolling_rate`` [1/s] (speed ``w r``), on its reference (``p_ref = p``, ``v_ref = v``,
    ``a_ref = 0``), with the robot's joint friction (stage 2 holds ``α̇_D = w`` against it):
    snapshot eigenvalues and co-moving exponents (module docstring)."""
    controller = controller_with_mode(
        controller if controller is not None else ControllerConfig.for_robot(params),
        "trajectory")
    if controller.task_space.mode != "trajectory":
        raise ValueError(f"task_space.mode = {controller.task_space.mode!r} is invalid here; "
                         "allowed: 'trajectory' (the reference moves with the robot)")
    diagram = make_analysis_closed_loop(params, controller)
    speed = rolling_rate * params.radius
    plant_state = steady_rolling_state(params, speed)
    names = STATE_NAMES
    state = plant_state
    if diagram.num_continuous_states() > len(plant_state):
        if controller.angle_mapper.mode != "robust":
            raise ValueError("the loop has controller states other than the robust mapper's; "
                             "rolling_modes handles the trajectory mode's loop only")
        names = names + ANGLE_MAPPER_STATE.labels
        state = np.concatenate([plant_state, plant_state[StateIndex.ALPHA],
                                plant_state[StateIndex.ALPHA_DOT]])
    reference = np.array([0.0, 0.0, 0.0, speed, 0.0, 0.0])
    model = linearize_system(diagram, state, reference, jacobian="autodiff", state_names=names,
                             input_names=REFERENCE_NAMES, output_names=STATE_NAMES,
                             description=f"closed loop rolling at {rolling_rate:g} 1/s")
    body_rate = np.array([-rolling_rate, 0.0, 0.0])
    generator = comoving_generator(body_rate, len(state))
    drift = generator @ state
    drift[StateIndex.Y] = speed
    drift[StateIndex.ALPHA_D] = rolling_rate
    if len(state) > len(plant_state):
        drift[len(plant_state)] = rolling_rate
    modes = [m for m in label_modes(model.A - generator, names)
             if abs(m.eigenvalue) >= FREE_MODE]
    modes.sort(key=lambda m: (-m.eigenvalue.real, -m.eigenvalue.imag))
    return RollingModes(rolling_rate, np.linalg.eigvals(model.A), modes,
                        float(np.max(np.abs(model.f0 - drift))))


def misalignment(plant_states: np.ndarray) -> np.ndarray:
    """``sin δ`` (N,) [-]: the sine of the angle between the spar axis (the shell's x axis,
    frame I) and the rolling axis (the horizontal part of ``ω_S``, frame I) at each row of
    ``plant_states`` (N, 13); the amplitude of the wobble that :func:`rolling_modes`
    finds unstable (NaN where the shell does not roll)."""
    out = np.full(len(plant_states), np.nan)
    for k, state in enumerate(plant_states):
        quaternion = state[StateIndex.QUATERNION]
        spar = rotation_from_quaternion(quaternion / np.linalg.norm(quaternion))[:, 0]
        axis = np.array([*state[StateIndex.OMEGA][:2], 0.0])
        norm = np.linalg.norm(axis)
        if norm > 0.0:
            out[k] = np.linalg.norm(np.cross(spar, axis / norm))
    return out


def rolling_simulator(params: RobotParams, rolling_rate: float, duration: float,
                      offset: float = 0.02, controller: ControllerConfig | None = None):
    """``(diagram, simulator)``: the run's own loop (``simulation.loop_simulator``,
    trajectory mode; ``controller`` default ``ControllerConfig.for_robot(params)``) on a
    straight line along +y at ``rolling_rate`` [1/s] (speed ``w r``) lasting ``duration``
    [s], at the steady rolling state of :func:`rolling_modes` with the shell turned
    ``offset`` [rad] about the vertical (its spar axis off the rolling axis by that much)
    and the mapper's state on the plant's; Drake's default integrator, not initialised."""
    controller = controller_with_mode(
        controller if controller is not None else ControllerConfig.for_robot(params),
        "trajectory")
    speed = rolling_rate * params.radius
    times = np.array([0.0, duration + 1.0])
    line = PiecewisePolynomial.FirstOrderHold(times, np.array([[0.0, 0.0], speed * times]))
    scenario = Scenario(name="line", reference="trajectory", duration=duration)
    diagram, simulator, _ = loop_simulator(params, scenario, line, controller)
    plant_state = steady_rolling_state(params, speed)
    plant_state[StateIndex.QUATERNION] = quaternion_from_rotation(rot_z(offset))
    context = simulator.get_mutable_context()
    state = context.get_continuous_state_vector().CopyToVector()
    state[:STATE_SIZE] = plant_state
    if len(state) > STATE_SIZE:
        state[STATE_SIZE:] = np.concatenate([plant_state[StateIndex.ALPHA],
                                             plant_state[StateIndex.ALPHA_DOT]])
    context.SetContinuousState(state)
    return diagram, simulator


def rolling_run(params: RobotParams, rolling_rate: float, duration: float,
                simulator_config: SimulatorConfig, offset: float = 0.02,
                controller: ControllerConfig | None = None) -> StepRecord:
    """The nonlinear run :func:`rolling_modes` linearises, perturbed
    (:func:`rolling_simulator`), for ``duration`` [s] with ``simulator_config``. Returns
    every accepted step (``integrator_diagnosis.record_steps``;
    ``misalignment(record.states[:, :STATE_SIZE])`` is the wobble's amplitude)."""
    _, simulator = rolling_simulator(params, rolling_rate, duration, offset, controller)
    ApplySimulatorConfig(simulator_config, simulator)
    simulator.Initialize()
    return record_steps(simulator, duration)


def envelope_growth(times: np.ndarray, amplitude: np.ndarray, start: float = 0.0,
                    stop: float = math.inf) -> tuple[float, np.ndarray]:
    """``(rate [1/s], per-second maxima)``: the least-squares slope of ``log`` of the largest
    ``amplitude`` in each whole second from ``start`` [s] (``times`` [s]), over the seconds
    before the first whose maximum reaches :data:`LINEAR_LIMIT` (and before ``stop`` [s]);
    NaN with fewer than three seconds to fit."""
    edges = np.arange(start, min(times[-1], stop) - 0.999, 1.0)
    peaks = np.array([np.nanmax(amplitude[(times >= e) & (times < e + 1.0)]) for e in edges])
    past = np.flatnonzero(peaks >= LINEAR_LIMIT)
    keep = slice(0, past[0] if len(past) else len(peaks))
    if len(peaks[keep]) < 3:
        return math.nan, peaks
    return float(np.polyfit(edges[keep], np.log(peaks[keep]), 1)[0]), peaks


def least_damped_along(diagram, context) -> tuple[complex, complex]:
    """``(snapshot, co-moving)``: the eigenvalue with the largest real part [1/s] (free
    directions dropped) of a run's loop ``diagram`` (its plant's state first, as
    ``simulation.loop_simulator`` builds it) linearised at ``context`` (Drake's
    ``FirstOrderTaylorApproximation``), of ``A`` and of ``A − G⁻¹Ġ`` with the shell's body
    rate there (``R_ISᵀ ω_S``). Along a run that is not steady rolling the second is
    indicative only: the motion is no relative equilibrium, so no constant matrix gives its
    exponents."""
    taylor = FirstOrderTaylorApproximation(diagram, context,
                                           input_port_index=InputPortSelection.kNoInput,
                                           output_port_index=OutputPortSelection.kNoOutput)
    A = taylor.A()
    state = context.get_continuous_state_vector().CopyToVector()
    quaternion = state[StateIndex.QUATERNION]
    rotation = rotation_from_quaternion(quaternion / np.linalg.norm(quaternion))
    body_rate = rotation.T @ state[StateIndex.OMEGA]
    picks = []
    for matrix in (A, A - comoving_generator(body_rate, len(state))):
        values = np.linalg.eigvals(matrix)
        values = values[np.abs(values) >= FREE_MODE]
        picks.append(complex(values[np.argmax(values.real)]))
    return picks[0], picks[1]
