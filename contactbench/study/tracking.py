"""A study's MLflow runs: one per finished cell, nested under the study's run.

A cell's run is made from its files (its record and its predictions) after the cell is finished,
in the study's own process; ``OUT/mlflow-logged-cells`` lists the cells logged, so that a study
killed between a worker's cell and its logging logs it on its next run (:func:`log_unlogged`).
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np

from contactbench.extras import require
from contactbench.study.config import StudyConfig, cell_file, cell_name

__all__ = ["log_cell", "log_unlogged"]


def _logged_file(out: Path) -> Path:
    return out / "mlflow-logged-cells"


def log_cell(out: Path, record_file: Path) -> None:
    """The MLflow run of a finished cell (nested under the study's run), from its files; the
    cell is then listed in ``OUT/mlflow-logged-cells``."""
    mlflow = require("mlflow")

    r = json.loads(record_file.read_text("utf-8"))
    with mlflow.start_run(run_name=f"{r['group']} s{r['dataset_seed']} {cell_name(r['method'], r['training_seed'])}",
                          nested=True), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        mlflow.log_params({"task": r["task"], "group": r["group"], "dataset_seed": r["dataset_seed"],
                           "method": r["method"], "training_seed": r["training_seed"],
                           "content_hash": r["content_hash"], "conditions": json.dumps(r.get("conditions", {})),
                           "trained_on": r.get("trained_on", r["task"])})
        mlflow.log_metrics({k: float(v) for k, v in r["metrics"].items() if np.isfinite(v)})
        mlflow.log_artifact(str(record_file.with_suffix(".parquet")), artifact_path="predictions")
    with open(_logged_file(out), "a", encoding="utf-8") as f:
        f.write(str(record_file.relative_to(out)) + "\n")


def log_unlogged(out: Path, config: StudyConfig) -> None:
    """Log the finished cells that no MLflow run holds yet (a run killed between a worker's
    cell and its logging; studies from before the list are taken as logged)."""
    listed = _logged_file(out)
    finished = [cell_file(out, *c) for c in config.cells() if cell_file(out, *c).exists()]
    if not listed.exists():
        listed.write_text("".join(str(p.relative_to(out)) + "\n" for p in finished), encoding="utf-8")
        return
    logged = set(listed.read_text("utf-8").split())
    for p in finished:
        if str(p.relative_to(out)) not in logged:
            log_cell(out, p)
