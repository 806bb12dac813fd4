"""What sets the 22 ms cap (issue 17): the direction run's ripple error decomposed.

``integrator_choice.MAX_STEP`` (22 ms) is set by the direction run's steady-state metric,
``metrics.direction_metrics(...).steady_max_error`` (the largest ``|v_i − v_cmd,i|`` over the
50 Hz samples from 10 s on), which must stay within 2 % of the reference's. Its error against
the reference is split here, exactly, into three parts (each in % of the reference's value
``m_ref``, the reference's continuous maximum: its samples every 1 ms):

* **logging**: the run's metric on its 50 Hz samples (every step, linearly resampled:
  ``run_result.resample_logs``) less the same metric on the run's own step instants;
* **state**: that less the reference's metric at the same step instants (the reference
  interpolated there): the integrated state's own error;
* **sampling** (the metric's definition): the reference's metric at the run's step instants
  less its continuous maximum (a maximum over samples of a rippling signal depends on where
  the samples fall).

With it, the swing of the actuators' and the shell's rates in the steady rolling and each
run's error in them (:func:`state_rows`): the velocity's ripple is a small residual of a large
motion of the actuators.

Then the ripple itself (its period against the shell's rolling period ``2π r / |v_cmd|``), and
whether the error is the transient's or the step's in force: runs whose max step changes at a
given time (:func:`scheduled_advance`); the metric for the same speed commanded along x and
along y (:func:`command_rows`). Last, other settings and schemes (RK3 under error
control alone at tighter accuracies, Bogacki–Shampine 3, RK5, fixed-step RK2) on the direction
run and the 60 s circle (:func:`scheme_rows`), and the fixed RK2 row on the saturated run and
the presets' circles (:func:`fixed_rk2_rows`).

Run from the repository root (~2 min)::

    python benchmarks/ripple_decomposition.py
    python benchmarks/ripple_decomposition.py --steps 0.022 0.03   # other max steps [s]
    python benchmarks/ripple_decomposition.py --preset rt_g --no-schemes   # another robot
"""

from __future__ import annotations

import argparse
import contextlib
import math
import pathlib
import sys
import types

import numpy as np
from pydrake.systems.analysis import SimulatorConfig

from spherobot_drake import simulation
from spherobot_drake.dynamics import StateIndex
from spherobot_drake.metrics import circle_metrics, direction_metrics
from spherobot_drake.params import RobotParams
from spherobot_drake.presets import PRESET_NAMES
from spherobot_drake.scenarios import Scenario
from spherobot_drake.simulation import simulate

sys.path.insert(0, str(pathlib.Path(__file__).parent))
from speed_table import (  # noqa: E402, I001
    METRIC_BOUND, SCENARIOS, SMOOTH_REFERENCE, deviations, rk3)

#: The direction scenario's command [m/s] and its steady window's start [s]
#: (``metrics.direction_metrics``' defaults).
COMMAND = np.array([0.15, 0.15])
STEADY_FROM = 10.0
#: Sample period of the dense reference [s] (its linear interpolation errs by
#: ``h² |v̈| / 8``: below 1e-3 µm/s on the paper robot's direction run).
DENSE_PERIOD = 1e-3


def steady_max(t: np.ndarray, velocity: np.ndarray, steady_from: float = STEADY_FROM,
               command: np.ndarray = COMMAND) -> float:
    """``steady_max_error`` [m/s] of samples ``velocity`` (N, 2) at ``t`` (N,) [s]: the
    largest ``|v_i − v_cmd,i|`` at ``t >= steady_from`` (``metrics.direction_metrics`` on
    those samples)."""
    samples = types.SimpleNamespace(t=t, velocity=velocity)
    return direction_metrics(samples, tuple(command), steady_from=steady_from).steady_max_error


def at(t: np.ndarray, times: np.ndarray, values: np.ndarray) -> np.ndarray:
    """``values`` (N, k) sampled at ``times`` (N,) [s], linearly interpolated at ``t``."""
    return np.column_stack([np.interp(t, times, values[:, i]) for i in range(values.shape[1])])


