"""The controllers never act on a rejected step's state, whatever the integration scheme.

Drake restores a rejected error-controlled step's start state without marking the
state-only caches stale (``spherobot_drake/state_tickets.py``). RK5 and Bogacki–Shampine
evaluate the rejected step's end state last, so a state-only output port read at the retry's
first stage would hand the controllers that end state. These tests probe every plant
derivative evaluation of the closed loop: the plant's ``state`` output and the angle mapper's
``angle_mapper_state`` output must equal the contexts' own states.
"""

from __future__ import annotations

import gc
import weakref

import numpy as np
import pytest
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
from pydrake.systems.framework import ContinuousStateIndex, LeafSystem

from spherobot_drake import closed_loop, simulation
from spherobot_drake.context_views import hold_context_views
from spherobot_drake.params import RobotParams
from spherobot_drake.state_tickets import declare_state_copy_port

SCHEMES = ("runge_kutta3", "runge_kutta5", "bogacki_shampine3", "radau3")


def _probed_run(monkeypatch, scheme: str, duration: float = 1.0, *,
                views: bool = False) -> tuple[int, int, int]:
    """(stale reads, plant evaluations, error-control shrinkages) of the circle's closed
    loop run for ``duration`` [s] at accuracy 3e-5 (RK5 rejects 8 steps there; 2 at 1e-4);
    ``views``: with the context's wrappers held, as ``simulate`` holds them
    (``context_views.py``: the state-copy ports then reuse the state vectors')."""
    scenario = simulation.resolve_scenario("circle", duration)
    controller = closed_loop.controller_with_mode(
        None, closed_loop.task_space_mode_for(scenario.reference))
    diagram = closed_loop.build_closed_loop(RobotParams(), reference=closed_loop.make_reference(
        scenario), controller=controller, log_period=0.0)
    plant = diagram.GetSubsystemByName("plant")
    mapper = diagram.GetSubsystemByName("angle_mapper")
    simulator = Simulator(diagram)
    ApplySimulatorConfig(SimulatorConfig(integration_scheme=scheme, accuracy=3e-5,
                                         max_step_size=0.02), simulator)
    root = simulator.get_mutable_context()
    mapper_context = mapper.GetMyContextFromRoot(root)
    mapper_state = mapper.GetOutputPort("angle_mapper_state")
    counts = [0, 0]
    derivatives = type(plant).DoCalcTimeDerivatives

    def probe(self, context, out):
        counts[1] += 1
        fresh = np.array_equal(self.state_port.Eval(context),
                               context.get_continuous_state_vector().CopyToVector())
        fresh &= np.array_equal(mapper_state.Eval(mapper_context),
                                mapper_context.get_continuous_state_vector().CopyToVector())
        counts[0] += not fresh
        derivatives(self, context, out)

    monkeypatch.setattr(type(plant), "DoCalcTimeDerivatives", probe)
    held = hold_context_views(diagram, root) if views else None
    simulator.Initialize()
    simulator.AdvanceTo(duration)
    if held is not None:
        held.release()
    shrinkages = simulator.get_integrator().get_num_step_shrinkages_from_error_control()
    return counts[0], counts[1], shrinkages


@pytest.mark.parametrize("scheme", SCHEMES)
def test_no_controller_reads_a_rejected_state(monkeypatch, scheme):
    stale, evaluations, shrinkages = _probed_run(monkeypatch, scheme)
    assert evaluations > 500
    assert shrinkages >= 5, "the run must reject steps for the check to mean anything"
    assert stale == 0, f"{stale} of {evaluations} evaluations read a stale state ({scheme})"


@pytest.mark.parametrize("scheme", ["runge_kutta5", "bogacki_shampine3"])
def test_no_controller_reads_a_rejected_state_with_the_wrappers_held(monkeypatch, scheme):
    stale, evaluations, shrinkages = _probed_run(monkeypatch, scheme, views=True)
    assert evaluations > 500
    assert shrinkages >= 5, "the run must reject steps for the check to mean anything"
    assert stale == 0, f"{stale} of {evaluations} evaluations read a stale state ({scheme})"


