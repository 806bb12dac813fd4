"""A state predictor (Smith predictor on the state) between a delayed sensor and the controllers.

The sensor (``sensors.NoisySensor``) hands on, at time t in ``[kT, (k+1)T)``, the state it
sampled at ``(k − n)T`` (``T`` the sample period, ``n = delay / T``): the controllers see a
state ``delay`` to ``delay + T`` old. Stage 2's bandwidth then has to drop to keep its phase
margin (``gains.gains_for_latency``), and tracking suffers (MODEL.md, "Gains, actuator limits
and latency"). This block removes the latency with the model and the torques already sent:

* it integrates the robot's model, ``ẋ̂ = f(x̂, τ)`` (``dynamics.state_derivatives``, the same
  numpy core as the plant), driven by the torques actually applied (the loop's saturated
  ``actuation``), so between measurements ``x̂`` follows the plant continuously (no hold);
* at every sample instant it compares the measurement ``m`` of time ``t_m`` with its own
  estimate of that time, carries the difference forward to the present with the model, and
  adds it: ``x̂ ← x̂ + Ψ (m − x̂(t_m))`` (Smith 1957, on the state), re-anchored at every
  sample so that the model never runs open loop for longer than ``delay + 2T``.

Sample k (time ``kT``) sees the sensor's output from before the sensor's own update at the
same instant (Drake updates simultaneous events from one context), so ``t_m = (k − n − 1)T``.
The correction is

    δ_k = Ψ((n+1)T) (m − x̂(t_m)) − Σ_{j = k−n}^{k−1} Ψ((k − j)T) δ_j,

the measurement's error carried to now less what the corrections made since ``t_m`` (which
the block's path already carries) contribute: to first order in the corrections this is
``x̂ ← Φ(m)``, the model's flow from the measurement under the torques sent. ``Ψ(h) v`` is
one Heun step of ``δ̇ = f(x̂ + δ, τ) − f(x̂, τ)`` over h, at the present x̂ and τ (no
derivative of the model is formed). With a matched model and no noise every correction is
zero and ``x̂`` equals the plant state up to the integrator's error. With measurement noise
``x̂`` carries the latest sample's noise, as the raw measurement would.

Implementation: ``x̂ = z + K`` with ``z`` (13) continuous and the accumulated correction
``K`` (13) discrete, so a sample updates discrete state only; the estimates ``x̂(jT)`` and
corrections ``δ_j`` of the last ``n + 1`` samples are kept. With a discrete plant ``z`` is
sampled at the plant's step instead (``update_period`` > 0: forward Euler of the same
``ż = f(x̂, τ)``, ``control/sampled_state.py``), like the controllers' own states.

Until its first sample (the update at the first sample instant, t = 0 in a simulation from
rest) the block passes the measurement through.
"""

from __future__ import annotations

import sys

import numpy as np
from pydrake.systems.framework import BasicVector_, LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from ..dynamics import STATE_SIZE, shared_model, state_derivatives
from ..params import RobotParams
from ..scalar import value_of
from ..scalar_types import SCALAR_TYPES
from ..terrain import Terrain
from ..validation import check_finite, require_positive_finite
from .sampled_state import ControllerState

__all__ = ["StatePredictor", "StatePredictor_", "resolve_predict_state", "predictor_for"]


def resolve_predict_state(predict_state: bool | None, sensor) -> bool:
    """Whether a run puts a :class:`StatePredictor` between ``sensor`` and the controllers.

    ``predict_state`` None (the default of ``simulate``, of a run config's ``predict_state``
    and of the CLI without ``--predict-state``/``--no-predict-state``): on exactly when there
    is a sensor (a ``sensors.SensorConfig``) with a delay > 0 [s]. True without a sensor is a
    ``ValueError`` (there is nothing to predict from).
    """
    if predict_state is None:
        return sensor is not None and sensor.validate().delay > 0.0
    if not isinstance(predict_state, bool):
        raise ValueError(f"predict_state = {predict_state!r} is invalid; allowed: true, false "
                         "or left out (on when the sensor has a delay)")
    if predict_state and sensor is None:
        raise ValueError("predict_state = true needs a sensor (a SensorConfig, the run "
                         "config's sensor section): the predictor compensates its delay")
    return predict_state


