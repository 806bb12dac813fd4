"""Desired pendulum tilt -> desired actuator angles and rates (eq. 20–28).

``R_IP,d = Rz(β2) Rx(β1)`` (eq. 20) is the pendulum attitude wanted in the inertial frame.
Seen from the shell it is ``R = R_ISᵀ R_IP,d`` (eq. 24–25), written ``Rx(αD) Ry(αP) Rz(αv)``
(eq. 26) with a virtual angle ``αv`` about the pendulum's own axis that does not matter. Only
the third column ``n = R e_z = R_ISᵀ z_d`` (the pendulum axis seen from the shell) enters:

    n = (sin αP, −sin αD cos αP, cos αD cos αP),
    αD,d = atan2(−n_y, n_z),   αP,d = atan2(n_x, sqrt(n_y² + n_z²))      (eq. 27–28)

(the printed eq. 28 uses the first row, ``sqrt(R11² + R12²)``, which equals ``ρ`` here).
"""

from __future__ import annotations

import dataclasses
import math
import sys
from collections.abc import Sequence
from typing import Any

import numpy as np
from pydrake.systems.framework import LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from .. import signals
from ..caching import InputMemo
from ..dynamics import STATE_SIZE, StateIndex
from ..params import RobotParams
from ..rotations import nearest_branch, rot_x, rot_z, rotation_rows
from ..scalar import scalar_math, value_of
from ..scalar_types import SCALAR_TYPES
from ..state_tickets import declare_state_copy_port, state_and_time
from .pointing import AngleMapperConfig, pointing_law, resolved_config
from .port_values import finite_scalars, scalars
from .sampled_state import ControllerState

__all__ = ["actuator_angles_for_tilt", "actuator_angles_for_axis", "pendulum_axis_desired",
           "pendulum_axis_from_tilt_vector", "PendulumAngleMapper",
           "PendulumAngleMapper_", "GIMBAL_LOCK_GUARD", "AngleMapperConfig"]

#: Default floor on ``ρ = sqrt(n_y² + n_z²) = |cos αP|`` in the paper mode's rates [-]. Below it
#: (within 0.057° of the gimbal lock ``αP = ±π/2``) ``α̇D,d = (n_y ṅ_z − n_z ṅ_y)/(ρ·guard)``
#: instead of ``/ρ²``, so ``|α̇D,d| <= |ṅ| / guard`` stays finite (continuous at ρ = guard).
GIMBAL_LOCK_GUARD = AngleMapperConfig.gimbal_lock_guard

#: ``ρ`` below which the mechanism counts as exactly at the gimbal lock [-] (round-off level):
#: αD is then undefined and ``αD,d`` holds the present αD.
_LOCKED = 1e-12

_E_Z = np.array([0.0, 0.0, 1.0])


def pendulum_axis_desired(beta1: Any, beta2: Any) -> np.ndarray:
    """``z_d = Rz(β2) Rx(β1) e_z`` = ``(sin β2 sin β1, −cos β2 sin β1, cos β1)``, frame I."""
    return rot_z(beta2) @ (rot_x(beta1) @ _E_Z)


def pendulum_axis_from_tilt_vector(tilt: Any) -> np.ndarray:
    """``z_d`` of a tilt vector ``t = β1 (−sin β2, cos β2)`` (``tilt.tilt_vector``), frame I:
    ``(−t_x sin β1/β1, −t_y sin β1/β1, cos β1)`` with ``β1 = |t|``; equal to
    :func:`pendulum_axis_desired` and smooth through ``t = 0`` (series there)."""
    return np.array(_axis_from_tilt(tilt[0], tilt[1]))


def _axis_from_tilt(t_x: Any, t_y: Any) -> tuple:
    squared = t_x * t_x + t_y * t_y
    if value_of(squared) < 1e-8:
        sinc = 1.0 - squared / 6.0 + squared * squared / 120.0
        cosine = 1.0 - squared / 2.0 + squared * squared / 24.0
    else:
        ops = scalar_math(squared)
        beta1 = ops.sqrt(squared)
        sinc, cosine = ops.sin(beta1) / beta1, ops.cos(beta1)
    return (-t_x * sinc, -t_y * sinc, cosine)


