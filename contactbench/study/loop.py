"""The loop as study groups: every method deployed in executions of a plan, beside the oracle.

A condition with ``execute = PLAN.json`` (:class:`~contactbench.study.config.StudyConfig`) is a
group of executions. Its cell (dataset seed, method, training seed) takes the method's fit on the
study task's nominal rows of that seed (or on ``trained_on``'s: executed or mixed data) — the fit
of the open-loop cells, loaded from the study's fits (:mod:`~contactbench.study.fits`), not made
again — and runs the plan with it (:func:`~contactbench.execution.policy.execute_episodes`) on
``execute_episodes`` episodes of seed :data:`~contactbench.study.config.EXECUTION_SEED_BASE` +
the dataset seed: the same episodes for every method of the seed, the oracle's (the true state
identifies: the upper bound) included, so that every difference is paired by episode. The cell
leaves ``<method>-t<seed>.parquet`` (one row per control period in the workspace: the truth, the
identification, ``right``, and the reference analytic classifier's ``hard`` and ``defeating``
flags), ``<method>-t<seed>.episodes.parquet`` (one row per episode:
:data:`~contactbench.execution.policy.EPISODE_FIELDS`) and its record.

:func:`loop_group` aggregates a group as :func:`~contactbench.study.aggregate.aggregate` does the
open-loop ones, on the metrics of :data:`LOOP_METRICS` — ``success`` (the share of episodes that
reach and hold the goal), ``loop_accuracy`` (the share of control periods whose state is
identified right, of those whose truth is a catalogue state) and ``loop_hard_ambiguity_accuracy``
(the same on the periods the analytic candidates leave ambiguous): each method's value with its
hierarchical interval (dataset seeds, episodes, training seeds) and its difference to the best
method, the oracle left out; and every method against the oracle (``vs_reference``, the
intervals table's ``vs-oracle`` rows).
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from contactbench.evaluation.scoring import Setup, scored_rows
from contactbench.evaluation.methods import method
from contactbench.evaluation.statistics import episode_sums, hierarchical_bootstrap
from contactbench.execution.loop import scored_frame
from contactbench.execution.plan import Plan
from contactbench.execution.policy import execute_episodes
from contactbench.files import atomic_write, write_json
from contactbench.study.config import EXECUTION_SEED_BASE, ORACLE, StudyConfig, cell_file

__all__ = ["execute_cell", "loop_group", "LOOP_METRICS", "EPISODES_SUFFIX", "kind_of"]

LOOP_METRICS = ("success", "loop_accuracy", "loop_hard_ambiguity_accuracy")
EPISODES_SUFFIX = ".episodes.parquet"


def kind_of(name: str) -> str:
    """A method's family, ``bound`` for the oracle."""
    return "bound" if name == ORACLE else method(name).kind


def _write(frame, path: Path) -> None:
    atomic_write(path, lambda tmp: frame.to_parquet(tmp, index=False))


def execute_cell(plan: Plan, setup: Setup, label: str, seed: int, method_name: str, training_seed: int, out: Path,
                 model, train_seconds: float, fit: str, episodes: int, record: dict) -> Path:
    """Execute ``plan`` with ``model`` (None for the oracle) on ``episodes`` episodes of seed
    ``EXECUTION_SEED_BASE + seed``; write the cell's files (see the module docstring; its record
    last: ``record`` holds the caller's facts of the cell) and return its record's path."""
    import pandas as pd

    record_file = cell_file(out, label, seed, method_name, training_seed)
    t0 = time.perf_counter()
    records, periods = execute_episodes(plan, method_name, range(int(episodes)), EXECUTION_SEED_BASE + int(seed),
                                        model=model)
    seconds = time.perf_counter() - t0
    rows = scored_rows(periods, setup.task)
    frame = scored_frame(rows, periods["identified"].to_numpy(object)[rows.kept], setup)
    frame.insert(1, "period", periods["period"].to_numpy()[rows.kept])
    _write(frame, record_file.with_suffix(".parquet"))
    outcomes = pd.DataFrame(records)
    _write(outcomes, record_file.with_name(record_file.stem + EPISODES_SUFFIX))
    right = frame["right"].to_numpy(bool)
    hard = frame["hard"].to_numpy(bool)
    metrics = {"success": float(outcomes["success"].mean()),
               "loop_accuracy": float(right.mean()) if len(right) else float("nan"),
               "loop_hard_ambiguity_accuracy": float(right[hard].mean()) if hard.any() else float("nan"),
               "time_to_goal": float(outcomes["time_to_goal"].mean()),
               "wrong_periods": float(outcomes["wrong_periods"].sum() / max(outcomes["periods"].sum(), 1)),
               "peak_force": float(outcomes["peak_force"].mean()),
               "train_seconds": float(train_seconds), "execution_seconds": seconds}
    write_json(record_file, {**record, "method": method_name, "kind": kind_of(method_name),
                             "training_seed": training_seed, "fit": fit, "rows": int(len(frame)),
                             "episodes": int(episodes), "execution_seed": EXECUTION_SEED_BASE + int(seed),
                             "metrics": metrics})
    return record_file


