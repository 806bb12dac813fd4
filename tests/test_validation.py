"""One module of checks (``validation.py``) and one way a NaN is reported, wherever it appears."""

import ast
import dataclasses
import math
import pathlib

import numpy as np
import pytest
from pydrake.systems.framework import LeafSystem

from spherobot_drake import signals, validation
from spherobot_drake.simulation import SimulationResult, simulate
from spherobot_drake.validation import NonFiniteSignalError


def test_configuration_checks_name_the_field_value_and_range():
    assert validation.require_positive_finite("a", 2) == 2.0
    assert validation.require_positive_finite("a", 0.0, allow_zero=True) == 0.0
    for bad, allowed in ((0.0, "a finite number > 0"), (math.nan, "a finite number > 0"),
                         ("abc", "a finite number"), (True, "a finite number"),
                         (None, "a finite number")):
        with pytest.raises(ValueError) as error:
            validation.require_positive_finite("Block.gain", bad)
        assert str(error.value) == f"Block.gain = {bad!r} is invalid; allowed: {allowed}"
    with pytest.raises(ValueError, match=r"^b = -1 is invalid; allowed: a finite number >= 0$"):
        validation.require_positive_finite("b", -1, allow_zero=True)
    assert validation.require_finite("c", np.float64(-3.5)) == -3.5
    with pytest.raises(ValueError, match=r"^c = inf is invalid; allowed: a finite number$"):
        validation.require_finite("c", math.inf)
    assert validation.require_finite_vector("v", [1, 2], 2) == (1.0, 2.0)
    assert validation.require_finite_vector("v", [[1], [2]], 2, flatten=True) == (1.0, 2.0)
    for bad in ([[1], [2]], [1.0], [1.0, math.nan], "ab", None):
        with pytest.raises(ValueError, match=r"^v = .* is invalid; allowed: 2 finite numbers$"):
            validation.require_finite_vector("v", bad, 2)


def test_field_checks_name_the_class_and_field():
    @dataclasses.dataclass
    class Gains:
        kp: float = 1.0
        kd: float = 0.0

    with pytest.raises(ValueError, match=r"^Gains\.kd = 0\.0 is invalid; allowed: a finite "
                                         r"number > 0$"):
        validation.require_positive_fields(Gains())
    validation.require_positive_fields(Gains(), allow_zero=True)
    validation.require_positive_fields(Gains(kd=-1.0), ("kp",))
    with pytest.raises(ValueError, match=r"^Gains\.kd = -1\.0 is invalid; allowed: a finite "
                                         r"number >= 0$"):
        validation.require_positive_fields(Gains(kd=-1.0), ("kp", "kd"), allow_zero=True)


def test_signal_check_names_signal_time_and_entries():
    validation.check_finite("x", np.array([1.0, 2.0]), 0.0)
    validation.check_finite("x", np.array([np.nan], dtype=object), 0.0)  # AutoDiff: skipped
    with pytest.raises(NonFiniteSignalError) as error:
        validation.check_finite("actuation", np.array([0.0, -np.inf]), 1.25,
                                signals.ACTUATION.labels)
    assert str(error.value) == "non-finite actuation at t = 1.25 s: tau_P [N*m] = -inf"
    # One type, caught by code written for either of the two it replaces.
    assert issubclass(NonFiniteSignalError, RuntimeError)
    assert issubclass(NonFiniteSignalError, ValueError)
    assert validation.NonFiniteStateError is NonFiniteSignalError
    assert not validation.all_finite(np.array([1e308, 1e308, np.nan]))
    assert validation.all_finite(np.array([1e308, 1e308]))  # the sum overflows, the entries do not


def test_validation_module_does_not_import_drake():
    # Only numpy and the pure-Python signal descriptions.
    tree = ast.parse(pathlib.Path(validation.__file__).read_text())
    modules = {alias.name for node in ast.walk(tree) if isinstance(node, ast.Import)
               for alias in node.names}
    modules |= {node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)}
    allowed = {"__future__", "dataclasses", "math", "collections.abc", "typing", "numpy",
               "signals"}
    assert modules <= allowed, modules


# --- a NaN at any block's input, reported the same way by simulate ---------------------------
T_BAD = 0.3


