"""The one-entry memo in front of the blocks' Drake cache entries (``caching.InputMemo``):
served again only when every input is bit for bit the same, never on AutoDiffXd."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.autodiffutils import AutoDiffXd
from pydrake.systems.framework import LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from spherobot_drake.caching import declare_python_cache_entry
from spherobot_drake.context_views import hold_context_views

CALLS = {float: 0, AutoDiffXd: 0}


@TemplateSystem.define("Doubler_", T_list=[float, AutoDiffXd])
def Doubler_(T):
    class Impl(LeafSystem_[T]):
        def _construct(self, converter=None):
            LeafSystem_[T].__init__(self, converter=converter)
            self.u = self.DeclareVectorInputPort("u", 2)
            self.DeclareContinuousState(1)
            self.entry = declare_python_cache_entry(self, "doubled", self._calc)
            self.DeclareVectorOutputPort("y", 2, lambda c, o: o.SetFromVector(
                self.entry.Eval(c)))

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, converter=converter)

        def _calc(self, context, value):
            CALLS[T] += 1
            x = context.get_continuous_state_vector().CopyToVector()
            value.set_value(2.0 * self.u.Eval(context) + x[0] + context.get_time())

    return Impl


def test_memo_serves_identical_inputs_and_recomputes_on_any_change():
    system = Doubler_[float]()
    context = system.CreateDefaultContext()
    port = system.GetInputPort("u")
    port.FixValue(context, [1.0, 2.0])
    y = system.GetOutputPort("y")
    CALLS[float] = 0
    np.testing.assert_array_equal(y.Eval(context), [2.0, 4.0])
    # Drake invalidates on these writes although nothing changed: the memo serves the value.
    context.SetContinuousState([0.0])
    port.FixValue(context, [1.0, 2.0])
    context.SetTime(0.0)
    np.testing.assert_array_equal(y.Eval(context), [2.0, 4.0])
    assert CALLS[float] == 1
    # Any change in an input, the state or the time is a new computation.
    for change, expected in ((lambda: port.FixValue(context, [1.0, 2.5]), [2.0, 5.0]),
                             (lambda: context.SetContinuousState([0.25]), [2.25, 5.25]),
                             (lambda: context.SetTime(0.5), [2.75, 5.75])):
        change()
        np.testing.assert_array_equal(y.Eval(context), expected)
    assert CALLS[float] == 4
    # A second context at the first one's inputs: served, and equal to a fresh computation.
    other = system.CreateDefaultContext()
    port.FixValue(other, [1.0, 2.5])
    other.SetContinuousState([0.25])
    other.SetTime(0.5)
    np.testing.assert_array_equal(y.Eval(other), [2.75, 5.75])
    assert CALLS[float] == 4


def test_autodiff_contexts_always_compute_and_keep_their_gradients():
    system = Doubler_[float]().ToAutoDiffXd()
    context = system.CreateDefaultContext()
    port = system.GetInputPort("u")
    u = np.array([AutoDiffXd(1.0, [1.0, 0.0]), AutoDiffXd(2.0, [0.0, 1.0])])
    CALLS[AutoDiffXd] = 0
    for _ in range(2):
        port.FixValue(context, u)
        y = system.GetOutputPort("y").Eval(context)
    assert CALLS[AutoDiffXd] == 2
    np.testing.assert_array_equal([v.derivatives() for v in y], [[2.0, 0.0], [0.0, 2.0]])


def test_pass_inputs_hands_the_calc_every_port_value_by_index():
    from pydrake.systems.framework import LeafSystem

    seen = []

    class Reader(LeafSystem):
        def __init__(self):
            super().__init__()
            self.a = self.DeclareVectorInputPort("a", 2)
            self.b = self.DeclareVectorInputPort("b", 1)  # left without a value
            entry = declare_python_cache_entry(
                self, "read", lambda c, v, inputs: (seen.append(inputs), v.set_value(1.0)),
                pass_inputs=True)
            self.DeclareVectorOutputPort("y", 1, lambda c, o: o.SetFromVector(
                [entry.Eval(c)]))

    system = Reader()
    context = system.CreateDefaultContext()
    system.a.FixValue(context, [3.0, 4.0])
    system.GetOutputPort("y").Eval(context)
    (a, b), = seen
    np.testing.assert_array_equal(a, [3.0, 4.0])
    assert b is None
    # Fixed later, the port's value is read (the memo stops asking HasValue first once
    # every port has a value again).
    for value in (5.0, 6.0):
        system.b.FixValue(context, [value])
        system.GetOutputPort("y").Eval(context)
        assert seen[-1][1].tolist() == [value]
    assert len(seen) == 3


SHARED_CALLS = []


@TemplateSystem.define("Shared_", T_list=[float, AutoDiffXd])
def Shared_(T):
    from spherobot_drake.caching import InputMemo

    class Impl(LeafSystem_[T]):
        def _construct(self, converter=None):
            LeafSystem_[T].__init__(self, converter=converter)
            self.u = self.DeclareVectorInputPort("u", 2)
            self.memo = InputMemo(self, lambda c, inputs: (SHARED_CALLS.append(T),
                                                            3.0 * inputs[0])[1],
                                  pass_inputs=True)
            self.DeclareVectorOutputPort("a", 2, lambda c, o: o.SetFromVector(
                self.memo.Eval(c)))
            self.DeclareVectorOutputPort("b", 2, lambda c, o: o.SetFromVector(
                -self.memo.Eval(c)))

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, converter=converter)

    return Impl


def test_outputs_sharing_one_memo_compute_once_per_distinct_inputs():
    """A block's outputs that call one ``InputMemo`` (no Drake cache entry in between)."""
    system = Shared_[float]()
    context = system.CreateDefaultContext()
    system.u.FixValue(context, [1.0, 2.0])
    SHARED_CALLS.clear()
    a, b = (system.GetOutputPort(n).Eval(context) for n in ("a", "b"))
    assert a.tolist() == [3.0, 6.0] and b.tolist() == [-3.0, -6.0] and len(SHARED_CALLS) == 1
    system.u.FixValue(context, [1.0, 2.5])
    assert system.GetOutputPort("b").Eval(context).tolist() == [-3.0, -7.5]
    assert system.GetOutputPort("a").Eval(context).tolist() == [3.0, 7.5]
    assert len(SHARED_CALLS) == 2
    # AutoDiffXd: no memo, every output computes.
    ad = system.ToAutoDiffXd()
    ad_context = ad.CreateDefaultContext()
    ad.get_input_port().FixValue(ad_context, np.array([AutoDiffXd(1.0, [1.0]),
                                                       AutoDiffXd(2.0, [0.0])]))
    SHARED_CALLS.clear()
    y = ad.GetOutputPort("b").Eval(ad_context)
    ad.GetOutputPort("a").Eval(ad_context)
    assert len(SHARED_CALLS) == 2 and y[0].derivatives().tolist() == [-3.0]