def actuator_angles_for_tilt(R_IS: np.ndarray, omega_S: np.ndarray, beta1: Any, beta2: Any,
                             alpha_now: np.ndarray,
                             guard: float = GIMBAL_LOCK_GUARD) -> tuple[np.ndarray, np.ndarray]:
    """:func:`actuator_angles_for_axis` for the polar tilt ``(β1, β2)`` [rad] (eq. 20)."""
    return actuator_angles_for_axis(R_IS, omega_S, pendulum_axis_desired(beta1, beta2),
                                    alpha_now, guard)


def actuator_angles_for_axis(R_IS: np.ndarray, omega_S: np.ndarray, z_d: np.ndarray,
                             alpha_now: np.ndarray,
                             guard: float = GIMBAL_LOCK_GUARD) -> tuple[np.ndarray, np.ndarray]:
    """Desired actuator angles and rates for a desired tilt (eq. 20–28).

    Args:
        R_IS: shell orientation (shell -> inertial), 3×3.
        omega_S: shell angular velocity [rad/s], expressed in I.
        z_d: desired pendulum axis ``R_IP,d e_z`` in I (eq. 20; unit vector).
        alpha_now: present ``(αD, αP)`` [rad], continuous (not wrapped).
        guard: floor on ``ρ = sqrt(n_y² + n_z²)`` in the rates (see ``GIMBAL_LOCK_GUARD``).

    Returns:
        ``(alpha_d, alpha_rate_d)``: ``(αD,d, αP,d)`` [rad], each moved to the ``2πk`` branch
        nearest ``alpha_now`` (continuous-rotation joints), and their rates [rad/s] with the
        tilt held fixed: ``ṅ = −R_ISᵀ (ω_S × z_d)``,
        ``α̇D = (n_y ṅ_z − n_z ṅ_y) / ρ²``, ``α̇P = ṅ_x ρ − n_x ρ̇`` (``n_x² + ρ² = 1``),
        ``ρ̇ = (n_y ṅ_y + n_z ṅ_z) / ρ``; for ``ρ < guard`` one factor ρ of ``ρ²`` is replaced
        by ``guard`` (see ``GIMBAL_LOCK_GUARD``). At the gimbal lock itself (``ρ < 1e-12``)
        αD is undefined and ``αD,d`` holds the present αD.
    """
    return _angles_for_axis(scalars(R_IS), scalars(omega_S), scalars(z_d),
                            scalars(alpha_now), guard)


def _angles_for_axis(R_IS, omega_S, z_d, alpha_now, guard: float):
    """:func:`actuator_angles_for_axis` on Python scalars (``R_IS`` as rows)."""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R_IS
    z0, z1, z2 = z_d
    w0, w1, w2 = omega_S
    # n = R_ISᵀ z_d and ṅ = −R_ISᵀ (ω_S × z_d).
    n0, n1, n2 = (r00 * z0 + r10 * z1 + r20 * z2, r01 * z0 + r11 * z1 + r21 * z2,
                  r02 * z0 + r12 * z1 + r22 * z2)
    c0, c1, c2 = w1 * z2 - w2 * z1, w2 * z0 - w0 * z2, w0 * z1 - w1 * z0
    d0 = -(r00 * c0 + r10 * c1 + r20 * c2)
    d1 = -(r01 * c0 + r11 * c1 + r21 * c2)
    d2 = -(r02 * c0 + r12 * c1 + r22 * c2)
    rho_squared = n1 * n1 + n2 * n2
    ops = scalar_math(rho_squared)
    rho_value = math.sqrt(value_of(rho_squared))
    if rho_value < _LOCKED:
        alpha_D = alpha_now[0] + 0.0 * n1
        rho = 0.0 * n1
        rho_value = 0.0
    else:
        alpha_D = nearest_branch(ops.atan2(-n1, n2), alpha_now[0])
        rho = ops.sqrt(rho_squared)
    alpha_P = nearest_branch(ops.atan2(n0, rho), alpha_now[1])
    cross = n1 * d2 - n2 * d1   # ~ ρ |ṅ|
    if rho_value >= guard:
        rate_D = cross / rho_squared
        rho_dot = (n1 * d1 + n2 * d2) / rho
    elif rho_value > 0.0:
        # Near the gimbal lock: one ρ in the denominator floored at `guard`, so
        # |α̇D| <= |ṅ| / guard; ρ̇ (a projection of ṅ, bounded by |ṅ|) stays exact.
        rate_D = cross / (rho * guard)
        rho_dot = (n1 * d1 + n2 * d2) / rho
    else:
        rate_D = 0.0 * cross
        rho_dot = 0.0 * cross
    rate_P = d0 * rho - n0 * rho_dot
    return np.array([alpha_D, alpha_P]), np.array([rate_D, rate_P])


