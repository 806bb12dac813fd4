"""Cost of one derivative evaluation of the circle's closed loop (issue 17), two ways.

Run from the repository root::

    python benchmarks/evaluation_cost.py                 # CPU µs per evaluation (~20 s)
    python benchmarks/evaluation_cost.py --instructions  # also instructions (valgrind, ~5 min)

The loop is the one ``simulate("circle")`` builds (loggers at every step, as the default
resampled logging has them), evaluated at 40 states taken from a run:

* ``fresh``: a new time and state at every evaluation (an integrator's inner stages), so no
  cache can help;
* ``step``: the loggers' publish at a step's end and then the derivative at that same state
  once Drake has marked it changed (what an error-controlled step's first stage does): the
  extra work each integrator step costs on top of its fresh stages.

CPU time moves with the load of a shared machine (and with CPU steal in a VM), so the script
prints the best of several repeats, and in units of the machine calibration's callback
(``benchmarks/run.py``). ``--instructions`` counts the instructions the same loops execute
under ``valgrind --tool=callgrind`` (instrumentation on around the loop only): independent of
the load, the number to compare code versions by.
"""

from __future__ import annotations

import argparse
import os
import pathlib
import re
import shutil
import subprocess
import sys
import time

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator

from spherobot_drake import closed_loop, simulation
from spherobot_drake.params import RobotParams

MODES = ("fresh", "step")
_CHILD = "SPHEROBOT_EVALUATION_COST_CHILD"


def circle_loop_and_states(count: int = 40):
    """The circle's closed loop (loggers at every step), a context of it and ``count``
    ``(time, state)`` pairs from a run of it (every 0.1 s)."""
    scenario = simulation.resolve_scenario("circle", 0.1 * count + 0.1)
    controller = closed_loop.controller_with_mode(
        None, closed_loop.task_space_mode_for(scenario.reference))
    diagram = closed_loop.build_closed_loop(RobotParams(),
                                            reference=closed_loop.make_reference(scenario),
                                            controller=controller, log_period=0.0)
    simulator = Simulator(diagram)
    ApplySimulatorConfig(simulation.default_simulator_config(), simulator)
    context = simulator.get_mutable_context()
    simulator.Initialize()
    states = []
    for k in range(1, count + 1):
        simulator.AdvanceTo(0.1 * k)
        states.append((context.get_time(), context.get_continuous_state_vector().CopyToVector()))
    return diagram, diagram.CreateDefaultContext(), states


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


def _child(mode: str, count: int) -> None:
    """Run under callgrind: instrumentation switched on around the loop only."""
    diagram, context, states = circle_loop_and_states()
    evaluate(diagram, context, states, mode, 20)
    control = ["callgrind_control", "-i"]
    subprocess.run([*control, "on", str(os.getpid())], check=True, capture_output=True)
    evaluate(diagram, context, states, mode, count)
    subprocess.run([*control, "off", str(os.getpid())], check=True, capture_output=True)


def instructions_per_evaluation(mode: str, count: int = 200) -> float:
    """Instructions per evaluation in ``mode`` counted by callgrind (NaN without valgrind)."""
    if shutil.which("valgrind") is None or shutil.which("callgrind_control") is None:
        return float("nan")
    out = pathlib.Path(f"/tmp/evaluation_cost.{os.getpid()}.{mode}.callgrind")
    completed = subprocess.run(
        ["valgrind", "--tool=callgrind", "--instr-atstart=no", f"--callgrind-out-file={out}",
         sys.executable, __file__, "--child", mode, str(count)],
        capture_output=True, text=True, env={**os.environ, _CHILD: "1"}, check=True)
    out.unlink(missing_ok=True)
    match = re.search(r"Collected : (\d+)", completed.stderr)
    return int(match.group(1)) / count if match else float("nan")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--instructions", action="store_true",
                        help="also count instructions under valgrind (minutes)")
    parser.add_argument("--child", nargs=2, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        _child(args.child[0], int(args.child[1]))
        return 0
    sys.path.insert(0, str(pathlib.Path(__file__).parent))
    import run  # noqa: PLC0415 (benchmarks/run.py: the machine calibration)

    unit = run.print_calibration()["drake+python callback [µs]"]
    print("\n# one derivative evaluation of the circle's closed loop (40 states of a run)")
    for mode in MODES:
        us = cpu_us(mode)
        line = f"{mode:6s} CPU {us:7.1f} µs = {us / unit:5.2f} calibration callbacks"
        if args.instructions:
            line += f"; {instructions_per_evaluation(mode) / 1e3:7.1f} k instructions"
        print(line, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
