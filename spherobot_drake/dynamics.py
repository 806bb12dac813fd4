"""Numerical core of the robot's constrained Lagrangian dynamics (pure numpy, no Drake).

Two coordinate choices share one body-level implementation (:func:`assemble_equations`):

* The **singularity-free form** that the plant integrates. State (13 numbers, SI units)::

      [x, y, qw, qx, qy, qz, alpha_D, alpha_P, wx, wy, wz, alpha_D_dot, alpha_P_dot]

  ``(x, y)`` is the sphere centre in the inertial frame I [m]; ``q`` the unit quaternion of
  ``R_IS`` (shell to inertial); ``alpha_D, alpha_P`` the actuator angles [rad] (continuous, not
  wrapped); ``w = ω_S`` the shell's angular velocity **expressed in I** [rad/s]; then the two
  actuator rates [rad/s]. The generalised speeds are ``ν = [ω_S, α̇_D, α̇_P]`` (5): the no-slip
  constraint (eq. 9) ``ṗ = r ω_S × e_z`` eliminates ``ẋ, ẏ``, so the rolling constraint holds by
  construction, and no Euler angle appears, so nothing is singular.
* The **paper's γ-form** (eq. 1, 7–11) in ``paper_model.py``, with XYZ Euler angles and the
  Pfaffian constraint enforced by multipliers; kept as an independent check.

Equations of motion are assembled from body Jacobians (Kane's / Lagrange's equations
projected on the generalised speeds): ``M(q) ν̇ = f(q, ν) + B τ`` with

    M = Σ_B m_B J_vBᵀ J_vB + J_ωBᵀ I_B,I J_ωB,
    f = -Σ_B [m_B J_vBᵀ (b_vB + g e_z) + J_ωBᵀ (I_B,I b_ωB + ω_B × I_B,I ω_B)] - friction,

where ``v_B = J_vB ν`` and ``a_B = J_vB ν̇ + b_vB`` (likewise for ω). The contact point's
acceleration term uses ``p̈ = r ω̇_S × e_z`` (the geometric contact point, MODEL.md).
:func:`assemble_equations` evaluates these sums for any choice of speeds (the γ-form uses it);
the plant and the PFL block get the same ``M, f`` for ``ν = [ω_S, α̇]`` from the closed form
in ``reduced_equations.py`` (tested against it to 1e-13), reduced once per state onto the
actuated speeds (``τ = S α̈ + h``, ``ActuatorReduction``), which gives both the forward
dynamics and the PFL law.
No finite differences anywhere. All functions accept numpy object arrays of AutoDiffXd.
The body-level route (:func:`body_kinematics`, :func:`assemble_equations`,
:func:`joint_friction`, :func:`solve_linear`) lives in ``body_equations.py`` and is
re-exported here.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import numpy as np

from .body_equations import (
    BodyKinematics,
    assemble_equations,
    body_kinematics,
    joint_friction,
    solve_linear,
)
from .params import RobotParams
from .reduced_equations import ActuatorReduction, actuator_reduction, reduced_equations
from .rotations import rotation_from_quaternion
from .signals import STATE
from .terrain import FLAT, Terrain

__all__ = [
    "STATE_SIZE", "NUM_POSITIONS", "NUM_VELOCITIES", "StateIndex", "RobotModel",
    "BodyKinematics", "body_kinematics", "assemble_equations", "mass_matrix_and_forces",
    "velocity_derivatives", "state_derivatives", "energy", "pfl_torque", "planar_velocity",
    "planar_velocity_scalars", "solve_linear", "joint_friction", "QUATERNION_STABILISATION",
    "shared_model", "split_state",
]

STATE_SIZE = STATE.size
NUM_POSITIONS = STATE.index("alpha_P") + 1
NUM_VELOCITIES = STATE_SIZE - NUM_POSITIONS

#: Rate [1/s] of the term ``-k (|q|² - 1) q`` added to q̇. It pulls integration drift of the
#: quaternion's norm back to 1 and has no effect on the physics (R is built from q/|q|).
QUATERNION_STABILISATION = 1.0


class StateIndex:
    """Indices into the plant's 13-element continuous state (entries of ``signals.STATE``)."""

    X = STATE.index("x")
    Y = STATE.index("y")
    QUATERNION = STATE.span("qw", "qz")
    ALPHA_D = STATE.index("alpha_D")
    ALPHA_P = STATE.index("alpha_P")
    ALPHA = STATE.span("alpha_D", "alpha_P")
    OMEGA = STATE.span("omega_x", "omega_z")
    ALPHA_D_DOT = STATE.index("alpha_D_dot")
    ALPHA_P_DOT = STATE.index("alpha_P_dot")
    ALPHA_DOT = STATE.span("alpha_D_dot", "alpha_P_dot")
    POSITIONS = STATE.span("x", "alpha_P")
    VELOCITIES = STATE.span("omega_x", "alpha_P_dot")


