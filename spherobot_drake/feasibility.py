"""What can this robot do? A scenario's demand against the robot's envelope, without
simulating (pure numpy).

The envelope (holding torque, usable tilt, largest acceleration, fastest circle speed, steepest
slope, distance to the keyhole) is :mod:`spherobot_drake.envelope`, re-exported here.

A scenario's **demand** is the peak acceleration its reference asks of stage 1 (the reference's
own acceleration, or for a velocity step the designed loop's response) plus a tracking margin
(``tracking_margin`` times it, for the feedback that corrects errors). Verdict:

* ``feasible``: the demand with its margin fits the envelope (acceleration, tilt, torque,
  speed);
* ``marginal``: the bare peak fits, the margin does not;
* ``infeasible``: even the bare peak does not fit; the limiting factor is named.

With a controller, :func:`check_stage1_loop` also checks its stage-1 loop against the
robot's inverse response (moving the pendulum first rolls the shell the other way): an
unstable loop is infeasible, one with a gain margin below the rule's is marginal.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .envelope import (
    SHELL_AXES,
    Envelope,
    FeasibilityConfig,
    axis_acceleration,
    axis_peak_tilt,
    envelope_lines,
    holding_torque,
    robot_envelope,
    steepest_slope,
    tilt_for_axis_acceleration,
)
from .params import RobotParams

__all__ = ["Envelope", "Demand", "Verdict", "FeasibilityConfig", "robot_envelope",
           "holding_torque", "axis_acceleration", "steepest_slope", "axis_peak_tilt",
           "tilt_for_axis_acceleration",
           "scenario_demand", "check_demand", "check_scenario", "VERDICTS", "SHELL_AXES",
           "step_response_peak_rate", "envelope_lines", "check_stage1_loop"]

VERDICTS = ("feasible", "marginal", "infeasible")


@dataclasses.dataclass(frozen=True)
class Demand:
    """What a scenario asks (SI units).

    Fields:
        peak_acceleration: peak acceleration the reference asks of stage 1 [m/s²].
        acceleration: the same plus the tracking margin [m/s²].
        peak_speed: peak reference speed [m/s].
        source: how the peak was found (for the report).
    """

    peak_acceleration: float
    acceleration: float
    peak_speed: float
    source: str


def step_response_peak_rate(damping_ratio: float) -> float:
    """``max_t ẏ(t) / ωn`` [-] of the unit step response of ``ωn² / (s² + 2ζωn s + ωn²)``
    (1/e for ζ = 1): a velocity step Δv then asks at most ``Δv ωn`` times this."""
    zeta = damping_ratio
    if abs(zeta - 1.0) < 1e-9:
        return math.exp(-1.0)
    t = np.linspace(0.0, 20.0 / max(zeta, 0.05), 20001)  # time in units of 1/ωn
    if zeta < 1.0:
        wd = math.sqrt(1.0 - zeta * zeta)
        rate = np.exp(-zeta * t) * np.sin(wd * t) / wd
    else:
        s = math.sqrt(zeta * zeta - 1.0)
        rate = (np.exp((-zeta + s) * t) - np.exp((-zeta - s) * t)) / (2.0 * s)
    return float(rate.max())


def scenario_demand(scenario, controller=None, *, trajectory=None,
                    config: FeasibilityConfig | None = None) -> Demand:
    """The :class:`Demand` of a :class:`~spherobot_drake.scenarios.Scenario`.

    * velocity: a step Δv through stage 1's designed loop (I-P, ``s² + 2ζωn s + ωn²``) asks
      ``|Δv| ωn max ẏ`` (:func:`step_response_peak_rate`; ``|Δv| ωn / e`` for ζ = 1);
    * circle: ``R (2π f)²``;
    * waypoints: the set-point law starts each leg at ``a = Kd v_max = 2ζωn v_max``; the tilt
      limit only slows that start, so the peak counted is the cruise's, ``0``, and the start
      is the margin: demand ``tracking_margin · Kd v_max``;
    * trajectory: ``max |p̈_ref|`` sampled every 10 ms over the trajectory.

    ``controller`` is a :class:`~spherobot_drake.scenarios.ControllerConfig` (defaults if
    None).
    """
    from .scenarios import ControllerConfig
    config = config or FeasibilityConfig()
    controller = controller or ControllerConfig()
    task = controller.task_space
    kind = scenario.reference
    if kind == "velocity":
        speed = float(np.hypot(*scenario.velocity))
        peak = speed * task.natural_frequency * step_response_peak_rate(task.damping_ratio)
        return Demand(peak, peak * (1 + config.tracking_margin), speed,
                      f"velocity step {speed:.3g} m/s through stage 1 "
                      f"(wn {task.natural_frequency:g} rad/s)")
    if kind == "circle":
        omega = 2.0 * math.pi * scenario.circle.frequency
        speed = scenario.circle.radius * omega
        peak = scenario.circle.radius * omega * omega
        return Demand(peak, peak * (1 + config.tracking_margin), speed,
                      f"circle R {scenario.circle.radius:g} m at "
                      f"{scenario.circle.frequency:g} Hz: R w^2")
    if kind == "waypoints":
        start = 2.0 * task.damping_ratio * task.natural_frequency * task.max_speed
        return Demand(0.0, config.tracking_margin * start, task.max_speed,
                      f"set-point legs at {task.max_speed:g} m/s; start Kd v_max = "
                      f"{start:.3g} m/s^2 counted as margin")
    if kind == "trajectory":
        if trajectory is None:
            raise ValueError("scenario_demand: Scenario.reference = 'trajectory' needs the "
                             "Drake Trajectory (trajectory=...)")
        times = np.arange(trajectory.start_time(), trajectory.end_time(), 0.01)
        accel = np.array([np.linalg.norm(trajectory.EvalDerivative(t, 2)) for t in times])
        speed = np.array([np.linalg.norm(trajectory.EvalDerivative(t, 1)) for t in times])
        peak = float(accel.max()) if len(accel) else 0.0
        return Demand(peak, peak * (1 + config.tracking_margin),
                      float(speed.max()) if len(speed) else 0.0,
                      "trajectory: max |a_ref| sampled every 10 ms")
    raise ValueError(f"Scenario.reference = {kind!r} is unknown")


@dataclasses.dataclass(frozen=True)
class Verdict:
    """The outcome of :func:`check_demand`.

    Fields:
        verdict: ``"feasible"``, ``"marginal"`` or ``"infeasible"``.
        limiting_factor: what limits (``""`` when feasible with room).
        envelope, demand: the figures compared.
        tilt_needed: tilt the demand (with margin) needs along the weaker axis [rad]
            (nan: no tilt gives it).
        torque_needed: holding torque at that tilt [N·m] (nan likewise).
        reason: one sentence for the CLI.
        stage1: the controller's stage-1 loop against the inverse response
            (``robot_gains.Stage1Margin``; None before :func:`check_stage1_loop`).
    """

    verdict: str
    limiting_factor: str
    envelope: Envelope
    demand: Demand
    tilt_needed: float
    torque_needed: float
    reason: str
    stage1: object = None

    @property
    def feasible(self) -> bool:
        return self.verdict == "feasible"


def check_demand(params: RobotParams, demand: Demand, envelope: Envelope) -> Verdict:
    """Compare a :class:`Demand` with an :class:`Envelope` (see the module docstring)."""
    weak_axis = min(envelope.max_acceleration, key=envelope.max_acceleration.get)
    a_max = envelope.max_acceleration[weak_axis]
    tilt = tilt_for_axis_acceleration(params, demand.acceleration, weak_axis)
    torque = holding_torque(params, tilt) if math.isfinite(tilt) else math.nan
    speed_ok = demand.peak_speed <= envelope.max_rolling_speed
    if demand.peak_acceleration > a_max or not speed_ok:
        verdict = "infeasible"
    elif demand.acceleration > a_max:
        verdict = "marginal"
    else:
        verdict = "feasible"
    if not speed_ok:
        factor = "motor speed"
        reason = (f"peak speed {demand.peak_speed:.3g} m/s > r w_max = "
                  f"{envelope.max_rolling_speed:.3g} m/s")
    elif verdict == "feasible":
        factor = ""
        reason = (f"needs {demand.acceleration:.3g} m/s^2 (tilt {tilt:.3g} rad, holding "
                  f"{torque:.3g} N*m) of {a_max:.3g} m/s^2 available along shell {weak_axis}")
    else:
        factor = envelope.tilt_limited_by
        what = "with the tracking margin " if verdict == "marginal" else ""
        amount = demand.acceleration if verdict == "marginal" else demand.peak_acceleration
        reason = (f"needs {what}{amount:.3g} m/s^2 but only {a_max:.3g} m/s^2 is available "
                  f"along shell {weak_axis} at tilt {envelope.max_tilt:.3g} rad (limited by "
                  f"the {factor}: holding torque {envelope.holding_torque_at_max_tilt:.3g} "
                  f"N*m at the controller's max tilt, motor limit "
                  f"{envelope.torque_limit:.3g} N*m)")
    return Verdict(verdict, factor, envelope, demand, tilt, torque, reason)


def check_scenario(params: RobotParams, scenario, controller=None, *, trajectory=None,
                   config: FeasibilityConfig | None = None) -> Verdict:
    """Envelope of ``params`` under ``controller``'s max tilt, demand of ``scenario``, verdict;
    then :func:`check_stage1_loop` (the controller's stage-1 loop against the robot's inverse
    response)."""
    from .scenarios import ControllerConfig
    controller = controller or ControllerConfig()
    envelope = robot_envelope(params, controller.task_space.max_tilt, config)
    demand = scenario_demand(scenario, controller, trajectory=trajectory, config=config)
    return check_stage1_loop(params, controller, check_demand(params, demand, envelope))


def check_stage1_loop(params: RobotParams, controller, verdict: Verdict) -> Verdict:
    """``verdict`` made worse when ``controller``'s stage-1 loop cannot work on this robot.

    Moving the pendulum rolls the shell the other way first: the rolling acceleration's
    response to the tilt has a right-half-plane zero ``z = sqrt(m_P g d / (m_P r d − I_O))``
    (``control/robot_gains.py``, rule step 4). Stage 1's loop ``L = (2ζ₁ωn₁ s + ωn₁²)/s² ·
    (1 − s²/z²) · G(s)`` then has a plateau ``2 ζ₁ ωn₁ ω_t / z²`` above the tilt loop's
    bandwidth ``ω_t``: **infeasible** when the linear loop is unstable (poles, exactly:
    ``robot_gains.stage1_loop_margin``; the robot falls into a limit cycle at the tilt and
    torque limits), **marginal** when the plateau is above ``1 / GM`` (GM = 2, the rule's
    margin), limiting factor ``"inverse response"``. ``ControllerConfig.for_robot``'s gains
    always pass.
    """
    from .control.robot_gains import INVERSE_RESPONSE_GAIN_MARGIN, stage1_loop_margin
    margin = stage1_loop_margin(params, controller)
    if margin.stable and margin.plateau <= 1.0 / INVERSE_RESPONSE_GAIN_MARGIN + 1e-9:
        return dataclasses.replace(verdict, stage1=margin)
    task = controller.task_space
    detail = (f"stage 1 (wn {task.natural_frequency:.3g} rad/s) against the inverse response "
              f"(zero at {margin.zero:.3g} rad/s): loop gain {margin.plateau:.3g} above the "
              f"tilt loop's bandwidth ({'unstable' if not margin.stable else 'stable'}, gain "
              f"margin {margin.gain_margin:.3g}; ControllerConfig.for_robot keeps it <= "
              f"{1.0 / INVERSE_RESPONSE_GAIN_MARGIN:g})")
    level = "infeasible" if not margin.stable else "marginal"
    if VERDICTS.index(level) <= VERDICTS.index(verdict.verdict):
        return dataclasses.replace(verdict, stage1=margin,
                                   reason=f"{verdict.reason}; and {detail}")
    return dataclasses.replace(verdict, verdict=level, limiting_factor="inverse response",
                               reason=detail, stage1=margin)