def _sums(out: Path, label: str, seed: int, name: str, training_seeds, metric: str, keys: np.ndarray) -> list:
    """Per training seed, the per-episode ``(numerator, denominator)`` of one method's cells of a seed."""
    import pandas as pd

    per = []
    for t in training_seeds:
        f = cell_file(out, label, seed, name, t)
        if not f.exists():
            continue
        if metric == "success":
            e = pd.read_parquet(f.with_name(f.stem + EPISODES_SUFFIX))
            per.append(episode_sums(e["success"].to_numpy(bool), e["episode"].to_numpy(), None, keys))
        else:
            rows = pd.read_parquet(f.with_suffix(".parquet"))
            mask = rows["hard"].to_numpy(bool) if metric == "loop_hard_ambiguity_accuracy" else np.ones(len(rows), bool)
            per.append(episode_sums(rows["right"].to_numpy(bool)[mask], rows["episode"].to_numpy()[mask], None, keys))
    return per


def loop_group(out: Path, config: StudyConfig, label: str, task_name: str, cond: str, dataset_seeds: list,
               task) -> dict | None:
    """An execution group's entry of the results (the shape of an open-loop group's, see the
    module docstring), or None when a method has not finished every dataset seed."""
    names = config.methods_for(cond)
    first = config.training_seeds[0]
    if not all(cell_file(out, label, s, m, first).exists() for m in names for s in dataset_seeds):
        names = [m for m in names if all(cell_file(out, label, s, m, first).exists() for s in dataset_seeds)]
        if ORACLE not in names or len(names) < 2:
            return None
    records = {(m, s): json.loads(cell_file(out, label, s, m, first).read_text("utf-8"))
               for m in names for s in dataset_seeds}
    episodes = config.execute_episodes(cond)
    keys = np.arange(episodes)
    stats = {}
    for metric in LOOP_METRICS:
        sums = {m: [_sums(out, label, s, m, config.training_seeds_for(m, s, cond), metric, keys) for s in dataset_seeds]
                for m in names}
        if not all(d[1].sum() > 0 for per in sums[ORACLE] for d in per) and metric != "success":
            continue           # no period of that kind in some seed's executions
        learners = {m: v for m, v in sums.items() if m != ORACLE}
        stats[metric] = hierarchical_bootstrap(learners, n_boot=config.n_boot, seed=0)
        stats[metric]["rows"] = int(sum(d[1].sum() for per in sums[ORACLE] for d in per))
        stats[metric]["seeds"] = len(dataset_seeds)
        stats[metric]["vs_reference"] = hierarchical_bootstrap(sums, n_boot=config.n_boot, seed=0, reference=ORACLE)
    means = {m: {k: float(np.nanmean([records[(m, s)]["metrics"][k] for s in dataset_seeds]))
                 for k in records[(m, dataset_seeds[0])]["metrics"]} for m in names}
    by_seed = {m: {str(s): records[(m, s)]["metrics"] for s in dataset_seeds} for m in names}
    return {"task": task.name, "methods": {m: kind_of(m) for m in names if m != ORACLE},
            "dataset_seeds": list(dataset_seeds), "condition": cond, "train_episodes": None,
            "conditions": {"execute": Path(config.execute(cond)).name, "execute_episodes": episodes,
                           **({"trained_on": config.trained_on(cond)} if config.trained_on(cond) else {})},
            "datasets": {str(s): {k: records[(names[-1], s)].get(k) for k in ("content_hash", "trained_on_dataset")}
                         for s in dataset_seeds},
            "test_episodes": [episodes] * len(dataset_seeds),
            "test_rows": int(sum(records[(ORACLE, s)]["rows"] for s in dataset_seeds)),
            "metrics": stats, "means": means, "by_seed": by_seed, "training_spread": {}, "reliability": {},
            "confusions": {}, "loop": True}
