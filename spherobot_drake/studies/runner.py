"""Run a study on Dask's distributed scheduler, writing every finished run at once.

* Cluster: by default a ``LocalCluster`` of worker processes with one thread each, every
  socket bound to 127.0.0.1 (Dask always serves its dashboard: here on a free localhost
  port); or an existing scheduler
  by address (``tcp://host:8786``, ``tls://...`` with a ``distributed.Security``).
* Journal: ``runs.jsonl`` in the output folder gets one line per finished run, flushed and
  synced as it arrives, so a crash or Ctrl-C loses nothing; ``study.json`` records the study's
  fingerprint. ``resume=True`` skips the runs already in the journal (of the same study).
* Failures: a run that raises, stops or exceeds the time limit is a row with its status and
  reason (:func:`~spherobot_drake.studies.execute.execute_run`); a run whose workers die is
  rescheduled by Dask up to ``retries`` times, then recorded as ``lost``.
* Determinism: rows are keyed by run index and each run's inputs and seed come from the study
  alone, so the table is the same whatever the number of workers or the completion order.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import logging
import math
import os
import pathlib
import sys
import time
from collections.abc import Callable, Iterator
from typing import IO, Any

from .execute import execute_run, warm_up
from .spec import RunSpec, Study, study_runs

__all__ = ["run_study", "StudyOutcome", "StudyProgress", "read_journal", "JOURNAL", "MANIFEST",
           "DASK_MISSING", "require_dask"]

JOURNAL = "runs.jsonl"
MANIFEST = "study.json"
DASK_MISSING = ("studies need Dask's distributed scheduler, which is not installed; "
                "install it with: pip install 'spherobot_drake[studies]' "
                "(or pip install 'dask[distributed]')")


def require_dask() -> None:
    """Raise ``ImportError`` with :data:`DASK_MISSING` when ``distributed`` is missing."""
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise ImportError(DASK_MISSING) from None


@dataclasses.dataclass
class StudyOutcome:
    """What :func:`run_study` did: ``rows`` (every run of the study, by index), how many ran
    now (``executed``) and were found in the journal (``skipped``), the wall time [s] of the
    runs (``elapsed``, cluster start excluded) and of starting the cluster (``startup``)."""

    rows: list[dict[str, Any]]
    executed: int
    skipped: int
    elapsed: float
    startup: float
    workers: int


class StudyProgress:
    """``progress(done, total, failed)``: a one-line bar of finished runs on a terminal."""

    def __init__(self, label: str, *, stream: IO[str] | None = None,
                 enabled: bool | None = None, clock=time.monotonic) -> None:
        self.label, self.stream = label, stream if stream is not None else sys.stderr
        self.enabled = (getattr(self.stream, "isatty", lambda: False)() if enabled is None
                        else enabled)
        self.clock, self.start, self.shown = clock, clock(), False

    def __call__(self, done: int, total: int, failed: int) -> None:
        if not self.enabled:
            return
        elapsed = self.clock() - self.start
        fraction = done / total if total else 1.0
        left = elapsed * (1 - fraction) / fraction if fraction > 0 else math.nan
        bar = "#" * round(30 * fraction) + "-" * (30 - round(30 * fraction))
        eta = f", ~{left:.0f} s left" if math.isfinite(left) and done < total else ""
        self.stream.write(f"\r{self.label} [{bar}] {done}/{total} runs, {failed} failed, "
                          f"{elapsed:.0f} s{eta}   ")
        self.stream.flush()
        self.shown = True

    def close(self) -> None:
        """End the bar's line (if one was drawn)."""
        if self.shown:
            self.stream.write("\n")
            self.stream.flush()


def read_journal(out: pathlib.Path) -> dict[int, dict[str, Any]]:
    """Finished runs in ``out``'s journal, by index (a torn last line is ignored)."""
    path = pathlib.Path(out) / JOURNAL
    rows: dict[int, dict[str, Any]] = {}
    if not path.exists():
        return rows
    for line in path.read_text(encoding="utf-8").splitlines():
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            continue  # a line cut short by a crash: that run runs again
        rows[int(row["index"])] = row
    return rows