_E_Z = np.array([0.0, 0.0, 1.0])
#: numpy's names for the per-evaluation functions, read once (a read of numpy's module
#: attributes costs about 4 times one of ``math``'s in CPython 3.11).
_FLOAT64, _NDARRAY, _array, _asarray = np.dtype(np.float64), np.ndarray, np.array, np.asarray


class RobotModel:
    """Constants derived once from :class:`RobotParams` for the dynamics functions.

    Build it once per parameter set (the plant and the PFL block each hold one); no constant is
    rebuilt per evaluation.
    """

    def __init__(self, params: RobotParams | None = None, terrain: Terrain | None = None) -> None:
        """``terrain``: the plane the robot rolls on (flat if None); its slope tilts gravity
        relative to the ground normal (``terrain.py``), its friction plays no part here."""
        self.params = params if params is not None else RobotParams()
        self.terrain = (terrain if terrain is not None else FLAT).validate()
        p = self.params
        self.radius = p.radius
        self.gravity = p.gravity
        self.centre_mass = p.shell_mass + p.spar_mass  # bodies whose centre of mass is at O
        self.pendulum_mass = p.pendulum_mass
        self.pendulum_offset = p.pendulum_offset
        self.shell_inertia = np.array(p.shell_inertia)
        self.spar_inertia = np.array(p.spar_inertia)
        self.pendulum_inertia = np.array(p.pendulum_inertia)
        self.pendulum_com = np.array([0.0, 0.0, -p.pendulum_offset])  # in P
        self.coulomb_smoothing = p.coulomb_smoothing
        # Python floats for reduced_equations (cheaper than numpy scalars in its arithmetic).
        self.shell_inertia_moments = tuple(float(v) for v in p.shell_inertia)
        self.spar_inertia_moments = tuple(float(v) for v in p.spar_inertia)
        self.pendulum_inertia_moments = tuple(float(v) for v in p.pendulum_inertia)
        self.viscous_coefficients = (float(p.spar_viscous), float(p.pendulum_viscous))
        self.coulomb_coefficients = (float(p.spar_coulomb), float(p.pendulum_coulomb))
        self.has_coulomb = any(c > 0.0 for c in self.coulomb_coefficients)
        r = p.radius
        # ṗ = r ω × e_z = C ω (eq. 9).
        self.rolling_matrix = np.array([[0.0, r, 0.0], [-r, 0.0, 0.0], [0.0, 0.0, 0.0]])
        # Generalised-speed Jacobians of the shell in the singularity-free form.
        self.shell_angular_jacobian = np.hstack([np.eye(3), np.zeros((3, 2))])
        self.centre_jacobian = np.hstack([self.rolling_matrix, np.zeros((3, 2))])
        # Precomputed for assemble_equations (stacked shell, spar, pendulum).
        self.principal_inertias = np.array([self.shell_inertia, self.spar_inertia,
                                            self.pendulum_inertia])[:, None, :]
        # g up_G: minus gravity's acceleration in the ground frame (g e_z on flat ground).
        self.gravity_vector = (self.gravity * _E_Z if self.terrain.is_flat
                               else self.gravity * self.terrain.up_in_ground())
        self.gravity_components = tuple(float(v) for v in self.gravity_vector)
        self.is_tilted = not self.terrain.is_flat
        self.zero_vector = np.zeros(3)
        for array in (self.shell_inertia, self.spar_inertia, self.pendulum_inertia,
                      self.pendulum_com, self.rolling_matrix, self.shell_angular_jacobian,
                      self.centre_jacobian, self.principal_inertias, self.gravity_vector,
                      self.zero_vector):
            array.setflags(write=False)
        # Last (state bytes, _Equations) of _equations_at.
        self._last_equations: tuple | None = None

    def clear_equation_cache(self) -> None:
        """Forget the cached ``M, f`` (see :func:`mass_matrix_and_forces`): the next call
        computes them afresh."""
        self._last_equations = None

    @property
    def cached_state_key(self) -> bytes | None:
        """The key (``_float_key``: a float64 state's bytes) of the state whose ``M, f`` are
        cached, or None if none are."""
        return None if self._last_equations is None else self._last_equations[0]

    def __repr__(self) -> str:
        if self.is_tilted:
            return f"RobotModel({self.params!r}, {self.terrain!r})"
        return f"RobotModel({self.params!r})"


