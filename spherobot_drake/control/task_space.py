"""Controller stage 1: desired acceleration in task space -> pendulum tilt (eq. 17–19).

Three laws give the desired acceleration ``a_d = (u_d, v_d)`` [m/s²] in the inertial x–y
plane; the tilt then follows from the 1-D relation (``tilt.tilt_for_acceleration``) and the
direction convention of ``tilt.tilt_direction``.
"""

import sys
from typing import Any, NamedTuple

import numpy as np
from pydrake.systems.framework import LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from .. import signals
from ..caching import InputMemo, in_logged_pass
from ..dynamics import STATE_SIZE, RobotModel, StateIndex, planar_velocity_scalars
from ..params import RobotParams
from ..scalar import value_of
from ..scalar_types import SCALAR_TYPES
from .gains import second_order_gains
from .gimbal_guard import gimbal_guard_acceleration
from .port_values import finite_scalars, scalars, shared_finite_scalars
from .sampled_state import ControllerState
from .task_space_config import MODES, TaskSpaceConfig
from .tilt import (
    peak_acceleration_tilt,
    planar_magnitude,
    tilt_acceleration,
    tilt_constants,
    tilt_from_vector,
    tilt_vector_pair,
)
from .wobble_damping import wobble_damping_acceleration

__all__ = ["TaskSpaceConfig", "TaskSpaceController", "TaskSpaceController_", "MODES",
           "trajectory_acceleration", "setpoint_acceleration", "integration_weight"]

# The inputs' entry names (for the finiteness messages), looked up once.
_REFERENCE_LABELS = signals.REFERENCE.labels
_STATE_LABELS = signals.STATE.labels


class _LawValues(NamedTuple):
    """One evaluation of the task-space law (the block's cache entry)."""

    acceleration: Any   # a_d incl. the gimbal guard [m/s²] (a pair of scalars in trajectory mode)
    error: Any          # velocity error (velocity mode) or None [m/s]
    velocity: Any       # planar velocity [m/s] (a pair of scalars in trajectory mode)
    guard: Any          # the gimbal guard's acceleration [m/s²] or None
    tilt: Any           # tilt vector [rad]
    saturated: bool     # β1 hit max_tilt


def trajectory_acceleration(reference: np.ndarray, position: np.ndarray, velocity: np.ndarray,
                            kp: float, kd: float) -> np.ndarray:
    """Eq. 19: ``a_d = a_ref + Kd (v_ref − v) + Kp (p_ref − p)`` [m/s²], inertial frame.

    ``reference = [p_ref (2), v_ref (2), a_ref (2)]``; arrays or sequences of scalars.
    """
    return np.array(_trajectory_acceleration(scalars(reference), scalars(position),
                                             scalars(velocity), kp, kd))


def _trajectory_acceleration(reference, position, velocity, kp: float, kd: float) -> tuple:
    """:func:`trajectory_acceleration` of sequences of Python scalars, as a pair (numpy's
    per-call cost exceeds the arithmetic)."""
    px, py, vx, vy, ax, ay = reference
    (x, y), (u, v) = position, velocity
    return (ax + kd * (vx - u) + kp * (px - x), ay + kd * (vy - v) + kp * (py - y))


def setpoint_acceleration(target: np.ndarray, position: np.ndarray, velocity: np.ndarray,
                          kp: float, kd: float, max_speed: float) -> np.ndarray:
    """Speed-limited PD to a fixed point: ``a_d = Kd (sat(Kp/Kd (p_ref − p), v_max) − v)``.

    ``sat`` scales a vector down to length ``max_speed`` [m/s] keeping its direction, so the
    robot approaches like the PD (critically damped for ζ = 1, no overshoot) but cruises at
    ``max_speed`` when far away. Result [m/s²], inertial frame.
    """
    speed_command = (kp / kd) * (target - position)
    speed = value_of(planar_magnitude(speed_command[0], speed_command[1]))
    if speed > max_speed:
        speed_command = speed_command * (max_speed / planar_magnitude(*speed_command))
    return kd * (speed_command - velocity)


