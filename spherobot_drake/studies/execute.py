"""One run of a study, as a Dask worker executes it: YAML config in, a plain row out.

The function takes and returns only plain data (text, numbers, strings, lists), so it travels to any
worker of any cluster, and it never raises: a config that does not load, a simulation that
raises or stops, a run over its wall-clock limit each come back as a row with a status and a
reason, so one bad run never stops a study.
"""

from __future__ import annotations

import functools
import math
import time
from typing import Any

__all__ = ["execute_run", "STATUSES", "warm_up"]

#: ok: ran to the end; stopped: the monitor stopped it (non-finite state, gimbal lock, ...);
#: timeout: over the study's time limit; error: it raised; invalid: its config was rejected;
#: lost: the workers running it died (after the retries). A run's own outcome
#: (``result.outcome``: ok, tracking lost, diverged, stopped) replaces "ok" and "stopped".
STATUSES = ("ok", "stopped", "timeout", "error", "invalid", "lost")


def warm_up() -> None:
    """Import the simulation stack (so the first run's wall time is the run's alone)."""
    from .. import simulation  # noqa: F401


@functools.lru_cache(maxsize=4)
def _base_config(base_yaml: str):
    from ..config import load_run_config
    return load_run_config(text=base_yaml)


def execute_run(base_yaml: str, settings: dict[str, Any], metrics: tuple[str, ...],
                window: tuple[float, float]) -> dict[str, Any]:
    """Simulate the study's base config (YAML text of a RunConfig, parsed once per worker)
    with the dotted keys of ``settings`` set, and measure ``metrics`` over ``window`` [s].

    Returns:
        ``{"status", "reason", "wall_time" [s], "metrics": {name: value}}``; the metrics are
        NaN when the run produced no result.
    """
    from ..config import simulate_options, validate_run_config
    from ..simulation import simulate
    from .config_keys import run_config
    from .metric_registry import measure

    start = time.perf_counter()
    values: dict[str, Any] = {name: math.nan for name in metrics}

    def row(status: str, reason: str) -> dict[str, Any]:
        return {"status": status, "reason": " ".join(reason.split()),
                "wall_time": time.perf_counter() - start, "metrics": values}

    try:
        config = validate_run_config(run_config(_base_config(base_yaml), settings), "run")
        options = simulate_options(config)
    except ValueError as error:
        return row("invalid", str(error))
    try:
        result = simulate(config.scenario, **options)
    except Exception as error:  # noqa: BLE001 - any failure of one run is recorded, not raised
        return row("error", f"{type(error).__name__}: {error}")
    values.update(measure(metrics, result, window, config.scenario.reference))
    if not result.completed and "wall-clock limit" in result.message:
        return row("timeout", result.message)
    outcome = getattr(result, "outcome", None)
    if outcome is not None:  # the library's own verdict on the run, when it gives one
        return row(str(outcome.status), outcome.reason or result.message)
    return row("ok" if result.completed else "stopped", result.message)
