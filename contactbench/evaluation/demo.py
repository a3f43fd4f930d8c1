"""``contactbench demo``: the whole comparison on a small dataset, in a few minutes.

Sizes (fixed, so that every run on every machine does the same work):

* dataset: ``EPISODES`` episodes of the paper's task at ``RATE`` Hz, seed ``SEED``, rigid
  deviations (about 12 test episodes and about a thousand hard-ambiguity test rows);
* out-of-distribution: ``OOD_EPISODES`` episodes with ``deviations="per-vertex"`` (the
  paper's worst case), seed ``SEED + 1``;
* learned methods: ``SETTINGS`` (the SVM's training cap, epochs, sizes);
* data-efficiency points: ``EFFICIENCY`` shares of the training episodes.

Everything goes to ``--out`` (default ``./contactbench-demo``): the datasets, the report,
and the MLflow store ``DIR/mlflow.db`` with artifacts in ``DIR/mlartifacts``.
"""

from __future__ import annotations

import time
from pathlib import Path

from contactbench.evaluation.compare import Comparison, compare
from contactbench.evaluation.methods import Settings, left_out_text, runnable
from contactbench.evaluation.report import terminal_table
from contactbench.datasets import generate
from contactbench.outputs import claim_folder
from contactbench.workers import default_workers

__all__ = ["run_demo", "EPISODES", "OOD_EPISODES", "RATE", "SEED", "SETTINGS", "EFFICIENCY"]

EPISODES = 80
OOD_EPISODES = 24
RATE = 50.0
SEED = 0
SETTINGS = Settings(svm_max_train=3000, hgb_max_iter=150, mlp_hidden=(128, 128), mlp_epochs=40,
                    gru_window=8, gru_hidden=48, gru_epochs=15, seed=SEED)
EFFICIENCY = (0.1, 0.3, 1.0)
NOTE = ("A small demo: one dataset of 80 episodes (about 12 test episodes). Its numbers show that everything runs; "
        "they do not rank the methods — the seeded study does (benchmarks/results/study/RESULTS.md).")


def run_demo(out: str | Path = "contactbench-demo", *, workers: int | None = None, overwrite: bool = False,
             log=print) -> Comparison:
    """Generate, compare, report and log (see the module docstring); returns the Comparison.

    ``out`` is a new or empty folder, or an earlier demo's, whose datasets are reused; its report
    is replaced only with ``overwrite`` (the write rule of :mod:`contactbench.outputs`).
    """
    out = Path(out)
    # both claims before any work: a folder of the user's, or an earlier report without
    # --overwrite, is refused before a dataset is generated
    folder = claim_folder(out, "demo", resume=True)
    claim_folder(out / "report", "compare", overwrite=overwrite, staged=True)
    with folder:
        comparison = _run(out, workers or default_workers(), overwrite, log)
    return comparison


def _run(out: Path, workers: int, overwrite: bool, log) -> Comparison:
    phases = {}
    t0 = time.perf_counter()
    data = generate(out / "data", EPISODES, SEED, workers=workers, rate=RATE, progress=False)
    ood = generate(out / "data-ood", OOD_EPISODES, SEED + 1, workers=workers, rate=RATE, deviations="per-vertex",
                   progress=False)
    phases["generate"] = time.perf_counter() - t0
    log(f"[generate] {EPISODES} + {OOD_EPISODES} episodes ({len(data.frame)} + {len(ood.frame)} samples, "
        f"{workers} workers): {phases['generate']:.1f} s")
    log(f"[settings] {SETTINGS.as_params()} (compare's defaults: {Settings().as_params()}; "
        "compare --settings FILE takes either)")
    names, left_out = runnable(None)
    note = NOTE
    if left_out:   # the methods it can: the others are said, with the extra each needs
        log(f"[methods] left out, their packages not installed: {left_out_text(left_out)}")
        note += f" Left out, their packages not installed here: {left_out_text(left_out)}."
    t0 = time.perf_counter()
    comparison = compare(data.path, ood=ood.path, methods=names, out=out / "report", store_folder=out,
                         settings=SETTINGS, efficiency=EFFICIENCY, experiment="contactbench-demo", note=note,
                         overwrite=overwrite, log=log)
    phases["compare"] = time.perf_counter() - t0
    log(f"[compare] train, score, report and log: {phases['compare']:.1f} s")
    log("")
    log(terminal_table(comparison.results))
    log("")
    log(note)
    log(f"report: {comparison.report.resolve()}")
    log(f"MLflow: mlflow ui --backend-store-uri {comparison.tracking_uri}")
    log(f"total: {sum(phases.values()):.1f} s")
    return comparison
