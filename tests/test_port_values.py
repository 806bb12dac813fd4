"""Input values as Python scalars, checked finite (``control.port_values``)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.autodiffutils import AutoDiffXd
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig

from spherobot_drake import closed_loop, simulation
from spherobot_drake.control.port_values import (
    finite_scalars,
    forget_shared_scalars,
    scalars,
    shared_finite_scalars,
)
from spherobot_drake.params import RobotParams
from spherobot_drake.validation import NonFiniteSignalError


def test_float_vector_comes_back_as_the_same_python_floats():
    vector = np.array([0.1, -2.5e300, 2.5e300, 7.0])  # the sum of these is finite: fast path
    values = finite_scalars("state input", vector, 1.5)
    assert values == vector.tolist() and all(type(v) is float for v in values)


def test_finite_entries_whose_sum_overflows_pass():
    vector = np.array([1.7e308, 1.7e308])
    assert math.isinf(sum(vector.tolist()))
    assert finite_scalars("state input", vector, 0.0) == vector.tolist()


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_float_raises_naming_the_entry_and_time(bad):
    with pytest.raises(NonFiniteSignalError, match=r"non-finite tilt input at t = 2\.5 s: "
                                                   r"t_y \[rad\] = "):
        finite_scalars("tilt input", np.array([0.3, bad]), 2.5, ["t_x [rad]", "t_y [rad]"])


def test_autodiff_values_are_checked_and_returned_with_their_derivatives():
    good = np.array([AutoDiffXd(0.5, [1.0, 0.0]), AutoDiffXd(-1.0, [0.0, 2.0])])
    values = finite_scalars("state input", good, 0.0)
    assert [v.value() for v in values] == [0.5, -1.0]
    assert values[1].derivatives().tolist() == [0.0, 2.0]
    bad = np.array([AutoDiffXd(np.nan, [1.0]), AutoDiffXd(1.0, [0.0])])
    with pytest.raises(NonFiniteSignalError, match=r"\[0\] = nan"):
        finite_scalars("state input", bad, 0.0)


def test_scalars_of_arrays_and_sequences():
    assert scalars(np.array([[1.0, 2.0], [3.0, 4.0]])) == [[1.0, 2.0], [3.0, 4.0]]
    pair = (0.25, 0.5)
    assert scalars(pair) is pair


# --- shared_finite_scalars: one conversion of the plant state per evaluation --------------

def _fresh(vector) -> tuple:
    return tuple(vector.tolist())


def test_shared_values_are_served_only_for_the_same_bytes():
    state = np.linspace(-1.0, 1.2, 13)
    first = shared_finite_scalars("state input", state, 0.0)
    assert first == _fresh(state) and all(type(v) is float for v in first)
    # Another copy of the same numbers (another block's port Eval) gets the same tuple.
    assert shared_finite_scalars("plant state", state.copy(), 0.5) is first
    forget_shared_scalars()  # emptied: converted again (equal values, a new tuple)
    again = shared_finite_scalars("plant state", state, 0.5)
    assert again == first and again is not first
    # One bit of the last entry different: converted again, not served.
    nudged = state.copy()
    nudged[-1] = np.nextafter(nudged[-1], 2.0)
    values = shared_finite_scalars("state input", nudged, 0.0)
    assert values == _fresh(nudged) and values[-1] != first[-1]
    # +0.0 and -0.0 compare equal as floats, not as bytes: the sign is kept.
    plus, minus = np.zeros(13), -np.zeros(13)
    assert math.copysign(1.0, shared_finite_scalars("state input", plus, 0.0)[3]) == 1.0
    assert math.copysign(1.0, shared_finite_scalars("state input", minus, 0.0)[3]) == -1.0


def test_shared_values_alternating_between_two_states_are_never_stale():
    """Two contexts (or a sensor's state and the plant's) in turn: each call gets its own
    vector's values."""
    a, b = np.linspace(0.0, 1.0, 13), np.linspace(0.0, 1.0, 13)[::-1].copy()
    for _ in range(3):
        assert shared_finite_scalars("state input", a, 0.0) == _fresh(a)
        assert shared_finite_scalars("state input", b, 0.0) == _fresh(b)


