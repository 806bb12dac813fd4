"""The machine calibration and timing helpers that the benchmarks share (``run.py``,
``contact_speed.py``, ``evaluation_cost.py``, ``speed_table.py``): fixed workloads that do not
depend on this project's code, so numbers taken on machines of different speed or load can be
compared, and a per-call timer."""

from __future__ import annotations

import math
import os
import statistics
import time

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
from pydrake.systems.framework import DiagramBuilder, LeafSystem

from spherobot_drake import dynamics
from spherobot_drake.rotations import quaternion_from_rotation, rotation_from_euler_xyz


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