def decompose(resampled, steps, dense, steady_from: float = STEADY_FROM,
              command: np.ndarray = COMMAND) -> dict[str, float]:
    """The metric's error split into its parts (module docstring), each relative to the
    dense reference's value ``m_ref``; ``resampled``, ``steps``, ``dense``: ``(t [s],
    velocity (N, 2) [m/s])`` of the run on its 50 Hz grid, the same run at its step instants
    and the reference every :data:`DENSE_PERIOD`. Returns ``"reference"`` (``m_ref`` [m/s]),
    ``"total"``, ``"logging"``, ``"state"``, ``"sampling"`` ([-]; the last three add up to
    the total) and ``"velocity_gap"`` (the largest ``|v − v_ref|`` at the step instants from
    ``steady_from`` [m/s])."""
    m_ref = steady_max(*dense, steady_from, command)
    m_run = steady_max(*resampled, steady_from, command)
    m_steps = steady_max(*steps, steady_from, command)
    t_steps = steps[0]
    reference_at_steps = at(t_steps, *dense)
    m_ref_steps = steady_max(t_steps, reference_at_steps, steady_from, command)
    late = t_steps >= steady_from
    gap = np.linalg.norm(steps[1][late] - reference_at_steps[late], axis=1)
    return {"reference": m_ref, "total": (m_run - m_ref) / m_ref,
            "logging": (m_run - m_steps) / m_ref, "state": (m_steps - m_ref_steps) / m_ref,
            "sampling": (m_ref_steps - m_ref) / m_ref, "velocity_gap": float(np.max(gap))}


#: Start [s] of the ripple's period fit: half the steady window's start, for a baseline of
#: more than one period on the larger robots (RT-G rolls once in 11.9 s).
PERIOD_FROM = 5.0


def ripple_period(t: np.ndarray, velocity: np.ndarray, steady_from: float = PERIOD_FROM,
                  command: np.ndarray = COMMAND) -> float:
    """The period [s] of the sinusoid (plus a constant) that fits ``v − v_cmd`` from
    ``steady_from`` best (least squares over both components; periods 0.5-30 s, 0.01 s
    apart)."""
    window = t >= steady_from
    time, error = t[window], velocity[window] - command
    periods = np.arange(0.5, 30.0, 0.01)
    residuals = []
    for period in periods:
        basis = np.column_stack([np.ones_like(time), np.cos(2 * np.pi * time / period),
                                 np.sin(2 * np.pi * time / period)])
        fit, *_ = np.linalg.lstsq(basis, error, rcond=None)
        residuals.append(float(np.sum((error - basis @ fit) ** 2)))
    return float(periods[int(np.argmin(residuals))])


#: The robot of every run (``--preset``; None: the paper robot's defaults).
ROBOT: RobotParams | None = None


def run(config: SimulatorConfig, log_scheme: str = "resample", log_period: float = 0.02,
        scenario: str | Scenario = "direction", duration: float = 20.0):
    """``simulate`` of :data:`ROBOT` with ``config`` and the given logging."""
    return simulate(scenario, duration=duration, simulator_config=config, params=ROBOT,
                    log_scheme=log_scheme, log_period=log_period)


def scheduled_advance(schedule: list[tuple[float, float]]):
    """A stand-in for ``simulation.advance_watching_rate`` that sets the integrator's max
    step to ``step`` [s] from each ``(time [s], step)`` of ``schedule`` on (times increasing;
    the config's own max step before the first)."""
    def advance(simulator, diagram, choice, end_time, piece_end=None, *, interruptible=True):
        watch = {"times": [], "max_steps": [], "note": "max step scheduled (benchmark)"}
        integrator = simulator.get_mutable_integrator()
        for time, step in [*schedule, (end_time, math.nan)]:
            status = simulator.AdvanceTo(min(time, end_time), interruptible)
            if (status.reason() != status.ReturnReason.kReachedBoundaryTime
                    or time >= end_time):
                return status, watch
            if piece_end is not None:
                piece_end()
            integrator.set_maximum_step_size(step)
            watch["times"].append(time)
            watch["max_steps"].append(step)
        return status, watch
    return advance


@contextlib.contextmanager
def schedule_of_steps(schedule: list[tuple[float, float]]):
    """``simulate`` with :func:`scheduled_advance` of ``schedule`` inside the block."""
    original = simulation.advance_watching_rate
    simulation.advance_watching_rate = scheduled_advance(schedule)
    try:
        yield
    finally:
        simulation.advance_watching_rate = original


#: (label, index into the plant's state) of :func:`state_rows`: the actuators' angle and
#: rates and the shell's rates.
STATES = (("α_P [rad]", StateIndex.ALPHA_P), ("α̇_D [rad/s]", StateIndex.ALPHA_D_DOT),
          ("α̇_P [rad/s]", StateIndex.ALPHA_P_DOT),
          ("ω_x [rad/s]", StateIndex.OMEGA.start), ("ω_y [rad/s]", StateIndex.OMEGA.start + 1),
          ("ω_z [rad/s]", StateIndex.OMEGA.start + 2))


