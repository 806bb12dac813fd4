"""Input values as Python scalars, checked finite (``control.port_values``)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.autodiffutils import AutoDiffXd

from spherobot_drake.control.port_values import finite_scalars, scalars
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
