"""Studies at scale: parameter grids and Monte Carlo draws over run configs, run on Dask's
distributed scheduler (README, "Studies").

``load_study`` reads a study file (:mod:`.spec`), ``run_study`` runs it on a local or remote
Dask cluster and journals every run (:mod:`.runner`), ``write_reports`` writes
``results.csv``, ``summary.md`` and the plots (:mod:`.report`); ``sweep`` does all three.
The shipped studies are :data:`STUDY_NAMES`. Importing this package does not import Dask.
"""

from .metric_registry import METRICS, Metric
from .report import write_reports
from .runner import StudyOutcome, run_study
from .spec import RunSpec, Study, load_study, seed_for_run, study_runs
from .sweep import STUDY_NAMES, SweepResult, named_study_path, sweep

__all__ = ["METRICS", "Metric", "RunSpec", "Study", "load_study", "seed_for_run", "study_runs",
           "run_study", "StudyOutcome", "write_reports", "sweep", "SweepResult", "STUDY_NAMES",
           "named_study_path"]
