"""A study's results as tidy tables a user loads with pandas (``pd.read_parquet``), beside
``study.json``.

``OUT/scores.parquet``: one row per cell and metric — ``group`` (the group's label,
``TASK`` or ``TASK@CONDITION``), ``task``, ``condition`` (``"nominal"`` under the model's
conditions), ``dataset_seed``, ``training_seed``, ``method``, ``kind``, ``fit`` (``fitted`` or
``reused``), ``metric``, ``value``, ``rows`` (the cell's scored test rows; a subset metric's own
count is its ``*_count`` or ``*_support`` metric) and ``episodes`` (its test episodes). Read from
the cells' records, so it holds every training seed of every cell.

``OUT/intervals.parquet``: one row per group, headline metric and method (``comparison`` =
``"best"``) — its ``kind``, ``value`` (over the group's dataset seeds) with its hierarchical
bootstrap interval ``low``, ``high``; and against the group's best method for that metric
(``reference``): ``difference``, ``difference_low``, ``difference_high`` (at the level of the
Holm step that decides it), ``p`` and ``p_holm`` (Holm's correction over the methods compared
with the best) and ``significant`` as
:func:`~contactbench.evaluation.statistics.hierarchical_bootstrap` decides it (the reference's
own row leaves these empty). Then one row per pair of families (``comparison`` =
``"learned-analytic"``, ``"hybrid-analytic"``, ``"hybrid-learned"``): the best of the first
family (``method``) against the best of the second (``reference``), a single comparison (its
``p_holm`` is its ``p``). On the learning curve (:mod:`~contactbench.study.curve`), each method
against ``analytic`` in the same group (``comparison`` = ``"vs-analytic"``), and in an execution
group (:mod:`~contactbench.study.loop`) each method against the oracle (``"vs-oracle"``); ``train_episodes``
names a row's point of the curve (its size, ``"all"`` for the nominal group of a task that has a
curve, empty elsewhere) and ``trained_on`` whose rows its models are trained on (``nominal``, a
condition's name, or empty: the group's own). Read from the aggregate (:func:`~contactbench.study.aggregate.aggregate`),
so it says exactly what ``study.json`` says.
"""

from __future__ import annotations

import json
from pathlib import Path

from contactbench.files import atomic_write
from contactbench.study.results import StudyResults
from contactbench.study.verdicts import verdicts

__all__ = ["score_table", "interval_table", "write_tables", "SCORES", "INTERVALS", "VERDICTS"]

SCORES, INTERVALS, VERDICTS = "scores.parquet", "intervals.parquet", "verdicts.parquet"
INTERVAL_COLUMNS = ["group", "task", "condition", "metric", "comparison", "method", "kind", "value", "low", "high",
                    "reference", "difference", "difference_low", "difference_high", "p", "p_holm", "significant",
                    "rows", "episodes", "dataset_seeds", "train_episodes", "trained_on"]
NOMINAL = "nominal"


def _episodes(rows_file: Path) -> int:
    import pyarrow.parquet as pq

    return len(set(pq.read_table(rows_file, columns=["episode"]).column("episode").to_pylist()))


def score_table(out: str | Path, conditions: dict[str, str | None] | None = None):
    """Every finished cell's metrics of study folder ``out`` as one tidy frame (see the module
    docstring); ``conditions`` maps a group's label to its condition's name (None: nominal;
    default: the part of the label after ``@``)."""
    import pandas as pd

    out = Path(out)
    rows = []
    for record_file in sorted((out / "cells").glob("*/s*/*.json")):
        cell = json.loads(record_file.read_text("utf-8"))
        group = cell["group"]
        episodes = cell.get("episodes")
        if episodes is None:   # a cell recorded before its record counted them
            episodes = _episodes(record_file.with_suffix(".parquet"))
        condition = (conditions or {}).get(group, group.split("@", 1)[1] if "@" in group else None)
        common = {"group": group, "task": cell["task"], "condition": condition or NOMINAL,
                  "dataset_seed": int(cell["dataset_seed"]), "training_seed": int(cell["training_seed"]),
                  "method": cell["method"], "kind": cell.get("kind", ""), "fit": cell.get("fit", "fitted"),
                  "rows": int(cell["rows"]), "episodes": int(episodes)}
        rows += [{**common, "metric": metric, "value": float(value)} for metric, value in cell["metrics"].items()]
    columns = ["group", "task", "condition", "dataset_seed", "training_seed", "method", "kind", "fit", "metric",
               "value", "rows", "episodes"]
    return pd.DataFrame(rows, columns=columns)