def shared_model(params: RobotParams, terrain: Terrain | None = None) -> RobotModel:
    """One :class:`RobotModel` per parameter value and slope, so blocks with equal parameters
    (the plant and a matched PFL block) share its cache of ``M, f`` at the last state."""
    key = (terrain if terrain is not None else FLAT).validate().key()
    return _shared_model(params, key)


@functools.lru_cache(maxsize=16)
def _shared_model(params: RobotParams, slope_key: tuple[float, float]) -> RobotModel:
    slope, downhill = slope_key
    return RobotModel(params, Terrain(slope=slope, downhill_direction=downhill))


def as_model(params_or_model: RobotParams | RobotModel | None) -> RobotModel:
    """A :class:`RobotModel` from parameters, a model (returned as is) or ``None`` (defaults)."""
    if isinstance(params_or_model, RobotModel):
        return params_or_model
    return RobotModel(params_or_model)


def split_state(state):
    state = np.asarray(state)
    return (rotation_from_quaternion(state[StateIndex.QUATERNION]), state[StateIndex.ALPHA_D],
            state[StateIndex.ALPHA_P], state[StateIndex.OMEGA], state[StateIndex.ALPHA_DOT])


class _Equations(NamedTuple):
    """``M`` (rows), ``f`` and their reduction onto the actuators at one state (Python
    scalars)."""

    mass: list
    forces: list
    reduction: ActuatorReduction


def _float_key(array) -> bytes | None:
    """Exact key of a state array: a float64 array's bytes; for an AutoDiffXd array its
    values and every entry's derivatives (Drake's ``Linearize`` and
    ``integrator_choice.RateWatch`` evaluate the plant and the PFL block at the same
    AutoDiffXd state); None for anything else (symbolic)."""
    if type(array) is not np.ndarray:
        return None
    dtype = array.dtype
    if dtype is _FLOAT64 or dtype == _FLOAT64:  # `is`: numpy's one float64 dtype, no compare
        return array.tobytes()
    if array.dtype != object or not array.size or not hasattr(array.flat[0], "derivatives"):
        return None
    parts = [np.array([x.value() for x in array.flat]).tobytes()]
    for x in array.flat:
        derivatives = x.derivatives()
        parts += (len(derivatives).to_bytes(4, "little"), derivatives.tobytes())
    return b"".join(parts)


