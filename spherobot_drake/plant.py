"""The robot as a Drake ``LeafSystem``: constrained Lagrangian dynamics (eq. 3–11).

The plant integrates the singularity-free form of ``dynamics.py`` (unit quaternion for the
shell, no-slip constraint eliminated) and reports the paper's γ coordinates as outputs.
"""

from __future__ import annotations

import sys

import numpy as np
from pydrake.systems.framework import BasicVector_, LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from .control.port_values import finite_scalars, shared_finite_scalars
from .dynamics import STATE_SIZE, StateIndex, shared_model, state_derivatives
from .paper_model import gamma_from_state, state_from_gamma
from .params import RobotParams
from .scalar_types import SCALAR_TYPES
from .signals import ACTUATION, GAMMA, GAMMA_DOT, STATE
from .state_tickets import declare_state_copy_port, state_and_time
from .terrain import Terrain
from .validation import require_plant_state

__all__ = ["SphericalRobotPlant", "SphericalRobotPlant_", "STATE_NAMES"]

#: Names of the 13 continuous-state entries, in order (units in brackets): ``signals.STATE``.
STATE_NAMES = STATE.labels
ACTUATION_LABELS = ACTUATION.labels


def _motor_torque(torque: list, limits: tuple[float, float]):
    """What the motors give: ``τ = (τ_D, τ_P)`` (a list of scalars) clipped to
    ``±RobotParams.torque_limits`` [N·m]: floats as a pair (``torque`` itself inside the
    limits), AutoDiffXd as an array."""
    (tau_D, tau_P), (limit_D, limit_P) = torque, limits
    if type(tau_D) is not float or type(tau_P) is not float:
        return np.clip(np.array(torque), -np.asarray(limits), np.asarray(limits))
    if -limit_D <= tau_D <= limit_D and -limit_P <= tau_P <= limit_P:
        return torque
    return (min(max(tau_D, -limit_D), limit_D), min(max(tau_P, -limit_P), limit_P))


