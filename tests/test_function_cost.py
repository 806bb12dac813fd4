"""benchmarks/function_cost.py records the calls of one fresh evaluation and replays them
(the instruction counts themselves need valgrind and are not run here)."""

from __future__ import annotations

import pathlib
import sys

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "benchmarks"))
import function_cost  # noqa: E402 (benchmarks/function_cost.py)


def test_one_fresh_evaluation_calls_each_function_as_the_table_says(monkeypatch, capsys):
    cost = function_cost
    diagram, context, states = cost.evaluation_cost.circle_loop_and_states(3)
    derivatives = diagram.AllocateTimeDerivatives()
    calls = cost.captured_calls(diagram, context, derivatives, states[1])
    counts = {label: len(arguments) for label, (_, arguments) in calls.items()}
    # M, f computed once for the plant and the PFL block (the second call a hit); the
    # quaternion's rows by the plant's equations and by the mapper; every block checks
    # its inputs (plant 2, PFL 3, task space 2, mapper 2), the plant state through one
    # shared conversion (4 calls: the first converts, the three others are served).
    assert counts["dynamics._equations_at"] == 2
    assert counts["reduced_equations.reduced_equations"] == 1
    assert counts["reduced_equations.actuator_reduction"] == 1
    assert counts["rotations.rotation_rows"] == 2
    assert counts["pointing.pointing_law"] == 1
    assert counts["port_values.shared_finite_scalars"] == 4
    assert counts["port_values.finite_scalars"] == 6
    for method in ("plant.DoCalcTimeDerivatives", "task_space._calc_law",
                   "actuator_controller._demanded", "angle_mapper._calc_mapping"):
        assert counts[method] == 1
    # A replay gives what the evaluation computed: M, f at the captured state.
    function, (arguments,) = calls["reduced_equations.reduced_equations"]
    model = arguments["model"]
    mass, forces = function(**arguments)
    assert np.array_equal(mass, model._last_equations[1].mass)
    assert np.array_equal(forces, model._last_equations[1].forces)
    rows = cost._replays(diagram, context, states)
    assert rows[0][0].startswith("fresh evaluation")
    labels = [label for label, _, _ in rows]
    assert "dynamics._equations_at (miss)" in labels and "dynamics._equations_at (hit)" in labels
    assert "port_values.shared_finite_scalars (hit)" in labels
    assert "plant.DoCalcTimeDerivatives (inputs cached)" in labels
    for _, _, replay in rows:
        replay()
    # Without valgrind: nothing to count, said so.
    monkeypatch.setattr(cost.shutil, "which", lambda name: None)
    assert cost.function_instructions(2) == []
    assert cost.main([]) == 0
    assert "valgrind (callgrind) is not installed" in capsys.readouterr().out