def _trained_on(task: dict) -> str:
    """Whose rows a group's models are trained on: ``nominal`` (the study task's nominal rows: a
    field condition, a transfer, an execution group by default), another condition's name, or
    empty (the group's own rows)."""
    conditions = task.get("conditions", {})
    if conditions.get("trained_on"):
        return str(conditions["trained_on"])
    if conditions.get("field") or conditions.get("transfer") or task.get("loop"):
        return NOMINAL
    return ""


def interval_table(results: StudyResults):
    """The aggregate's intervals and differences to the best as one tidy frame (see the module
    docstring)."""
    import pandas as pd

    rows = []
    nan = float("nan")
    for group, task in results["tasks"].items():
        kinds = task.get("methods", {})
        for metric, boot in task["metrics"].items():
            reference = boot.get("reference", boot.get("best"))
            size = task.get("train_episodes")
            common = {"group": group, "task": task["task"], "condition": task.get("condition") or NOMINAL,
                      "metric": metric, "rows": int(boot.get("rows", 0)), "episodes": int(boot.get("episodes", 0)),
                      "dataset_seeds": int(boot.get("seeds", len(task["dataset_seeds"]))),
                      "train_episodes": "" if size is None else str(size),
                      "trained_on": _trained_on(task)}
            for name, e in boot["methods"].items():
                theirs = name == reference
                rows.append({**common, "comparison": "best", "method": name, "kind": kinds.get(name, ""),
                             "value": e["value"], "low": e["lo"], "high": e["hi"], "reference": reference,
                             "difference": nan if theirs else e["diff"],
                             "difference_low": nan if theirs else e["diff_lo"],
                             "difference_high": nan if theirs else e["diff_hi"],
                             "p": nan if theirs else e["p"], "p_holm": nan if theirs else e["p_holm"],
                             "significant": False if theirs else bool(e["significant"])})
            # the families' bests against each other (one comparison each: its own 95 % interval)
            for pair, d in boot.get("families", {}).get("differences", {}).items():
                e = boot["methods"][d["of"]]
                rows.append({**common, "comparison": pair, "method": d["of"], "kind": kinds.get(d["of"], ""),
                             "value": e["value"], "low": e["lo"], "high": e["hi"], "reference": d["less"],
                             "difference": d["diff"], "difference_low": d["diff_lo"], "difference_high": d["diff_hi"],
                             "p": d["p"], "p_holm": d["p"], "significant": bool(d["significant"])})
            # on the learning curve every method against the analytic one, in an execution group
            # against the oracle: in this group
            against = boot.get("vs_reference")
            for name, e in (against or {}).get("methods", {}).items():
                if name != against["reference"]:
                    rows.append({**common, "comparison": f"vs-{against['reference']}", "method": name,
                                 "kind": kinds.get(name, ""),
                                 "value": e["value"], "low": e["lo"], "high": e["hi"], "reference": against["reference"],
                                 "difference": e["diff"], "difference_low": e["diff_lo"], "difference_high": e["diff_hi"],
                                 "p": e["p"], "p_holm": e["p_holm"], "significant": bool(e["significant"])})
    return pd.DataFrame(rows, columns=INTERVAL_COLUMNS)


def write_tables(out: str | Path, results: StudyResults) -> list[str]:
    """Write ``scores.parquet``, ``intervals.parquet`` and ``verdicts.parquet``
    (:func:`~contactbench.study.verdicts.verdicts` of the intervals) into study folder ``out``
    (atomically) from its cells and their aggregate ``results``; returns their names."""
    out = Path(out)
    conditions = {label: task.get("condition") for label, task in results["tasks"].items()}
    intervals = interval_table(results)
    for name, frame in ((SCORES, score_table(out, conditions)), (INTERVALS, intervals), (VERDICTS, verdicts(intervals))):
        atomic_write(out / name, lambda tmp, frame=frame: frame.to_parquet(tmp, index=False))
    return [SCORES, INTERVALS, VERDICTS]
