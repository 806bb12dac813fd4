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

**The max step follows the loop's rate during the run** (:class:`RateWatch`). RK3's step on
this loop is set by stability, not by the path: the error estimate that limits it is an
actuator rate's (``integrator_diagnosis.py``), and error control alone lets the step hover at
the stability bound ``2.51/|λ|``, where the fast modes are barely damped (RK3's amplification
at ``h|λ| = 2`` is −0.33). The fast modes' forced response then carries an error of order
``h³`` into the slow motion: with session 6's mapper (K_v = 200 1/s, no rate feed-forward,
loop modes at 97–100 1/s while rolling) the direction run's velocity ripple (0.80 mm/s)
measured 4.0 % off at 20 ms steps and 1.7 % at 15 ms (benchmarks/speed_table.py, README
"Performance"). So the max step is a fixed share :data:`STEP_FRACTION` of the bound at the
loop's fastest rate, at most :data:`MAX_STEP` (:func:`stable_max_step`); the same share for
every robot, since under similarity the loop's modes and the step scale together. With the
session-7 mapper (K_v = 60 1/s with its rate feed-forward, ``control/pointing.py``) the
fastest modes are stage 2's 50 1/s or slower, so the cap binds for the paper robot,
RoboBall-II and RT-G (``tests/test_integrator_choice_presets.py``); the desk toy's steps are
set by accuracy. The rate at the start need not be the rate while rolling (session 6's
mapper: the paper circle 50 1/s at rest, where the mapper's acceleration limit hid its K_v
modes, 98 1/s rolling; RT-G 8 and 153 1/s), so :func:`advance_watching_rate` linearises the
running loop every :data:`REMEASURE_PERIOD` of simulated time and sets the integrator's max
step from the latest rate (the paper circle now: 50 1/s at every measurement).

**Fixed steps where the shell rolls fast** (opt-in: ``simulate(..., fixed_rolling_steps=True)``,
``IntegratorChoice.fixed_rolling_steps``): at each re-measurement the run may go to fixed
RK3 steps of :data:`~spherobot_drake.fixed_steps.ROLLING_PER_STEP` of rolling
(:mod:`~spherobot_drake.fixed_steps`). It gives the desk toy's paper circle 20x, but on other
small robots' fast circles it can end further from the reference than error control alone
(4 of the 31 measured runs that error control keeps within the bounds), so it is off by
default.

The choice and both rates are reported in ``SimulationResult.statistics`` (``"integrator"``,
``"integrator_reason"``, ``"rate_watch"``, ...), with the accuracy Drake actually works at
(``"accuracy_in_use"``, :func:`accuracy_in_use`: Drake 1.51 replaces a target looser than
:data:`LOOSEST_ACCURACY` by it, e.g. RK5 asked for 1e-2 runs at 1e-3). A caller that passes
a ``SimulatorConfig`` gets that config, unchanged during the run.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from pydrake.autodiffutils import ExtractGradient, InitializeAutoDiff
from pydrake.systems.analysis import SimulatorConfig
from pydrake.systems.framework import InputPortSelection, OutputPortSelection
from pydrake.systems.primitives import FirstOrderTaylorApproximation

from . import fixed_steps
from .dynamics import RobotModel
from .fixed_steps import expected_rolling, rolling_rate, rolling_step
from .params import RobotParams
from .reduced_equations import actuator_reduction, reduced_equations

__all__ = ["IntegratorChoice", "STIFF_RATE", "RK3_STABILITY_LIMIT", "STEP_FRACTION", "MAX_STEP",
           "REMEASURE_PERIOD", "LOOSEST_ACCURACY", "accuracy_in_use", "explicit_config",
           "stable_max_step", "stiff_config",
           "integrator_for_rate", "friction_rate", "closed_loop_rate", "choose_integrator",
           "given_integrator", "RateWatch", "advance_watching_rate", "watch_statistics"]

#: ``h |λ|`` at the end of RK3's stability interval on the negative real axis [-].
RK3_STABILITY_LIMIT = 2.51