def run_study(study: Study, out: str | pathlib.Path, *, workers: int | None = None,
              scheduler: str | None = None, security: Any = None, resume: bool = False,
              retries: int = 2, on_dashboard: Callable[[str], None] | None = None,
              progress: Callable[[int, int, int], None] | None = None) -> StudyOutcome:
    """Run every run of ``study`` not yet in ``out``'s journal; return all rows by index.

    Args:
        study: a loaded study (:func:`~spherobot_drake.studies.load_study`).
        out: output folder (created); the journal and manifest go there.
        workers: local worker processes (default: the CPU count); ignored with ``scheduler``.
        scheduler: address of a running Dask scheduler (default: start a local cluster).
        security: a ``distributed.Security`` for a TLS scheduler (see the README).
        resume: continue a study whose journal is in ``out`` (else that is an error).
        retries: how often a run is rescheduled after its worker died (local cluster; an
            external scheduler uses its own ``distributed.scheduler.allowed-failures``).
        on_dashboard: called with the address of Dask's dashboard once the cluster is up.
        progress: ``progress(done, total, failed)`` after each finished run.

    Raises:
        ValueError: ``out`` holds another study's journal, or this one's without ``resume``;
            ``workers`` < 1.
        ImportError: Dask's ``distributed`` is not installed (the message says how to).
    """
    require_dask()
    if workers is not None and workers < 1:
        raise ValueError(f"workers = {workers!r} is invalid; allowed: an integer >= 1")
    out = pathlib.Path(out)
    runs = study_runs(study)
    done = _prepare_output(out, study, resume)
    todo = [run for run in runs if run.index not in done]
    failed = sum(1 for row in done.values() if row["status"] != "ok")
    if progress is not None:
        progress(len(done), len(runs), failed)
    executed, elapsed, startup, worker_count = 0, 0.0, 0.0, 0
    if todo:
        started = time.perf_counter()
        with _client(workers, scheduler, security, retries) as client:
            if on_dashboard is not None:
                on_dashboard(client.dashboard_link)
            client.run(warm_up)
            worker_count = len(client.scheduler_info()["workers"])
            startup = time.perf_counter() - started
            started = time.perf_counter()
            with open(out / JOURNAL, "a", encoding="utf-8") as journal, \
                    contextlib.closing(_execute(client, study, todo)) as finished:
                for row in finished:
                    journal.write(json.dumps(row, sort_keys=True) + "\n")
                    journal.flush()
                    os.fsync(journal.fileno())
                    done[row["index"]] = row
                    executed += 1
                    failed += row["status"] != "ok"
                    if progress is not None:
                        progress(len(done), len(runs), failed)
            elapsed = time.perf_counter() - started
    rows = [done[run.index] for run in runs]
    return StudyOutcome(rows=rows, executed=executed, skipped=len(runs) - len(todo),
                        elapsed=elapsed, startup=startup, workers=worker_count)


def _prepare_output(out: pathlib.Path, study: Study, resume: bool) -> dict[int, dict]:
    manifest = out / MANIFEST
    if manifest.exists() or (out / JOURNAL).exists():
        try:
            recorded = json.loads(manifest.read_text(encoding="utf-8"))["fingerprint"]
        except (OSError, ValueError, KeyError):
            recorded = None
        if recorded != study.fingerprint:
            raise ValueError(f"output folder {str(out)!r} holds the results of another study "
                             f"(or of an earlier version of {study.name!r}); choose another "
                             "--out")
        if not resume:
            raise ValueError(f"output folder {str(out)!r} holds results of study "
                             f"{study.name!r} already; add --resume to continue it or choose "
                             "another --out")
        return read_journal(out)
    out.mkdir(parents=True, exist_ok=True)
    manifest.write_text(json.dumps({"name": study.name, "fingerprint": study.fingerprint,
                                    "runs": study.count or None}, indent=1) + "\n",
                        encoding="utf-8")
    return {}


@contextlib.contextmanager
def _client(workers: int | None, scheduler: str | None, security: Any,
            retries: int) -> Iterator[Any]:
    import dask
    from distributed import Client, LocalCluster
    if scheduler is not None:
        with Client(scheduler, security=security, set_as_default=False) as client:
            yield client
        return
    count = workers if workers is not None else (os.cpu_count() or 1)
    with dask.config.set({"distributed.scheduler.allowed-failures": retries}):
        cluster = LocalCluster(n_workers=count, threads_per_worker=1, processes=True,
                               host="127.0.0.1",
                               dashboard_address="127.0.0.1:0",
                               silence_logs=logging.ERROR, memory_limit=0)
    try:
        with Client(cluster, set_as_default=False) as client:
            yield client
    finally:
        cluster.close()


def _execute(client: Any, study: Study, todo: list[RunSpec]) -> Iterator[dict[str, Any]]:
    """Submit the runs; yield each finished one's row (completion order)."""
    from distributed import as_completed
    by_key = {}
    base = study.base_yaml  # a few kB per task; each worker parses it once
    for run in todo:
        future = client.submit(execute_run, base, run.settings, study.metrics, study.window,
                               key=f"{study.name}-{study.fingerprint}-run-{run.index}",
                               pure=False)
        by_key[future.key] = (future, run)
    try:
        for future in as_completed([f for f, _ in by_key.values()], loop=client.loop):
            run = by_key[future.key][1]
            try:
                result = future.result()
            except Exception as error:  # noqa: BLE001 - KilledWorker, a cancelled future, ...
                result = _lost(error, study.metrics)
            yield {"index": run.index, "seed": run.seed, "inputs": run.inputs, **result}
            future.release()
    finally:
        client.cancel([f for f, _ in by_key.values()])


def _lost(error: BaseException, metrics: tuple[str, ...]) -> dict[str, Any]:
    from distributed.scheduler import KilledWorker
    status = "lost" if isinstance(error, KilledWorker) else "error"
    reason = (f"its workers died (retried): {error}" if status == "lost"
              else f"{type(error).__name__}: {error}")
    return {"status": status, "reason": " ".join(reason.split()), "wall_time": math.nan,
            "metrics": {name: math.nan for name in metrics}}
