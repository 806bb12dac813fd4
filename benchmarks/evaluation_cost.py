"""Cost of one derivative evaluation of the circle's closed loop (issue 17), two ways.

Run from the repository root::

    python benchmarks/evaluation_cost.py                 # CPU µs per evaluation (~20 s)
    python benchmarks/evaluation_cost.py --instructions  # also instructions (valgrind, ~5 min)
                                                         # and per step, with/without loggers
    python benchmarks/evaluation_cost.py --compare /tmp/old [--robot rt_g]  # CPU, two checkouts
    python benchmarks/evaluation_cost.py --logged-ports  # CPU of each logged-only output
    python benchmarks/evaluation_cost.py --whole-runs    # instructions of whole simulate() runs

The loop is the one ``simulate("circle")`` builds (loggers at every step, as the default
resampled logging has them), evaluated at 40 states taken from a run:

* ``fresh``: a new time and state at every evaluation (an integrator's inner stages), so no
  cache can help;
* ``step``: the loggers' publish at a step's end and then the derivative at that same state
  once Drake has marked it changed (what an error-controlled step's first stage does): the
  extra work each integrator step costs on top of its fresh stages;
* ``logged``: a fresh evaluation and then the loggers' publish at the same state, with no
  change in between: the logged outputs the loop itself does not evaluate (what the step
  recorder's sample adds to a first stage).

``--instructions`` also counts a whole step of the circle (1 to 3 s) four ways: with the
loggers at every step, without logging, with ``simulate``'s step recorder, which takes
the loggers' samples at each step's first stage (``spherobot_drake/step_log.py``), and with
the recorder never armed (its callbacks alone).

CPU time moves with the load of a shared machine (and with CPU steal in a VM), so the script
prints the best of several repeats, and in units of the machine calibration's callback
(``benchmarks/run.py``). ``--instructions`` counts the instructions the same loops execute
under ``valgrind --tool=callgrind`` (instrumentation on around the loop only): independent of
the load, the number to compare code versions by. ``--compare CHECKOUT`` runs the 60 s circle
(``simulate``'s defaults, or ``--robot``'s preset) in fresh processes on this checkout and on
another one (e.g. ``git worktree add /tmp/old <commit>``), alternately, and prints the CPU of
each run and the change of the best runs (the load drifts: compare runs made back to back).
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import subprocess
import sys
import time
from contextlib import nullcontext

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator

from spherobot_drake import closed_loop, simulation
from spherobot_drake.caching import logged_pass
from spherobot_drake.context_views import hold_context_views
from spherobot_drake.monitor import RunMonitor
from spherobot_drake.params import RobotParams
from spherobot_drake.presets import robot_from_argument
from spherobot_drake.step_log import RECORDER_NAME

sys.path.insert(0, str(pathlib.Path(__file__).parent))
from callgrind import callgrind_instructions, instrumented  # noqa: E402, I001 (benchmarks/)

MODES = ("fresh", "step", "logged")
_CHILD = "SPHEROBOT_EVALUATION_COST_CHILD"


#: ``circle_simulator``'s logging: Drake's loggers at every step, none, the step recorder
#: taking the loggers' samples at each step's first stage (``step_log.py``), or the recorder
#: in the diagram but never armed (what its callback at every stage costs alone).
LOGGING = ("loggers", "none", "first stage", "recorder unarmed")

#: ``context_views.ContextViews`` of the simulators made here (see ``circle_simulator``).
_HELD_VIEWS: list = []


def circle_simulator(loggers: bool | str = True, duration: float = 10.0) -> Simulator:
    """An initialised ``Simulator`` of the circle's closed loop at ``simulate``'s default
    integrator with ``simulate``'s run monitor, logging as ``loggers`` says
    (:data:`LOGGING`; True: ``"loggers"``, False: ``"none"``): the same steps, with or
    without a publish at the end of each, or with the samples taken at first stages."""
    logging = {True: "loggers", False: "none"}.get(loggers, loggers)
    if logging not in LOGGING:
        raise ValueError(f"logging = {logging!r} is unknown; allowed: {', '.join(LOGGING)}")
    scenario = simulation.resolve_scenario("circle", duration)
    controller = closed_loop.controller_with_mode(
        None, closed_loop.task_space_mode_for(scenario.reference))
    diagram = closed_loop.build_closed_loop(RobotParams(),
                                            reference=closed_loop.make_reference(scenario),
                                            controller=controller, log_period=0.0,
                                            with_loggers=logging != "none",
                                            step_recorder=logging.startswith(
                                                ("first stage", "recorder")))
    simulator = Simulator(diagram)
    ApplySimulatorConfig(simulation.default_simulator_config(), simulator)
    recorder = None
    if logging == "first stage":
        recorder = diagram.GetSubsystemByName(RECORDER_NAME)
        recorder.start(diagram, simulator.get_mutable_context())
    simulator.set_monitor(RunMonitor(diagram.GetSubsystemByName("plant"), recorder=recorder))
    # As simulate: one Python wrapper of each of the context's objects for the whole run
    # (kept as long as the process: the benchmark's simulators are).
    _HELD_VIEWS.append(hold_context_views(diagram, simulator.get_mutable_context()))
    simulator.Initialize()
    return simulator


def circle_loop_and_states(count: int = 40):
    """The circle's closed loop (loggers at every step), a context of it and ``count``
    ``(time, state)`` pairs from a run of it (every 0.1 s)."""
    simulator = circle_simulator(True, 0.1 * count + 0.1)
    diagram, context = simulator.get_system(), simulator.get_mutable_context()
    states = []
    for k in range(1, count + 1):
        simulator.AdvanceTo(0.1 * k)
        states.append((context.get_time(), context.get_continuous_state_vector().CopyToVector()))
    evaluated = diagram.CreateDefaultContext()
    _HELD_VIEWS.append(hold_context_views(diagram, evaluated))  # as simulate's context
    return diagram, evaluated, states


def evaluate(diagram, context, states, mode: str, count: int) -> None:
    """``count`` evaluations in ``mode`` (:data:`MODES`), cycling through ``states``."""
    derivatives = diagram.AllocateTimeDerivatives()
    for i in range(count):
        t, x = states[i % len(states)]
        context.SetTimeAndContinuousState(t, x)
        if mode == "step":
            diagram.ForcedPublish(context)
            # The state written again with the same numbers: Drake invalidates its caches.
            context.get_mutable_continuous_state_vector().SetFromVector(x)
        diagram.CalcTimeDerivatives(context, derivatives)
        if mode == "logged":
            # The logged signals read right after, at the same state: what taking a sample
            # adds to a first stage (the outputs the loop itself does not evaluate).
            diagram.ForcedPublish(context)


def cpu_us(mode: str, count: int = 300, repeats: int = 5) -> float:
    """Best of ``repeats`` CPU µs per evaluation in ``mode``."""
    diagram, context, states = circle_loop_and_states()
    evaluate(diagram, context, states, mode, 20)  # warm up
    best = np.inf
    for _ in range(repeats):
        start = time.process_time()
        evaluate(diagram, context, states, mode, count)
        best = min(best, (time.process_time() - start) / count * 1e6)
    return best


#: The logged outputs the loop itself does not evaluate: (subsystem, output port).
LOGGED_ONLY = (("task_space", "tilt"), ("task_space", "acceleration_desired"),
               ("angle_mapper", "pointing_error"), ("actuator_controller", "actuation_demanded"))


def logged_port_cpu_us(count: int = 300, repeats: int = 4,
                       in_pass: bool = False) -> dict[str, float]:
    """Best of ``repeats`` CPU µs of a fresh evaluation alone (``"none"``) and followed by
    the evaluation of one logged-only output (:data:`LOGGED_ONLY`) at the same state, by
    ``"subsystem.port"``: what each costs a sample with the loggers. ``in_pass``: both in
    one ``caching.logged_pass`` (the step recorder's case: the blocks' memos serve the law
    of the evaluation)."""
    diagram, context, states = circle_loop_and_states()
    derivatives = diagram.AllocateTimeDerivatives()
    ports = {f"{name}.{port}": diagram.GetSubsystemByName(name).GetOutputPort(port)
             for name, port in LOGGED_ONLY}
    subcontexts = {key: port.get_system().GetMyContextFromRoot(context)
                   for key, port in ports.items()}

    def run(key: str | None) -> None:
        for i in range(count):
            t, x = states[i % len(states)]
            context.SetTimeAndContinuousState(t, x)
            with logged_pass() if in_pass else nullcontext():
                diagram.CalcTimeDerivatives(context, derivatives)
                if key is not None:
                    ports[key].Eval(subcontexts[key])

    best: dict[str, float] = {}
    for _ in range(repeats):
        for key in (None, *ports):
            start = time.process_time()
            run(key)
            us = (time.process_time() - start) / count * 1e6
            best[key or "none"] = min(best.get(key or "none", np.inf), us)
    return best


def _child(mode: str, count: int) -> None:
    """Run under callgrind: instrumentation switched on around the loop only."""
    diagram, context, states = circle_loop_and_states()
    evaluate(diagram, context, states, mode, 20)
    with instrumented():
        evaluate(diagram, context, states, mode, count)


def _steps_child(loggers: str, start: float, end: float) -> None:
    """Run under callgrind: the circle from ``start`` to ``end`` [s] instrumented; prints
    the number of steps taken there."""
    simulator = circle_simulator(loggers, end + 1.0)
    simulator.AdvanceTo(start)
    steps = simulator.get_num_steps_taken()
    with instrumented():
        simulator.AdvanceTo(end)
    print(simulator.get_num_steps_taken() - steps)


def instructions_per_step(loggers: bool | str, start: float = 1.0, end: float = 3.0) -> float:
    """Instructions per integrator step of the circle between ``start`` and ``end`` [s]
    (``circle_simulator``: logging as ``loggers`` says, :data:`LOGGING`), counted by
    callgrind; NaN without valgrind."""
    logging = {True: "loggers", False: "none"}.get(loggers, loggers)
    count, stdout = callgrind_instructions(
        __file__, ["--steps-child", logging, str(start), str(end)], _CHILD)
    return float("nan") if count is None else count / int(stdout.split()[-1])


def _run_child(robot: str, duration: float) -> None:
    """Run under callgrind: ``simulate("circle")`` (``robot`` a preset, "" the defaults)
    instrumented, after a short run (imports, first calls); prints its evaluations."""
    params = robot_from_argument(robot) if robot else None
    simulation.simulate("circle", duration=0.5, params=params)
    with instrumented():
        result = simulation.simulate("circle", duration=duration, params=params)
    print(result.statistics["derivative_evaluations"])


def instructions_per_run(robot: str = "", duration: float = 60.0) -> tuple[float, int]:
    """``(instructions, evaluations)`` of one ``simulate("circle", duration)`` on ``robot``
    ("" for the defaults), counted by callgrind; ``(NaN, 0)`` without valgrind."""
    count, stdout = callgrind_instructions(
        __file__, ["--run-child", robot or "-", str(duration)], _CHILD)
    return (float("nan"), 0) if count is None else (float(count), int(stdout.split()[-1]))


def instructions_per_evaluation(mode: str, count: int = 200) -> float:
    """Instructions per evaluation in ``mode`` counted by callgrind (NaN without valgrind)."""
    instructions, _ = callgrind_instructions(__file__, ["--child", mode, str(count)], _CHILD)
    return float("nan") if instructions is None else instructions / count


#: A fresh process's CPU [s] and evaluations of the circle, as JSON. Arguments: the robot
#: preset ("" for simulate's defaults) and the duration [s].
_CHILD_CIRCLE = """
import json, sys, time
import spherobot_drake
from spherobot_drake.presets import robot_from_argument
params = robot_from_argument(sys.argv[1]) if sys.argv[1] else None
spherobot_drake.simulate("circle", duration=1.0, params=params)
start = time.process_time()
result = spherobot_drake.simulate("circle", duration=float(sys.argv[2]), params=params)
print(json.dumps({"cpu": time.process_time() - start,
                  "evaluations": result.statistics["derivative_evaluations"]}))
