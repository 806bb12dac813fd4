"""Simulation speed of spherobot_drake on this machine, and where the time goes (issue 7).

Run from the repository root::

    python benchmarks/run.py            # full: 5 closed-loop runs, ~1 min
    python benchmarks/run.py --quick    # fewer repetitions, ~15 s
    python benchmarks/run.py --contact  # the calibration and the contact plant's rows only

Prints:

* a machine calibration (fixed workloads that do not depend on this project: a Python loop and
  one Drake-calls-Python derivative evaluation, CPU time) with the load average, at the start
  and the end, so that numbers from machines of different speed can be compared: costs per
  evaluation are also given in units of the calibration's callback, and every run lists its
  derivative-evaluation count, which does not depend on the machine;
* the closed-loop real-time factor (simulated s per wall s) of the ``circle`` scenario over
  60 s, and of the plant alone under a fixed torque: median, min and max of several runs;
* microseconds per evaluation of the dynamics core, of the plant's time derivatives and of
  each controller block's output (cycling through distinct states, so no cache can help);
* start-up time: ``import spherobot_drake`` in a fresh interpreter, and building the closed
  loop (diagram, simulator, initialisation);
* the integrator and accuracy used (``simulation.default_simulator_config()``) and Drake's
  simulator statistics (steps, derivative evaluations, step sizes);
* the framework floor: the same diagram with blocks that compute nothing;
* the contact plant's rows (``benchmarks/contact_speed.py``): its real-time factor on the
  circle (1 and 2 ms steps), the plant alone per step, and the same run with the
  controllers' states continuous (before they were sampled at the plant's step).

Wall-clock numbers depend on the load of the machine: compare runs made back to back.
"""

from __future__ import annotations

import argparse
import pathlib
import statistics
import subprocess
import sys
import time

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig

import spherobot_drake
from spherobot_drake.closed_loop import (
    build_closed_loop,
    make_reference,
    task_space_mode_for,
)
from spherobot_drake.control.task_space import TaskSpaceConfig
from spherobot_drake.params import RobotParams
from spherobot_drake.plant import SphericalRobotPlant
from spherobot_drake.scenarios import ControllerConfig, named_scenario
from spherobot_drake.simulation import default_simulator_config

sys.path.insert(0, str(pathlib.Path(__file__).parent))
import speed_table  # noqa: E402, I001  (benchmarks/speed_table.py: issue 17's table)
from cost_probes import (  # noqa: E402, F401  (re-exported: run.core_costs, ...)
    block_costs,
    core_costs,
    empty_blocks_diagram,
    framework_floor_us,
    publish_reevaluation_counts,
)
from machine import (  # noqa: E402, F401  (re-exported: run.print_calibration, ...)
    print_calibration,
    spread,
)

CIRCLE_DURATION = 60.0
PLANT_DURATION = 10.0
PLANT_TORQUE = (0.05, 0.1)  # [N·m]: the robot rolls off slowly and keeps tumbling


# --- start-up ---------------------------------------------------------------------------
def import_time_s(repeats: int) -> list[float]:
    code = ("import time; t = time.perf_counter(); import spherobot_drake; "
            "print(time.perf_counter() - t)")
    return [float(subprocess.run([sys.executable, "-c", code], check=True, capture_output=True,
                                 text=True).stdout) for _ in range(repeats)]


def circle_closed_loop():
    scenario = named_scenario("circle")
    controller = ControllerConfig()
    controller.task_space = TaskSpaceConfig(mode=task_space_mode_for(scenario.reference))
    return build_closed_loop(RobotParams(), reference=make_reference(scenario),
                             controller=controller)


def build_times_s(repeats: int) -> tuple[list[float], list[float]]:
    builds, simulators = [], []
    for _ in range(repeats):
        start = time.perf_counter()
        diagram = circle_closed_loop()
        middle = time.perf_counter()
        simulator = Simulator(diagram)
        ApplySimulatorConfig(default_simulator_config(), simulator)
        simulator.Initialize()
        simulators.append(time.perf_counter() - middle)
        builds.append(middle - start)
    return builds, simulators