#: Fastest rate [1/s] above which ``radau3`` is cheaper than RK3 (module docstring):
#: RK3 costs ``3 |λ| / 2.51 ≈ 1.2 |λ|`` evaluations per simulated second, radau3 about 900.
STIFF_RATE = 800.0


#: Share of RK3's stability bound ``2.51/|λ|`` used as the max step [-] (module docstring):
#: session 6's paper loop (98 1/s) had its direction ripple within 1.4 % of the reference at
#: 0.55 (13.7 ms); at 50 1/s it gives 27.6 ms, above :data:`MAX_STEP`.
STEP_FRACTION = 0.55

#: Largest max step of the explicit integrator [s] (loops at stage 2's 50 1/s or slower): the
#: paper robot's direction ripple within 1.6 % of the reference at 22 ms, 2.4 % at 25 ms
#: (mapper K_v = 60 1/s with its rate feed-forward; 0.02 s with the former K_v = 200 1/s).
MAX_STEP = 0.022

#: Simulated time between two measurements of the loop's rate in a run [s].
REMEASURE_PERIOD = 3.0


#: The loosest accuracy [-] Drake 1.51's error-controlled integrators work at, per scheme:
#: a looser target accuracy is replaced by it (each integrator's ``DoInitialize``; measured:
#: ``tests/test_integrator_choice.py`` finds the same run at 10x and 1.0001x of it and another
#: at 0.9999x). Schemes not listed: not measured.
LOOSEST_ACCURACY = {"runge_kutta3": 1e-1, "runge_kutta5": 1e-3, "radau3": 1e-2}


def accuracy_in_use(config: SimulatorConfig) -> float:
    """The accuracy [-] Drake works at for ``config``: its ``accuracy``, at most the scheme's
    :data:`LOOSEST_ACCURACY`; NaN without error control (a fixed step)."""
    if not config.use_error_control:
        return math.nan
    return min(config.accuracy, LOOSEST_ACCURACY.get(config.integration_scheme, math.inf))


def stable_max_step(rate: float) -> float:
    """``min(MAX_STEP, STEP_FRACTION · 2.51 / rate)`` [s] for the loop's fastest rate
    ``rate`` [1/s]; :data:`MAX_STEP` if the rate is unknown (NaN) or zero."""
    if not rate > 0.0:
        return MAX_STEP
    return min(MAX_STEP, STEP_FRACTION * RK3_STABILITY_LIMIT / rate)


def explicit_config(rate: float = math.nan) -> SimulatorConfig:
    """Error-controlled RK3, accuracy 1e-2, max step :func:`stable_max_step` of ``rate``
    [1/s] (:data:`MAX_STEP` without a rate; README, "Performance")."""
    return SimulatorConfig(integration_scheme="runge_kutta3",
                           max_step_size=stable_max_step(rate), accuracy=1e-2,
                           use_error_control=True)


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
        follows_rate: the run sets RK3's max step from the loop's rate as it goes
            (:func:`advance_watching_rate`); False for a caller's config, radau3, or a loop
            that could not be linearised.
        fixed_rolling_steps: with ``follows_rate``, a piece may run at fixed steps of
            :data:`~spherobot_drake.fixed_steps.ROLLING_PER_STEP` of rolling
            (:mod:`~spherobot_drake.fixed_steps`). Off by default: opt-in, since off the
            desk toy's paper circle it can end a run further from the reference than error
            control alone (README, issue 17, "Other small robots on fast circles").
    """

    config: SimulatorConfig
    closed_loop_rate: float
    friction_rate: float
    reason: str
    follows_rate: bool = False
    fixed_rolling_steps: bool = False

    def statistics(self) -> dict:
        """Entries for ``SimulationResult.statistics``."""
        c = self.config
        return {"integrator": c.integration_scheme, "accuracy": c.accuracy,
                "accuracy_in_use": accuracy_in_use(c), "max_step_size": c.max_step_size,
                "error_control": c.use_error_control,
                "closed_loop_rate": self.closed_loop_rate, "friction_rate": self.friction_rate,
                "integrator_reason": self.reason, "max_step_follows_rate": self.follows_rate}


def given_integrator(config: SimulatorConfig) -> IntegratorChoice:
    """The choice for a caller's own ``SimulatorConfig`` (nothing measured)."""
    return IntegratorChoice(config, math.nan, math.nan, "given by the caller")