"""
ROOT = pathlib.Path(__file__).resolve().parents[1]


def circle_in_child(tree: pathlib.Path = ROOT, robot: str = "", duration: float = 60.0) -> dict:
    """The circle (``duration`` [s]; ``robot`` a preset name, "" for the defaults) in a fresh
    process on the checkout ``tree``: ``{"cpu": s, "evaluations": n}``."""
    completed = subprocess.run(
        [sys.executable, "-c", _CHILD_CIRCLE, robot, str(duration)], check=True,
        capture_output=True, text=True, cwd=tree,
        env={**os.environ, "PYTHONPATH": str(tree), "MPLBACKEND": "Agg"})
    return json.loads(completed.stdout.splitlines()[-1])


def print_comparison(other: pathlib.Path, pairs: int, robot: str = "",
                     duration: float = 60.0) -> float:
    """This checkout against ``other``, ``pairs`` pairs run alternately (which runs first
    alternates too); prints every run and returns the best CPU's change [%]."""
    name = robot or "simulate's defaults"
    print(f"\n# the {duration:g} s circle ({name}), this checkout against {other}, fresh "
          f"processes, alternately, {pairs} pairs")
    cpu = {ROOT: [], other: []}
    for k in range(pairs):
        for tree in (ROOT, other) if k % 2 == 0 else (other, ROOT):
            run = circle_in_child(tree, robot, duration)
            cpu[tree].append(run["cpu"])
            print(f"  {'this ' if tree == ROOT else 'other'}: {run['cpu']:.3f} s CPU "
                  f"({duration / run['cpu']:.1f}x), {run['evaluations']} evaluations",
                  flush=True)
    mine, theirs = min(cpu[ROOT]), min(cpu[other])
    change = 100.0 * (mine / theirs - 1.0)
    print(f"best: this {mine:.3f} s ({duration / mine:.1f}x), other {theirs:.3f} s "
          f"({duration / theirs:.1f}x): {change:+.1f} %")
    return change


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--instructions", action="store_true",
                        help="also count instructions under valgrind (minutes)")
    parser.add_argument("--compare", type=pathlib.Path, metavar="CHECKOUT",
                        help="CPU of the 60 s circle, this checkout against CHECKOUT")
    parser.add_argument("--pairs", type=int, default=4, help="pairs for --compare (4)")
    parser.add_argument("--robot", default="", help="preset for --compare (default: none)")
    parser.add_argument("--logged-ports", action="store_true",
                        help="CPU of each logged output the loop does not evaluate, without "
                        "and within a logged pass (~60 s)")
    parser.add_argument("--child", nargs=2, help=argparse.SUPPRESS)
    parser.add_argument("--steps-child", nargs=3, help=argparse.SUPPRESS)
    parser.add_argument("--run-child", nargs=2, help=argparse.SUPPRESS)
    parser.add_argument("--whole-runs", action="store_true",
                        help="instructions of whole simulate() runs: the 60 s circle and the "
                        "desk toy's 10 s (valgrind, ~3 min)")
    args = parser.parse_args(argv)
    if args.child:
        _child(args.child[0], int(args.child[1]))
        return 0
    if args.run_child:
        _run_child("" if args.run_child[0] == "-" else args.run_child[0],
                   float(args.run_child[1]))
        return 0
    if args.whole_runs:
        for robot, duration in (("", 60.0), ("desk_toy", 10.0)):
            count, evaluations = instructions_per_run(robot, duration)
            print(f"simulate('circle', {duration:g} s) {robot or 'defaults':9s} "
                  f"{count / 1e6:8.1f} M instructions, {evaluations} evaluations "
                  f"({count / max(evaluations, 1) / 1e3:.1f} k each, all-in)", flush=True)
        return 0
    if args.steps_child:
        loggers, start, end = args.steps_child
        _steps_child(loggers, float(start), float(end))
        return 0
    sys.path.insert(0, str(pathlib.Path(__file__).parent))
    import run  # noqa: PLC0415 (benchmarks/run.py: the machine calibration)

    if args.logged_ports:
        unit = run.print_calibration()["drake+python callback [µs]"]
        print("\n# each logged output the loop does not evaluate, after a fresh evaluation "
              "at the same state (CPU µs, best of 4 x 300)")
        for in_pass in (False, True):
            print("with the loggers (no pass)" if not in_pass else
                  "in one caching.logged_pass (the step recorder's case)")
            costs = logged_port_cpu_us(in_pass=in_pass)
            for key, us in costs.items():
                extra = "" if key == "none" else f" (+{us - costs['none']:.1f} µs)"
                print(f"  {key:40s} {us:7.1f} µs = {us / unit:5.2f} calibration "
                      f"callbacks{extra}")
        return 0
    if args.compare is not None:
        run.print_calibration()
        print_comparison(args.compare.resolve(), args.pairs, args.robot)
        run.print_calibration()
        return 0
    unit = run.print_calibration()["drake+python callback [µs]"]
    print("\n# one derivative evaluation of the circle's closed loop (40 states of a run)")
    for mode in MODES:
        us = cpu_us(mode)
        line = f"{mode:6s} CPU {us:7.1f} µs = {us / unit:5.2f} calibration callbacks"
        if args.instructions:
            line += f"; {instructions_per_evaluation(mode) / 1e3:7.1f} k instructions"
        print(line, flush=True)
    if args.instructions:
        # What the loggers' publish at every step costs, with the re-evaluation after it,
        # and the step recorder that takes the same samples at the first stages.
        print("\n# a step of the circle's simulation (1 to 3 s, simulate's integrator and "
              "run monitor)")
        per_step = {logging: instructions_per_step(logging) for logging in LOGGING}
        with_loggers = per_step["loggers"]
        for logging, count in per_step.items():
            label = {"loggers": "the loggers at every step", "none": "no logging",
                     "first stage": "the step recorder (first stages)",
                     "recorder unarmed": "the step recorder, never armed"}[logging]
            print(f"{label:34s} {count / 1e3:7.1f} k instructions per step "
                  f"({100.0 * (count / with_loggers - 1.0):+.1f} % against the loggers)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
