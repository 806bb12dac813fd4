"""Studies at scale: parameter grids and Monte Carlo draws over run configs, run on Dask's
distributed scheduler (see the README, "Studies").

``load_study`` reads a study file (:mod:`.spec`), ``run_study`` runs it on a local or remote
Dask cluster and journals every run (:mod:`.runner`), ``write_reports`` writes
``results.csv``, ``summary.md`` and the plots (:mod:`.report`), ``sweep`` does all three.
Studies that ship: :data:`STUDY_NAMES` (``named_study_path``).
"""

from .metric_registry import METRICS, Metric
from .spec import RunSpec, Study, load_study, seed_for_run, study_runs

__all__ = ["METRICS", "Metric", "RunSpec", "Study", "load_study", "seed_for_run", "study_runs"]
