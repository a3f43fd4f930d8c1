"""The seeded study (docs/architecture.md §7): many dataset seeds, training seeds and conditions,
each cell's rows on disk, and paired statistics over them.

Modules, one job each: ``config`` (what a study runs, where its cells live), ``run`` (cells,
resume, workers, MLflow, the outputs), ``aggregate`` (results from the cells' rows), ``report``
(``study.md``), ``tables`` and ``verdicts`` (the tidy tables and the claims), ``page`` (``RESULTS.md``), ``figures``, ``tuning`` (the validation search) and
``transfer`` (scoring on another task).
"""

from contactbench.study.aggregate import HEADLINE_METRICS, aggregate, score_rows
from contactbench.study.config import StudyConfig, study_settings
from contactbench.study.report import render_markdown
from contactbench.study.outputs import copy_results, report_study
from contactbench.study.run import cell_rows, run_study

__all__ = ["StudyConfig", "study_settings", "run_study", "report_study", "aggregate", "score_rows", "copy_results",
           "cell_rows", "render_markdown", "HEADLINE_METRICS"]
