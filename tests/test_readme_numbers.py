"""The README's numbers come from code (issue 19, part 4).

* The physics table is the output of ``benchmarks/physics_checks.py`` (rules below).
* Numbers in the prose marked ``<!-- value:NAME -->…<!-- /value -->`` are
  ``benchmarks/readme_values.py``'s (exactly).
* The results table is ``spherobot demo``'s committed ``diagrams/figures/summary.md``, which
  ``test_closed_loop.py`` re-derives from the runs.

``benchmarks/physics_checks.py`` prints the README's physics table by re-running the tests'
checks; here the README's table must be that output. Numbers at round-off level (below
1e-11, e.g. "4.0e-15") must agree within a factor of 3 (they move with any reordering of the
floating-point arithmetic and carry no physics); every other number and all the text must
match exactly. After a change that moves a number: ``PYTHONPATH=$PWD python
benchmarks/physics_checks.py --write-readme``.
"""

from __future__ import annotations

import functools
import importlib.util
import pathlib
import re
import sys

import pytest
from xdist_groups import PAPER_MAPPER_CIRCLE, SHARED_RUNS

ROOT = pathlib.Path(__file__).resolve().parents[1]
ROUND_OFF = 1e-11
_NUMBER = re.compile(r"(?<![\w.])[-+]?\d+(?:\.\d+)?(?:e[-+]?\d+)?(?![\w.])")


@functools.cache
def _script(name: str = "physics_checks"):
    """The benchmark script ``name``, loaded once per process (its runs' caches are shared)."""
    spec = importlib.util.spec_from_file_location(name, ROOT / "benchmarks" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


def _disagreement(readme_row: str, generated_row: str) -> str | None:
    """Why two table rows disagree, or None."""
    if _NUMBER.sub("#", readme_row) != _NUMBER.sub("#", generated_row):
        return "text differs"
    for written, measured in zip(_NUMBER.findall(readme_row), _NUMBER.findall(generated_row)):
        a, b = float(written), float(measured)
        if max(abs(a), abs(b)) < ROUND_OFF:
            if min(abs(a), abs(b)) > 0 and max(abs(a), abs(b)) / min(abs(a), abs(b)) > 3.0:
                return f"round-off figure {written} vs measured {measured} (> 3x apart)"
        elif written != measured:
            return f"{written} written, {measured} measured"
    return None


def _readme_rows(script) -> list[str]:
    return script.readme_table((ROOT / "README.md").read_text()).splitlines()


def test_the_comparison_rules():
    assert _disagreement("| a | 4.0e-15 (1e-9) |", "| a | 9.0e-15 (1e-9) |") is None
    assert _disagreement("| a | 4.0e-15 (1e-9) |", "| a | 2.0e-14 (1e-9) |")
    assert _disagreement("| a | 2.5e-08 of 1.1 J |", "| a | 2.6e-08 of 1.1 J |")
    assert _disagreement("| a | 29 rad/s² |", "| a | 29 rad/s² |") is None
    assert _disagreement("| a | 29 rad/s² |", "| b | 29 rad/s² |") == "text differs"


def test_readme_has_the_generated_table_with_every_row():
    script = _script()
    rows = _readme_rows(script)
    assert tuple(rows[:2]) == script.HEADER
    assert len(rows) == 2 + 12


def test_the_cheap_rows_agree_with_the_script():
    """The rows that need no long simulation (about 2 s), against the README's."""
    script = _script()
    readme = _readme_rows(script)
    for row in (script.gamma_form_row(), script.closed_form_row(), script.tilt_row(),
                script.autodiff_row(), script.pfl_row()):
        generated = row.markdown()
        matches = [r for r in readme if r.startswith(f"| {row.check} |")]
        assert len(matches) == 1, f"README has no row for {row.check!r}"
        problem = _disagreement(matches[0], generated)
        assert problem is None, f"{row.check}: {problem}; run benchmarks/physics_checks.py"


@pytest.mark.slow
def test_the_whole_table_agrees_with_the_script():
    script = _script()
    readme = _readme_rows(script)
    generated = script.table(script.all_rows()).splitlines()
    assert len(readme) == len(generated)
    for written, measured in zip(readme, generated):
        problem = _disagreement(written, measured)
        assert problem is None, (f"{problem}:\n  README: {written}\n  script: {measured}\n"
                                 "run PYTHONPATH=$PWD python benchmarks/physics_checks.py "
                                 "--write-readme")


# --- prose values and the results table ---------------------------------------------------

def test_every_marked_readme_value_is_known_to_the_script():
    values = _script("readme_values")
    marked = values.readme_values((ROOT / "README.md").read_text())
    assert set(marked) == set(values.VALUES), (set(marked), set(values.VALUES))


#: Values made from the same runs share a worker (``pytest -n auto --dist loadgroup``): the
#: tests' cached runs, and readme_values' cached 60 s circle with the paper's mapper.
_VALUE_GROUPS = {"sensor_noise_rms": SHARED_RUNS,
                 "gimbal_guard_on_the_circle": PAPER_MAPPER_CIRCLE,
                 "alpha_p_drift_on_the_circle": PAPER_MAPPER_CIRCLE}


@pytest.mark.slow
@pytest.mark.parametrize("name", [pytest.param(name, marks=_VALUE_GROUPS.get(name, ()))
                                  for name in sorted(_script("readme_values").VALUES)])
def test_marked_readme_values_are_the_scripts(name):
    # One test per value: each is a run or two, and pytest -n spreads them over the workers.
    values = _script("readme_values")
    marked = values.readme_values((ROOT / "README.md").read_text())
    computed = values.VALUES[name]()
    assert marked[name] == computed, (f"README {name}: {marked[name]!r}, script: "
                                      f"{computed!r}; run PYTHONPATH=$PWD python "
                                      "benchmarks/readme_values.py --write-readme")


def test_readme_results_table_is_the_committed_demo_summary():
    values = _script("readme_values")
    summary = (ROOT / "diagrams" / "figures" / "summary.md").read_text()
    assert values.results_table((ROOT / "README.md").read_text()) == values.results_table(
        summary), (
        "README's results table differs from diagrams/figures/summary.md (regenerate with "
        "`spherobot demo --out diagrams/figures`, then benchmarks/readme_values.py "
        "--write-readme)")