def mass_matrix_and_forces(model: RobotModel, state) -> tuple[np.ndarray, np.ndarray]:
    """``(M, f)`` of the singularity-free form: ``M ν̇ = f + [0, 0, 0, τ_D, τ_P]``.

    ``M`` is 5×5 [kg·m², SI mixed], ``f`` holds gravity, Coriolis/centripetal and friction
    generalised forces [N·m]. ``ν = [ω_S (in I), α̇_D, α̇_P]``. Returns new arrays.
    """
    equations = _equations_at(model, state)
    return np.array(equations.mass), np.array(equations.forces)


def _equations_at(model: RobotModel, state, entries: list | None = None) -> _Equations:
    """``M, f`` and their :class:`~.reduced_equations.ActuatorReduction`, from the model's
    one-entry cache when ``state`` is the same float64 array (bit for bit) as at the
    last call.

    In closed loop the PFL block and the plant evaluate ``M, f`` at the same state in every
    derivative evaluation; with equal parameters they share one model (:func:`shared_model`)
    and so compute and reduce it once; AutoDiffXd states are keyed by their values and
    gradients (the same computation, shared), symbolic ones never cached. The entries are
    shared with the cache: callers must not modify them. ``entries``: ``state.tolist()``
    when the caller has it (not computed again).
    """
    # _float_key's float64 case written here (a call less per evaluation; the same key).
    key = (state.tobytes() if type(state) is _NDARRAY and state.dtype is _FLOAT64
           else _float_key(state))
    last = model._last_equations
    if key is not None and last is not None and last[0] == key:
        return last[1]
    mass, forces = reduced_equations(model, entries if entries is not None
                                     else np.asarray(state).tolist())
    # tuple.__new__: the NamedTuple without its Python-level __new__ (a call less).
    equations = tuple.__new__(_Equations, (mass, forces, actuator_reduction(mass, forces)))
    if key is not None:
        model._last_equations = (key, equations)
    return equations


def velocity_derivatives(model: RobotModel, state, torque) -> np.ndarray:
    """``ν̇ = [ω̇_S (in I) [rad/s²], α̈_D, α̈_P]`` under actuator torques ``(τ_D, τ_P)`` [N·m]."""
    return np.array(_accelerations(model, state, torque))


def _accelerations(model: RobotModel, state, torque) -> list:
    """``ν̇`` as a list, from ``M ν̇ = f + [0, 0, 0, τ_D, τ_P]`` via the actuator reduction:
    ``α̈ = S⁻¹ (τ − h)``, ``ω̇_S = g − K α̈``."""
    g, K, _, S_inverse, h = _equations_at(model, state).reduction
    tau_D, tau_P = torque.tolist() if isinstance(torque, _NDARRAY) else torque
    # Unpacked, not subscripted (fewer operations); a comprehension would be a call.
    (i_DD, i_DP), (i_PD, i_PP) = S_inverse
    h_D, h_P = h
    e_D, e_P = tau_D - h_D, tau_P - h_P
    acc_D = i_DD * e_D + i_DP * e_P
    acc_P = i_PD * e_D + i_PP * e_P
    (k0D, k0P), (k1D, k1P), (k2D, k2P) = K
    g0, g1, g2 = g
    return [g0 - k0D * acc_D - k0P * acc_P, g1 - k1D * acc_D - k1P * acc_P,
            g2 - k2D * acc_D - k2P * acc_P, acc_D, acc_P]


def planar_velocity(model: RobotModel, omega) -> np.ndarray:
    """``(ẋ, ẏ) = (r ω_y, -r ω_x)`` [m/s], inertial frame: the no-slip constraint (eq. 9)."""
    return np.array(planar_velocity_scalars(model, omega))


def planar_velocity_scalars(model: RobotModel, omega) -> tuple:
    """:func:`planar_velocity` as a pair of scalars (no array: a controller's hot path)."""
    return (model.radius * omega[1], -model.radius * omega[0])