def decomposition_rows(reference, steps: tuple[float, ...]) -> None:
    """The split (:func:`decompose`) at each max step of ``steps`` [s], against
    ``reference`` (sampled every :data:`DENSE_PERIOD`), then :func:`state_rows`."""
    dense = (reference.t, reference.velocity)
    print("\n## direction 20 s, RK3 1e-2: the ripple metric's error against the reference "
          f"(RK5 1e-8, max step 5 ms, sampled every {DENSE_PERIOD * 1e3:g} ms), split")
    print("| max step [ms] | evaluations | metric [mm/s] | off the reference | logging | "
          "state | sampling | largest velocity difference at the steps, t >= 10 s [µm/s] |")
    print("|" + "---|" * 8)
    runs = []
    for step in steps:
        resampled = run(rk3(1e-2, step))
        every = run(rk3(1e-2, step), log_scheme="periodic", log_period=0.0)
        assert (every.statistics["steps"] == resampled.statistics["steps"]), "same steps"
        runs.append(every)
        parts = decompose((resampled.t, resampled.velocity), (every.t, every.velocity),
                          dense)
        print(f"| {step * 1e3:g} | {resampled.statistics['derivative_evaluations']} | "
              f"{steady_max(resampled.t, resampled.velocity) * 1e3:.4f} | "
              f"{parts['total'] * 100:+.2f} % | {parts['logging'] * 100:+.3f} % | "
              f"{parts['state'] * 100:+.2f} % | {parts['sampling'] * 100:+.3f} % | "
              f"{parts['velocity_gap'] * 1e6:.1f} |", flush=True)
    state_rows(reference, runs, steps)


def state_rows(reference, runs, steps: tuple[float, ...]) -> None:
    """For each state of :data:`STATES`: its mean and swing (peak to peak) from 10 s in
    ``reference`` and each run's largest difference from it at the run's step instants (the
    run at every step: ``runs``, one per max step of ``steps`` [s]), absolute and in % of
    the swing: how large the motion is whose residual the ripple metric measures."""
    late = reference.t >= STEADY_FROM
    print("\n| state | mean from 10 s (reference) | swing (peak to peak) | "
          + " | ".join(f"largest difference at {step * 1e3:g} ms" for step in steps)
          + " |\n|" + "---|" * (3 + len(steps)))
    for label, index in STATES:
        swing = float(np.ptp(reference.state[late, index]))
        cells = []
        for result in runs:
            mine = result.t >= STEADY_FROM
            theirs = np.interp(result.t[mine], reference.t, reference.state[:, index])
            gap = float(np.max(np.abs(result.state[mine, index] - theirs)))
            share = gap / swing * 100 if swing > 0.0 else math.nan
            cells.append(f"{gap:.2e} ({share:.2g} %)")
        mean = float(np.mean(reference.state[late, index]))
        print(f"| {label} | {mean:.4g} | {swing:.4g} | " + " | ".join(cells) + " |",
              flush=True)


def schedule_rows(dense, first: float, second: float, switch_times=(3.0, 9.0)) -> None:
    """Runs at ``first`` [s] until a switch time, then ``second``, and back: is the error
    after 10 s the start's transient carried on, or the step in force then?"""
    m_ref = steady_max(*dense)
    print(f"\n## direction 20 s, RK3 1e-2, max step changed during the run: metric off the "
          f"reference ({m_ref * 1e3:.4f} mm/s), largest velocity difference from 10 s")
    print("| max step | evaluations | off the reference | velocity difference [µm/s] |")
    print("|---|---|---|---|")
    rows = [(f"{first * 1e3:g} ms throughout", first, []),
            (f"{second * 1e3:g} ms throughout", second, [])]
    rows += [(f"{first * 1e3:g} ms, {second * 1e3:g} ms from {s:g} s", first, [(s, second)])
             for s in switch_times]
    rows += [(f"{second * 1e3:g} ms, {first * 1e3:g} ms from {switch_times[-1]:g} s", second,
              [(switch_times[-1], first)])]
    for label, start, schedule in rows:
        with schedule_of_steps(schedule):
            result = run(rk3(1e-2, start))
        late = result.t >= STEADY_FROM
        gap = np.linalg.norm(result.velocity - at(result.t, *dense), axis=1)[late]
        off = steady_max(result.t, result.velocity) / m_ref - 1.0
        print(f"| {label} | {result.statistics['derivative_evaluations']} | "
              f"{off * 100:+.2f} % | {np.max(gap) * 1e6:.1f} |", flush=True)