def integration_weight(accel: Any, error: Any, max_acceleration: float, band: float) -> Any:
    """Conditional integration with a continuous fade: ``w`` in ``ξ̇ = w e`` [-].

    ``accel`` is ``a_d`` [m/s²] and ``error`` ``e = v_ref − v`` [m/s] (frame I, 2-vectors of
    scalars); ``max_acceleration`` is ``a_max`` [m/s²], the largest ``|a_d|`` the tilt
    limit lets eq. 17 realise. While the error pushes into the limit (``a_d · e > 0``)::

        w = clip((1 + δ − |a_d| / a_max) / δ, 0, 1)

    (1 up to the limit, 0 from ``(1 + δ) a_max``, linear in ``|a_d|`` between, with its
    derivative in the band, so AutoDiff sees the fade); otherwise ``w = 1`` (the integral
    unwinds at once). ``band`` δ = 0 is the plain switch: ``w = 0`` beyond ``a_max``.
    With δ > 0 a saturated loop settles at ``|a_d| -> (1 + δ) a_max`` instead of sliding on
    ``|a_d| = a_max``. Only the branches are chosen on values; AutoDiff-safe.
    """
    if value_of(accel[0] * error[0] + accel[1] * error[1]) <= 0.0:
        return 1.0
    magnitude = planar_magnitude(accel[0], accel[1])
    ratio = value_of(magnitude) / max_acceleration
    if ratio <= 1.0:
        return 1.0
    if ratio >= 1.0 + band:
        return 0.0
    return (1.0 + band - magnitude / max_acceleration) / band