def test_a_time_free_memo_serves_a_later_time_and_a_state_port_keys_the_state():
    """``uses_time=False``: same inputs and state at another time are served; the state read
    through ``state_port`` (Drake's state output) is in the key and handed to the compute."""
    from pydrake.systems.framework import ContinuousStateIndex, LeafSystem

    from spherobot_drake.caching import InputMemo

    seen = []

    class TimeFree(LeafSystem):
        def __init__(self):
            super().__init__()
            self.u = self.DeclareVectorInputPort("u", 1)
            self.DeclareContinuousState(2)
            port = self.DeclareStateOutputPort("x", ContinuousStateIndex(0))
            self.memo = InputMemo(self, self._compute, pass_inputs=True, uses_time=False,
                                  state_port=port)
            self.DeclareVectorOutputPort("y", 1, lambda c, o: o.SetFromVector(
                [self.memo.Eval(c)]))

        def _compute(self, context, inputs):
            state = self.memo.state
            seen.append(state.tolist())
            return inputs[0][0] + state[0] - state[1]

    system = TimeFree()
    context = system.CreateDefaultContext()
    system.u.FixValue(context, [1.0])
    context.SetContinuousState([0.5, 0.25])
    y = system.GetOutputPort("y")
    assert y.Eval(context)[0] == 1.25 and seen == [[0.5, 0.25]]
    context.SetTime(3.0)
    assert y.Eval(context)[0] == 1.25 and len(seen) == 1   # another time: served
    context.SetContinuousState([0.5, 0.5])
    assert y.Eval(context)[0] == 1.0 and seen[-1] == [0.5, 0.5]  # another state: computed
    system.u.FixValue(context, [2.0])
    assert y.Eval(context)[0] == 2.0 and len(seen) == 3


def test_the_memo_keeps_no_view_into_a_context_after_evaluating():
    """The state read for the key is handed to the computation only through ``state_port``
    (a copy) and dropped afterwards; without the port the key reads a view of the context's
    state, which must not outlive the call (the context may be freed by the next one)."""
    from pydrake.systems.framework import ContinuousStateIndex, LeafSystem

    from spherobot_drake.caching import InputMemo

    class Stateful(LeafSystem):
        def __init__(self, with_port):
            super().__init__()
            self.DeclareContinuousState(2)
            port = (self.DeclareStateOutputPort("x", ContinuousStateIndex(0)) if with_port
                    else None)
            self.seen = []
            self.memo = InputMemo(self, lambda c: (self.seen.append(self.memo.state),
                                                   1.0)[1], state_port=port)

    for with_port in (True, False):
        system = Stateful(with_port)
        context = system.CreateDefaultContext()
        context.SetContinuousState([0.5, 0.25])
        assert system.memo.Eval(context) == 1.0 and system.memo.state is None
        (state,) = system.seen
        if with_port:
            assert state.tolist() == [0.5, 0.25] and state.flags.owndata
        else:
            assert state is None