# --- real-time factors --------------------------------------------------------------------
#: The default integrator before issue 7 (error-controlled RK3, accuracy 1e-3, max step
#: 0.02 s), for the same code at the tighter accuracy (benchmarks/integrator_accuracy.py).
TIGHTER = {"simulator_config": SimulatorConfig(integration_scheme="runge_kutta3",
                                               max_step_size=0.02, accuracy=1e-3)}
#: The default integrator and logging of issue 17's "old" column (periodic 50 Hz loggers).
OLD_DEFAULT = SimulatorConfig(integration_scheme="runge_kutta3", max_step_size=0.02,
                              accuracy=1e-2)


def circle_runs(repeats: int, **options) -> tuple[list[float], dict]:
    """Wall seconds of ``repeats`` 60 s circles (``simulate`` with ``options``) and the last
    run's statistics (CPU seconds of each run under ``"cpu"``)."""
    walls, cpus, stats = [], [], {}
    for _ in range(repeats):
        start, start_cpu = time.perf_counter(), time.process_time()
        result = spherobot_drake.simulate("circle", duration=CIRCLE_DURATION, **options)
        walls.append(time.perf_counter() - start)
        cpus.append(time.process_time() - start_cpu)
        stats = dict(result.statistics)
        if not result.completed:
            raise RuntimeError(f"circle run did not complete: {result.message}")
    stats["cpu"] = cpus
    return walls, stats


def print_circle_rows(label: str, walls: list[float], stats: dict,
                      calibration: dict[str, float]) -> None:
    """Wall and CPU time, real-time factors, evaluations and the cost per evaluation in
    units of the machine calibration's callback (machine-independent)."""
    cpus = stats["cpu"]
    evaluations = stats["derivative_evaluations"]
    per_evaluation = statistics.median(cpus) / evaluations * 1e6
    unit = calibration["drake+python callback [µs]"]
    print(f"{label}: {stats['integrator']}, accuracy {stats['accuracy']:g}, max step "
          f"{stats['max_step_size']:g} s; {evaluations} derivative evaluations, "
          f"{stats['steps']} steps")
    print(f"  wall [s]:                   {spread(walls)}")
    print(f"  CPU [s]:                    {spread(cpus)}")
    print(f"  real-time factor, wall [x]: {spread([CIRCLE_DURATION / w for w in walls])}")
    print(f"  real-time factor, CPU [x]:  {spread([CIRCLE_DURATION / c for c in cpus])}")
    print(f"  CPU per derivative evaluation (all-in): {per_evaluation:.1f} µs = "
          f"{per_evaluation / unit:.2f} calibration callbacks")


def instrumented_circle_run() -> dict:
    """One run with direct access to Drake's integrator statistics."""
    diagram = circle_closed_loop()
    simulator = Simulator(diagram)
    ApplySimulatorConfig(default_simulator_config(), simulator)
    simulator.Initialize()
    simulator.AdvanceTo(CIRCLE_DURATION)
    integrator = simulator.get_integrator()
    return {
        "steps": integrator.get_num_steps_taken(),
        "derivative evaluations": integrator.get_num_derivative_evaluations(),
        "smallest step [s]": integrator.get_smallest_adapted_step_size_taken(),
        "largest step [s]": integrator.get_largest_step_size_taken(),
        "error-control shrinkages": integrator.get_num_step_shrinkages_from_error_control(),
        "publishes": simulator.get_num_publishes(),
    }