def test_a_state_only_port_would_be_stale_under_rk5(monkeypatch):
    """The probe can fail: with Drake's own state port (state-only prerequisites) in place of
    the stale-proof copy, RK5 hands the controllers rejected states."""
    monkeypatch.setattr("spherobot_drake.plant.declare_state_copy_port",
                        lambda system, name, size, read: system.DeclareStateOutputPort(
                            name, ContinuousStateIndex(0)))
    stale, _, shrinkages = _probed_run(monkeypatch, "runge_kutta5")
    assert shrinkages >= 5
    assert stale >= 1


def test_state_copy_port_is_recomputed_when_only_the_time_changes():
    """The integrator's restore in miniature: the state written through a reference taken
    earlier (no notice), then the time set. Drake's state port keeps the old value; the
    stale-proof copy does not."""
    class Holder(LeafSystem):
        def __init__(self):
            super().__init__()
            self.DeclareContinuousState(2)
            self.copy = declare_state_copy_port(
                self, "x", 2, lambda c: c.get_continuous_state_vector().CopyToVector())
            self.drake = self.DeclareStateOutputPort("x_drake", ContinuousStateIndex(0))

    holder = Holder()
    context = holder.CreateDefaultContext()
    xc = context.get_mutable_continuous_state_vector()
    xc.SetFromVector([1.0, 2.0])
    assert holder.copy.Eval(context).tolist() == [1.0, 2.0]
    assert holder.drake.Eval(context).tolist() == [1.0, 2.0]
    xc.SetFromVector([3.0, 4.0])  # the same reference, as the integrator's restore
    context.SetTime(1.0)
    assert holder.copy.Eval(context).tolist() == [3.0, 4.0]
    assert holder.drake.Eval(context).tolist() == [1.0, 2.0]  # Drake's: stale


class _WholeState(LeafSystem):
    """Two continuous states and their copy port with ``read`` None (the whole state)."""

    def __init__(self):
        super().__init__()
        self.DeclareContinuousState(2)
        self.copy = declare_state_copy_port(self, "x", 2)


def test_whole_state_copy_with_held_wrappers_is_each_contexts_state_now():
    """``read`` None keeps weak references to the last context and its state vector: with
    the wrappers alive (held here as a run holds them) the copy is still each context's
    own state, and after the restore in miniature (a write through the held vector, then
    the time) the state written."""
    system = _WholeState()
    a, b = system.CreateDefaultContext(), system.CreateDefaultContext()
    held_a = a.get_mutable_continuous_state_vector()
    held_b = b.get_mutable_continuous_state_vector()
    held_a.SetFromVector([1.0, 2.0])
    held_b.SetFromVector([5.0, 6.0])
    for time in (0.5, 1.0):  # another context in between, then a new time
        assert system.copy.Eval(a).tolist() == [1.0, 2.0]
        assert system.copy.Eval(b).tolist() == [5.0, 6.0]
        a.SetTime(time)
        b.SetTime(time)
    assert system.copy.Eval(a).tolist() == [1.0, 2.0]
    held_a.SetFromVector([3.0, 4.0])  # the integrator's restore: no notice, then the time
    a.SetTime(2.0)
    assert system.copy.Eval(a).tolist() == [3.0, 4.0]  # (the kept vector, read now)
    assert system.copy.Eval(b).tolist() == [5.0, 6.0]


def test_whole_state_copy_keeps_no_context_alive():
    system = _WholeState()
    context = system.CreateDefaultContext()
    context.SetContinuousState([7.0, 8.0])
    assert system.copy.Eval(context).tolist() == [7.0, 8.0]
    gone = weakref.ref(context)
    del context
    gc.collect()
    assert gone() is None
    fresh = system.CreateDefaultContext()  # (perhaps at the same address)
    fresh.SetContinuousState([9.0, 1.0])
    assert system.copy.Eval(fresh).tolist() == [9.0, 1.0]
