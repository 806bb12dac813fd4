"""What goes wrong when a small robot's shell rolls fast (session 11): the spar axis's
misalignment with the rolling axis is an unstable mode of the closed loop, growing at a
rate the co-moving linearisation gives (``analysis.rolling_modes``; README, "Fast rolling:
the wobble").

Run from the repository root::

    python benchmarks/fast_rolling.py                   # exponents against the rolling rate
    python benchmarks/fast_rolling.py --lines           # the nonlinear cross-check (~1 min)
    python benchmarks/fast_rolling.py --cases           # five fast circles' histories (~3 min)
    python benchmarks/fast_rolling.py --family          # the 75 fast circles (~20 min)
    python benchmarks/fast_rolling.py --gains           # which gains move the exponent
    python benchmarks/fast_rolling.py --damped          # the opt-in wobble damping (~15 min)
    python benchmarks/fast_rolling.py --family --with-damping   # any part with it on

Parts:

* exponents: for the presets and the family's small robots (``rolling_steps.SMALL_ROBOTS``),
  each with ``ControllerConfig.for_robot``, the least-damped co-moving exponent σ ± jω [1/s]
  of steady straight rolling about the spar axis at 1-15 1/s, the snapshot's least-damped
  real part (Drake's ``FirstOrderTaylorApproximation`` at the same state, not the motion's
  exponent), and the open-loop plant's largest co-moving real part (zero friction, zero
  torque: a conservative system, so neutral).
* ``--lines``: the nonlinear run that the exponent must predict: straight rolling from the
  steady state with the shell turned ``δ0`` = 0.02 rad about the vertical (RK5 1e-8), the
  misalignment ``sin δ`` (``rolling_modes.misalignment``) each second, and its growth rate
  (a least-squares line through ``log max sin δ`` per second while it is below 0.3).
* ``--cases``: fast circles (``rolling_steps.fast_circle``) with the run's default integrator
  (RK3 1e-2, error control) and the RK5 1e-8 reference, recorded at every step: per 3 s, the
  error control's mean step, the state whose replayed error set most steps
  (``integrator_diagnosis.limiting_shares``), the reference's largest ``sin δ`` and ``α_P``'s
  peak-to-peak, the path error, and ``h (sin δ)^(1/3)`` (constant if the error control
  resolves an oscillation of amplitude ``δ`` at a fixed rate: RK3's error ~ ``δ (wh)^3``),
  and the loop's least-damped eigenvalue at the reference's state in the window's middle,
  of the snapshot and co-moving with the shell's body rate there
  (``rolling_modes.least_damped_along``: indicative only off steady rolling).
* ``--family``: every fast circle of ``rolling_steps.py --family`` (error control alone and
  the reference; the same runs as session 10's ``off`` and ``ref``) with σ at its rolling rate
  and the growth ``exp(σ T)`` over its 30 s at full rate.
* ``--gains``: σ at 6 1/s for one robot with one gain scaled at a time (stage 2's ωn₂ and ζ₂,
  the mapper's ``K_e`` and rate gain, stage 1's ωn₁), then one setting changed at a time (the
  mapper's rate feed-forward off, stage 1's ζ₁, the PD servo as stage 2, the paper's exact
  mapper, stage 1 nearly open: ωn₁ x 0.1 .. x 0.001).
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import math
import pathlib
import sys

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig

from spherobot_drake.analysis import linearize_plant
from spherobot_drake.analysis.rolling_modes import (
    FREE_MODE,
    comoving_generator,
    envelope_growth,
    least_damped_along,
    misalignment,
    rolling_modes,
    rolling_run,
)
from spherobot_drake.closed_loop import controller_with_mode
from spherobot_drake.dynamics import STATE_SIZE, StateIndex
from spherobot_drake.integrator_diagnosis import (
    limiting_shares,
    record_steps,
    replay_errors,
    state_labels,
)
from spherobot_drake.params import RobotParams
from spherobot_drake.presets import PRESET_NAMES
from spherobot_drake.scenarios import ControllerConfig
from spherobot_drake.simulation import integrator_for_run, loop_simulator, resolve_scenario

sys.path.insert(0, str(pathlib.Path(__file__).parent))
from machine import print_calibration  # noqa: E402, I001  (benchmarks/machine.py)
from rolling_steps import FAMILY_ROLLING, family_case, fast_circle, small_robots  # noqa: E402
from speed_table import SMOOTH_REFERENCE  # noqa: E402
from wobble_option import wobble_damping  # noqa: E402

RATES = (1.0, 2.0, 4.0, 6.0, 8.0, 10.0, 12.0, 15.0)
#: ``TaskSpaceConfig.wobble_damping`` of ``--damped`` (c = 1: the rolling axis turns toward the
#: spar axis at stage 1's own rate ωn₁; ``control/wobble_damping.py``).
DAMPING = 1.0
#: Fast circles of session 10's table where error control alone missed the bounds.
MISSED = (("38", 8.0), ("36", 6.0), ("1", 8.0), ("46", 10.0), ("35", 10.0))
#: (robot, rolling rate [1/s]) of the nonlinear cross-check.
LINES = (("38", 2.0), ("38", 6.0), ("38", 10.0), ("paper", 6.0), ("desk_toy", 12.6))
#: (robot, rolling rate [1/s] or None for the robot's own 60 s paper circle) of ``--cases``.
CASES = (("38", 6.0), ("38", 8.0), ("36", 6.0), ("34", 10.0), ("desk_toy", None))


def damped(gain: float = DAMPING):
    """Every ``ControllerConfig.for_robot`` (and so ``simulate``'s default gains, robot_family's
    and rolling_steps') and every ``simulate`` run with ``task_space.wobble_damping = gain``
    inside the block (``wobble_option.wobble_damping``, the scripts' ``--wobble-damping``)."""
    return wobble_damping(gain)


def robot(name: str) -> RobotParams:
    """A preset by name or a family robot by index (``"38"``, ``"#38"``)."""
    if name in PRESET_NAMES:
        return RobotParams.preset(name)
    (_, params), = small_robots([name])
    return params


def plant_exponent(params: RobotParams, rate: float) -> float:
    """Largest real part [1/s] of the open-loop plant's co-moving exponents (zero torque,
    zero friction: ``linearize_plant(..., "rolling")``) at ``rate`` [1/s]."""
    model = linearize_plant(params, operating_point="rolling", speed=rate * params.radius)
    values = np.linalg.eigvals(model.A - comoving_generator(np.array([-rate, 0.0, 0.0]),
                                                            STATE_SIZE))
    return float(values[np.abs(values) >= FREE_MODE].real.max())


def exponent_rows(names, rates=RATES) -> None:
    """Print σ ± jω of each robot at each rate, and the snapshot's and the plant's at 6 1/s."""
    print("\n## least-damped co-moving exponent of steady rolling about the spar axis, "
          "sigma +- j omega [1/s]\n| robot | r [m] | " + " | ".join(f"{w:g} 1/s" for w in rates)
          + " | snapshot's largest Re at 6 1/s | plant alone, largest Re at 6 1/s |\n|"
          + "---|" * (len(rates) + 4))
    for name in names:
        params = robot(name)
        cells = []
        for rate in rates:
            lam = rolling_modes(params, rate).least_damped
            cells.append(f"{lam.real:+.4f} ± {abs(lam.imag):.2f}j")
        snapshot = rolling_modes(params, 6.0).snapshot
        snapshot = snapshot[np.abs(snapshot) >= FREE_MODE].real.max()
        print(f"| {name} | {params.radius:.3f} | " + " | ".join(cells)
              + f" | {snapshot:+.4f} | {plant_exponent(params, 6.0):+.1e} |", flush=True)


def line_rows(cases=LINES, duration: float = 20.0) -> None:
    """Print the nonlinear cross-check (module docstring) against σ."""
    print(f"\n## straight rolling from the steady state, shell turned 0.02 rad, RK5 1e-8, "
          f"{duration:g} s\n| robot | v/r [1/s] | sigma (co-moving) [1/s] | snapshot's largest "
          "Re [1/s] | measured growth of sin(delta) [1/s] | sin(delta) at 0 s / at the end |"
          "\n|---|---|---|---|---|---|")
    for name, rate in cases:
        params = robot(name)
        modes = rolling_modes(params, rate)
        record = rolling_run(params, rate, duration, SMOOTH_REFERENCE)
        amplitude = misalignment(record.states[:, :STATE_SIZE])
        growth, peaks = envelope_growth(record.times, amplitude)
        snapshot = modes.snapshot[np.abs(modes.snapshot) >= FREE_MODE].real.max()
        print(f"| {name} | {rate:g} | {modes.least_damped.real:+.4f} | {snapshot:+.4f} | "
              f"{growth:+.4f} | {peaks[0]:.4f} / {peaks[-1]:.4f} |", flush=True)


def recorded(params, scenario, trajectory, controller, config=None):
    """``(diagram, scratch context, record)``: the run's loop with ``config`` (None: the
    run's own integrator), every accepted step recorded."""
    diagram, simulator, _ = loop_simulator(params, scenario, trajectory, controller)
    chosen = config or integrator_for_run(params, scenario, trajectory, controller).config
    ApplySimulatorConfig(chosen, simulator)
    simulator.Initialize()
    record = record_steps(simulator, scenario.duration)
    scratch = diagram.CreateDefaultContext()
    scratch.SetTimeStateAndParametersFrom(simulator.get_context())
    return diagram, scratch, record


def modes_at(diagram, context, record, time: float) -> str:
    """``least_damped_along`` at the recorded state nearest ``time`` [s], as a table cell."""
    k = min(int(np.searchsorted(record.times, time)), len(record.times) - 1)
    context.SetTime(record.times[k])
    context.SetContinuousState(record.states[k])
    snapshot, comoving = least_damped_along(diagram, context)
    return (f"{snapshot.real:+.3f} ± {abs(snapshot.imag):.2f}j / "
            f"{comoving.real:+.3f} ± {abs(comoving.imag):.2f}j")


def case_rows(cases=CASES, window: float = 3.0) -> None:
    """Print, per robot and rate, the 3 s windows of the default run and its reference."""
    for name, rate in cases:
        params = robot(name)
        if rate is None:
            scenario = resolve_scenario("circle", 60.0)
            controller = controller_with_mode(ControllerConfig.for_run(params), "trajectory")
            trajectory, ramp = None, 0.0
        else:
            scenario, trajectory, controller, _, _, ramp = fast_circle(params, rate)
            controller = controller_with_mode(controller, "trajectory")
        diagram, scratch, record = recorded(params, scenario, trajectory, controller)
        _, _, reference = recorded(params, scenario, trajectory, controller, SMOOTH_REFERENCE)
        errors, mismatch = replay_errors(diagram, scratch, record)
        labels = state_labels(diagram)
        rolling = np.linalg.norm(reference.states[:, StateIndex.OMEGA][:, :2], axis=1)
        full = float(np.median(rolling[reference.times >= ramp]))
        sigma = rolling_modes(params, full, controller).least_damped.real
        amplitude = misalignment(reference.states[:, :STATE_SIZE])
        # From the ramp's end, and not over a start from rest (no rolling axis yet).
        growth, _ = envelope_growth(reference.times, amplitude, start=max(math.ceil(ramp), 3.0))
        ours = np.interp(reference.times, record.times, record.states[:, StateIndex.X]), \
            np.interp(reference.times, record.times, record.states[:, StateIndex.Y])
        gap = np.hypot(ours[0] - reference.states[:, StateIndex.X],
                       ours[1] - reference.states[:, StateIndex.Y])
        print(f"\n## {name} {scenario.name} {scenario.duration:g} s (rolling {full:.2f} 1/s "
              f"after {ramp:.1f} s): sigma {sigma:+.4f} 1/s (co-moving), sin(delta) grows at "
              f"{growth:+.4f} 1/s in the reference; default run {len(record.steps)} steps, hand "
              f"step vs Drake {mismatch:.1e}\n| t [s] | rolling [1/s] | mean step [ms] | "
              "step set by (share) | max sin(delta) | alpha_P peak-to-peak [rad] | "
              "h sin(delta)^(1/3) [ms] | path vs reference [mm] | least-damped at the window's "
              "middle, snapshot / co-moving [1/s] |\n|" + "---|" * 9)
        for start in np.arange(0.0, scenario.duration - 1e-9, window):
            mine = (record.times[1:] > start) & (record.times[1:] <= start + window)
            theirs = (reference.times >= start) & (reference.times < start + window)
            shares = limiting_shares(errors[mine], labels)
            top = next(iter(shares.items()))
            step = float(record.steps[mine].mean())
            peak = float(np.nanmax(amplitude[theirs]))
            print(f"| {start:g}-{start + window:g} | {rolling[theirs].mean():.2f} | "
                  f"{step * 1e3:.2f} | {top[0].split(' ')[0]} ({top[1] * 100:.0f} %) | "
                  f"{peak:.4f} | {np.ptp(reference.states[theirs, StateIndex.ALPHA_P]):.3f} | "
                  f"{step * peak ** (1 / 3) * 1e3:.2f} | {gap[theirs].max() * 1e3:.3f} | "
                  f"{modes_at(diagram, scratch, reference, start + window / 2)} |", flush=True)


def family_rows(names=None, rates=FAMILY_ROLLING, pairs=None) -> list[dict]:
    """Print σ, ``exp(σ 30 s)`` and the outcome of error control alone against the
    reference for every fast circle (module docstring; bounds: path 1 mm, metrics 2 %), or
    only those in ``pairs`` (``(robot, rate)``)."""
    print_calibration()
    print("\n## fast circles (rolling_steps.fast_circle): error control alone against RK5 1e-8"
          "\n| robot | v/r [1/s] | sigma [1/s] | exp(sigma 30 s) | path [µm] | worst metric | "
          "within the bounds | targets ref / off | outcome ref |\n|---|---|---|---|---|---|---|"
          "---|---|")
    rows = []
    wanted = None if pairs is None else {(str(n).lstrip("#"), float(w)) for n, w in pairs}
    for name, params in small_robots(names):
        for rate in rates:
            if wanted is not None and (name.lstrip("#"), float(rate)) not in wanted:
                continue
            case = family_case(params, rate, labels=("off",))
            sigma = rolling_modes(params, rate).least_damped.real
            off = case["off"]
            within = off["path"] <= 1e-3 and off["worst"][0] <= 0.02
            met = ["yes" if m["met"] else "no" for m in (case["reference_metrics"],
                                                          off["metrics"])]
            rows.append({"robot": name, "rate": rate, "sigma": sigma, "within": within,
                         "path": off["path"], "worst": off["worst"][0],
                         "reference_met": case["reference_metrics"]["met"]})
            print(f"| {name} | {rate:g} | {sigma:.4f} | {math.exp(30.0 * sigma):.3g} | "
                  f"{off['path'] * 1e6:.0f} | {off['worst'][0] * 100:.2f} % "
                  f"({off['worst'][1]}) | {'yes' if within else 'no'} | {' / '.join(met)} | "
                  f"{case['reference'].status} |", flush=True)
    print_calibration()
    print_bins(rows)
    return rows


#: Edges [1/s] of the σ bins that :func:`print_bins` counts.
SIGMA_BINS = (-math.inf, 0.1, 0.15, 0.2, math.inf)


def print_bins(rows: list[dict]) -> None:
    """Per σ bin (:data:`SIGMA_BINS`): the runs, how many error control alone keeps within the
    bounds, and how many references meet issue 13's targets (rows of :func:`family_rows`)."""
    print("\n| sigma [1/s] | runs | error control within the bounds | reference meets the "
          "targets |\n|---|---|---|---|")
    for low, high in zip(SIGMA_BINS[:-1], SIGMA_BINS[1:]):
        inside = [r for r in rows if low <= r["sigma"] < high]
        label = (f"< {high:g}" if low == -math.inf else f">= {low:g}" if high == math.inf
                 else f"{low:g}-{high:g}")
        print(f"| {label} | {len(inside)} | {sum(r['within'] for r in inside)} | "
              f"{sum(r['reference_met'] for r in inside)} |")


def gain_rows(name: str = "38", rate: float = 6.0) -> None:
    """Print σ at ``rate`` for ``name`` with one gain of ``ControllerConfig.for_robot`` scaled
    at a time, then with one setting changed at a time."""
    params = robot(name)
    base = ControllerConfig.for_robot(params)

    def changed(block: str, field: str, value) -> ControllerConfig:
        part = getattr(base, block)
        return dataclasses.replace(base, **{block: dataclasses.replace(part, **{field: value})})

    def sigma(controller: ControllerConfig) -> str:
        return f"{rolling_modes(params, rate, controller).least_damped.real:+.4f}"
    print(f"\n## robot {name} at {rate:g} 1/s: sigma [1/s] with one gain scaled (x 1: "
          f"{sigma(base)})\n| gain | value | x 0.25 | x 0.5 | x 2 | x 4 |\n|" + "---|" * 6)
    for block, field in (("pfl", "natural_frequency"), ("pfl", "damping_ratio"),
                         ("angle_mapper", "error_gain"), ("angle_mapper", "rate_gain"),
                         ("task_space", "natural_frequency")):
        value = getattr(getattr(base, block), field)
        cells = [sigma(changed(block, field, value * f)) for f in (0.25, 0.5, 2.0, 4.0)]
        print(f"| {block}.{field} | {value:.4g} | " + " | ".join(cells) + " |", flush=True)
    print("\n| setting | sigma [1/s] |\n|---|---|")
    for label, controller in (
            ("angle_mapper.rate_feed_forward = False",
             changed("angle_mapper", "rate_feed_forward", False)),
            ("task_space.damping_ratio = 0.7", changed("task_space", "damping_ratio", 0.7)),
            ("task_space.damping_ratio = 1.5", changed("task_space", "damping_ratio", 1.5)),
            ("stage 2: the PD servo", dataclasses.replace(base, stage2="servo")),
            ("angle_mapper.mode = paper (eq. 27-28 exactly, no mapper dynamics)",
             changed("angle_mapper", "mode", "paper")),
            *((f"task_space.natural_frequency x {f:g} (stage 1 nearly open)",
               changed("task_space", "natural_frequency",
                       base.task_space.natural_frequency * f)) for f in (0.1, 0.01, 0.001))):
        print(f"| {label} | {sigma(controller)} |", flush=True)


def presets_circles(run, metric_values, circle_metrics) -> None:
    """Every preset's 60 s paper circle with ``simulate``'s own integrator, the wobble damping
    off and on: evaluations, CPU, real-time factor and the RMS error (what switching the
    default would change)."""
    print("\n## the presets' 60 s circles, default integrator, wobble damping off / on\n"
          "| preset | evaluations off / on | CPU [s] off / on | x real time (CPU) off / on | "
          "RMS error [mm] off / on |\n|---|---|---|---|---|")
    for name in PRESET_NAMES:
        params = RobotParams.preset(name)
        cells = []
        for gain in (0.0, DAMPING):
            with damped(gain):
                result, cpu = run("circle", 60.0, None, params=params)
            cells.append((result.statistics["derivative_evaluations"], cpu,
                          metric_values(circle_metrics, result)["rms_error"]))
        (e0, c0, r0), (e1, c1, r1) = cells
        print(f"| {name} | {e0} / {e1} | {c0:.2f} / {c1:.2f} | {60 / c0:.1f} / {60 / c1:.1f} | "
              f"{r0 * 1e3:.3g} / {r1 * 1e3:.3g} |", flush=True)


def damped_rows() -> None:
    """``--damped``: the opt-in wobble damping (``TaskSpaceConfig.wobble_damping`` =
    :data:`DAMPING`) against none: σ for the presets and six small robots, the nonlinear
    lines, the desk toy's 60 s paper circle (each against its own RK5 1e-8 reference), the
    presets' five issue-13 paths, and fast circles that missed (:data:`MISSED`)."""
    from integrator_study import path_gap, run  # noqa: PLC0415
    from robot_family import preset_rows  # noqa: PLC0415
    from speed_table import metric_values  # noqa: PLC0415

    from spherobot_drake.metrics import circle_metrics  # noqa: PLC0415
    names = list(PRESET_NAMES) + [str(i) for i in (1, 11, 33, 34, 36, 38)]
    print("\n## least-damped co-moving exponent [1/s], wobble damping off -> on (c = "
          f"{DAMPING:g})\n| robot | " + " | ".join(f"{w:g} 1/s" for w in RATES) + " |\n|"
          + "---|" * (len(RATES) + 1))
    for name in names:
        params = robot(name)
        off = [rolling_modes(params, w).least_damped.real for w in RATES]
        with damped():
            on = [rolling_modes(params, w).least_damped.real for w in RATES]
        print(f"| {name} | " + " | ".join(f"{a:+.3f} -> {b:+.3f}" for a, b in zip(off, on))
              + " |", flush=True)
    with damped():
        line_rows()
    print_calibration()
    print("\n## desk toy, paper circle 60 s, default integrator, each against its own RK5 1e-8 "
          "reference\n| wobble damping | evaluations | steps | CPU [s] | x real time (CPU) | "
          "path [µm] | worst metric | RMS error [mm] | outcome |\n|" + "---|" * 9)
    params = RobotParams.preset("desk_toy")
    for label, gain in (("off", 0.0), (f"on (c = {DAMPING:g})", DAMPING)):
        with damped(gain):
            reference, _ = run("circle", 60.0, SMOOTH_REFERENCE, params=params)
            result, cpu = run("circle", 60.0, None, params=params)
        theirs, ours = (metric_values(circle_metrics, r) for r in (reference, result))
        worst, key = max((abs(ours[k] - v) / abs(v), k) for k, v in theirs.items())
        stats = result.statistics
        print(f"| {label} | {stats['derivative_evaluations']} | {stats['steps']} | {cpu:.2f} | "
              f"{60.0 / cpu:.1f} | {path_gap(result, reference) * 1e6:.0f} | "
              f"{worst * 100:.2f} % ({key}) | {ours['rms_error'] * 1e3:.3g} | "
              f"{result.status} |", flush=True)
    print_calibration()
    presets_circles(run, metric_values, circle_metrics)
    print("\n## the presets' five paths (issue 13's targets), wobble damping on")
    with damped():
        rows = preset_rows(False)
    print(f"\ntargets met with the damping on: {sum(r['met'] for r in rows)}/{len(rows)}")
    print("\n## fast circles where error control alone missed (session 10), damping on")
    with damped():
        family_rows([n for n, _ in MISSED], rates=sorted({w for _, w in MISSED}),
                    pairs=MISSED)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--lines", action="store_true", help="the nonlinear cross-check")
    parser.add_argument("--cases", action="store_true", help="five fast circles' histories")
    parser.add_argument("--family", action="store_true", help="the 75 fast circles")
    parser.add_argument("--gains", action="store_true", help="which gains move sigma")
    parser.add_argument("--damped", action="store_true",
                        help="the opt-in wobble damping against none (~15 min)")
    parser.add_argument("--robots", default="", metavar="I,J,...",
                        help="with --family or the exponents: only these robots")
    parser.add_argument("--with-damping", action="store_true",
                        help="run the chosen part with the opt-in wobble damping on (c = 1)")
    args = parser.parse_args(argv)
    names = args.robots.split(",") if args.robots else None
    with damped() if args.with_damping else contextlib.nullcontext():
        return run_part(args, names)


def run_part(args, names) -> int:
    """The part of :func:`main` that ``args`` chose."""
    if args.lines:
        line_rows()
    elif args.cases:
        case_rows()
    elif args.family:
        family_rows(names)
    elif args.gains:
        gain_rows()
    elif args.damped:
        damped_rows()
    else:
        exponent_rows(names or list(PRESET_NAMES) + [str(i) for i in (1, 11, 33, 34, 36, 38)])
    return 0


if __name__ == "__main__":
    sys.exit(main())