def test_the_memo_keys_every_input_port_whatever_their_number():
    """The memo reads up to four ports written out (``caching._reader``), more in a loop:
    with 1 to 5 ports a change in any one of them is a new computation, no change is
    served, and the computation gets every port's value by index."""
    from pydrake.systems.framework import LeafSystem

    from spherobot_drake.caching import InputMemo

    class Ports(LeafSystem):
        def __init__(self, count):
            super().__init__()
            self.ports = [self.DeclareVectorInputPort(f"u{i}", i + 1) for i in range(count)]
            self.seen = []
            self.memo = InputMemo(self, lambda c, inputs: (self.seen.append(
                [value.tolist() for value in inputs]), len(self.seen))[1], pass_inputs=True,
                uses_time=False)

    for count in range(1, 6):
        system = Ports(count)
        context = system.CreateDefaultContext()
        values = [[float(10 * i + j) for j in range(i + 1)] for i in range(count)]
        for port, value in zip(system.ports, values):
            port.FixValue(context, value)
        assert system.memo.Eval(context) == 1 and system.seen == [values]
        for port, value in zip(system.ports, values):  # the same values again: served
            port.FixValue(context, value)
        assert system.memo.Eval(context) == 1
        for i, port in enumerate(system.ports):
            values[i] = [v + 0.5 for v in values[i]]
            port.FixValue(context, values[i])
            assert system.memo.Eval(context) == i + 2 and system.seen[-1] == values


def test_a_state_port_of_the_one_discrete_group_keys_the_memo():
    """A system without continuous state: ``state_port`` may output its one discrete group
    (a sampled controller's state, Drake's state output port); the key reads it there and
    the computation gets it as ``memo.state``."""
    from pydrake.systems.framework import LeafSystem

    from spherobot_drake.caching import InputMemo

    class Sampled(LeafSystem):
        def __init__(self):
            super().__init__()
            self.u = self.DeclareVectorInputPort("u", 1)
            group = self.DeclareDiscreteState(2)
            port = self.DeclareStateOutputPort("x", group)
            self.seen = []
            self.memo = InputMemo(self, self._compute, pass_inputs=True, uses_time=False,
                                  state_port=port)

        def _compute(self, context, inputs):
            state = self.memo.state
            self.seen.append(state.tolist())
            return inputs[0][0] + state[0] - state[1]

    system = Sampled()
    context = system.CreateDefaultContext()
    system.u.FixValue(context, [1.0])
    context.SetDiscreteState([0.5, 0.25])
    assert system.memo.Eval(context) == 1.25 and system.seen == [[0.5, 0.25]]
    context.SetDiscreteState([0.5, 0.25])   # Drake invalidates; the same numbers: served
    assert system.memo.Eval(context) == 1.25 and len(system.seen) == 1
    context.SetDiscreteState([0.5, 0.5])
    assert system.memo.Eval(context) == 1.0 and system.seen[-1] == [0.5, 0.5]
    assert system.memo.state is None


def test_a_logged_pass_serves_the_value_returned_in_it_without_reading_the_inputs():
    """``logged_pass``: inside it a memo returns the value it last returned in that pass
    without reading the inputs (a changed input is not seen: the pass's one ``Eval`` in one
    context rules that out); outside, and in a new pass, the inputs key it again."""
    from spherobot_drake.caching import in_logged_pass, logged_pass

    system = Shared_[float]()
    memo = system.memo
    context = system.CreateDefaultContext()
    system.u.FixValue(context, [1.0, 2.0])
    SHARED_CALLS.clear()
    a, b = system.GetOutputPort("a"), system.GetOutputPort("b")
    assert a.Eval(context).tolist() == [3.0, 6.0]
    reads, read = [], memo._read
    memo._read = lambda c: (reads.append(c), read(c))[1]  # counts the memo's input reads
    with logged_pass():
        assert in_logged_pass() and not memo.served_in_pass()
        assert b.Eval(context).tolist() == [-3.0, -6.0]  # keyed on the inputs: served
        assert len(reads) == 1 and memo.served_in_pass()
        system.u.FixValue(context, [1.0, 2.5])  # (never in a real pass: shows no read)
        assert a.Eval(context).tolist() == [3.0, 6.0]
        assert len(reads) == 1 and len(SHARED_CALLS) == 1
    assert not in_logged_pass() and not memo.served_in_pass()
    assert b.Eval(context).tolist() == [-3.0, -7.5]
    assert len(reads) == 2 and len(SHARED_CALLS) == 2
    with logged_pass():  # a new pass: its first evaluation reads the inputs again
        system.u.FixValue(context, [2.0, 2.5])
        assert a.Eval(context).tolist() == [6.0, 7.5]
        assert b.Eval(context).tolist() == [-6.0, -7.5]
    assert len(reads) == 3 and len(SHARED_CALLS) == 3
    with pytest.raises(ValueError), logged_pass():  # the pass ends with an error, too
        raise ValueError("in the pass")
    assert not in_logged_pass()