def plant_runs(repeats: int) -> tuple[list[float], dict]:
    walls, stats = [], {}
    plant = SphericalRobotPlant(RobotParams())
    for _ in range(repeats):
        simulator = Simulator(plant)
        ApplySimulatorConfig(default_simulator_config(), simulator)
        context = simulator.get_mutable_context()
        plant.get_input_port().FixValue(context, np.array(PLANT_TORQUE))
        simulator.Initialize()
        start = time.perf_counter()
        simulator.AdvanceTo(PLANT_DURATION)
        walls.append(time.perf_counter() - start)
        integrator = simulator.get_integrator()
        stats = {"steps": integrator.get_num_steps_taken(),
                 "derivative_evaluations": integrator.get_num_derivative_evaluations()}
    return walls, stats


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repetitions")
    parser.add_argument("--contact", action="store_true",
                        help="only the contact plant's rows")
    args = parser.parse_args(argv)
    runs, calls, repeats = (2, 200, 3) if args.quick else (5, 500, 5)
    import contact_speed  # benchmarks/contact_speed.py (it imports this module's helpers)
    if args.contact:
        return contact_speed.main(["--quick"] if args.quick else [])

    config = default_simulator_config()
    print(f"spherobot_drake {spherobot_drake.__version__}, Python {sys.version.split()[0]}, "
          f"numpy {np.__version__}")
    print(f"integrator: {config.integration_scheme}, accuracy {config.accuracy:g}, "
          f"max step {config.max_step_size:g} s, error control {config.use_error_control}")

    calibration = print_calibration()

    print("\n# start-up [s]")
    print(f"import spherobot_drake (fresh interpreter): {spread(import_time_s(runs))}")
    builds, simulators = build_times_s(runs)
    print(f"build_closed_loop (circle) [ms]:           {spread([1e3 * b for b in builds])}")
    print(f"Simulator + config + Initialize [ms]:      {spread([1e3 * s for s in simulators])}")

    print(f"\n# closed loop: circle, {CIRCLE_DURATION:g} s simulated, {runs} runs each, "
          "old and new logging in this run")
    walls, stats = circle_runs(runs)
    print_circle_rows("default (log_scheme='resample')", walls, stats, calibration)
    new_wall = statistics.median(walls)
    walls, stats = circle_runs(runs, log_scheme="periodic", simulator_config=OLD_DEFAULT)
    print_circle_rows("old default (RK3 1e-2, 0.02 s, periodic 50 Hz loggers)", walls, stats,
                      calibration)
    print(f"  old/new wall ratio: {statistics.median(walls) / new_wall:.2f}")
    for key, value in instrumented_circle_run().items():
        print(f"  {key}: {value:g}" if isinstance(value, float) else f"  {key}: {value}")
    print("\n# the same at the accuracy before issue 7 (RK3, 1e-3, max step 0.02 s)")
    walls, stats = circle_runs(runs, **TIGHTER)
    print_circle_rows("RK3 1e-3", walls, stats, calibration)

    print("\n# the same (default integrator) logging at 10 Hz instead of 50 Hz (log_period 0.1 s)")
    walls, stats = circle_runs(runs, log_period=0.1)
    print_circle_rows("10 Hz", walls, stats, calibration)

    print(f"\n# plant alone: fixed torque {PLANT_TORQUE} N·m, {PLANT_DURATION:g} s, {runs} runs")
    walls, stats = plant_runs(runs)
    print(f"wall [s]:              {spread(walls)}")
    print(f"real-time factor [x]:  {spread([PLANT_DURATION / w for w in walls])}")
    print(f"statistics: {stats}; "
          f"{statistics.median(walls) / stats['derivative_evaluations'] * 1e6:.1f} µs per "
          "derivative evaluation")

    contact_speed.print_contact_rows(runs)

    print("\n# re-evaluation after publishes (one-state toy system, 10 s)")
    for period in (None, 0.1):
        print(f"logger period {period}: {publish_reevaluation_counts(period)}")

    print("\n# framework floor: the same diagram with blocks that compute nothing")
    print(f"µs per derivative evaluation: {spread(framework_floor_us(runs))}")

    print("\n# issue 17: integrator and logging, the old and the new default in this run "
          "(benchmarks/speed_table.py has more settings)")
    speed_table.table(["circle", "direction"], ["old default", "chosen integrator, resampled"],
                      1 if args.quick else 3)
    speed_table.contact_row()
    if not args.quick:
        speed_table.preset_rows()

    print(f"\n# µs per evaluation (median of {repeats} x {calls} calls, distinct states)")
    for label, value in {**core_costs(calls, repeats), **block_costs(calls, repeats)}.items():
        print(f"{label:40s} {value:8.1f}")
    print_calibration()
    return 0


if __name__ == "__main__":
    sys.exit(main())