def integrator_for_rate(rate: float) -> tuple[SimulatorConfig, str]:
    """RK3 (:func:`explicit_config` of ``rate``) for ``rate <= STIFF_RATE`` [1/s], else
    radau3, with the reason. A rate that could not be measured (NaN) keeps RK3."""
    if not rate > STIFF_RATE:
        bound = RK3_STABILITY_LIMIT / rate if rate > 0.0 else math.inf
        config = explicit_config(rate)
        return config, (f"explicit RK3: fastest rate {rate:.4g} 1/s <= {STIFF_RATE:g} 1/s "
                        f"(RK3 stable for steps up to {bound:.3g} s; max step "
                        f"{config.max_step_size:.3g} s, re-measured every "
                        f"{REMEASURE_PERIOD:g} s)")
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
    follows = config.integration_scheme == "runge_kutta3" and not math.isnan(loop)
    return IntegratorChoice(config, loop, friction, reason + note, follows)


class RateWatch:
    """The fastest ``|λ|`` of a diagram's continuous dynamics at a context, through a copy of
    the diagram converted to ``AutoDiffXd`` once (the same matrix as
    :func:`closed_loop_rate`, without converting the diagram at every call)."""

    def __init__(self, diagram) -> None:
        self.diagram = diagram.ToAutoDiffXd()
        self.context = self.diagram.CreateDefaultContext()

    def __call__(self, context) -> float:
        self.context.SetTimeStateAndParametersFrom(context)
        state = context.get_continuous_state_vector().CopyToVector()
        self.context.SetContinuousState(InitializeAutoDiff(state).ravel())
        A = ExtractGradient(self.diagram.EvalTimeDerivatives(self.context).CopyToVector())
        if A.shape != (state.size, state.size):  # no entry depends on the state
            return 0.0 if state.size == 0 or not A.size else math.nan
        return float(np.max(np.abs(np.linalg.eigvals(A)))) if A.size else 0.0