@TemplateSystem.define("TaskSpaceController_", T_list=SCALAR_TYPES, scope=sys.modules[__name__])
def TaskSpaceController_(T):
    """Templated stage-1 controller; use :data:`TaskSpaceController` for ``float``."""

    class Impl(LeafSystem_[T]):
        """Task-space controller: reference and state -> pendulum tilt (paper eq. 17–19).

        Laws (``config.mode``), with ``p = (x, y)`` and ``v = planar_velocity`` (eq. 9):

        - ``"trajectory"`` (eq. 19): ``a_d = a_ref + Kd (v_ref − v) + Kp (p_ref − p)``.
        - ``"setpoint"``: ``a_d = Kd (sat(Kp/Kd (p_ref − p), max_speed) − v)``; ``v_ref``,
          ``a_ref`` are ignored.
        - ``"velocity"`` (direction control): ``e = v_ref − v``,
          ``a_d = a_ref + Kp (b v_ref − v) + Ki ξ + Kd ė̂`` with ``ξ̇ = e`` (continuous state
          ``ξ`` [m]; ``b`` the setpoint weight, b = 1 is PI on the error).
          ``ė̂ = a_ref − v̇̂``, ``v̇̂ = (v − z)/τ``, ``ż = (v − z)/τ``: a first-order filtered
          derivative of the measured velocity (state ``z`` [m/s], only when Kd > 0; filtering
          ``v`` rather than ``e`` avoids a kick at reference steps).
          **Anti-windup** (conditional integration with a continuous fade): ``ξ̇ = w e``,
          ``w = clip((1 + δ − |a_d|/a_max)/δ, 0, 1)`` while the error pushes further into the
          tilt limit (``a_d · e > 0``; ``a_max`` the largest ``|a_d|`` eq. 17 gives within
          ``max_tilt``, δ = ``anti_windup_band``; :func:`integration_weight`), ``ξ̇ = 0``
          while the gimbal guard opposes the error (``a_guard · e < 0``); otherwise ``ξ̇ = e``.

        Then ``β1 = tilt_for_acceleration(|a_d|)`` limited to ``max_tilt`` (eq. 17, exact 1-D
        inverse) and ``β2 = tilt_direction(u_d, v_d)`` (eq. 18 with the project's convention:
        the robot accelerates toward ``a_d``). Saturation keeps the direction.

        Ports:
            input ``reference`` (6): ``[p_ref (2) m, v_ref (2) m/s, a_ref (2) m/s²]``, frame I.
            input ``state`` (13): plant state (``dynamics.StateIndex``).
            output ``tilt`` (2): ``(β1, β2)`` [rad] (eq. 17–18), for logging and plots.
            output ``tilt_vector`` (2): the same tilt as ``β1 (−sin β2, cos β2)`` [rad],
                frame I, pointing where the mass is moved; smooth through zero demand, so it
                is what the angle mapper is wired to (``tilt.tilt_vector_for_acceleration``).
            output ``acceleration_desired`` (2): ``(u_d, v_d)`` [m/s²], frame I, before the
                tilt limit.
            Both outputs are direct feedthrough of both inputs.

        Continuous state: ``ξ`` (2) in velocity mode, plus ``z`` (2) when Kd > 0; none in the
        other modes. With ``sample_period`` > 0 [s] the same state is discrete, sampled with
        a discrete plant (``sampled_state.py``: forward Euler at each plant update). A
        non-finite input raises ``validation.NonFiniteSignalError``.
        """

        def _construct(self, config: TaskSpaceConfig | None = None,
                       params: RobotParams | None = None, sample_period: float = 0.0,
                       converter=None) -> None:
            LeafSystem_[T].__init__(self, converter=converter)
            self.config = (config if config is not None else TaskSpaceConfig()).validate()
            self.params = params if params is not None else RobotParams()
            self.model = RobotModel(self.params)
            c = self.config
            self.mode = c.mode
            if c.mode == "velocity":
                self.ki, self.kp = second_order_gains(c.damping_ratio, c.natural_frequency)
            else:
                self.kp, self.kd = second_order_gains(c.damping_ratio, c.natural_frequency)
            self.velocity_kd = c.velocity_derivative_gain
            # a_max [m/s²]: eq. 17's acceleration at the tilt limit (or at the peak tilt β*).
            self._tilt_constants = tilt_constants(self.params)  # eq. 17's, computed once
            self.max_acceleration = float(tilt_acceleration(
                self.params, min(c.max_tilt, peak_acceleration_tilt(self.params))))
            self.has_filter = c.mode == "velocity" and self.velocity_kd > 0.0
            state_size = (2 + 2 * self.has_filter) if c.mode == "velocity" else 0
            self.sample_period = sample_period
            self.controller_state = (ControllerState(self, state_size, self._rates,
                                                     sample_period) if state_size else None)
            self.reference_port = self.DeclareVectorInputPort("reference", 6)
            self.state_port = self.DeclareVectorInputPort("state", STATE_SIZE)
            # The outputs and the integrator share one evaluation of the law per distinct
            # inputs (float contexts); the law reads inputs and state, no time.
            self.law_cache = InputMemo(self, self._calc_law, pass_inputs=True,
                                       uses_time=False)
            # What the law reads at every evaluation, as one tuple: each attribute read of a
            # Drake system goes through pybind (about 6 times a plain object's read).
            self._law_constants = (int(self.reference_port.get_index()),
                                   int(self.state_port.get_index()), self.model,
                                   self.mode == "trajectory", self.kp,
                                   self.kd if c.mode != "velocity" else None, self.params,
                                   c.max_tilt, self._tilt_constants, c.gimbal_guard_gain)
            self._wobble_gain = c.wobble_damping
            self.DeclareVectorOutputPort("tilt", 2, self._calc_tilt)
            self.tilt_vector_port = self.DeclareVectorOutputPort("tilt_vector", 2,
                                                                 self._calc_tilt_vector)
            self.DeclareVectorOutputPort("acceleration_desired", 2, self._calc_acceleration)
            if self.controller_state is not None and not self.controller_state.sampled:
                # Only a block with a continuous state gets the class that defines
                # DoCalcTimeDerivatives: Drake calls a Python override for every instance of
                # a class that has one (pybind looks it up per class), an empty call per
                # derivative evaluation for a stateless block (benchmarks/evaluation_cost.py).
                # Named as the block (the template names its class after it is defined).
                Integrating.__name__, Integrating.__qualname__ = Impl.__name__, Impl.__qualname__
                self.__class__ = Integrating

        def _construct_copy(self, other, converter=None) -> None:
            Impl._construct(self, other.config, other.params, other.sample_period,
                            converter=converter)

        # --- control law ---------------------------------------------------------------
        def _calc_law(self, context, inputs) -> _LawValues:
            i, j, model, trajectory, kp, kd, params, max_tilt, tilt_constants, guard_gain = (
                self._law_constants)
            # The input values (``caching`` passes them) as lists of scalars, checked finite.
            reference = finite_scalars("reference input", inputs[i], context,
                                       _REFERENCE_LABELS)
            state = shared_finite_scalars("state input", inputs[j], context, _STATE_LABELS)
            # Unpacked (dynamics.StateIndex order): cheaper than two slices of the list.
            x, y, _, _, _, _, _, _, omega_x, omega_y, _, _, _ = state
            velocity = planar_velocity_scalars(model, (omega_x, omega_y))
            if trajectory:  # eq. 19 on the pairs of scalars (no array on the hot path)
                accel = _trajectory_acceleration(reference, (x, y), velocity, kp, kd)
                error = None
            else:
                accel, error, velocity = self._law_acceleration(context, reference, (x, y),
                                                                velocity)
            # (The guard's gain tested here: a call less while it is disabled.)
            guard = None if guard_gain == 0.0 else self._guard(state)
            if guard is not None:
                accel = np.asarray(accel) + guard
            if self._wobble_gain != 0.0:  # opt-in (wobble_damping.py); off: not evaluated
                accel = np.asarray(accel) + self._wobble(state)
            tilt, saturated = tilt_vector_pair(params, accel, max_tilt, tilt_constants)
            # (a_d stays a pair in trajectory mode: only the acceleration_desired output, read
            # at the loggers' publish, needs an array.)
            # tuple.__new__: the NamedTuple without its Python-level __new__ (a call less).
            return tuple.__new__(_LawValues, (accel, error, velocity, guard, tilt, saturated))

        def _wobble(self, state):
            """The wobble damping's acceleration [m/s²] (``wobble_damping.py``)."""
            c = self.config
            return wobble_damping_acceleration(state[StateIndex.QUATERNION],
                                               state[StateIndex.OMEGA], c.wobble_damping,
                                               c.natural_frequency, self.params.radius)

        def _guard(self, state):
            """The gimbal guard's acceleration [m/s²], or None when it is disabled."""
            c = self.config
            if c.gimbal_guard_gain == 0.0:
                return None
            quaternion = state[StateIndex.QUATERNION]
            return gimbal_guard_acceleration(quaternion, c.gimbal_guard_gain,
                                             c.gimbal_guard_margin, c.gimbal_guard_width)

        def _law_acceleration(self, context, reference, position, velocity
                              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            """``(a_d, e, v)`` of the setpoint and velocity modes (arrays; the trajectory
            mode's eq. 19 is in ``_calc_law``); ``e`` is the velocity error (velocity mode)
            or None. ``reference`` a list of scalars, ``position`` and ``velocity`` (eq. 9)
            pairs of scalars."""
            reference, position = np.array(reference), np.array(position)
            velocity = np.array(velocity)
            if self.mode == "setpoint":
                return setpoint_acceleration(reference[0:2], position, velocity, self.kp,
                                             self.kd, self.config.max_speed), None, velocity
            xc = self.controller_state.value(context)
            error = reference[2:4] - velocity
            weighted_error = self.config.velocity_setpoint_weight * reference[2:4] - velocity
            accel = reference[4:6] + self.kp * weighted_error + self.ki * xc[0:2]
            if self.has_filter:
                tau = self.config.derivative_filter_time_constant
                accel_estimate = (velocity - xc[2:4]) / tau
                accel = accel + self.velocity_kd * (reference[4:6] - accel_estimate)
            return accel, error, velocity

        # --- outputs and dynamics ---------------------------------------------------------
        def _calc_tilt(self, context, output) -> None:
            # Logged only. From the tilt vector (the same values): in the step recorder's
            # pass, the law's (the memo serves it to the tilt_vector port after: no call
            # into Drake; caching.logged_pass); else the tilt_vector port's, which Drake
            # then caches for the mapper (a logger of `tilt` evaluates it first).
            vector = (self.law_cache.Eval(context).tilt if in_logged_pass()
                      else self.tilt_vector_port.Eval(context))
            output.SetFromVector(tilt_from_vector(vector))

        def _calc_tilt_vector(self, context, output) -> None:
            output.SetFromVector(self.law_cache.Eval(context).tilt)

        def _calc_acceleration(self, context, output) -> None:
            # Logged only: in the step recorder's pass the memo serves the stage's law
            # without reading the inputs (caching.logged_pass). The two entries set one by
            # one: cheaper than an array for SetFromVector.
            accel_x, accel_y = self.law_cache.Eval(context).acceleration
            output.SetAtIndex(0, accel_x)
            output.SetAtIndex(1, accel_y)

        def _rates(self, context):
            """``(ξ̇, ż)`` (velocity mode): the velocity error weighted by the anti-windup
            (:func:`integration_weight`) and the derivative filter's rate."""
            law = self.law_cache.Eval(context)
            accel, error, guard = law.acceleration, law.error, law.guard
            # Anti-windup: hold the integral while the gimbal guard stops the error from
            # being corrected; fade it out past the tilt limit.
            held_by_guard = guard is not None and value_of(guard @ error) < 0.0
            if held_by_guard:
                integral_rate = 0.0 * error
            elif self.config.anti_windup_band == 0.0:   # the old switch, for reproduction
                pushing = law.saturated and value_of(accel @ error) > 0.0
                integral_rate = 0.0 * error if pushing else error
            else:
                integral_rate = integration_weight(accel, error, self.max_acceleration,
                                                   self.config.anti_windup_band) * error
            if not self.has_filter:
                return integral_rate
            xc = self.controller_state.value(context)
            tau = self.config.derivative_filter_time_constant
            return np.concatenate([integral_rate, (law.velocity - xc[2:4]) / tau])

        def integral_state(self, context) -> np.ndarray:
            """The integral ``ξ = ∫ e dt`` [m] (velocity mode), a copy."""
            if self.mode != "velocity":
                raise ValueError(f"integral_state: mode = {self.mode!r} has no integrator")
            return self.controller_state.value(context)[0:2]

    class Integrating(Impl):
        """The block with a continuous state (velocity mode, not sampled): its
        ``DoCalcTimeDerivatives`` (``_construct`` picks the class)."""

        def DoCalcTimeDerivatives(self, context, derivatives) -> None:  # noqa: N802
            derivatives.SetFromVector(self._rates(context))

    return Impl


TaskSpaceController = TaskSpaceController_[None]
