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
import math
import os
import pathlib
import statistics
import subprocess
import sys
import time

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import LogVectorOutput

import spherobot_drake
from spherobot_drake import dynamics
from spherobot_drake.caching import InputMemo
from spherobot_drake.closed_loop import (
    build_closed_loop,
    connect_loop,
    make_reference,
    task_space_mode_for,
)
from spherobot_drake.control.angle_mapper import PendulumAngleMapper
from spherobot_drake.control.pfl import PflController
from spherobot_drake.control.task_space import TaskSpaceConfig, TaskSpaceController
from spherobot_drake.params import RobotParams
from spherobot_drake.plant import SphericalRobotPlant
from spherobot_drake.references import CircleReference
from spherobot_drake.rotations import quaternion_from_rotation, rotation_from_euler_xyz
from spherobot_drake.scenarios import ControllerConfig, named_scenario
from spherobot_drake.simulation import default_simulator_config

sys.path.insert(0, str(pathlib.Path(__file__).parent))
import speed_table  # noqa: E402, I001  (benchmarks/speed_table.py: issue 17's table)

CIRCLE_DURATION = 60.0
PLANT_DURATION = 10.0
PLANT_TORQUE = (0.05, 0.1)  # [N·m]: the robot rolls off slowly and keeps tumbling


def sample_states(count: int, seed: int = 0) -> list[np.ndarray]:
    """``count`` distinct, representative plant states (tilted shell, moving actuators)."""
    rng = np.random.default_rng(seed)
    states = []
    for _ in range(count):
        euler = rng.uniform(-0.8, 0.8, 3)
        state = np.zeros(dynamics.STATE_SIZE)
        state[0:2] = rng.uniform(-2.0, 2.0, 2)
        state[dynamics.StateIndex.QUATERNION] = quaternion_from_rotation(
            rotation_from_euler_xyz(*euler))
        state[dynamics.StateIndex.ALPHA] = rng.uniform(-1.0, 1.0, 2)
        state[dynamics.StateIndex.OMEGA] = rng.uniform(-3.0, 3.0, 3)
        state[dynamics.StateIndex.ALPHA_DOT] = rng.uniform(-2.0, 2.0, 2)
        states.append(state)
    return states


