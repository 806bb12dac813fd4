"""What sets the integrator's step on a run (issue 17): which state's error estimate, and how
the step compares with RK3's stability bound at the loop's fastest rate along the run.

Run from the repository root::

    python benchmarks/step_limit.py                       # paper circle 60 s, direction 20 s
    python benchmarks/step_limit.py --preset desk_toy --scenario circle --duration 20
    python benchmarks/step_limit.py --accuracy 0.1 --max-step 0.1   # another RK3 setting
    python benchmarks/step_limit.py --preset desk_toy --scenario circle --duration 30 \
        --scheme runge_kutta5                             # Drake's RK5 (accuracy >= 1e-3)

For each run (RK3 with the run's own choice of accuracy and max step unless given): the
steps, their mean, the states whose error estimate set the most steps
(``integrator_diagnosis.limiting_shares``; Drake's RK3 step replayed by hand, with the
largest difference from Drake's own end state as a check), the largest error per group of
states, and the loop's fastest rate ``|λ|`` at the start (what ``integrator_choice``
measures) and at ``--samples`` states along the run, with RK3's stability bound
``2.51/|λ|``. Then the error control's rejections: for each accepted step that followed a
rejected try, the try (rebuilt with Drake's step control from the step before,
``integrator_diagnosis.rejected_tries``) replayed, and its error against its smooth
prediction (about 1 where the right-hand side is smooth; far above at a kink in it or a
fast transient). ``--scheme runge_kutta5`` replays Drake's RK5
(``integrator_diagnosis.rk5_step``), whose accuracy in use is at most 1e-3
(``integrator_diagnosis.RK5_LOOSEST_ACCURACY``).
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, SimulatorConfig

from spherobot_drake.closed_loop import controller_with_mode, task_space_mode_for
from spherobot_drake.integrator_choice import MAX_STEP, RK3_STABILITY_LIMIT
from spherobot_drake.integrator_diagnosis import (
    RK5_LOOSEST_ACCURACY,
    limiting_shares,
    rates_along,
    record_steps,
    rejected_tries,
    replay_errors,
    rk3_step,
    rk5_step,
    state_labels,
)
from spherobot_drake.params import RobotParams
from spherobot_drake.scenarios import ControllerConfig
from spherobot_drake.simulation import integrator_for_run, loop_simulator, resolve_scenario

#: Groups of state labels for the per-group error column (prefix match).
GROUPS = {"plant position/orientation": ("x ", "y ", "q"),
          "plant actuator angles": ("alpha_D [", "alpha_P ["),
          "plant shell rates": ("omega",),
          "plant actuator rates": ("alpha_D_dot", "alpha_P_dot"),
          "task_space": ("task_space",), "angle_mapper": ("angle_mapper",)}


def diagnose(scenario_name: str, duration: float, preset: str | None,
             config: SimulatorConfig | None, samples: int) -> None:
    params = RobotParams.preset(preset) if preset else RobotParams()
    scenario = resolve_scenario(scenario_name, duration)
    controller = controller_with_mode(ControllerConfig.for_run(params if preset else None),
                                      task_space_mode_for(scenario.reference))
    choice = integrator_for_run(params, scenario, None, controller)
    config = config or choice.config
    diagram, simulator, _ = loop_simulator(params, scenario, None, controller)
    ApplySimulatorConfig(config, simulator)
    simulator.Initialize()
    start = time.process_time()
    record = record_steps(simulator, scenario.duration)
    cpu = time.process_time() - start
    integrator = simulator.get_integrator()
    scratch = diagram.CreateDefaultContext()
    scratch.SetTimeStateAndParametersFrom(simulator.get_context())
    fifth = config.integration_scheme == "runge_kutta5"
    step, order = (rk5_step, 5) if fifth else (rk3_step, 3)
    accuracy = min(config.accuracy, RK5_LOOSEST_ACCURACY) if fifth else config.accuracy
    errors, mismatch = replay_errors(diagram, scratch, record, step=step)
    labels = state_labels(diagram)
    steps = record.steps
    print(f"\n## {preset or 'paper'} {scenario_name} {scenario.duration:g} s: "
          f"{config.integration_scheme} accuracy {config.accuracy:g} (in use {accuracy:g}), "
          f"max step {config.max_step_size:g} s")
    print(f"{integrator.get_num_derivative_evaluations()} evaluations, {len(steps)} steps "
          f"(mean {steps.mean() * 1e3:.2f} ms, median {np.median(steps) * 1e3:.2f} ms), "
          f"{integrator.get_num_step_shrinkages_from_error_control()} error-control "
          f"rejections, CPU {cpu:.2f} s; hand step vs Drake: {mismatch:.1e}")
    at_max = steps >= 0.999 * config.max_step_size
    shares = limiting_shares(errors[~at_max], labels) if not at_max.all() else {}
    print(f"steps at the max step: {at_max.mean() * 100:.1f} %; the others set by: "
          + ", ".join(f"{label} {share * 100:.1f} %"
                      for label, share in list(shares.items())[:6]))
    # A smooth error estimate of order p shrinks 2^p times when the step is halved (RK3 8,
    # RK5 32); a kink (a clip, a switch) less, a stiff mode's more (near RK3's bound).
    sample = np.flatnonzero(~at_max)[::10]
    ratios = []
    for k in sample:
        _, whole = step(diagram, scratch, record.times[k], record.states[k], steps[k])
        _, half = step(diagram, scratch, record.times[k], record.states[k], steps[k] / 2)
        i = int(np.argmax(whole))
        ratios.append(whole[i] / half[i] if half[i] > 0.0 else np.inf)
    if ratios:
        print(f"error of the largest entry, step / half step: median {np.median(ratios):.1f} "
              f"({2 ** order} for a smooth error of order {order}), "
              f"{np.mean(np.array(ratios) < 0.75 * 2 ** order) * 100:.0f} % of {len(ratios)} "
              f"sampled steps below {0.75 * 2 ** order:g}")
    tries = rejected_tries(diagram, scratch, record, errors, step, accuracy, order,
                           config.max_step_size)
    if len(tries["index"]):
        surprise, tried = tries["surprise"], tries["tried"]
        late = np.mean(record.times[tries["index"]] >= scenario.duration / 2)
        capped = np.mean(tried >= config.max_step_size * (1 - 1e-9))
        print(f"{len(tries['index'])} steps followed a rejected try (rebuilt from the step "
              f"before: Drake's step control gives {float(tries['rebuilt']) * 100:.1f} % of the "
              f"other steps' lengths; {np.mean(tries['error'] > accuracy) * 100:.0f} % of the "
              f"rebuilt tries err above the accuracy in use); the try's error over its smooth "
              f"prediction: median {np.median(surprise):.2f}, "
              f"{np.mean(surprise > 3.0) * 100:.0f} % above 3, "
              f"{np.mean(surprise > 30.0) * 100:.0f} % above 30 (a kink or a transient); "
              f"tries at the max step {capped * 100:.0f} %; "
              f"{late * 100:.0f} % of them in the run's second half")
    for group, prefixes in GROUPS.items():
        columns = [i for i, label in enumerate(labels) if label.startswith(prefixes)]
        if columns:
            worst = errors[:, columns].max(axis=1)
            print(f"  {group:28s} error per step: median {np.median(worst):.2e}, "
                  f"max {worst.max():.2e}")
    times, rates = rates_along(diagram, scratch, record, samples)
    print(f"fastest rate |λ| [1/s]: start (integrator_choice) {choice.closed_loop_rate:.1f}; "
          f"along the run median {np.median(rates[1:]):.1f}, max {rates[1:].max():.1f} "
          f"(RK3 stable for h <= {RK3_STABILITY_LIMIT / np.median(rates[1:]) * 1e3:.1f} ms "
          f"at the median rate)")
    print("  " + ", ".join(f"t={t:.1f} s: {rate:.0f}" for t, rate in zip(times, rates)))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", choices=("circle", "direction"), default=None)
    parser.add_argument("--duration", type=float, default=None)
    parser.add_argument("--preset", default=None)
    parser.add_argument("--accuracy", type=float, default=None)
    parser.add_argument("--max-step", type=float, default=None)
    parser.add_argument("--scheme", choices=("runge_kutta3", "runge_kutta5"), default=None,
                        help="Drake's integrator (default: the run's own choice, RK3)")
    parser.add_argument("--samples", type=int, default=9)
    args = parser.parse_args(argv)
    config = None
    if args.accuracy is not None or args.max_step is not None or args.scheme:
        config = SimulatorConfig(integration_scheme=args.scheme or "runge_kutta3",
                                 accuracy=args.accuracy or 1e-2,
                                 max_step_size=args.max_step or MAX_STEP)
    runs = ([(args.scenario, args.duration)] if args.scenario
            else [("circle", 60.0), ("direction", 20.0)])
    for name, duration in runs:
        diagnose(name, duration, args.preset, config, args.samples)
    return 0


if __name__ == "__main__":
    sys.exit(main())