class _StandIn(LeafSystem):
    """Stands in for one loop block: the same ports, zero outputs, and NaN in one output
    (entry ``index``) from ``T_BAD`` on, so that the block downstream meets it at its input."""

    def __init__(self, inputs: dict[str, int], outputs: dict[str, int], poisoned: str,
                 index: int) -> None:
        super().__init__()
        for name, size in inputs.items():
            self.DeclareVectorInputPort(name, size)
        for name, size in outputs.items():
            self.DeclareVectorOutputPort(
                name, size, lambda context, output, n=name, s=size: output.SetFromVector(
                    self._value(context, n, s)))
        self.poisoned, self.index = poisoned, index

    def _value(self, context, name: str, size: int) -> np.ndarray:
        value = np.zeros(size)
        if name == self.poisoned and context.get_time() >= T_BAD:
            value[self.index] = np.nan
        return value


class _StatePoison(LeafSystem):
    """A 'sensor' that passes the state on, with NaN in entry ``index`` from ``T_BAD`` on."""

    def __init__(self, index: int) -> None:
        super().__init__()
        self.index = index
        self.DeclareVectorInputPort("state", 13)
        self.DeclareVectorOutputPort("measured_state", 13, self._calc)

    def _calc(self, context, output) -> None:
        value = self.get_input_port(0).Eval(context).copy()
        if context.get_time() >= T_BAD:
            value[self.index] = np.nan
        output.SetFromVector(value)


_STAGE1 = {"tilt": 2, "tilt_vector": 2, "acceleration_desired": 2}
_STAGE1B = {"alpha_desired": 2, "alpha_rate_desired": 2}
_STAGE2 = {"actuation": 2, "actuation_demanded": 2}
#: block whose input is poisoned: (replaced upstream block, its stand-in, message expected)
CASES = {
    "task_space.reference": ("reference", lambda: _StandIn({}, {"reference": 6}, "reference", 1),
                             "non-finite reference input at t = 0.3 s: p_ref_y [m] = nan"),
    "angle_mapper.tilt_vector": (
        "task_space", lambda: _StandIn({"reference": 6, "state": 13}, _STAGE1, "tilt_vector", 0),
        "non-finite tilt_vector input at t = 0.3 s: t_x [rad] = nan"),
    "actuator_controller.alpha_desired": (
        "angle_mapper",
        lambda: _StandIn({"tilt_vector": 2, "state": 13}, _STAGE1B, "alpha_desired", 1),
        "non-finite alpha_desired input at t = 0.3 s: alpha_P_desired [rad] = nan"),
    "actuator_controller.alpha_rate_desired": (
        "angle_mapper",
        lambda: _StandIn({"tilt_vector": 2, "state": 13}, _STAGE1B, "alpha_rate_desired", 0),
        "non-finite alpha_rate_desired input at t = 0.3 s: alpha_D_dot_desired [rad/s] = nan"),
    "plant.actuation": (
        "actuator_controller",
        lambda: _StandIn({"alpha_desired": 2, "alpha_rate_desired": 2, "state": 13}, _STAGE2,
                         "actuation", 1),
        "non-finite actuation at t = 0.3 s: tau_P [N*m] = nan"),
    "every block's state input": (
        "sensor", lambda: _StatePoison(9),
        "non-finite state input at t = 0.3 s: omega_y [rad/s] = nan"),
}


@pytest.mark.parametrize("where", list(CASES))
def test_a_nan_at_any_block_input_stops_simulate_with_the_same_report(where, monkeypatch):
    import spherobot_drake.closed_loop as closed_loop
    block, make, expected = CASES[where]
    original = closed_loop.build_closed_loop

    def with_stand_in(*args, **kwargs):
        kwargs[block] = make()
        return original(*args, **kwargs)

    monkeypatch.setattr(closed_loop, "build_closed_loop", with_stand_in)
    result = simulate("direction", duration=1.0, log_period=0.1)
    assert isinstance(result, SimulationResult)
    assert not result.completed
    # The NaN is met at the first evaluation at or after T_BAD: steps are not cut at the log
    # grid (resampled logging), so that is within one step (the largest allowed) after it.
    head, tail = expected.split(f"t = {T_BAD:g} s")
    assert result.message.startswith(head) and result.message.endswith(tail), result.message
    stop = float(result.message[len(head):-len(tail)].removeprefix("t = ").removesuffix(" s"))
    assert T_BAD <= stop <= T_BAD + result.statistics["max_step_size"]
    assert 0.2 <= result.t[-1] < T_BAD
    assert np.all(np.isfinite(result.state))
