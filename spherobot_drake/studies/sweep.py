"""``sweep``: load a study (a file or a shipped name), run it on Dask, write its reports.

The Python face of ``spherobot sweep STUDY.yaml [--workers N] [--scheduler ADDRESS]
[--out DIR] [--resume]``.
"""

from __future__ import annotations

import dataclasses
import pathlib
from collections.abc import Callable
from typing import Any

from .report import write_reports
from .runner import StudyOutcome, run_study
from .spec import Study, load_study

__all__ = ["sweep", "SweepResult", "STUDY_NAMES", "named_study_path", "resolve_study",
           "DEFAULT_STUDY_OUT"]

LIBRARY = pathlib.Path(__file__).with_name("library")
#: Studies that ship with the package (``spherobot sweep NAME``).
STUDY_NAMES = tuple(sorted(p.stem for p in LIBRARY.glob("*.yaml")))
DEFAULT_STUDY_OUT = pathlib.Path("spherobot_output") / "studies"


def named_study_path(name: str) -> pathlib.Path:
    """The file of a shipped study (``ValueError`` lists the names)."""
    if name not in STUDY_NAMES:
        raise ValueError(f"unknown study {name!r}; shipped studies: {', '.join(STUDY_NAMES)} "
                         "(or give a STUDY.yaml file)")
    return LIBRARY / f"{name}.yaml"


def resolve_study(study: str | pathlib.Path | Study) -> Study:
    """A :class:`Study` from itself, a shipped name or a file path."""
    if isinstance(study, Study):
        return study
    path = pathlib.Path(study)
    if isinstance(study, str) and study in STUDY_NAMES and not path.exists():
        path = named_study_path(study)
    elif not path.exists() and path.suffix not in (".yaml", ".yml"):
        named_study_path(str(study))  # raises with the list of names
    return load_study(path)


@dataclasses.dataclass
class SweepResult:
    """A finished sweep: the ``study``, the runner's ``outcome`` and the ``files`` written."""

    study: Study
    outcome: StudyOutcome
    files: list[pathlib.Path]
    out: pathlib.Path


def sweep(study: str | pathlib.Path | Study, *, out: str | pathlib.Path | None = None,
          workers: int | None = None, scheduler: str | None = None, security: Any = None,
          resume: bool = False, retries: int = 2,
          on_dashboard: Callable[[str], None] | None = None,
          plots: bool = True,
          progress: Callable[[int, int, int], None] | None = None) -> SweepResult:
    """Run a study and write ``results.csv``, ``summary.md`` and its plots.

    Args:
        study: a :class:`Study`, the name of a shipped study (:data:`STUDY_NAMES`) or a
            study file.
        out: output folder (default ``spherobot_output/studies/<name>``); the journal
            ``runs.jsonl`` there makes ``resume`` possible.
        workers, scheduler, security, resume, retries, on_dashboard, progress: see
            :func:`~spherobot_drake.studies.runner.run_study`.
        plots: write the figures too.

    Raises:
        ValueError: a bad study (the message names the key), or an output folder that holds
            another study's results.
        ImportError: Dask's ``distributed`` is not installed.
    """
    study = resolve_study(study)
    out = pathlib.Path(out) if out is not None else DEFAULT_STUDY_OUT / study.name
    outcome = run_study(study, out, workers=workers, scheduler=scheduler, security=security,
                        resume=resume, retries=retries, on_dashboard=on_dashboard,
                        progress=progress)
    files = write_reports(study, outcome.rows, out, plots=plots)
    return SweepResult(study=study, outcome=outcome, files=files, out=out)