def advance_watching_rate(simulator, diagram, choice: IntegratorChoice, end_time: float,
                          piece_end=None, *, interruptible: bool = True):
    """``simulator.AdvanceTo(end_time)``; if ``choice.follows_rate`` (the explicit RK3 chosen
    here), in pieces of :data:`REMEASURE_PERIOD`, after each of which the loop's
    fastest rate is measured (:class:`RateWatch`) and the integrator's max step set to
    :func:`stable_max_step` of it. Returns ``(status, watch)``: the last ``AdvanceTo``'s
    status (a monitor's termination ends the run as without pieces) and a dict for
    ``SimulationResult.statistics["rate_watch"]`` (``"times"`` [s], ``"rates"`` [1/s],
    ``"max_steps"`` [s], the shell's ``"rolling_rates"`` [1/s] and the
    ``"expected_rolling"`` [1/s] of :func:`expected_rolling`, the error control's
    ``"mean_steps"`` over the piece [s] (NaN after fixed steps) and the ``"fixed_steps"``
    [s] of :func:`rolling_step` that the next piece runs at (NaN: error control, at the max
    step); ``"note"`` if the loop is not linearised: a sensor's or a discrete
    plant's state, or a block without ``AutoDiffXd``, e.g. a live viewer). ``piece_end()``,
    if given, is called at the end of each piece but the last, before the rate is measured
    (``simulate``: the step recorder's pending sample, ``step_log.py``). ``interruptible``:
    pydrake's Ctrl-C check at every step (``Simulator.AdvanceTo``'s flag); False when a
    Python monitor runs at every step anyway (Python handles the signal there)."""
    watch = {"times": [], "rates": [], "max_steps": [], "note": ""}
    context = simulator.get_context()
    rate_of = None
    if choice.follows_rate and not (context.is_stateless()
                                    or context.has_only_continuous_state()):
        # As choose_integrator: only a continuous loop is linearised (a sensor's samples).
        watch["note"] = "max step fixed: the run's loop has discrete state"
    elif choice.follows_rate:
        try:
            rate_of = RateWatch(diagram)
        except RuntimeError as error:  # e.g. a block without AutoDiffXd (a live viewer)
            watch["note"] = f"max step fixed: {str(error).splitlines()[0][:120]}"
    else:
        watch["note"] = f"max step fixed: {choice.reason}"
    if rate_of is None:
        return simulator.AdvanceTo(end_time, interruptible), watch
    plant = diagram.GetSubsystemByName("plant")
    integrator = simulator.get_mutable_integrator()
    watch.update({"rolling_rates": [], "expected_rolling": [], "mean_steps": [],
                  "fixed_steps": []})
    previous = rolling_rate(plant.GetMyContextFromRoot(context))
    while True:
        start, steps = context.get_time(), integrator.get_num_steps_taken()
        target = min(end_time, start + REMEASURE_PERIOD)
        status = simulator.AdvanceTo(target, interruptible)
        if (status.reason() != status.ReturnReason.kReachedBoundaryTime
                or target >= end_time):
            return status, watch
        if piece_end is not None:
            piece_end()
        rate = rate_of(context)
        step = stable_max_step(rate)
        rolling = rolling_rate(plant.GetMyContextFromRoot(context))
        mean = (math.nan if integrator.get_fixed_step_mode()
                else (target - start) / max(integrator.get_num_steps_taken() - steps, 1))
        expected = expected_rolling(previous, rolling)
        previous = rolling
        fixed = (rolling_step(expected, step, mean) if choice.fixed_rolling_steps
                 else math.nan)
        integrator.set_fixed_step_mode(not math.isnan(fixed))
        integrator.set_maximum_step_size(step if math.isnan(fixed) else fixed)
        for key, value in (("times", target), ("rates", rate), ("max_steps", step),
                           ("rolling_rates", rolling), ("expected_rolling", expected),
                           ("mean_steps", mean), ("fixed_steps", fixed)):
            watch[key].append(value)


def watch_statistics(choice: IntegratorChoice, watch: dict) -> dict:
    """Entries for ``SimulationResult.statistics`` that a run's pieces change
    (:func:`advance_watching_rate`'s ``watch``): ``"fixed_step_from"`` [s] (the first piece
    at fixed steps; NaN if none), ``"fixed_step_final"`` [s] (the last piece's fixed step;
    NaN if it ran under error control), ``"accuracy_in_use_final"`` (NaN if the run ended at
    fixed steps, else ``"accuracy_in_use"``) and ``"integrator_reason"`` with the switch and
    its reason appended."""
    fixed = watch.get("fixed_steps", [])
    first = next((k for k, step in enumerate(fixed) if not math.isnan(step)), None)
    stats = {"fixed_step_from": math.nan, "fixed_step_final": math.nan,
             "accuracy_in_use_final": accuracy_in_use(choice.config),
             "integrator_reason": choice.reason}
    if first is None:
        return stats
    stats["fixed_step_from"] = watch["times"][first]
    if not math.isnan(fixed[-1]):
        stats["fixed_step_final"] = fixed[-1]
        stats["accuracy_in_use_final"] = math.nan
    stats["integrator_reason"] += (
        f"; fixed steps of {fixed[first] * 1e3:.3g} ms from t = {watch['times'][first]:g} s "
        f"(the shell rolling at {watch['rolling_rates'][first]:.3g} 1/s, "
        f"{fixed_steps.ROLLING_PER_STEP:g} rad a step, longer than the error control's mean step "
        f"{watch['mean_steps'][first] * 1e3:.3g} ms: Drake's error norm holds every actuator "
        f"rate to the same absolute accuracy, finer than the rolling needs)")
    return stats