@TemplateSystem.define("SphericalRobotPlant_", T_list=SCALAR_TYPES, scope=sys.modules[__name__])
def SphericalRobotPlant_(T):
    """Templated plant; use :data:`SphericalRobotPlant` for ``float``."""

    class Impl(LeafSystem_[T]):
        """Pendulum-driven spherical robot rolling without slipping on a plane.

        The plane is flat unless a :class:`~spherobot_drake.terrain.Terrain` with a slope is
        given; positions and vectors are then in the ground frame G (``terrain.py``).

        Continuous state (13: 8 configuration and 5 speed entries), see
        ``dynamics.StateIndex``::

            [x, y, qw, qx, qy, qz, alpha_D, alpha_P, wx, wy, wz, alpha_D_dot, alpha_P_dot]

        ``(x, y)`` [m] in the inertial frame I; ``q`` the quaternion of ``R_IS``; actuator
        angles [rad]; ``ω_S`` the shell's angular velocity expressed in I [rad/s]; actuator
        rates [rad/s].

        Ports:
            input ``actuation`` (2): ``(τ_D, τ_P)`` [N·m], the spar motor about the shell's x
                axis and the pendulum motor about the spar's y axis (eq. 7, ``f``). The motors
                give at most ``RobotParams.torque_limits``: a larger command is clipped.
            output ``state`` (13): the continuous state.
            output ``gamma`` (7): the paper's ``[x, y, φ, θ, ψ, α_D, α_P]`` (eq. 1), Euler
                angles computed from the orientation.
            output ``gamma_dot`` (7): its rate (singular at ``cos θ = 0``, see
                ``paper_model.gamma_from_state``).
            All outputs depend on the state only (no direct feedthrough).

        A non-finite state or actuation raises ``validation.NonFiniteSignalError`` (alias
        ``NonFiniteStateError``) with the time and the offending entries, so a simulation stops
        instead of producing NaN.
        """

        def _construct(self, params: RobotParams | None = None, terrain: Terrain | None = None,
                       converter=None) -> None:
            LeafSystem_[T].__init__(self, converter=converter)
            self.params = params if params is not None else RobotParams()
            self.terrain = terrain if terrain is not None else Terrain()
            # Shares M, f with a matched PFL block; a slope tilts gravity (terrain.py).
            self.model = shared_model(self.params, self.terrain)
            self._torque_limits = self.params.torque_limits  # (τ_D, τ_P) limits [N·m]
            # Default: at rest at the origin, shell upright, pendulum hanging down.
            default = np.zeros(STATE_SIZE)
            default[StateIndex.QUATERNION] = [1.0, 0.0, 0.0, 0.0]
            # All 13 entries are declared "misc" state: Drake's q/v split requires nq == nv
            # for its default q̇ <-> v maps, and here nq = 8, nv = 5.
            self.DeclareContinuousState(BasicVector_[T](default), 0, 0, STATE_SIZE)
            self.actuation_port = self.DeclareVectorInputPort("actuation", ACTUATION.size)
            # Computed from the state alone, but stale-proof after a rejected step
            # (state_tickets.py): not Drake's DeclareStateOutputPort.
            state_only = state_and_time(self)
            self.state_port = declare_state_copy_port(self, "state", STATE_SIZE, None)  # all
            self.gamma_port = self.DeclareVectorOutputPort(
                "gamma", GAMMA.size, self._calc_gamma, prerequisites_of_calc=state_only)
            self.gamma_dot_port = self.DeclareVectorOutputPort(
                "gamma_dot", GAMMA_DOT.size, self._calc_gamma_dot, prerequisites_of_calc=state_only)

        def _construct_copy(self, other, converter=None) -> None:
            Impl._construct(self, other.params, other.terrain, converter=converter)

        # --- state -------------------------------------------------------------------
        def set_state(self, context, state_vector) -> None:
            """Set the 13-element continuous state (validated for size and finiteness)."""
            context.SetContinuousState(require_plant_state(state_vector, context.get_time()))

        def set_state_from_gamma(self, context, gamma, gamma_dot) -> None:
            """Set the state from the paper's ``(γ, γ̇)`` (eq. 1).

            Raises ``ValueError`` if ``(ẋ, ẏ)`` violate the rolling constraint (eq. 9).
            """
            context.SetContinuousState(state_from_gamma(self.model, gamma, gamma_dot))

        def get_state(self, context) -> np.ndarray:
            """The 13-element continuous state."""
            return context.get_continuous_state_vector().CopyToVector()

        # --- outputs -------------------------------------------------------------------
        def _calc_gamma(self, context, output) -> None:
            state = context.get_continuous_state_vector().CopyToVector()
            output.set_value(gamma_from_state(self.model, state)[0])

        def _calc_gamma_dot(self, context, output) -> None:
            state = context.get_continuous_state_vector().CopyToVector()
            output.set_value(gamma_from_state(self.model, state)[1])

        # --- dynamics ------------------------------------------------------------------
        def DoCalcTimeDerivatives(self, context, derivatives) -> None:  # noqa: N802
            # The `state` output port's copy, which Drake caches per context (stage 2 has
            # read it already or reads it next): one call instead of two on the context.
            # It is stale-proof: after a rejected error-controlled step Drake restores the
            # state without marking state-only caches stale (state_tickets.py), but this
            # port depends on the time too, which the restore does change.
            state = self.state_port.Eval(context)
            # Checked finite on the way to Python scalars (one tolist() each, reused below).
            entries = shared_finite_scalars("plant state", state, context, STATE_NAMES)
            torque = _motor_torque(finite_scalars("actuation", self.actuation_port.Eval(context),
                                                  context, ACTUATION_LABELS),
                                   self._torque_limits)
            derivatives.SetFromVector(state_derivatives(self.model, state, torque,
                                                        entries=entries))

    return Impl


SphericalRobotPlant = SphericalRobotPlant_[None]
