"""Which integrator a run uses, chosen from the robot's time scales (issue 17).

Drake's explicit, error-controlled RK3 (``runge_kutta3``) is the cheapest integrator for the
closed loop as long as its step is set by accuracy. Its stability interval on the negative
real axis is ``h |λ| <= 2.51``, so a loop with a fast, well-damped mode ``λ`` forces
``h <= 2.51/|λ|`` whatever the accuracy asked for: three derivative evaluations per step,
``≈ 1.2 |λ|`` evaluations per simulated second. Drake's L-stable ``radau3`` has no such bound,
but each step costs Newton iterations on a finite-difference Jacobian: measured here about
18 evaluations per step at steps of about 20 ms on a stiff loop, ``≈ 900`` evaluations per
simulated second (``benchmarks/run.py``, stiff robot row). Hence the rule
(:func:`integrator_for_rate`): RK3 while the fastest rate is below :data:`STIFF_RATE`,
``radau3`` above it.

Two time scales are measured before the run (:func:`choose_integrator`), both at the run's
initial state:

* the **closed loop's** fastest mode: the largest ``|λ|`` of the diagram's linearisation
  (Drake's ``FirstOrderTaylorApproximation`` on ``AutoDiffXd``), which holds the designed
  loops (PFL poles, the angle mapper's ``K_v``, a servo's PD against the joint inertia);
* the **joint friction's** rate ``b/J_eff``: the largest eigenvalue of ``S⁻¹ B`` with ``S`` the
  actuators' effective inertia (``reduced_equations.ActuatorReduction``, eq. 29–32) and
  ``B = diag(b + c/ε)`` the friction's slope (viscous plus the smoothed Coulomb law's slope at
  rest). Exact PFL cancels friction, so it is not a mode of the loop, but it is one whenever a
  torque saturates (or the controller's model is wrong): tiny inertias with ordinary friction
  make the robot stiff then.

The choice and both rates are reported in ``SimulationResult.statistics`` (``"integrator"``,
``"integrator_reason"``, ...). A caller that passes a ``SimulatorConfig`` gets that config.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from pydrake.systems.analysis import SimulatorConfig
from pydrake.systems.framework import InputPortSelection, OutputPortSelection
from pydrake.systems.primitives import FirstOrderTaylorApproximation

from .dynamics import RobotModel
from .params import RobotParams
from .reduced_equations import actuator_reduction, reduced_equations

__all__ = ["IntegratorChoice", "STIFF_RATE", "RK3_STABILITY_LIMIT", "explicit_config",
           "stiff_config", "integrator_for_rate", "friction_rate", "closed_loop_rate",
           "choose_integrator", "given_integrator"]

#: ``h |λ|`` at the end of RK3's stability interval on the negative real axis [-].
RK3_STABILITY_LIMIT = 2.51

#: Fastest rate [1/s] above which ``radau3`` is cheaper than RK3 (module docstring):
#: RK3 costs ``3 |λ| / 2.51 ≈ 1.2 |λ|`` evaluations per simulated second, radau3 about 900.
STIFF_RATE = 800.0


def explicit_config() -> SimulatorConfig:
    """Error-controlled RK3, accuracy 1e-2, max step 0.02 s (README, "Performance")."""
    return SimulatorConfig(integration_scheme="runge_kutta3", max_step_size=0.02,
                           accuracy=1e-2, use_error_control=True)


def stiff_config() -> SimulatorConfig:
    """Error-controlled ``radau3`` (L-stable, third order), accuracy 1e-2, max step 0.05 s.

    Not the first-order implicit Euler schemes: their numerical damping shrinks the
    quaternion's norm on every step (``|q|`` drifts past the monitor's 1e-3 in a fraction of a
    second of rolling).
    """
    return SimulatorConfig(integration_scheme="radau3", max_step_size=0.05, accuracy=1e-2,
                           use_error_control=True)


@dataclasses.dataclass(frozen=True)
class IntegratorChoice:
    """The integrator of a run and why.

    Fields:
        config: the Drake ``SimulatorConfig`` used.
        closed_loop_rate: fastest ``|λ|`` of the loop's linearisation at the start [1/s]
            (NaN if not measured).
        friction_rate: largest ``b/J_eff`` of the joint friction at the start [1/s] (NaN if
            not measured).
        reason: one sentence, for ``SimulationResult.statistics``.
    """

    config: SimulatorConfig
    closed_loop_rate: float
    friction_rate: float
    reason: str

    def statistics(self) -> dict:
        """Entries for ``SimulationResult.statistics``."""
        c = self.config
        return {"integrator": c.integration_scheme, "accuracy": c.accuracy,
                "max_step_size": c.max_step_size, "error_control": c.use_error_control,
                "closed_loop_rate": self.closed_loop_rate, "friction_rate": self.friction_rate,
                "integrator_reason": self.reason}


def given_integrator(config: SimulatorConfig) -> IntegratorChoice:
    """The choice for a caller's own ``SimulatorConfig`` (nothing measured)."""
    return IntegratorChoice(config, math.nan, math.nan, "given by the caller")


