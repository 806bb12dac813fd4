"""The parallel ``spherobot demo`` (``--jobs`` >= 2, Linux): its runs and figures spread over
forked processes, with no threads.

This process forks one worker per long run (for the demo: the circle) as soon as it is called,
runs the shortest run itself (the direction run) and imports matplotlib. Then it forks
``jobs - 1`` figure workers, which start with matplotlib imported and with this process's
results in memory (forked before the circle's run ends, so that no core idles; drawing one
figure first, to share the font and mathtext caches, would save less CPU, about 0.05 s, than
the core would idle). This process and the figure workers take the figures from one shared
list: the longest run's first, each scenario's slowest figure first, each process the next
one whose run is done. A run worker hands its result (or its exception) over in a pickle
file in a private temporary folder and then sets its run's flag in shared memory.

No thread is started, so every fork happens in a single-threaded process (Python 3.12 warns
about forking a multi-threaded one; OpenBLAS stops its thread at a fork, and restarts it only
for a large product). The processes share a few bytes of memory (``RawArray``) and a lock (a
semaphore), read the run files, and each figure worker reports its figures' outcomes through a
pipe. Errors are raised in the serial path's order: the runs' in scenario order, then the
figures' in the order the serial path draws them; a worker that died is reported as such.
"""

from __future__ import annotations

import multiprocessing
import os
import pathlib
import pickle
import tempfile
import time
from collections.abc import Callable, Sequence
from multiprocessing.connection import wait as wait_for
from typing import Any

from .cli_output import RunFailed

__all__ = ["run_in_workers"]

PENDING, READY, FAILED = 0, 1, 2  # a run's state in shared memory

#: [s] between two looks at the shared state while waiting for a run to finish
POLL_PERIOD = 0.002


def run_in_workers(configs: dict[str, Any], jobs: int, *, run: Callable[..., Any],
                   draw: Callable[[Any, str, str], None], stems: Sequence[str],
                   slowest_stem: str | None = None) -> dict[str, Any]:
    """Run every config (``run(config, progress=False)``) and draw every (run, stem) figure
    (``draw(result, name, stem)``) over this process and ``jobs - 1`` forked figure workers,
    with the longer runs in forked run workers.

    Returns:
        The results by name, in the order of ``configs``.

    Raises:
        The first run's exception in ``configs`` order, else the first figure's in the serial
        order (``configs``, then ``stems``); RunFailed when a worker died.
    """
    order = sorted(configs, key=lambda name: -configs[name].scenario.duration)
    away = order[:max(0, min(jobs - 1, len(order) - 1))]  # the longest runs, one per worker
    priority = sorted(stems, key=lambda stem: stem != slowest_stem)
    with tempfile.TemporaryDirectory(prefix="spherobot-demo-") as folder:
        demo = _Demo(configs, [(name, stem) for name in order for stem in priority],
                     pathlib.Path(folder), run, draw)
        try:
            demo.start_runs(away)
            demo.run_here([name for name in configs if name not in away])
            demo.draw_figures(jobs - 1)
            demo.finish()
        finally:
            demo.stop()
    demo.raise_errors(stems)
    return {name: demo.results[name] for name in configs}


