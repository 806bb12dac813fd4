"""The β → α block: desired pendulum tilt -> desired actuator angles, rates and accelerations.

A Drake ``LeafSystem`` around two laws: the paper's exact extraction (eq. 20–28,
``axis_angles.py``, whose functions this module re-exports) and the singularity-robust law
of ``pointing.py``, whose state ``(α_d, α̇_d)`` is continuous, sampled by the block
(``sampled_state.ControllerState``) or held by Drake outside it (``held_state``,
``sampled_state.add_held_state``).
"""

from __future__ import annotations

import dataclasses
import sys
import weakref
from collections.abc import Sequence

import numpy as np
from pydrake.systems.framework import LeafSystem, LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from .. import signals
from ..caching import InputMemo
from ..dynamics import STATE_SIZE, StateIndex
from ..params import RobotParams
from ..rotations import rotation_rows
from ..scalar_types import SCALAR_TYPES
from ..state_tickets import declare_state_copy_port, state_and_time
from .axis_angles import (
    GIMBAL_LOCK_GUARD,
    actuator_angles_for_axis,
    actuator_angles_for_tilt,
    angles_for_axis_rows,
    axis_from_tilt,
    pendulum_axis_desired,
    pendulum_axis_from_tilt_vector,
)
from .pointing import AngleMapperConfig, pointing_law, resolved_config
from .port_values import finite_scalars, scalars, shared_finite_scalars
from .sampled_state import ControllerState, add_held_state

