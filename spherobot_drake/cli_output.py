"""Output of the ``spherobot`` commands: the error types, staged output folders, CSV and
``.npz`` writers and the progress bar (``cli.py`` re-exports the public names)."""

from __future__ import annotations

import contextlib
import math
import os
import pathlib
import re
import shutil
import sys
import tempfile
import time
from collections.abc import Iterator
from typing import IO

import numpy as np

__all__ = ["BadInput", "RunFailed", "DEFAULT_OUT", "staged_output", "check_output_dir",
           "file_stem", "signal_columns", "write_csv", "NPZ_ARRAYS", "write_npz", "ProgressBar"]

#: Default root of the output folders (``spherobot_output/<scenario>`` etc.).
DEFAULT_OUT = pathlib.Path("spherobot_output")


class BadInput(ValueError):
    """Invalid command-line input (exit code 2)."""


class RunFailed(RuntimeError):
    """A run that did not finish (exit code 1)."""


# ---------------------------------------------------------------------------------------------
# Output helpers


@contextlib.contextmanager
def staged_output(out: pathlib.Path) -> Iterator[pathlib.Path]:
    """Yield an empty staging folder inside ``out``; on success move its files into ``out``.

    Each file lands with ``os.replace`` (atomic on one file system), so a reader never sees a
    half-written file, and nothing at all is written when the block raises.
    """
    check_output_dir(out)
    out.mkdir(parents=True, exist_ok=True)
    stage = pathlib.Path(tempfile.mkdtemp(prefix=".spherobot-staging-", dir=out))
    try:
        yield stage
        for path in sorted(stage.iterdir()):
            target = out / path.name
            if path.is_dir() and target.is_dir():  # a sub-folder replaces the old one whole
                shutil.rmtree(target)
            os.replace(path, target)
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def check_output_dir(out: pathlib.Path) -> None:
    """Raise :class:`BadInput` when ``out`` (or its first existing parent) is not a writable
    folder."""
    for parent in (out, *out.parents):
        if parent.exists():
            if not parent.is_dir():
                raise BadInput(f"output folder {str(out)!r}: {str(parent)!r} is not a folder")
            if not os.access(parent, os.W_OK):
                raise BadInput(f"output folder {str(out)!r}: {str(parent)!r} is not writable")
            return


def file_stem(name: str) -> str:
    """``name`` as a safe file-name stem (``run`` when nothing is left)."""
    return re.sub(r"[^\w.-]+", "_", name).strip("._") or "run"


def signal_columns(result) -> list[tuple[str, np.ndarray]]:
    """The logged signals as ``(header with unit, values (N,))`` columns, for CSV."""
    from . import signals
    reference = np.column_stack([result.p_ref, result.v_ref, result.a_ref])
    groups = [
        (signals.TIME.column_labels, result.t[:, None]),
        (signals.GAMMA.column_labels, result.gamma),
        (signals.GAMMA_DOT.column_labels, result.gamma_dot),
        (signals.TILT.column_labels, result.beta),
        (signals.ACCELERATION_DESIRED.column_labels, result.acceleration_desired),
        (signals.ALPHA_DESIRED.column_labels, result.alpha_desired),
        (signals.ACTUATION.column_labels, result.torque),
        (signals.REFERENCE.column_labels, reference),
        (tuple(f"state.{label}" for label in signals.STATE.column_labels), result.state),
    ]
    if getattr(result, "slip_velocity", None) is not None:  # the contact plant
        groups += [(signals.SLIP_VELOCITY.column_labels, result.slip_velocity),
                   (signals.NORMAL_FORCE.column_labels, result.normal_force[:, None])]
    return [(name, values[:, i]) for names, values in groups for i, name in enumerate(names)]


def write_csv(result, path: pathlib.Path) -> None:
    """All logged signals, one row per sample; the header names each column and its unit."""
    columns = signal_columns(result)
    data = np.column_stack([values for _, values in columns])
    header = ",".join(name for name, _ in columns)
    np.savetxt(path, data, delimiter=",", header=header, comments="", fmt="%.10g")


#: Arrays of a SimulationResult saved in the ``.npz``.
NPZ_ARRAYS = ("t", "state", "gamma", "gamma_dot", "beta", "acceleration_desired",
              "alpha_desired", "torque", "p_ref", "v_ref", "a_ref")


def write_npz(result, path: pathlib.Path) -> None:
    """The arrays of :data:`NPZ_ARRAYS` (SI units, as in ``SimulationResult``) and
    ``scenario``, ``completed``, ``message``."""
    with open(path, "wb") as stream:
        np.savez_compressed(stream, **{k: getattr(result, k) for k in NPZ_ARRAYS},
                            scenario=np.array(result.scenario), completed=result.completed,
                            message=np.array(result.message))


# ---------------------------------------------------------------------------------------------
# Progress bar


class ProgressBar:
    """``progress(t, total)`` callback that draws simulated time out of total on a stream.

    Nothing is drawn until the run has taken ``delay`` seconds of wall time, and only on a
    terminal unless ``enabled`` says otherwise; redraws at most every ``interval`` seconds.
    """

    def __init__(self, label: str, *, stream: IO[str] | None = None, delay: float = 1.0,
                 interval: float = 0.1, width: int = 30, enabled: bool | None = None,
                 clock=time.monotonic) -> None:
        self.label, self.stream = label, stream if stream is not None else sys.stderr
        self.delay, self.interval, self.width, self.clock = delay, interval, width, clock
        isatty = getattr(self.stream, "isatty", lambda: False)
        self.enabled = isatty() if enabled is None else enabled
        self.start = clock()
        self.last_draw = -math.inf
        self.shown = False
        self.fraction = 0.0

    def __call__(self, t: float, total: float) -> None:
        now = self.clock()
        self.fraction = min(max(t / total, 0.0), 1.0) if total > 0 else 1.0
        if not self.enabled or now - self.start < self.delay:
            return
        if now - self.last_draw < self.interval and self.fraction < 1.0:
            return
        self.last_draw, self.shown = now, True
        filled = round(self.width * self.fraction)
        bar = "#" * filled + "-" * (self.width - filled)
        self.stream.write(f"\r{self.label} [{bar}] {t:6.1f}/{total:.1f} s sim, "
                          f"{now - self.start:5.1f} s wall")
        self.stream.flush()

    def close(self) -> None:
        """End the bar's line (if one was drawn)."""
        if self.shown:
            self.stream.write("\n")
            self.stream.flush()