class _Demo:
    """The parent's side: the workers, the shared board, the outcomes."""

    def __init__(self, configs: dict[str, Any], tasks: list[tuple[str, str]],
                 folder: pathlib.Path, run: Callable[..., Any],
                 draw: Callable[[Any, str, str], None]):
        self.configs, self.folder, self.run, self.draw = configs, folder, run, draw
        self.fork = multiprocessing.get_context("fork")
        self.board = _Board(self.fork, list(configs), tasks)
        self.runners: dict[str, Any] = {}
        self.drawers: list[tuple[Any, Any]] = []  # (process, connection)
        self.results: dict[str, Any] = {}
        self.run_errors: dict[str, BaseException] = {}
        self.figure_errors: dict[tuple[str, str], BaseException] = {}
        self.died: list[str] = []

    def start_runs(self, names: list[str]) -> None:
        for name in names:
            process = self.fork.Process(
                target=_run_worker, daemon=True, name=f"spherobot demo: {name}",
                args=(self.board, name, self.configs[name], self.run, self.folder / name))
            process.start()
            self.runners[name] = process

    def run_here(self, names: list[str]) -> None:
        for name in names:
            try:
                self.results[name] = self.run(self.configs[name], progress=False)
                self.board.set_run(name, READY)
            except Exception as error:
                self.run_errors[name] = error
                self.board.set_run(name, FAILED)

    def draw_figures(self, workers: int) -> None:
        """Draw the figures here and in ``workers`` figure workers, forked now (matplotlib
        imported, this process's runs done)."""
        from .plotting import import_matplotlib
        if self.run_errors:
            return  # the serial path stops at a failed run: no figure at all
        import_matplotlib()
        self._fork_drawers(workers)
        while (index := self._next_task()) is not None:
            self._draw_here(index)

    def _fork_drawers(self, workers: int) -> None:
        for k in range(workers):
            mine, theirs = self.fork.Pipe(duplex=False)
            process = self.fork.Process(
                target=_figure_worker, daemon=True, name=f"spherobot demo: figures {k + 1}",
                args=(self.board, dict(self.results), self.folder, self.draw, theirs))
            process.start()
            theirs.close()
            self.drawers.append((process, mine))

    def _next_task(self) -> int | None:
        while not self.board.abort.value:
            index = self.board.claim()
            if index != _WAIT:
                return index
            self._check_runners()
            time.sleep(POLL_PERIOD)
        return None

    def _check_runners(self) -> None:
        """A run worker gone with its run still pending died: its run failed."""
        for name, process in self.runners.items():
            # the state after the exit: a worker sets it before it exits
            if process.exitcode is not None and self.board.run_state(name) == PENDING:
                self.died.append(f"the {name} run's worker, exit code {process.exitcode}")
                self.run_errors[name] = _died(self.died[-1])
                self.board.set_run(name, FAILED)
            if self.board.run_state(name) == FAILED:
                self.board.abort.value = 1  # no more figures: the serial path has none

    def _draw_here(self, index: int) -> None:
        name, stem = self.board.tasks[index]
        try:
            self.draw(self._result(name), name, stem)
        except Exception as error:
            self.figure_errors[(name, stem)] = error

    def _result(self, name: str) -> Any:
        if name not in self.results:
            ok, value = _load(self.folder / name)
            if not ok:
                raise value
            self.results[name] = value
        return self.results[name]

    def finish(self) -> None:
        """Wait for the figure workers and the runs; collect what they report."""
        for process, connection in self.drawers:
            while True:
                wait_for([connection, process.sentinel])
                if connection.poll():
                    try:
                        index, error = connection.recv()
                    except EOFError:  # it has closed its end: all its reports are read
                        break
                    if error is not None:
                        self.figure_errors[self.board.tasks[index]] = error
                elif process.exitcode is not None:
                    break
            process.join()
            if process.exitcode != 0:
                self.died.append(f"{process.name}, exit code {process.exitcode}")
        for name in self.configs:
            if self._run_error_decided():
                return  # stop() ends the runs still going: their outcome would not be raised
            process = self.runners.get(name)
            if process is None:
                continue
            process.join()
            self._check_runners()
            if name not in self.run_errors:
                ok, value = _load(self.folder / name)
                if ok:
                    self.results[name] = value
                else:
                    self.run_errors[name] = value

    def _run_error_decided(self) -> bool:
        """Whether the error to raise is known: a run failed and every run before it in
        ``configs`` order is done."""
        for name in self.configs:
            if name in self.run_errors:
                return True
            if self.board.run_state(name) == PENDING:
                return False
        return False

    def stop(self) -> None:
        """End every worker still running (after an error here) and reap them all."""
        self.board.abort.value = 1
        processes = [*self.runners.values(), *(process for process, _ in self.drawers)]
        for process in processes:
            if process.is_alive():
                process.terminate()
        for process in processes:
            process.join()
        for _, connection in self.drawers:
            connection.close()

    def raise_errors(self, stems: Sequence[str]) -> None:
        for name in self.configs:
            if name in self.run_errors:
                raise self.run_errors[name]
        serial = sorted(self.figure_errors, key=lambda task: (list(self.configs).index(task[0]),
                                                              list(stems).index(task[1])))
        if serial:
            raise self.figure_errors[serial[0]]
        if self.died:
            raise _died(self.died[0])