def state_derivatives(model: RobotModel, state, torque, *, entries: list | None = None
                      ) -> np.ndarray:
    """Time derivative of the 13-element state under actuator torques ``(τ_D, τ_P)`` [N·m].
    ``entries``: ``state.tolist()`` when the caller has it (not computed again)."""
    state = _asarray(state)
    nu_dot = _accelerations(model, state, torque)
    _, _, w, qx, qy, qz, _, _, wx, wy, wz, alpha_D_dot, alpha_P_dot = (
        entries if entries is not None else state.tolist())
    # q̇ = ½ (0, ω) ⊗ q with ω in I, plus the norm stabilisation.
    norm_error = QUATERNION_STABILISATION * (w * w + qx * qx + qy * qy + qz * qz - 1.0)
    r = model.radius
    derivatives = _array([
        r * wy, -r * wx,                                           # planar_velocity (eq. 9)
        -0.5 * (wx * qx + wy * qy + wz * qz) - norm_error * w,
        0.5 * (w * wx + (wy * qz - wz * qy)) - norm_error * qx,
        0.5 * (w * wy + (wz * qx - wx * qz)) - norm_error * qy,
        0.5 * (w * wz + (wx * qy - wy * qx)) - norm_error * qz,
        alpha_D_dot, alpha_P_dot, *nu_dot])
    return derivatives


def energy(model: RobotModel, state) -> tuple:
    """Kinetic and potential energy ``(K, U)`` [J] (eq. 4–6), U measured from the ground z = 0.

    ``K = ½ νᵀ M ν`` and ``U = g Σ m_B z_B``, the height of each centre of mass above the ground
    plane's origin: on a slope ``U = g up_G · Σ m_B p_B`` with the positions in G
    (``terrain.py``).
    """
    M = np.array(_equations_at(model, state).mass)
    nu = np.asarray(state)[StateIndex.VELOCITIES]
    R_IS, alpha_D, alpha_P, _, _ = split_state(state)
    kin = body_kinematics(model, R_IS, alpha_D, alpha_P)
    total_mass = model.centre_mass + model.pendulum_mass
    if model.is_tilted:
        state = np.asarray(state)
        centre = np.array([state[StateIndex.X], state[StateIndex.Y], model.radius])
        potential = model.gravity_vector @ (total_mass * centre
                                            + model.pendulum_mass * kin.pendulum_com)
        return 0.5 * (nu @ M @ nu), potential
    potential = model.gravity * (total_mass * model.radius
                                 + model.pendulum_mass * kin.pendulum_com[2])
    return 0.5 * (nu @ M @ nu), potential


def pfl_torque(model: RobotModel, state, alpha_ddot_desired, *, entries: list | None = None
               ) -> np.ndarray:
    """Exact partial feedback linearisation (eq. 29–32, corrected as in MODEL.md).

    Returns the actuator torques ``(τ_D, τ_P)`` [N·m] that make ``α̈ = u`` for
    ``u = alpha_ddot_desired`` [rad/s²]. The split is done on the constraint-reduced dynamics
    ``M ν̇ = f + [0; τ]`` (ν = [ω_S, α̇]), so the rolling constraint's force is kept:
    ``ω̇_S = M11⁻¹ (f1 − M12 u)``, ``τ = M21 ω̇_S + M22 u − f2``, i.e. ``τ = S u + h`` with
    the effective inertia ``S`` and bias ``h`` of :class:`~.reduced_equations.ActuatorReduction`.
    ``entries``: ``state.tolist()`` when the caller has it (not computed again).
    """
    _, _, ((s_DD, s_DP), (s_PD, s_PP)), _, (h_D, h_P) = _equations_at(model, state,
                                                                      entries).reduction
    u = alpha_ddot_desired
    u_D, u_P = u.tolist() if isinstance(u, _NDARRAY) else u
    return _array([s_DD * u_D + s_DP * u_P + h_D, s_PD * u_D + s_PP * u_P + h_P])