__all__ = ["actuator_angles_for_tilt", "actuator_angles_for_axis", "pendulum_axis_desired",
           "pendulum_axis_from_tilt_vector", "PendulumAngleMapper",
           "PendulumAngleMapper_", "GIMBAL_LOCK_GUARD", "AngleMapperConfig"]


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
            output ``angle_mapper_state`` (4, robust mode only; with ``held_state`` an
                input): the state ``(α_d, α̇_d)`` [rad, rad/s] (``signals.ANGLE_MAPPER_STATE``),
                one copy per state (``closed_loop.connect_loop`` feeds stage 2 from it).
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
            held_state: with ``sample_period > 0`` (robust mode): the same sampled state held
                by Drake outside the block (:meth:`add_state_holder`: a C++ ``LinearSystem``
                takes each forward-Euler sample, bit for bit the block's own, without a
                Python call per update); the block then has an input ``angle_mapper_state``
                (4) instead of that output, and no state. ``closed_loop`` builds the sampled
                mapper so.

        A non-finite input raises ``validation.NonFiniteSignalError``.
        """

        def _construct(self, gimbal_lock_guard: float | None = None, *,
                       config: AngleMapperConfig | None = None, mode: str | None = None,
                       params: RobotParams | None = None,
                       torque_limits: Sequence[float] = (5.0, 5.0), max_tilt: float = 0.5,
                       sample_period: float = 0.0, held_state: bool = False,
                       converter=None) -> None:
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
            self.sample_period, self.held_state = sample_period, held_state
            self.controller_state = self.state_output = self.held_state_port = None
            if held_state and not (self.mode == "robust" and sample_period > 0.0):
                raise ValueError("PendulumAngleMapper: held_state=True needs the robust mode "
                                 f"and sample_period > 0; got mode {self.mode!r}, "
                                 f"sample_period {sample_period!r}")
            if held_state:
                # (α_d, α̇_d) held by Drake outside the block (add_state_holder), read here.
                self.held_state_port = self.DeclareVectorInputPort(
                    signals.ANGLE_MAPPER_STATE.name, 4)
                self._held_index = int(self.held_state_port.get_index())
                held = {self.input_port_ticket(self.held_state_port.get_index())}
                self.DeclareVectorOutputPort("alpha_desired", 2, self._calc_held_alpha,
                                             prerequisites_of_calc=held)
                self.DeclareVectorOutputPort("alpha_rate_desired", 2, self._calc_held_rate,
                                             prerequisites_of_calc=held)
                self._held_start = None
                self.DeclareInitializationUnrestrictedUpdateEvent(self._initialise)
            elif self.mode == "robust":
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
                        self, signals.ANGLE_MAPPER_STATE.name, 4, None)  # all of it
            else:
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
            # (weak reference to the context, d/dt (α_d, α̇_d)) of the last calc of
            # alpha_acceleration_desired (float contexts, robust continuous mode): the
            # derivative, while Drake's cache of that output is up to date in that context
            # (DoCalcTimeDerivatives).
            self._calc_rates = None
            self._acceleration_entry = self.acceleration_port.cache_entry()
            self._keeps_rates = (isinstance(self, LeafSystem) and self.state_output is not None
                                 and not self.controller_state.sampled)

        def _construct_copy(self, other, converter=None) -> None:
            Impl._construct(self, config=other.config, sample_period=other.sample_period,
                            held_state=other.held_state, converter=converter)

        def _inputs(self, context, inputs):
            """``(tilt, state)`` as lists from the input values (``caching`` passes them),
            checked finite."""
            i, j = self._port_indices
            tilt, state = inputs[i], inputs[j]
            return (finite_scalars("tilt_vector input", tilt, context,
                                   signals.TILT_VECTOR.labels),
                    shared_finite_scalars("state input", state, context, signals.STATE.labels))

        def _calc_mapping(self, context, inputs):
            tilt, x = self._inputs(context, inputs)
            R_IS = rotation_rows(x[StateIndex.QUATERNION])
            z_d = axis_from_tilt(*tilt)
            if self.mode == "paper":
                return angles_for_axis_rows(R_IS, x[StateIndex.OMEGA], z_d,
                                            x[StateIndex.ALPHA], self.gimbal_lock_guard)
            if self.held_state:
                xc = finite_scalars("angle_mapper_state input",
                                    inputs[self._held_index], context,
                                    signals.ANGLE_MAPPER_STATE.labels)
            else:
                xc = self.mapping_cache.state  # the state the memo has read (float contexts)
                xc = (xc if xc is not None else self.controller_state.value(context)).tolist()
            return pointing_law(R_IS, x[StateIndex.OMEGA], z_d, xc[0:2], xc[2:4], self.config)

        def initial_state(self, x: Sequence) -> list:
            """``(α_d, α̇_d)`` at the start [rad, rad/s]: the plant's ``(α, α̇)`` from the
            13-entry state ``x``, ``α̇`` clipped to the rate limit."""
            x = scalars(x)
            limit = self.config.rate_limit
            rates = [min(max(rate, -limit), limit) for rate in x[StateIndex.ALPHA_DOT]]
            return x[StateIndex.ALPHA] + rates

        def _initialise(self, context, state) -> None:
            start = self.initial_state(self.state_port.Eval(context))
            if self.held_state:  # for the holder's initialisation, which runs next
                self._held_start = start
            else:
                self.controller_state.set(state, start)

        def _take_held_start(self) -> list:
            start, self._held_start = self._held_start, None
            if start is None:
                raise RuntimeError("angle_mapper_state: initialised before its angle mapper "
                                   "(the mapper's initialisation event did not run)")
            return start

        def add_state_holder(self, builder):
            """With ``held_state``: add to ``builder`` (which holds this block) the Drake
            system that holds ``(α_d, α̇_d)`` (subsystem ``angle_mapper_state``,
            ``sampled_state.add_held_state``): ``(α_d, α̇_d) += h (α̇_d, α̈_d)`` every
            ``sample_period`` ``h`` from this block's ``alpha_acceleration_desired``,
            started at :meth:`initial_state` of the ``state`` input (this block's
            initialisation event computes it, the holder's sets it); connect it to this
            block's ``angle_mapper_state`` input. Returns the holder's output port (the
            state, for stage 2: Drake copies it)."""
            if not self.held_state:
                raise ValueError("PendulumAngleMapper.add_state_holder needs held_state=True")
            rate_of_state = np.zeros((4, 4))
            rate_of_state[0, 2] = rate_of_state[1, 3] = 1.0  # d/dt α_d = α̇_d
            rate_of_input = np.zeros((4, 2))
            rate_of_input[2, 0] = rate_of_input[3, 1] = 1.0  # d/dt α̇_d = α̈_d
            held = add_held_state(builder, signals.ANGLE_MAPPER_STATE.name, self.sample_period,
                                  rate_of_state, rate_of_input, self.acceleration_port,
                                  self._take_held_start)
            builder.Connect(held, self.held_state_port)
            return held

        def _calc_state_alpha(self, context, output) -> None:
            output.SetFromVector(self.state_output.Eval(context)[0:2])

        def _calc_state_rate(self, context, output) -> None:
            output.SetFromVector(self.state_output.Eval(context)[2:4])

        def _calc_held_alpha(self, context, output) -> None:
            output.SetFromVector(self.held_state_port.Eval(context)[0:2])

        def _calc_held_rate(self, context, output) -> None:
            output.SetFromVector(self.held_state_port.Eval(context)[2:4])

        def _calc_alpha(self, context, output) -> None:
            output.SetFromVector(self.mapping_cache.Eval(context)[0])

        def _calc_alpha_rate(self, context, output) -> None:
            output.SetFromVector(self.mapping_cache.Eval(context)[1])

        def _calc_alpha_acceleration(self, context, output) -> None:
            if self.mode == "paper":
                output.SetFromVector(np.zeros(2))
                return
            # The two entries set one by one: cheaper than an array for SetFromVector.
            memo = self.mapping_cache
            accel_D, accel_P = memo.Eval(context).alpha_acceleration
            output.SetAtIndex(0, accel_D)
            output.SetAtIndex(1, accel_P)
            if self._keeps_rates:
                # (α̇_d, α̈_d) at this context: the state the memo's key has just read, and
                # the value written (what _rates would read back through two port Evals).
                state = memo.key_state
                if state is None:
                    self._calc_rates = None
                else:
                    state[0:2] = state[2:4]
                    state[2:4] = (accel_D, accel_P)
                    # A weak reference: a kept wrapper could outlive its context, and pybind
                    # would hand it out for a new object at the same address.
                    self._calc_rates = (weakref.ref(context), state)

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
            if self.controller_state is None or self.controller_state.sampled:
                return
            # The derivative the last calc of alpha_acceleration_desired kept, if that calc
            # was in this context and Drake has not invalidated the output there since (its
            # prerequisites are all sources: time, state, inputs): the output's cached value
            # and the state are then those of the calc (one Drake call instead of two port
            # Evals; the same numbers).
            kept = self._calc_rates
            if (kept is not None and kept[0]() is context
                    and not self._acceleration_entry.is_out_of_date(context)):
                derivatives.SetFromVector(kept[1])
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