_WAIT = -1  # Board.claim: no task ready yet, but some wait for a run


class _Board:
    """What the processes share: each run's state and each figure task's claim."""

    def __init__(self, fork, runs: list[str], tasks: list[tuple[str, str]]):
        self.runs, self.tasks = runs, tasks
        self.lock = fork.Lock()
        self.states = fork.RawArray("b", len(runs))
        self.claimed = fork.RawArray("b", len(tasks))
        self.abort = fork.RawValue("b", 0)

    def run_state(self, name: str) -> int:
        return self.states[self.runs.index(name)]

    def set_run(self, name: str, state: int) -> None:
        self.states[self.runs.index(name)] = state

    def claim(self) -> int | None:
        """Claim the first unclaimed task whose run is done and return its index; _WAIT when
        the unclaimed ones wait for a run, None when none is left (or their runs failed)."""
        with self.lock:
            waiting = False
            for index, (name, _) in enumerate(self.tasks):
                if self.claimed[index]:
                    continue
                state = self.run_state(name)
                if state == READY:
                    self.claimed[index] = 1
                    return index
                waiting = waiting or state == PENDING
            return _WAIT if waiting else None


def _run_worker(board: _Board, name: str, config: Any, run: Callable[..., Any],
                path: pathlib.Path) -> None:
    """A run worker: run ``config``, write the outcome to ``path``, flag the run done."""
    try:
        outcome = (True, run(config, progress=False))
        state = READY
    except Exception as error:
        outcome, state = (False, error), FAILED
    _dump(outcome, path)
    board.set_run(name, state)


def _figure_worker(board: _Board, results: dict[str, Any], folder: pathlib.Path,
                   draw: Callable[[Any, str, str], None], connection) -> None:
    """A figure worker: draw the board's figures until none is left; report each one's
    outcome (its index and None or the exception) through ``connection``."""
    while not board.abort.value:
        index = board.claim()
        if index is None:
            break
        if index == _WAIT:
            time.sleep(POLL_PERIOD)
            continue
        name, stem = board.tasks[index]
        try:
            if name not in results:
                ok, results[name] = _load(folder / name)
                if not ok:
                    raise results.pop(name)
            draw(results[name], name, stem)
            error = None
        except Exception as failure:
            error = _picklable(failure)
        connection.send((index, error))
    connection.close()


def _dump(outcome: tuple[bool, Any], path: pathlib.Path) -> None:
    ok, value = outcome
    if not ok:
        value = _picklable(value)
    partial = path.with_suffix(".partial")
    with open(partial, "wb") as file:
        pickle.dump((ok, value), file, protocol=pickle.HIGHEST_PROTOCOL)
    os.replace(partial, path)  # whole, or not there


def _load(path: pathlib.Path) -> tuple[bool, Any]:
    with open(path, "rb") as file:
        return pickle.load(file)


def _picklable(error: BaseException) -> BaseException:
    """``error`` if it survives pickling, else a RunFailed with its type and message."""
    try:
        pickle.loads(pickle.dumps(error))
        return error
    except Exception:
        return RunFailed(f"{type(error).__name__}: {error}")


def _died(what: str) -> RunFailed:
    return RunFailed(f"a demo worker process died ({what}); run with --jobs 1 to see it fail "
                     "in this process")