def test_shared_values_of_other_shapes_and_types_are_not_served():
    state = np.arange(4.0)
    shared_finite_scalars("state input", state, 0.0)
    # The same bytes as float32 entries: not the cached float64 values.
    as_float32 = np.frombuffer(state.tobytes(), dtype=np.float32)
    assert shared_finite_scalars("x", as_float32, 0.0) == _fresh(as_float32)
    good = np.array([AutoDiffXd(0.5, [1.0, 0.0]), AutoDiffXd(-1.0, [0.0, 2.0])])
    values = shared_finite_scalars("state input", good, 0.0)
    assert [v.value() for v in values] == [0.5, -1.0]
    assert values[1].derivatives().tolist() == [0.0, 2.0]


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_shared_non_finite_values_raise_at_every_call(bad):
    state = np.ones(13)
    shared_finite_scalars("state input", state, 0.0)
    state[5] = bad
    for _ in range(2):  # never kept: the same bytes raise again
        with pytest.raises(NonFiniteSignalError, match=r"non-finite plant state at t = 3 s"):
            shared_finite_scalars("plant state", state, 3.0)


_USERS = ("spherobot_drake.plant", "spherobot_drake.control.task_space",
          "spherobot_drake.control.angle_mapper", "spherobot_drake.control.actuator_loop")


def _probe(monkeypatch, check) -> dict:
    """Wrap every block's use of ``shared_finite_scalars``: each value it returns must be
    its vector's own values (``check``: the wrapped function); counts of calls and of
    values served from the cache (the tuple the previous call returned)."""
    counts = {"calls": 0, "served": 0, "stale": 0}
    last = [None]

    def probed(name, vector, context, labels=None):
        values = check(name, vector, context, labels)
        counts["calls"] += 1
        counts["served"] += values is last[0]
        last[0] = values
        counts["stale"] += np.array(values).tobytes() != vector.tobytes()
        return values
    for module in _USERS:
        monkeypatch.setattr(f"{module}.shared_finite_scalars", probed)
    return counts


def _rejecting_run(duration: float = 1.0) -> int:
    """The circle's closed loop at RK5, accuracy 3e-5 (it rejects steps:
    tests/test_stale_state.py) for ``duration`` [s]; returns the error-control
    shrinkages."""
    scenario = simulation.resolve_scenario("circle", duration)
    controller = closed_loop.controller_with_mode(
        None, closed_loop.task_space_mode_for(scenario.reference))
    diagram = closed_loop.build_closed_loop(RobotParams(), reference=closed_loop.make_reference(
        scenario), controller=controller, log_period=0.0)
    simulator = Simulator(diagram)
    ApplySimulatorConfig(SimulatorConfig(integration_scheme="runge_kutta5", accuracy=3e-5,
                                         max_step_size=0.02), simulator)
    simulator.Initialize()
    simulator.AdvanceTo(duration)
    return simulator.get_integrator().get_num_step_shrinkages_from_error_control()


def test_the_loop_never_gets_stale_shared_values_across_rejected_steps(monkeypatch):
    counts = _probe(monkeypatch, shared_finite_scalars)
    shrinkages = _rejecting_run()
    assert shrinkages >= 5, "the run must reject steps for the check to mean anything"
    # Four blocks read the state per evaluation: the first converts, three are served.
    assert counts["calls"] > 1500 and counts["served"] >= 0.7 * counts["calls"]
    assert counts["stale"] == 0


def test_the_probe_finds_a_cache_that_ignores_the_state(monkeypatch):
    """The probe above can fail: a cache keyed on nothing serves stale values."""
    kept = []

    def keyed_on_nothing(name, vector, context, labels=None):
        if not kept:
            kept.append(finite_scalars(name, vector, context, labels))
        return kept[0]
    counts = _probe(monkeypatch, keyed_on_nothing)
    _rejecting_run(0.1)
    assert counts["stale"] > 0