#: Velocity commands [m/s] of :func:`command_rows`: the direction run's (Fig. 4, 45° to the
#: spar at the start) and the same speed along x and along y.
COMMANDS = ((0.15, 0.15), (0.2121, 0.0), (0.0, 0.2121))


def command_rows(steps: tuple[float, ...] = (0.022, 0.04)) -> None:
    """The ripple metric for each command of :data:`COMMANDS` (a 20 s velocity run from
    rest): the reference's value, the swing of ``α_P`` from 10 s, and the runs' error at
    RK3 1e-2 with each max step of ``steps`` [s], relative and absolute. A bound relative to
    the reference's value needs a ripple to be relative to."""
    print("\n## the ripple metric by command direction (20 s from rest): reference (RK5 1e-8, "
          "50 Hz) and RK3 1e-2")
    print("| command [m/s] | reference metric [mm/s] | α_P swing from 10 s [rad] | "
          + " | ".join(f"off at {step * 1e3:g} ms" for step in steps) + " |\n|"
          + "---|" * (3 + len(steps)))
    for command in COMMANDS:
        scenario = Scenario(name="velocity", reference="velocity", velocity=list(command),
                            duration=20.0)
        reference = run(SMOOTH_REFERENCE, "periodic", scenario=scenario)
        theirs = steady_max(reference.t, reference.velocity, command=np.array(command))
        swing = float(np.ptp(reference.state[reference.t >= STEADY_FROM, StateIndex.ALPHA_P]))
        cells = []
        for step in steps:
            result = run(rk3(1e-2, step), scenario=scenario)
            ours = steady_max(result.t, result.velocity, command=np.array(command))
            cells.append(f"{(ours / theirs - 1) * 100:+.4g} % ({(ours - theirs) * 1e6:+.2f} "
                         "µm/s)")
        print(f"| ({command[0]:g}, {command[1]:g}) | {theirs * 1e3:.3g} | {swing:.3f} | "
              + " | ".join(cells) + " |", flush=True)


#: (label, SimulatorConfig) of :func:`scheme_rows`: RK3 at today's cap and one step above;
#: RK3 under error control alone (max step 50 ms, at its stability bound at 50 1/s) at
#: tighter accuracies; the other explicit schemes near the largest step at which they keep
#: the ripple within 2 %.
SCHEMES = (
    ("RK3 1e-2, 22 ms (today's cap)", rk3(1e-2, 0.022)),
    ("RK3 1e-2, 25 ms", rk3(1e-2, 0.025)),
    ("RK3 1e-2, 50 ms", rk3(1e-2, 0.05)),
    ("RK3 3e-3, 50 ms", rk3(3e-3, 0.05)),
    ("RK3 1e-3, 50 ms", rk3(1e-3, 0.05)),
    ("Bogacki-Shampine 3 1e-1, 22 ms", SimulatorConfig(
        integration_scheme="bogacki_shampine3", accuracy=1e-1, max_step_size=0.022)),
    ("RK5 1e-3, 50 ms", SimulatorConfig(integration_scheme="runge_kutta5", accuracy=1e-3,
                                        max_step_size=0.05)),
    ("RK5 fixed 50 ms", SimulatorConfig(integration_scheme="runge_kutta5",
                                        max_step_size=0.05, use_error_control=False)),
    *((f"RK2 fixed {step * 1e3:g} ms", SimulatorConfig(
        integration_scheme="runge_kutta2", max_step_size=step, use_error_control=False))
      for step in (0.015, 0.017)),
)