@TemplateSystem.define("PendulumAngleMapper_", T_list=SCALAR_TYPES, scope=sys.modules[__name__])
def PendulumAngleMapper_(T):
    """Templated angle mapper; use :data:`PendulumAngleMapper` for ``float``."""

    class Impl(LeafSystem_[T]):
        """Desired tilt -> desired actuator angles, rates and accelerations (eq. 20–28).

        Two modes (``AngleMapperConfig.mode``):

        - ``"robust"`` (default): the singularity-robust law of ``pointing.py`` (damped least
          squares, closed-loop inverse kinematics). Continuous state ``(α_d, α̇_d)`` (4),
          set from the plant's ``(α, α̇)`` by an initialisation event (``Simulator.Initialize``;
          α̇_d clipped to the rate limit). Guarantees: ``|α̇_d,i| <= rate_limit``,
          ``|α̈_d,i| <= acceleration_limit``; the pointing error (angle between the pendulum
          axis that α_d gives and the desired one) is an output, not bounded a priori.
          ``alpha_desired`` and ``alpha_rate_desired`` depend on the state only (no direct
          feedthrough); ``alpha_acceleration_desired`` is the state's own derivative, so a
          stage 2 that feeds it forward (PFL: ``u = α̈_d + Kd ė + Kp e``) makes the actuator
          error obey exactly its designed poles.
        - ``"paper"``: the paper's exact extraction, stateless (eq. 27–28,
          :func:`actuator_angles_for_axis`); ``alpha_acceleration_desired`` and
          ``pointing_error`` are zero. Its αD rate grows like ``1/|cos αP|`` near the keyhole.

        Ports:
            input ``tilt_vector`` (2): the tilt ``t = β1 (−sin β2, cos β2)`` [rad], frame I
                (``tilt.tilt_vector``; ``R_IP,d = Rz(β2) Rx(β1)``, eq. 20).
            input ``state`` (13): plant state (``dynamics.StateIndex``); uses ``R_IS``, ``ω_S``
                [rad/s] in I and the present ``(αD, αP)`` (and ``α̇`` at initialisation).
            output ``alpha_desired`` (2): ``(αD,d, αP,d)`` [rad] (continuous-rotation joints).
            output ``alpha_rate_desired`` (2): ``(α̇D,d, α̇P,d)`` [rad/s].
            output ``alpha_acceleration_desired`` (2): ``(α̈D,d, α̈P,d)`` [rad/s²].
            output ``angle_mapper_state`` (4, robust mode only): the state ``(α_d, α̇_d)``
                [rad, rad/s] (``signals.ANGLE_MAPPER_STATE``), one copy per state
                (``closed_loop.connect_loop`` feeds stage 2 from it).
            output ``pointing_error`` (1): angle [rad] between ``n(α_d)`` and ``n_d``.

        Args:
            config: an :class:`~spherobot_drake.control.pointing.AngleMapperConfig`. An
                automatic (zero) acceleration limit is taken from ``params``,
                ``torque_limits`` and ``max_tilt`` (``pointing.acceleration_limit_for``).
            gimbal_lock_guard: shortcut for ``config.gimbal_lock_guard`` (paper mode).
            params: the robot (default ``RobotParams()``); torque_limits: (τ_D, τ_P) limits
                [N·m] (default 5, 5); max_tilt: stage 1's largest tilt [rad] (default 0.5).
            sample_period: 0 (default): ``(α_d, α̇_d)`` is a continuous state; > 0 [s]: a
                discrete state sampled with a discrete plant (``sampled_state.py``: forward
                Euler at each plant update; the rate and acceleration bounds then hold to
                first order in the period).

        A non-finite input raises ``validation.NonFiniteSignalError``.
        """

        def _construct(self, gimbal_lock_guard: float | None = None, *,
                       config: AngleMapperConfig | None = None, mode: str | None = None,
                       params: RobotParams | None = None,
                       torque_limits: Sequence[float] = (5.0, 5.0), max_tilt: float = 0.5,
                       sample_period: float = 0.0, converter=None) -> None:
            LeafSystem_[T].__init__(self, converter=converter)
            config = dataclasses.replace(config) if config is not None else AngleMapperConfig()
            if gimbal_lock_guard is not None:
                config.gimbal_lock_guard = gimbal_lock_guard
            if mode is not None:
                config.mode = mode
            self.config = resolved_config(_validated(config), params or RobotParams(),
                                          torque_limits, max_tilt)
            self.mode = self.config.mode
            self.gimbal_lock_guard = self.config.gimbal_lock_guard
            self.tilt_port = self.DeclareVectorInputPort("tilt_vector", 2)
            self.state_port = self.DeclareVectorInputPort("state", STATE_SIZE)
            self._port_indices = (int(self.tilt_port.get_index()),
                                  int(self.state_port.get_index()))
            self.sample_period = sample_period
            if self.mode == "robust":
                self.controller_state = ControllerState(self, 4, self._rates, sample_period,
                                                        rates_take_state=True)
                state_only = state_and_time(self)  # stale-proof (state_tickets.py)
                self.DeclareVectorOutputPort("alpha_desired", 2, self._calc_state_alpha,
                                             prerequisites_of_calc=state_only)
                self.DeclareVectorOutputPort("alpha_rate_desired", 2, self._calc_state_rate,
                                             prerequisites_of_calc=state_only)
                self.DeclareInitializationUnrestrictedUpdateEvent(self._initialise)
                # The whole state (α_d, α̇_d). Continuous: a copy recomputed after a rejected
                # step too (state_tickets.py; Drake's DeclareStateOutputPort would not be).
                # Sampled (discrete): no integrator restores it, so Drake's own port.
                if self.controller_state.sampled:
                    self.state_output = self.DeclareStateOutputPort(
                        signals.ANGLE_MAPPER_STATE.name, self.controller_state.index)
                else:
                    self.state_output = declare_state_copy_port(
                        self, signals.ANGLE_MAPPER_STATE.name, 4, self._state_vector)
            else:
                self.state_output = None
                self.DeclareVectorOutputPort("alpha_desired", 2, self._calc_alpha)
                self.DeclareVectorOutputPort("alpha_rate_desired", 2, self._calc_alpha_rate)
            # The outputs share one computation per distinct inputs and state (float
            # contexts; the law reads no time), its key reading the state through the
            # state output (the copy port; sampled: Drake's port of the discrete state).
            self.mapping_cache = InputMemo(self, self._calc_mapping, pass_inputs=True,
                                           uses_time=False, state_port=self.state_output)
            self.acceleration_port = self.DeclareVectorOutputPort(
                "alpha_acceleration_desired", 2, self._calc_alpha_acceleration)
            self.DeclareVectorOutputPort("pointing_error", 1, self._calc_pointing_error)

        def _construct_copy(self, other, converter=None) -> None:
            Impl._construct(self, config=other.config, sample_period=other.sample_period,
                            converter=converter)

        def _inputs(self, context, inputs):
            """``(tilt, state)`` as lists from the input values (``caching`` passes them),
            checked finite."""
            i, j = self._port_indices
            tilt, state = inputs[i], inputs[j]
            return (finite_scalars("tilt_vector input", tilt, context,
                                   signals.TILT_VECTOR.labels),
                    finite_scalars("state input", state, context, signals.STATE.labels))

        def _calc_mapping(self, context, inputs):
            tilt, x = self._inputs(context, inputs)
            R_IS = rotation_rows(x[StateIndex.QUATERNION])
            z_d = _axis_from_tilt(*tilt)
            if self.mode == "paper":
                return _angles_for_axis(R_IS, x[StateIndex.OMEGA], z_d, x[StateIndex.ALPHA],
                                        self.gimbal_lock_guard)
            xc = self.mapping_cache.state  # the state the memo has read (float contexts)
            xc = (xc if xc is not None else self.controller_state.value(context)).tolist()
            return pointing_law(R_IS, x[StateIndex.OMEGA], z_d, xc[0:2], xc[2:4], self.config)

        def _initialise(self, context, state) -> None:
            x = self.state_port.Eval(context).tolist()
            limit = self.config.rate_limit
            rates = [min(max(rate, -limit), limit) for rate in x[StateIndex.ALPHA_DOT]]
            self.controller_state.set(state, x[StateIndex.ALPHA] + rates)

        def _state_vector(self, context):
            """``(α_d, α̇_d)``: the context's Drake vector of the continuous state (no copy),
            which the state-copy port copies in one call (a sampled state has Drake's own
            port)."""
            return context.get_continuous_state_vector()

        def _calc_state_alpha(self, context, output) -> None:
            output.SetFromVector(self.state_output.Eval(context)[0:2])

        def _calc_state_rate(self, context, output) -> None:
            output.SetFromVector(self.state_output.Eval(context)[2:4])

        def _calc_alpha(self, context, output) -> None:
            output.SetFromVector(self.mapping_cache.Eval(context)[0])

        def _calc_alpha_rate(self, context, output) -> None:
            output.SetFromVector(self.mapping_cache.Eval(context)[1])

        def _calc_alpha_acceleration(self, context, output) -> None:
            if self.mode == "paper":
                output.SetFromVector(np.zeros(2))
                return
            # The two entries set one by one: cheaper than an array for SetFromVector.
            accel_D, accel_P = self.mapping_cache.Eval(context).alpha_acceleration
            output.SetAtIndex(0, accel_D)
            output.SetAtIndex(1, accel_P)

        def _calc_pointing_error(self, context, output) -> None:
            if self.mode == "paper":
                output.SetFromVector(np.zeros(1))
                return
            output.SetAtIndex(0, self.mapping_cache.Eval(context).pointing_error)

        def _rates(self, context, state=None):
            """``d/dt (α_d, α̇_d) = (α̇_d, α̈_d)`` (robust mode): an array, or with ``state``
            (``(α_d, α̇_d)`` as a list, when the caller has it: a sample,
            ``sampled_state.py``) a list."""
            # α̈_d from its output port, which Drake caches per context (no recomputation and
            # no memo look-up: stage 2 has evaluated it already).
            if state is not None:
                return [state[2], state[3], *self.acceleration_port.Eval(context).tolist()]
            rates = self.state_output.Eval(context)  # a copy
            rates[0:2] = rates[2:4]
            rates[2:4] = self.acceleration_port.Eval(context)
            return rates

        def DoCalcTimeDerivatives(self, context, derivatives) -> None:  # noqa: N802
            if self.mode == "paper" or self.controller_state.sampled:
                return
            derivatives.SetFromVector(self._rates(context))

    return Impl


def _validated(config: AngleMapperConfig) -> AngleMapperConfig:
    try:
        return config.validate()
    except ValueError as error:
        # Keep the historical name of the paper mode's guard in the message.
        if "gimbal_lock_guard" in str(error):
            raise ValueError(str(error).replace("AngleMapperConfig.gimbal_lock_guard",
                                                "PendulumAngleMapper.gimbal_lock_guard")
                             ) from None
        raise


PendulumAngleMapper = PendulumAngleMapper_[None]
