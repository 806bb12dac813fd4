"""context_views: one Python wrapper per context object for a whole run, and the same run."""

import numpy as np
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import ConstantVectorSource

from spherobot_drake import simulation
from spherobot_drake.context_views import ContextViews, hold_context_views


class _Watcher(LeafSystem):
    """One continuous state; output ``y`` = state + input, recording what Drake hands its
    calc."""

    def __init__(self) -> None:
        super().__init__()
        self.DeclareContinuousState(1)
        self.u = self.DeclareVectorInputPort("u", 1)
        self.seen: list = []
        self.y = self.DeclareVectorOutputPort("y", 1, self._calc)

    def _calc(self, context, output) -> None:
        self.seen.append((context, output, context.get_continuous_state_vector()))
        output.SetAtIndex(0, context.get_continuous_state_vector()[0] + self.u.Eval(context)[0])


def _watched_loop():
    builder = DiagramBuilder()
    watcher = builder.AddNamedSystem("watcher", _Watcher())
    source = builder.AddNamedSystem("source", ConstantVectorSource([0.25]))
    builder.Connect(source.get_output_port(), watcher.u)
    diagram = builder.Build()
    return diagram, watcher, diagram.CreateDefaultContext()


def test_a_block_is_handed_the_held_wrappers_and_nothing_is_evaluated():
    diagram, watcher, root = _watched_loop()
    views = hold_context_views(diagram, root)
    assert watcher.seen == []  # holding evaluates nothing
    context = watcher.GetMyContextFromRoot(root)
    held = list(views.views)
    for k in range(3):
        root.SetContinuousState([float(k)])  # the output is out of date: its calc runs
        assert watcher.y.Eval(context)[0] == k + 0.25
    assert len(watcher.seen) == 3
    for seen_context, output, state in watcher.seen:
        # The very objects held (pybind reuses a live wrapper), not new ones per call.
        assert any(seen_context is view for view in held)
        assert any(output is view for view in held)
        assert any(state is view for view in held)
    views.release()
    assert len(views) == 0


def test_an_up_to_date_value_is_held_as_it_is():
    diagram, watcher, root = _watched_loop()
    context = watcher.GetMyContextFromRoot(root)
    root.SetContinuousState([2.0])
    assert watcher.y.Eval(context)[0] == 2.25
    views = hold_context_views(diagram, root)
    root.SetContinuousState([3.0])
    assert watcher.y.Eval(context)[0] == 3.25
    assert any(watcher.seen[-1][1] is view for view in views.views)


def test_simulate_is_the_same_run_without_the_views(monkeypatch):
    held = simulation.simulate("circle", duration=2.0)
    monkeypatch.setattr(simulation, "hold_context_views",
                        lambda diagram, context: ContextViews([]))  # none held
    plain = simulation.simulate("circle", duration=2.0)
    assert held.statistics["derivative_evaluations"] == plain.statistics["derivative_evaluations"]
    for name in ("t", "state", "beta", "torque", "alpha_desired", "pointing_error"):
        np.testing.assert_array_equal(getattr(held, name), getattr(plain, name))