def scheme_rows() -> None:
    """Each setting of :data:`SCHEMES` on the direction run and the 60 s circle, against
    ``speed_table``'s reference (issue 17's bounds: path 0.5 mm, metrics 2 %), with each
    run's mean step [ms] over the time it ran (evaluations per step: RK2 2, RK3 3,
    Bogacki-Shampine 4, RK5 7)."""
    runs = (("direction", 20.0), ("circle", 60.0))
    references = {name: run(SMOOTH_REFERENCE, "periodic", scenario=name, duration=duration)
                  for name, duration in runs}
    print("\n## other settings and schemes: direction 20 s and circle 60 s against the "
          "reference (RK5 1e-8, 5 ms)")
    print("| setting | direction evaluations | mean step [ms] | ripple off | circle "
          "evaluations | mean step [ms] | path [µm] | worst metric | outcome |")
    print("|" + "---|" * 9)
    for label, config in SCHEMES:
        cells = []
        for name, duration in runs:
            result = run(config, scenario=name, duration=duration)
            metrics_of = direction_metrics if name == "direction" else circle_metrics
            path, worst, metric = deviations(result, references[name], metrics_of)
            stats = result.statistics
            cells += [f"{stats['derivative_evaluations']}",
                      f"{stats['final_time'] / stats['steps'] * 1e3:.1f}"]
            missed = "" if worst <= METRIC_BOUND else " (missed)"
            cells += ([f"{worst * 100:.2f} %{missed}"] if name == "direction" else
                      [f"{path * 1e6:.0f}", f"{worst * 100:.2f} % ({metric}){missed}",
                       result.outcome.status])
        print(f"| {label} | " + " | ".join(cells) + " |", flush=True)


#: Drake's fixed-step RK2 at 15 ms (:func:`fixed_rk2_rows`), the one row of :data:`SCHEMES`
#: that meets both runs' bounds with fewer circle evaluations than RK3.
FIXED_RK2 = SimulatorConfig(integration_scheme="runge_kutta2", max_step_size=0.015,
                            use_error_control=False)


def fixed_rk2_rows() -> None:
    """:data:`FIXED_RK2` beyond the two runs: the saturated 3 m/s run (``speed_table``'s,
    against its reference) and every preset's 60 s circle (outcome, evaluations)."""
    scenario, duration, reference_config, metrics_of = SCENARIOS["3 m/s (saturated)"]
    reference = simulate(scenario, duration=duration, simulator_config=reference_config,
                         log_scheme="periodic")
    result = simulate(scenario, duration=duration, simulator_config=FIXED_RK2)
    path, worst, metric = deviations(result, reference, metrics_of)
    print(f"\nfixed RK2 15 ms, saturated 3 m/s run: {result.statistics['final_time']:.2f} of "
          f"{duration:g} s, outcome {result.outcome.status}, path {path * 1e6:.0f} µm, worst "
          f"metric {worst * 100:.2f} % ({metric})")
    for name in PRESET_NAMES:
        result = simulate("circle", duration=60.0, params=RobotParams.preset(name),
                          simulator_config=FIXED_RK2)
        print(f"fixed RK2 15 ms, {name} circle 60 s: {result.statistics['final_time']:.2f} s, "
              f"{result.statistics['derivative_evaluations']} evaluations, outcome "
              f"{result.outcome.status}", flush=True)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=float, nargs="+", default=[0.022, 0.03, 0.04],
                        help="max steps of the decomposition rows [s]")
    parser.add_argument("--no-schemes", action="store_true", help="skip the schemes' rows")
    parser.add_argument("--preset", choices=PRESET_NAMES, default=None,
                        help="another robot (its own gains; default: the paper robot)")
    args = parser.parse_args(argv)
    global ROBOT
    ROBOT = RobotParams.preset(args.preset) if args.preset else None
    reference = run(SMOOTH_REFERENCE, "periodic", log_period=DENSE_PERIOD)
    dense = (reference.t, reference.velocity)
    grid = np.isclose(np.mod(reference.t + 1e-9, 0.02), 0.0, atol=1e-6)
    rolling = 2 * np.pi * (ROBOT or RobotParams()).radius / float(np.linalg.norm(COMMAND))
    print(f"reference: {reference.statistics['derivative_evaluations']} evaluations; ripple "
          f"metric {steady_max(*dense) * 1e3:.5f} mm/s every {DENSE_PERIOD * 1e3:g} ms, "
          f"{steady_max(reference.t[grid], reference.velocity[grid]) * 1e3:.5f} mm/s at 50 Hz; "
          f"ripple period {ripple_period(*dense):.2f} s from {PERIOD_FROM:g} s (shell's "
          f"rolling period 2π r/|v_cmd| = {rolling:.2f} s)")
    decomposition_rows(reference, tuple(args.steps))
    schedule_rows(dense, 0.022, 0.04)
    command_rows()
    if not args.no_schemes:
        scheme_rows()
        fixed_rk2_rows()
    return 0


if __name__ == "__main__":
    sys.exit(main())
