"""Marks that keep tests sharing one process-wide cached run in one worker process.

The README's test command is ``pytest -q -n auto --dist loadgroup tests``: pytest-xdist
spreads the tests over the cores, except that tests with the same ``xdist_group`` run in
the same worker, so a run cached per process (``achieved_levels.cached_run``, the README
values' cached circles) is made once, not once per worker.
"""

from __future__ import annotations

import pytest

#: Tests that use ``achieved_levels.cached_run``.
SHARED_RUNS = pytest.mark.xdist_group("achieved_levels_runs")

#: README values made from ``benchmarks/readme_values.py``'s cached paper-mapper circle.
PAPER_MAPPER_CIRCLE = pytest.mark.xdist_group("readme_paper_mapper_circle")
