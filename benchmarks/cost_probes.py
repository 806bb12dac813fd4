"""Where an evaluation's time goes (``run.py``): the framework floor (the closed loop's
topology with blocks that compute nothing), how often a logger's publish re-evaluates the
outputs, and the cost of the numerical core and of each block on cycling inputs."""

from __future__ import annotations

import time

import numpy as np
from machine import per_call_us, sample_states  # benchmarks/machine.py
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import LogVectorOutput

from spherobot_drake import dynamics
from spherobot_drake.caching import InputMemo
from spherobot_drake.closed_loop import (
    connect_loop,
)
from spherobot_drake.control.angle_mapper import PendulumAngleMapper
from spherobot_drake.control.pfl import PflController
from spherobot_drake.control.task_space import TaskSpaceConfig, TaskSpaceController
from spherobot_drake.params import RobotParams
from spherobot_drake.plant import SphericalRobotPlant
from spherobot_drake.references import CircleReference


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