def _circle_loop():
    from spherobot_drake import closed_loop, simulation
    scenario = simulation.resolve_scenario("circle", 1.0)
    controller = closed_loop.controller_with_mode(
        None, closed_loop.task_space_mode_for(scenario.reference))
    return closed_loop.build_closed_loop(reference=closed_loop.make_reference(scenario),
                                         controller=controller, with_loggers=False)


def test_the_angle_mappers_derivative_is_its_acceleration_calcs_while_that_is_cached():
    """The robust mapper's derivative ``(α̇_d, α̈_d)`` is kept by the calc of
    ``alpha_acceleration_desired`` (its memo's ``key_state``) and used only in that context
    while Drake's cache of the output is up to date: bit for bit what the two port Evals
    give, which are taken whenever it is not."""
    diagram = _circle_loop()
    mapper = diagram.GetSubsystemByName("angle_mapper")
    calls = []
    evaluated = mapper._rates

    def counted(context, state=None):
        calls.append(context)
        return evaluated(context, state)

    mapper._rates = counted
    root, other = diagram.CreateDefaultContext(), diagram.CreateDefaultContext()
    state = root.get_continuous_state_vector().CopyToVector()
    state[[13, 14, 15, 16]] = [0.1, -0.2, 0.3, 0.05]  # (α_d, α̇_d): not the plant's α
    state[[8, 9]] = [0.4, -0.3]  # the shell turning: a non-zero α̈_d
    for context in (root, other):
        context.SetTimeAndContinuousState(0.5, state)
    mapper_context = mapper.GetMyContextFromRoot(root)
    reference = np.concatenate([state[15:17],
                                mapper.acceleration_port.Eval(mapper_context)])
    assert np.abs(reference[2:]).min() > 0.0
    derivatives = diagram.AllocateTimeDerivatives()
    diagram.CalcTimeDerivatives(root, derivatives)  # the plant's Evals run the calc first
    mapper_part = derivatives.CopyToVector()[13:17]
    assert calls == [] and np.array_equal(mapper_part, reference)  # the calc's rates
    # Another context with no wrapper of its subcontexts alive: the calc's context wrapper
    # is gone when the mapper's derivative is asked (a weak reference), so the Evals.
    other_derivatives = diagram.AllocateTimeDerivatives()
    diagram.CalcTimeDerivatives(other, other_derivatives)
    assert len(calls) == 1
    assert np.array_equal(other_derivatives.CopyToVector(), derivatives.CopyToVector())
    # With its wrappers held (as simulate holds them: context_views.py), the calc's rates.
    views = hold_context_views(diagram, other)
    other.SetContinuousState(state)
    calls.clear()
    diagram.CalcTimeDerivatives(other, other_derivatives)
    assert calls == []
    assert np.array_equal(other_derivatives.CopyToVector(), derivatives.CopyToVector())
    # Another context's calc ran last: the root's output is still cached, but the kept
    # rates are the other context's, so the root's derivative takes the port Evals.
    alone = mapper.AllocateTimeDerivatives()
    mapper.CalcTimeDerivatives(mapper_context, alone)
    assert len(calls) == 1 and np.array_equal(alone.CopyToVector(), reference)
    views.release()
    # The root's calc last (the state written again: Drake recomputes), then the same state
    # written once more: the output is invalidated, so the Evals again.
    root.SetContinuousState(state)
    calls.clear()
    diagram.CalcTimeDerivatives(root, derivatives)
    assert calls == [] and np.array_equal(derivatives.CopyToVector()[13:17], reference)
    root.SetContinuousState(state)
    mapper.CalcTimeDerivatives(mapper_context, alone)
    assert len(calls) == 1 and np.array_equal(alone.CopyToVector(), reference)
    # A different time: the output's cache is stale too (rejected steps restore the state
    # with a new time, state_tickets.py).
    diagram.CalcTimeDerivatives(root, derivatives)
    calls.clear()
    root.SetTime(0.75)
    mapper.CalcTimeDerivatives(mapper_context, alone)
    assert len(calls) == 1
    # The kept rates hold no wrapper of the context (a weak reference): once the last one
    # is dropped, none is left that pybind could hand out for a later object at its address.
    calls.clear()
    del mapper_context, root
    assert mapper._calc_rates is not None and mapper._calc_rates[0]() is None