@TemplateSystem.define("StatePredictor_", T_list=SCALAR_TYPES, scope=sys.modules[__name__])
def StatePredictor_(T):
    """Templated state predictor; use :data:`StatePredictor` for ``float``."""

    class Impl(LeafSystem_[T]):
        """Predicts the plant state from a sampled, delayed measurement (Smith predictor).

        Args:
            params: the model's parameters (the controllers' model, which may differ from the
                plant's).
            sample_period: the sensor's sample period T [s], > 0.
            delay: the sensor's delay [s], a whole number n >= 0 of sample periods.
            terrain: the ground the model assumes (``terrain.py``; flat if None).
            update_period: 0 (default): ``z`` continuous; > 0 [s]: ``z`` sampled every that
                long (a discrete plant's step, ``plants.controller_sample_period``).

        Ports:
            input ``measured_state`` (13): the sensor's output (plant-state layout).
            input ``actuation`` (2): the torques applied to the plant (τ_D, τ_P) [N·m].
            output ``predicted_state`` (13): x̂, the estimate of the present plant state.
            No direct feedthrough after the first sample (the output is state only).

        State: ``z`` (13; continuous, or discrete with ``update_period``); discrete
        ``[started, K (13), x̂ and δ at the last n + 1 sample instants (13 each), oldest
        first]``.
        """

        def _construct(self, params: RobotParams | None = None, sample_period: float = 0.01,
                       delay: float = 0.0, terrain: Terrain | None = None,
                       update_period: float = 0.0, converter=None) -> None:
            LeafSystem_[T].__init__(self, converter=converter)
            self.params = params if params is not None else RobotParams()
            self.sample_period = require_positive_finite("sample_period", sample_period)
            self.delay = require_positive_finite("delay", delay, allow_zero=True)
            steps = self.delay / self.sample_period
            if abs(steps - round(steps)) > 1e-9 * max(1.0, steps):
                raise ValueError(f"delay = {delay!r} is invalid; allowed: a whole number of "
                                 f"sample periods ({self.sample_period} s)")
            self.delay_steps = int(round(steps))
            self.terrain = (terrain if terrain is not None else Terrain()).validate()
            self.model = shared_model(self.params, self.terrain)
            # Samples kept: j = k − n − 1, ..., k − 1 (the measurement's and every later one).
            self._slots = self.delay_steps + 1
            size = STATE_SIZE * self._slots
            self._offset = slice(1, 1 + STATE_SIZE)
            self._estimates = slice(1 + STATE_SIZE, 1 + STATE_SIZE + size)
            self._corrections = slice(1 + STATE_SIZE + size, 1 + STATE_SIZE + 2 * size)
            self.update_period = update_period
            self.model_state = ControllerState(self, STATE_SIZE, self._rates, update_period)
            self._discrete_index = self.DeclareDiscreteState(
                BasicVector_[T](np.zeros(1 + STATE_SIZE + 2 * size)))
            self.measured_port = self.DeclareVectorInputPort("measured_state", STATE_SIZE)
            self.actuation_port = self.DeclareVectorInputPort("actuation", 2)
            self.DeclareVectorOutputPort(
                "predicted_state", STATE_SIZE, self._calc_prediction,
                prerequisites_of_calc={self.all_state_ticket(),
                                       self.measured_port.ticket()})
            self.DeclarePeriodicDiscreteUpdateEvent(self.sample_period, 0.0, self._on_sample)

        def _construct_copy(self, other, converter=None) -> None:
            Impl._construct(self, other.params, other.sample_period, other.delay,
                            other.terrain, other.update_period, converter=converter)

        def _discrete(self, context) -> np.ndarray:
            return context.get_discrete_state(self._discrete_index).CopyToVector()

        def _prediction(self, context, discrete: np.ndarray) -> np.ndarray:
            return self.model_state.value(context) + discrete[self._offset]

        def _calc_prediction(self, context, output) -> None:
            discrete = self._discrete(context)
            if value_of(discrete[0]) == 0.0:
                output.SetFromVector(self.measured_port.Eval(context))
            else:
                output.SetFromVector(self._prediction(context, discrete))

        def _rates(self, context):
            """``ż = f(x̂, τ)`` (0 before the first sample)."""
            discrete = self._discrete(context)
            if value_of(discrete[0]) == 0.0:
                return np.zeros(STATE_SIZE, dtype=discrete.dtype)
            torque = self.actuation_port.Eval(context)
            return state_derivatives(self.model, self._prediction(context, discrete), torque)

        def DoCalcTimeDerivatives(self, context, derivatives) -> None:  # noqa: N802
            if not self.model_state.sampled:
                derivatives.get_mutable_vector().SetFromVector(self._rates(context))

        def _propagate(self, state, torque, rates, deviation, duration):
            """A state deviation ``δ`` carried ``duration`` [s] forward by the model around
            ``state`` (Heun's method on ``δ̇ = f(x + δ, τ) − f(x, τ)``, x and τ held)."""
            if not np.any(deviation):
                return deviation
            first = state_derivatives(self.model, state + deviation, torque) - rates
            second = state_derivatives(self.model, state + deviation + duration * first,
                                       torque) - rates
            return deviation + 0.5 * duration * (first + second)

        def _on_sample(self, context, discrete_state) -> None:
            values = self._discrete(context)
            measured = self.measured_port.Eval(context)
            check_finite("state predictor input 'measured_state'", measured, context.get_time())
            estimate = self._prediction(context, values)
            slots, size = self._slots, STATE_SIZE
            if value_of(values[0]) == 0.0:
                # First sample: the state before it is taken as constant (at rest), so every
                # earlier estimate is the measurement, and x̂ = m from now on.
                offset = measured - self.model_state.value(context)
                estimates = np.tile(measured, slots)
                corrections = np.zeros(size * slots, dtype=values.dtype)
            else:
                torque = self.actuation_port.Eval(context)
                rates = state_derivatives(self.model, estimate, torque)
                estimates = values[self._estimates].reshape(slots, size)
                corrections = values[self._corrections].reshape(slots, size)
                # δ_k = Ψ((n+1)T) (m − x̂(t_m)) − Σ_{j > t_m} Ψ((k−j)T) δ_j: the measurement's
                # error carried to now, less what later corrections already carried.
                correction = self._propagate(estimate, torque, rates,
                                             measured - estimates[0], slots * self.sample_period)
                for j in range(1, slots):
                    correction = correction - self._propagate(
                        estimate, torque, rates, corrections[j],
                        (slots - j) * self.sample_period)
                offset = values[self._offset] + correction
                estimates = np.concatenate([estimates[1:].reshape(-1), estimate + correction])
                corrections = np.concatenate([corrections[1:].reshape(-1), correction])
            discrete_state.get_mutable_vector(self._discrete_index).SetFromVector(
                np.concatenate([[1.0], offset, estimates, corrections]))

    return Impl


StatePredictor = StatePredictor_[None]


def predictor_for(params: RobotParams, sensor, *, model_scale: float = 1.0,
                  predict_state: bool | None = None, terrain: Terrain | None = None,
                  update_period: float = 0.0):
    """The run's :class:`StatePredictor` (None when :func:`resolve_predict_state` says off):
    its model is ``params`` with every mass and inertia times ``model_scale`` (the
    controllers' model, ``ControllerConfig.model_scale``), at the sensor's sample period and
    delay [s], on ``terrain`` (the plant's ground; flat if None), its model's state sampled
    every ``update_period`` [s] (0: continuous). ``simulate`` and the diagram export both
    build it here."""
    if not resolve_predict_state(predict_state, sensor):
        return None
    model = params if model_scale == 1.0 else params.scaled(model_scale)
    return StatePredictor(model, sensor.sample_period, sensor.delay, terrain, update_period)