def integrator_for_rate(rate: float) -> tuple[SimulatorConfig, str]:
    """RK3 (:func:`explicit_config`) for ``rate <= STIFF_RATE`` [1/s], else radau3, with the
    reason. A rate that could not be measured (NaN) keeps RK3."""
    if not rate > STIFF_RATE:
        bound = RK3_STABILITY_LIMIT / rate if rate > 0.0 else math.inf
        return explicit_config(), (f"explicit RK3: fastest rate {rate:.4g} 1/s <= "
                                   f"{STIFF_RATE:g} 1/s (RK3 stable for steps up to "
                                   f"{bound:.3g} s)")
    return stiff_config(), (f"implicit radau3: fastest rate {rate:.4g} 1/s > {STIFF_RATE:g} "
                            f"1/s would hold RK3 to steps of {RK3_STABILITY_LIMIT / rate:.3g} s")


def friction_rate(params: RobotParams, state: np.ndarray) -> float:
    """Largest eigenvalue [1/s] of ``S⁻¹ B`` at ``state``: the joint friction's rate against
    the actuators' effective inertia ``S`` (eq. 29–32), ``B = diag(b + c/ε)`` per joint."""
    model = RobotModel(params)
    mass, forces = reduced_equations(model, np.asarray(state, dtype=float).tolist())
    inertia = np.array(actuator_reduction(mass, forces).S, dtype=float)
    slopes = [b + c / params.coulomb_smoothing for b, c in
              ((params.spar_viscous, params.spar_coulomb),
               (params.pendulum_viscous, params.pendulum_coulomb))]
    rates = np.linalg.eigvals(np.linalg.solve(inertia, np.diag(slopes)))
    return float(np.max(np.abs(rates)))


def closed_loop_rate(diagram, context) -> float:
    """Largest ``|λ|`` [1/s] of the diagram's continuous dynamics linearised at ``context``
    (Drake's ``FirstOrderTaylorApproximation``, through ``AutoDiffXd``)."""
    taylor = FirstOrderTaylorApproximation(diagram, context,
                                           input_port_index=InputPortSelection.kNoInput,
                                           output_port_index=OutputPortSelection.kNoOutput)
    A = taylor.A()
    return float(np.max(np.abs(np.linalg.eigvals(A)))) if A.size else 0.0


def choose_integrator(diagram, context, params: RobotParams,
                      plant_state: np.ndarray) -> IntegratorChoice:
    """:func:`integrator_for_rate` of the faster of :func:`closed_loop_rate` (``diagram`` at
    ``context``: a loop without sensors, whose initialisation events have run) and
    :func:`friction_rate` (``params`` at ``plant_state``).

    If the loop cannot be linearised (discrete state, e.g. a waypoint reference, or a block
    without ``AutoDiffXd`` support), only the friction's rate decides, and the reason says so.
    """
    friction = friction_rate(params, plant_state)
    loop, note = math.nan, ""
    if not (context.is_stateless() or context.has_only_continuous_state()):
        # Drake linearises a purely continuous (or purely discrete) system only.
        note = "; loop not linearised (it has discrete state)"
    else:
        try:
            loop = closed_loop_rate(diagram, context)
        except RuntimeError as error:
            note = f"; loop not linearised ({str(error).splitlines()[0][:120]})"
    rate = friction if math.isnan(loop) else max(loop, friction)
    config, reason = integrator_for_rate(rate)
    return IntegratorChoice(config, loop, friction, reason + note)