def per_call_us(function, calls: int, repeats: int) -> float:
    """Median over ``repeats`` of the mean time of one ``function(i)`` call [µs]."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        for i in range(calls):
            function(i)
        times.append((time.perf_counter() - start) / calls * 1e6)
    return statistics.median(times)


def spread(values: list[float]) -> str:
    return (f"median {statistics.median(values):7.2f}  min {min(values):7.2f}  "
            f"max {max(values):7.2f}")


# --- machine calibration -------------------------------------------------------------------
def calibration_us(repeats: int = 7) -> dict[str, float]:
    """Fixed workloads that do not depend on this project's code, to compare numbers taken on
    different machines (best of ``repeats``, CPU time of this process, so less sensitive to
    other processes than wall time):

    * ``"python sum(range(1000)) [µs]"``: the interpreter's speed (what TEAM.md quotes:
      ``python -m timeit "sum(range(1000))"``);
    * ``"drake+python callback [µs]"``: one derivative evaluation of a Drake diagram of two
      trivial Python ``LeafSystem`` s (a 1-state decay reading its own output through a
      gain block), fixed-step RK3: Drake's framework calling Python.

    Divide a measured CPU time per evaluation by these to get a machine-independent cost.
    """
    def best(function, calls):
        times = []
        for _ in range(repeats):
            start = time.process_time()
            function(calls)
            times.append((time.process_time() - start) / calls * 1e6)
        return min(times)

    def python_loop(calls):
        for _ in range(calls):
            sum(range(1000))

    class Decay(LeafSystem):
        def __init__(self):
            super().__init__()
            index = self.DeclareContinuousState(1)
            self.rate = self.DeclareVectorInputPort("rate", 1)
            self.DeclareStateOutputPort("y", index)

        def DoCalcTimeDerivatives(self, context, derivatives):  # noqa: N802
            derivatives.get_mutable_vector().SetFromVector(self.rate.Eval(context))

    class Gain(LeafSystem):
        def __init__(self):
            super().__init__()
            self.y = self.DeclareVectorInputPort("y", 1)
            self.DeclareVectorOutputPort("rate", 1, lambda c, o: o.SetFromVector(
                -self.y.Eval(c)))

    builder = DiagramBuilder()
    decay, gain = builder.AddSystem(Decay()), builder.AddSystem(Gain())
    builder.Connect(decay.get_output_port(), gain.get_input_port())
    builder.Connect(gain.get_output_port(), decay.get_input_port())
    simulator = Simulator(builder.Build())
    ApplySimulatorConfig(SimulatorConfig(integration_scheme="runge_kutta3", max_step_size=1e-3,
                                         use_error_control=False), simulator)
    simulator.get_mutable_context().SetContinuousState([1.0])
    simulator.Initialize()

    def callbacks(calls):
        context = simulator.get_context()
        simulator.AdvanceTo(context.get_time() + calls / 3 * 1e-3)

    return {"python sum(range(1000)) [µs]": best(python_loop, 2000),
            "drake+python callback [µs]": best(callbacks, 3000)}


def print_calibration() -> dict[str, float]:
    """Print the machine calibration (:func:`calibration_us`) and the load average."""
    values = calibration_us()
    load = os.getloadavg() if hasattr(os, "getloadavg") else (math.nan,) * 3
    print(f"\n# machine calibration (CPU time, best of 7; load average {load[0]:.2f} "
          f"{load[1]:.2f} {load[2]:.2f} on {os.cpu_count()} cores)")
    for label, value in values.items():
        print(f"{label:40s} {value:8.2f}")
    return values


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


# --- framework floor ----------------------------------------------------------------------
def empty_blocks_diagram():
    """The closed loop's topology with blocks that read their inputs and return zeros: what
    Drake's framework and the Python callbacks cost with no computation at all.

    As in ``closed_loop.build_closed_loop``: plant (state port), circle reference, task
    space (one output through an ``InputMemo``, an empty derivative), mapper (state (α_d,
    α̇_d) with Drake's state port, fed to stage 2 through the ``Demultiplexer`` that
    ``connect_loop`` adds; α̈_d through an ``InputMemo``; derivatives from its output
    ports), stage 2 (``actuation`` through an ``InputMemo``)."""
    zeros2, rates = np.zeros(2), np.full(dynamics.STATE_SIZE, 1e-3)

    class Plant(LeafSystem):
        def __init__(self):
            super().__init__()
            index = self.DeclareContinuousState(dynamics.STATE_SIZE)
            self.actuation = self.DeclareVectorInputPort("actuation", 2)
            self.state = self.DeclareStateOutputPort("state", index)

        def DoCalcTimeDerivatives(self, context, derivatives):  # noqa: N802
            self.state.Eval(context)
            self.actuation.Eval(context)
            derivatives.SetFromVector(rates)

    class Reader(LeafSystem):
        def __init__(self, inputs, outputs, state_size=0):
            super().__init__()
            for name, size in inputs:
                self.DeclareVectorInputPort(name, size)
            self.state_port = None
            if state_size:
                index = self.DeclareContinuousState(state_size)
                self.state_port = self.DeclareStateOutputPort("angle_mapper_state", index)
            memo = InputMemo(self, lambda c, inputs: zeros2, pass_inputs=True,
                             uses_time=False, state_port=self.state_port)
            self.output_ports = [self.DeclareVectorOutputPort(
                name, 2, lambda c, o: o.SetFromVector(memo.Eval(c))) for name in outputs]

        def DoCalcTimeDerivatives(self, context, derivatives):  # noqa: N802
            if self.state_port is not None:
                self.state_port.Eval(context)
                derivatives.SetFromVector(np.r_[zeros2, self.output_ports[0].Eval(context)])

    builder = DiagramBuilder()
    plant = builder.AddSystem(Plant())
    reference = builder.AddSystem(CircleReference())
    task = builder.AddSystem(Reader([("reference", 6), ("state", 13)], ["tilt_vector"]))
    mapper = builder.AddSystem(Reader([("tilt_vector", 2), ("state", 13)],
                                      ["alpha_acceleration_desired"], state_size=4))
    stage2 = builder.AddSystem(Reader([("alpha_desired", 2), ("alpha_rate_desired", 2),
                                       ("alpha_acceleration_desired", 2), ("state", 13)],
                                      ["actuation"]))
    connect_loop(builder, plant, plant.GetOutputPort("state"), reference=reference,
                 task_space=task, angle_mapper=mapper, actuator_controller=stage2)
    return builder.Build()


def framework_floor_us(repeats: int) -> list[float]:
    """µs per derivative evaluation of :func:`empty_blocks_diagram` (fixed-step RK3, 5 ms)."""
    results = []
    for _ in range(repeats):
        simulator = Simulator(empty_blocks_diagram())
        ApplySimulatorConfig(SimulatorConfig(integration_scheme="runge_kutta3",
                                             max_step_size=0.005, use_error_control=False),
                             simulator)
        simulator.Initialize()
        start = time.perf_counter()
        simulator.AdvanceTo(10.0)
        wall = time.perf_counter() - start
        results.append(wall / simulator.get_integrator().get_num_derivative_evaluations() * 1e6)
    return results


def publish_reevaluation_counts(log_period: float | None) -> dict[str, int]:
    """A one-state system whose derivative reads its own output, simulated 10 s (RK3,
    accuracy 1e-2) with or without a logger: counts of output and derivative evaluations and
    publishes. With a logger, outputs = derivatives + publishes: Drake evaluates again after
    each publish (the next step starts by invalidating state-dependent caches)."""
    counts = {"outputs": 0, "derivatives": 0}

    class Decay(LeafSystem):
        def __init__(self):
            super().__init__()
            self.DeclareContinuousState(1)
            self.y = self.DeclareVectorOutputPort("y", 1, self._output,
                                                  prerequisites_of_calc={
                                                      self.all_state_ticket()})

        def _output(self, context, output):
            counts["outputs"] += 1
            output.SetFromVector(context.get_continuous_state_vector().CopyToVector())

        def DoCalcTimeDerivatives(self, context, derivatives):  # noqa: N802
            counts["derivatives"] += 1
            derivatives.get_mutable_vector().SetFromVector(-self.y.Eval(context))

    builder = DiagramBuilder()
    system = builder.AddSystem(Decay())
    if log_period is not None:
        LogVectorOutput(system.y, builder, log_period)
    simulator = Simulator(builder.Build())
    ApplySimulatorConfig(SimulatorConfig(integration_scheme="runge_kutta3", max_step_size=0.1,
                                         accuracy=1e-2), simulator)
    simulator.get_mutable_context().SetContinuousState([1.0])
    simulator.Initialize()
    simulator.AdvanceTo(10.0)
    return {**counts, "publishes": simulator.get_num_publishes()}


# --- per-evaluation costs -----------------------------------------------------------------
def core_costs(calls: int, repeats: int) -> dict[str, float]:
    model = dynamics.RobotModel(RobotParams())
    states = sample_states(calls)
    torque = np.array([0.1, -0.2])
    u = np.array([3.0, -1.0])
    return {
        "dynamics.state_derivatives": per_call_us(
            lambda i: dynamics.state_derivatives(model, states[i], torque), calls, repeats),
        "dynamics.mass_matrix_and_forces": per_call_us(
            lambda i: dynamics.mass_matrix_and_forces(model, states[i]), calls, repeats),
        "dynamics.pfl_torque": per_call_us(
            lambda i: dynamics.pfl_torque(model, states[i], u), calls, repeats),
    }


def block_costs(calls: int, repeats: int) -> dict[str, float]:
    """µs per output (or derivative) evaluation of each block on fixed, cycling inputs.

    Each call fixes a new input value (so nothing is served from a cache) and evaluates; the
    cost of the FixValue alone is measured and subtracted.
    """
    params = RobotParams()
    states = sample_states(calls, seed=1)
    references = [np.array([-2.0 + 2.0 * np.cos(a), 2.0 * np.sin(a), -0.6 * np.sin(a),
                            0.6 * np.cos(a), -0.2 * np.cos(a), -0.2 * np.sin(a)])
                  for a in np.linspace(0.0, 6.0, calls)]
    tilts = [np.array([0.2 + 0.1 * np.sin(a), a - 3.0]) for a in np.linspace(0.0, 6.0, calls)]
    results = {}

    def measure(label, system, fixed, varying_port, varying_values, evaluate):
        context = system.CreateDefaultContext()
        for port_name, value in fixed.items():
            system.GetInputPort(port_name).FixValue(context, value)
        port = system.GetInputPort(varying_port)
        fix_only = per_call_us(lambda i: port.FixValue(context, varying_values[i]), calls,
                               repeats)
        total = per_call_us(lambda i: (port.FixValue(context, varying_values[i]),
                                       evaluate(context)), calls, repeats)
        results[label] = total - fix_only

    plant = SphericalRobotPlant(params)
    context = plant.CreateDefaultContext()
    plant.get_input_port().FixValue(context, np.array([0.1, -0.2]))
    results["plant EvalTimeDerivatives"] = per_call_us(
        lambda i: (context.SetContinuousState(states[i]), plant.EvalTimeDerivatives(context)),
        calls, repeats) - per_call_us(lambda i: context.SetContinuousState(states[i]), calls,
                                      repeats)

    task_space = TaskSpaceController(TaskSpaceConfig(mode="trajectory"), params)
    tilt_port = task_space.GetOutputPort("tilt_vector")
    measure("task_space tilt_vector", task_space, {"reference": references[0]}, "state", states,
            lambda c: tilt_port.Eval(c))

    mapper = PendulumAngleMapper()
    alpha_port = mapper.GetOutputPort("alpha_desired")
    measure("angle_mapper alpha_desired", mapper, {"state": states[0]}, "tilt_vector", tilts,
            lambda c: alpha_port.Eval(c))

    pfl = PflController(params)
    actuation_port = pfl.GetOutputPort("actuation")
    measure("actuator_controller (PFL) actuation", pfl,
            {"alpha_desired": np.array([0.3, -0.2]), "alpha_rate_desired": np.array([0.1, 0.0])},
            "state", states, lambda c: actuation_port.Eval(c))
    return results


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
