"""Counting instructions under ``valgrind --tool=callgrind`` for the benchmarks
(``evaluation_cost.py``, ``crossings.py``): a script runs a child of itself under callgrind
with the instrumentation off, and the child switches it on around the part it measures."""

from __future__ import annotations

import contextlib
import os
import pathlib
import re
import shutil
import subprocess
import sys

__all__ = ["instrumented", "callgrind_instructions"]


@contextlib.contextmanager
def instrumented():
    """In a process run by :func:`callgrind_instructions`: callgrind's instrumentation on
    for the ``with`` block only."""
    control = ["callgrind_control", "-i"]
    subprocess.run([*control, "on", str(os.getpid())], check=True, capture_output=True)
    try:
        yield
    finally:
        subprocess.run([*control, "off", str(os.getpid())], check=True, capture_output=True)


def callgrind_instructions(script: str, arguments: list[str], flag: str
                           ) -> tuple[int | None, str]:
    """``(instructions, stdout)`` of ``python script *arguments`` under ``valgrind
    --tool=callgrind`` with the instrumentation off at the start (the script counts the
    part it wraps in :func:`instrumented`), ``flag`` set in its environment; ``(None, "")``
    without valgrind."""
    if shutil.which("valgrind") is None or shutil.which("callgrind_control") is None:
        return None, ""
    tag = "_".join(arguments).replace(" ", "_").replace("/", "_")
    out = pathlib.Path(f"/tmp/{pathlib.Path(script).stem}.{os.getpid()}.{tag}.callgrind")
    completed = subprocess.run(
        ["valgrind", "--tool=callgrind", "--instr-atstart=no", f"--callgrind-out-file={out}",
         sys.executable, script, *arguments],
        capture_output=True, text=True, env={**os.environ, flag: "1"}, check=True)
    out.unlink(missing_ok=True)
    match = re.search(r"Collected : (\d+)", completed.stderr)
    return (int(match.group(1)) if match else None), completed.stdout
