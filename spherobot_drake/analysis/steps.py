"""Step responses: metrics, the second-order formulas, nonlinear and linear simulations."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LinearSystem

from ..closed_loop import controller_with_mode
from ..dynamics import StateIndex
from ..params import RobotParams
from ..scenarios import ControllerConfig, Scenario
from ..simulation import simulate
from .linearization import (
    linearize_actuator_loop,
    linearize_closed_loop,
    make_actuator_loop,
)
from .models import LinearModel, StepMetrics, StepResponse


# --------------------------------------------------------------------------------------
# Step metrics
# --------------------------------------------------------------------------------------
def _crossing(t: np.ndarray, y: np.ndarray, level: float, start: int = 0) -> float:
    """First time at or after sample ``start`` where ``y`` reaches ``level`` (rising),
    linearly interpolated; NaN if never."""
    above = np.flatnonzero(y[start:] >= level)
    if len(above) == 0:
        return math.nan
    k = start + int(above[0])
    if k == 0:
        return float(t[0])
    y0, y1 = y[k - 1], y[k]
    return float(t[k - 1] + (level - y0) / (y1 - y0) * (t[k] - t[k - 1]))


def step_metrics(t: Sequence[float], y: Sequence[float], *, target: float,
                 initial: float | None = None, band: float = 0.02) -> StepMetrics:
    """Rise time (10–90 %), overshoot, peak time, settling time (±band) and steady error.

    Args:
        t: sample times [s], increasing; y: the response (any unit).
        target: the commanded final value; initial: the value before the step (``y[0]``).
        band: settling band as a fraction of the step (0.02 = 2 %).

    Levels are fractions of the step ``target − initial``; the response is normalised so
    the step is positive. Crossing times are linearly interpolated between samples (error
    O(Δt²) for a smooth response). Overshoot is ``(max y − target) / step`` (0 if the
    response never passes the target); the steady-state error is ``target − y[-1]``.
    """
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    initial = float(y[0]) if initial is None else float(initial)
    step = target - initial
    if step == 0.0:
        raise ValueError("step_metrics: target equals the initial value; no step to measure")
    s = (y - initial) / step   # normalised: 0 -> 1
    rise = _crossing(t, s, 0.9) - _crossing(t, s, 0.1)
    k_peak = int(np.argmax(s))
    if 0 < k_peak < len(s) - 1:   # parabolic refinement of the peak
        y0, y1, y2 = s[k_peak - 1], s[k_peak], s[k_peak + 1]
        denominator = y0 - 2 * y1 + y2
        offset = 0.5 * (y0 - y2) / denominator if denominator != 0 else 0.0
        dt = t[k_peak + 1] - t[k_peak]
        peak_time = float(t[k_peak] + offset * dt)
        peak = float(y1 - 0.25 * (y0 - y2) * offset)
    else:
        peak_time, peak = float(t[k_peak]), float(s[k_peak])
    overshoot = max(0.0, peak - 1.0)
    outside = np.flatnonzero(np.abs(s - 1.0) > band)
    if len(outside) == 0:
        settling = float(t[0])
    elif outside[-1] == len(s) - 1:
        settling = math.nan
    else:
        k = int(outside[-1])
        e0, e1 = abs(s[k] - 1.0) - band, abs(s[k + 1] - 1.0) - band
        settling = float(t[k] + e0 / (e0 - e1) * (t[k + 1] - t[k]))
    return StepMetrics(rise, overshoot, peak_time, settling, float(target - y[-1]), band)


def second_order_step(t: np.ndarray, damping_ratio: float, natural_frequency: float
                      ) -> np.ndarray:
    """Unit step response of ``ωn² / (s² + 2ζωn s + ωn²)`` (exact, any ζ > 0)."""
    z, w = damping_ratio, natural_frequency
    t = np.asarray(t, float)
    if abs(z - 1.0) < 1e-12:
        return 1.0 - (1.0 + w * t) * np.exp(-w * t)
    if z < 1.0:
        wd = w * math.sqrt(1.0 - z * z)
        phase = math.acos(z)
        return 1.0 - np.exp(-z * w * t) * np.sin(wd * t + phase) / math.sqrt(1.0 - z * z)
    root = math.sqrt(z * z - 1.0)
    p1, p2 = w * (z - root), w * (z + root)   # the two real poles are -p1, -p2
    return 1.0 - (p2 * np.exp(-p1 * t) - p1 * np.exp(-p2 * t)) / (p2 - p1)


def _bisect(f, lo: float, hi: float, iterations: int = 200) -> float:
    f_lo = f(lo)
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        if (f(mid) > 0) == (f_lo > 0):
            lo, f_lo = mid, f(mid)
        else:
            hi = mid
    return 0.5 * (lo + hi)


def second_order_step_metrics(damping_ratio: float, natural_frequency: float,
                              band: float = 0.02) -> StepMetrics:
    """Exact step metrics of ``ωn² / (s² + 2ζωn s + ωn²)`` (the designed loops).

    Overshoot ``exp(−ζπ / sqrt(1 − ζ²))`` and peak time ``π / (ωn sqrt(1 − ζ²))`` for ζ < 1
    (0 and ∞ otherwise); rise time and settling time by bisection on the analytic response
    (no closed form; ``≈ 4/(ζωn)`` is only the envelope estimate). Steady error 0.
    """
    z, w = damping_ratio, natural_frequency
    y = lambda t: float(second_order_step(np.array([t]), z, w)[0])  # noqa: E731
    horizon = 40.0 / (z * w) + 40.0 / w
    grid = np.linspace(0.0, horizon, 200001)
    values = second_order_step(grid, z, w)

    def first_crossing(level: float) -> float:
        k = int(np.flatnonzero(values >= level)[0])
        return _bisect(lambda t: y(t) - level, grid[k - 1], grid[k])

    rise = first_crossing(0.9) - first_crossing(0.1)
    if z < 1.0:
        overshoot = math.exp(-z * math.pi / math.sqrt(1.0 - z * z))
        peak_time = math.pi / (w * math.sqrt(1.0 - z * z))
    else:
        overshoot, peak_time = 0.0, math.inf
    outside = np.flatnonzero(np.abs(values - 1.0) > band)
    k = int(outside[-1])
    settling = _bisect(lambda t: abs(y(t) - 1.0) - band, grid[k], grid[k + 1])
    return StepMetrics(rise, overshoot, peak_time, settling, 0.0, band)


# --------------------------------------------------------------------------------------
# Step responses
# --------------------------------------------------------------------------------------
def simulate_linear_step(model: LinearModel, u_step: np.ndarray, times: np.ndarray,
                         accuracy: float = 1e-10) -> np.ndarray:
    """Deviation state ``δx(t)`` of ``δẋ = A δx + B δu`` from ``δx(0) = 0`` for a constant
    ``δu = u_step``, simulated as a Drake ``LinearSystem`` (RK5, error-controlled) and
    sampled at ``times`` [s] (rows). ``f0`` is ignored (equilibrium models)."""
    n = model.A.shape[0]
    builder = DiagramBuilder()
    system = builder.AddSystem(LinearSystem(model.A, model.B, np.eye(n), np.zeros(
        (n, model.B.shape[1]))))
    source = builder.AddSystem(ConstantVectorSource(np.asarray(u_step, float)))
    builder.Connect(source.get_output_port(), system.get_input_port())
    diagram = builder.Build()
    simulator = Simulator(diagram)
    integrator = simulator.get_mutable_integrator()
    integrator.set_target_accuracy(accuracy)
    context = simulator.get_mutable_context()
    out = np.empty((len(times), n))
    for i, time in enumerate(times):
        if time > context.get_time():
            simulator.AdvanceTo(float(time))
        out[i] = context.get_continuous_state_vector().CopyToVector()
    return out


def alpha_step(params: RobotParams | None = None, controller: ControllerConfig | None = None,
               *, step: float = 0.01, joint: int = 1, duration: float = 0.3,
               log_period: float = 1e-3, accuracy: float = 1e-9) -> StepResponse:
    """Inner-loop step: ``α_d`` of one joint (0 = αD, 1 = αP) steps by ``step`` [rad] at
    t = 0 from rest; nonlinear plant + PFL simulated with Drake's Simulator (RK3 with error
    control at ``accuracy``, logger every ``log_period`` s), against the linear model
    (:func:`linearize_actuator_loop`) and the designed second order (ζ₂, ωn₂).
    """
    params = params if params is not None else RobotParams()
    controller = controller if controller is not None else ControllerConfig()
    diagram = make_actuator_loop(params, controller, with_logger=True, log_period=log_period)
    simulator = Simulator(diagram)
    integrator = simulator.get_mutable_integrator()
    integrator.set_target_accuracy(accuracy)
    integrator.set_maximum_step_size(log_period)
    context = simulator.get_mutable_context()
    command = np.zeros(2)
    command[joint] = step
    diagram.get_input_port(0).FixValue(context, command)
    simulator.AdvanceTo(duration)
    log = diagram.GetSubsystemByName("state_log").FindLog(context)
    t, states = log.sample_times(), log.data().T
    index = StateIndex.ALPHA_D + joint
    model = linearize_actuator_loop(params, controller)
    linear = simulate_linear_step(model, command, t)[:, index]
    z, w = controller.pfl.damping_ratio, controller.pfl.natural_frequency
    ideal = step * second_order_step(t, z, w)
    nonlinear = states[:, index]
    return StepResponse(
        name=f"alpha step ({'alpha_D' if joint == 0 else 'alpha_P'}, {step} rad)", t=t,
        nonlinear=nonlinear, linear=linear, ideal=ideal, step=step,
        metrics_nonlinear=step_metrics(t, nonlinear, target=step, initial=0.0),
        metrics_linear=step_metrics(t, linear, target=step, initial=0.0),
        metrics_formula=second_order_step_metrics(z, w), damping_ratio=z,
        natural_frequency=w)


def velocity_step(params: RobotParams | None = None,
                  controller: ControllerConfig | None = None, *,
                  command: Sequence[float] = (0.0, 0.1), duration: float = 6.0,
                  log_period: float = 0.01) -> StepResponse:
    """Outer-loop step: scenario ``reference = "velocity"``, a step to ``command`` [m/s]
    (frame I) at t = 0 from rest, simulated with ``simulation.simulate`` (Drake Simulator,
    default integrator, loggers). The component along the command is compared with the
    linear closed loop at rest (:func:`linearize_closed_loop`, reference input ``v_ref``)
    and with the designed second order: I-P (setpoint weight b = 0) gives
    ``ωn² / (s² + 2ζωn s + ωn²)``; for b > 0 the formula column is the b = 0 one (the
    zero at ``−Ki/(b Kp)`` adds overshoot).
    """
    params = params if params is not None else RobotParams()
    controller = controller_with_mode(controller, "velocity")
    command = np.asarray(command, float)
    speed = float(np.linalg.norm(command))
    direction = command / speed
    scenario = Scenario(name="velocity step", reference="velocity", velocity=command.tolist(),
                        duration=duration)
    result = simulate(scenario, params=params, controller=controller, log_period=log_period)
    t = result.t
    nonlinear = result.velocity @ direction
    model = linearize_closed_loop(params, controller, operating_point="rest")
    u = np.zeros(6)
    u[2:4] = command
    states = simulate_linear_step(model, u, t)
    r = params.radius
    linear = (r * states[:, StateIndex.OMEGA.start + 1] * direction[0]
              - r * states[:, StateIndex.OMEGA.start] * direction[1])
    z, w = controller.task_space.damping_ratio, controller.task_space.natural_frequency
    ideal = speed * second_order_step(t, z, w)
    return StepResponse(
        name=f"velocity step ({command.tolist()} m/s)", t=t, nonlinear=nonlinear,
        linear=linear, ideal=ideal, step=speed,
        metrics_nonlinear=step_metrics(t, nonlinear, target=speed, initial=0.0),
        metrics_linear=step_metrics(t, linear, target=speed, initial=0.0),
        metrics_formula=second_order_step_metrics(z, w), damping_ratio=z,
        natural_frequency=w)
