"""The study's results from its cells' files (docs/architecture.md §7).

:func:`aggregate` reads the per-row Parquet files back and gives, per task and headline metric,
each method's value over the dataset seeds with its paired, episode-level bootstrap against the
best method (:mod:`~contactbench.evaluation.statistics`), the mean of every metric per dataset
seed, the training-seed spread, the reliability bins and the confusions that remain.
"""

from __future__ import annotations

import json
from itertools import combinations
from pathlib import Path

import numpy as np

from contactbench.evaluation.methods import FAMILIES, method
from contactbench.evaluation.metrics import (expected_calibration_error, hard_ambiguous, prior_defeating,
                                             reliability_bins, separating_metrics, subset_accuracy)
from contactbench.evaluation.statistics import episode_sums, hierarchical_bootstrap
from contactbench.study.config import StudyConfig, cell_file, tuning_files
from contactbench.study.curve import ALL, CURVE_METRICS, REFERENCE
from contactbench.study.loop import loop_group
from contactbench.study.results import StudyResults
from contactbench.task import Task

__all__ = ["aggregate", "score_rows", "tuning_summary", "shift_differences", "HEADLINE_METRICS", "SHIFT_METRICS",
           "PRIOR"]

HEADLINE_METRICS = ("prior_defeating_accuracy", "accuracy", "balanced_accuracy", "hard_ambiguity_accuracy",
                    "hard_ambiguity_balanced", "e5_recall", "e6_recall", "two_contact_recall")

PRIOR = "analytic"   # the method that answers the training prior over the candidates (metrics.prior_defeating)


def _hard_rows(frame) -> np.ndarray:
    """``(N,)`` bool: a cell record's :func:`~contactbench.evaluation.metrics.hard_ambiguous` rows."""
    c = frame["candidates"]
    n_cand = c.str.count(r"\|").to_numpy() + (c.str.len().to_numpy() > 0)
    return hard_ambiguous(n_cand, frame["true"].to_numpy(object))


def score_rows(frame, task: Task, seen, step_ms: float) -> dict[str, float]:
    """Every metric of one cell from its per-row record (what :func:`aggregate` recomputes)."""
    y = frame["true"].to_numpy(object)
    pred = frame["pred"].to_numpy(object)
    hard = _hard_rows(frame)
    multi = [s.name for s in task.states if len(s.contacts) == 2]
    out = {"accuracy": float(np.mean(y == pred)) if len(y) else float("nan")}
    cand = frame["candidates"].to_numpy(object)
    # the reference analytic classifier's soundness on these rows: its candidates hold the truth
    out["analytic_soundness"] = float(np.mean([t in c.split("|") for t, c in zip(y, cand)])) if len(y) else float("nan")
    out.update(separating_metrics(y, pred, frame["episode"].to_numpy(), hard, seen, multi, step_ms))
    # ECE of the top-1 probability (the record keeps it as p1): calibration, from the rows alone
    out["ece"] = expected_calibration_error(frame["p1"].to_numpy(dtype=float), y == pred)
    return out


def _reliability(frames: list, bins: int = 15) -> dict:
    """The reliability diagram of the top-1 probability over a group's test rows (all dataset
    seeds pooled): per equal-width bin, its mean probability, its accuracy and its rows (``count``)."""
    import pandas as pd

    f = pd.concat(frames, ignore_index=True)
    return reliability_bins(f["p1"].to_numpy(dtype=float), f["true"].to_numpy(object) == f["pred"].to_numpy(object), bins)


def _confusions(frames: list, top: int = 5) -> list[list]:
    """A method's most frequent errors over a group's test rows (every dataset seed pooled):
    ``[true, predicted, rows]``, most frequent first — the confusions that remain."""
    import pandas as pd

    f = pd.concat(frames, ignore_index=True)
    wrong = f[f["true"] != f["pred"]]
    counts = wrong.groupby(["true", "pred"]).size().sort_values(ascending=False, kind="stable")
    return [[t, p, int(n)] for (t, p), n in counts.head(top).items()]


def _cells(out: Path, label: str) -> list[dict]:
    """The finished cells' records of one task (its folder)."""
    return [json.loads(p.read_text("utf-8")) for p in sorted((out / "cells" / label).glob("s*/*.json"))]


def aggregate(out: str | Path, config: StudyConfig | None = None) -> StudyResults:
    """The study's results from its cells' files: per task and headline metric, the paired
    hierarchical bootstrap (dataset seeds, then test episodes, then every finished training seed
    of a method on that dataset seed), the mean of every metric over dataset seeds (the first
    training seed of each method), and the spread over training seeds.

    Returns
    -------
    StudyResults
        ``tasks``: task → ``methods`` (name → kind), ``dataset_seeds``, ``test_episodes``
        (per seed), ``test_rows``, ``metrics`` (metric →
        :func:`~contactbench.evaluation.statistics.hierarchical_bootstrap`'s result),
        ``means`` (name → metric → mean over seeds), ``training_spread`` (name → accuracy
        values over training seeds), ``datasets`` (seed → the ``content_hash`` of the dataset
        scored and of the one trained on); and ``config`` (:mod:`~contactbench.study.results`).
    """
    import pandas as pd

    out = Path(out)
    config = config or StudyConfig.from_dict(json.loads((out / "config.json").read_text("utf-8")), out)
    finished = [c for c in config.cells() if cell_file(out, *c).exists()]
    results: StudyResults = {"config": config.to_dict(relative_to=out), "tasks": {},
                     "cells": {"finished": len(finished), "total": len(config.cells())}}
    for label, task_name, cond, dataset_seeds in config.groups():
        dataset_seeds = list(dataset_seeds)
        task = Task.load(config.transfer(cond) or task_name)
        if config.execute(cond) is not None:      # a group of executions: its own metrics (study.loop)
            entry = loop_group(out, config, label, task_name, cond, dataset_seeds, task)
            if entry is not None:
                results["tasks"][label] = entry
            continue
        mine = _cells(out, label)
        first = config.training_seeds[0]
        # each method's record of each dataset seed with the first training seed: the one whose
        # timings, data and training states the group reports
        firsts = {(r["method"], r["dataset_seed"]): r for r in mine if r["training_seed"] == first}
        methods = [m for m in config.methods if all((m, s) in firsts for s in dataset_seeds)]
        if not methods:
            continue
        frames = {(m, s): pd.read_parquet(cell_file(out, label, s, m, first, ".parquet"))
                  for m in methods for s in dataset_seeds}
        # every finished training seed's rows (the same test rows): the intervals' training level
        trained = {(m, s): [frames[(m, s)]] + [
            pd.read_parquet(cell_file(out, label, s, m, t, ".parquet")) for t in config.training_seeds_for(m, s, cond)
            if t != first and cell_file(out, label, s, m, t, ".parquet").exists()]
            for m in methods for s in dataset_seeds}
        ref = {s: frames[(methods[0], s)] for s in dataset_seeds}
        episodes = [ref[s]["episode"].to_numpy() for s in dataset_seeds]
        y = {s: ref[s]["true"].to_numpy(object) for s in dataset_seeds}
        hard = {s: _hard_rows(ref[s]) for s in dataset_seeds}
        multi = [st.name for st in task.states if len(st.contacts) == 2]
        # the training prior's answer over the candidates is the `analytic` method's (its rows); on
        # the learning curve, that of the nominal group (every training episode: the same rows at every size)
        prior_group = label.split("@", 1)[0] if config.train_episodes(cond) else label
        prior = None
        if PRIOR in methods and all(cell_file(out, prior_group, s, PRIOR, first, ".parquet").exists() for s in dataset_seeds):
            prior = {s: pd.read_parquet(cell_file(out, prior_group, s, PRIOR, first, ".parquet"))["pred"].to_numpy(object)
                     for s in dataset_seeds}
        # a point of the learning curve, or its last (the nominal group of a task that has one)
        size = config.train_episodes(cond) or (ALL if cond is None and any(
            config.train_episodes(c) for lab, t, c, _ in config.groups() if t == task_name) else None)
        subsets = {"accuracy": {s: np.ones(len(y[s]), bool) for s in dataset_seeds},
                   "balanced_accuracy": {s: np.ones(len(y[s]), bool) for s in dataset_seeds},
                   "hard_ambiguity_accuracy": hard, "hard_ambiguity_balanced": hard,
                   "e5_recall": {s: y[s] == "E5" for s in dataset_seeds},
                   "e6_recall": {s: y[s] == "E6" for s in dataset_seeds},
                   "two_contact_recall": {s: np.isin(y[s], multi) for s in dataset_seeds}}
        if prior is not None:
            subsets["prior_defeating_accuracy"] = {s: prior_defeating(hard[s], prior[s], y[s]) for s in dataset_seeds}
        index = {st: i for i, st in enumerate(task.state_order)}
        stats = {}
        for metric, rows in subsets.items():
            seeds = [s for s in dataset_seeds if rows[s].any()]
            if not seeds:
                continue
            balanced = metric.endswith("balanced") or metric == "balanced_accuracy"
            ep = {s: episodes[dataset_seeds.index(s)][rows[s]] for s in seeds}
            keys = {s: np.unique(ep[s]) for s in seeds}
            groups = {s: np.array([index[v] for v in y[s][rows[s]]]) if balanced else None for s in seeds}
            sums = {}
            for m in methods:
                per = []
                for s in seeds:
                    models = []
                    for f in trained[(m, s)]:
                        p = f["pred"].to_numpy(object)
                        # any two-contact state is detected by any two-contact estimate; elsewhere the state itself
                        ok = np.isin(p, multi) if metric == "two_contact_recall" else p == y[s]
                        models.append(episode_sums(ok[rows[s]], ep[s], groups[s], keys[s]))
                    per.append(models)
                sums[m] = per
            stats[metric] = hierarchical_bootstrap(sums, balanced=balanced, n_boot=config.n_boot, seed=0)
            stats[metric]["rows"] = int(sum(rows[s].sum() for s in seeds))
            stats[metric]["seeds"] = len(seeds)
            stats[metric]["families"] = _family_differences(sums, stats[metric], balanced, config.n_boot)
            if size is not None and metric in CURVE_METRICS and REFERENCE in sums:
                # every method against the analytic one at this size (the curve's crossing, study.verdicts)
                stats[metric]["vs_reference"] = hierarchical_bootstrap(
                    sums, balanced=balanced, n_boot=config.n_boot, seed=0, reference=REFERENCE)
        means, by_seed = {}, {}
        for m in methods:
            # every metric recomputed from the per-row files (the cells' JSON keep the timings)
            per_seed = []
            for s in dataset_seeds:
                rec = firsts[(m, s)]
                per_seed.append({**score_rows(frames[(m, s)], task, rec["seen_states"], 1000.0 / rec["rate"]),
                                 "train_seconds": rec["metrics"]["train_seconds"],
                                 "latency_us": rec["metrics"]["latency_us"]})
                if "prior_defeating_accuracy" in subsets:
                    d = subsets["prior_defeating_accuracy"][s]
                    right = frames[(m, s)]["pred"].to_numpy(object) == y[s]
                    per_seed[-1]["prior_defeating_accuracy"] = subset_accuracy(right, d)
                    per_seed[-1]["prior_defeating_count"] = float(d.sum())
            by_seed[m] = {str(s): p for s, p in zip(dataset_seeds, per_seed)}
            means[m] = {k: float(np.nanmean([p[k] for p in per_seed])) if any(np.isfinite(p[k]) for p in per_seed)
                        else float("nan") for k in per_seed[0]}
        spread = {}
        for m in methods:
            vals = sorted((r["training_seed"], r["metrics"]["accuracy"], r["metrics"]["hard_ambiguity_accuracy"])
                          for r in mine if r["method"] == m and r["dataset_seed"] == dataset_seeds[0])
            if len(vals) > 1:
                spread[m] = {"training_seeds": [v[0] for v in vals], "accuracy": [v[1] for v in vals],
                             "hard_ambiguity_accuracy": [v[2] for v in vals]}
        results["tasks"][label] = {
            "task": task.name, "methods": {m: method(m).kind for m in methods},
            "dataset_seeds": dataset_seeds, "condition": cond, "train_episodes": size,
            "conditions": {**config.condition(cond).to_dict(),
                           **({"transfer": task.name} if config.transfer(cond) else {}),
                           **({"log": Path(config.log(cond)).name} if config.log(cond) else {}),
                           **({"field": True} if config.field(cond) else {}),
                           **({"trained_on": config.trained_on(cond)} if config.trained_on(cond) else {}),
                           **({"holdout": config.holdout(cond)} if config.holdout(cond) else {}),
                           **({"train_episodes": config.train_episodes(cond)} if config.train_episodes(cond) else {})},
            # the data by content, so that a rerun elsewhere can tell its datasets from these
            "datasets": {str(s): {k: firsts[(methods[0], s)][k] for k in ("content_hash", "trained_on_dataset")}
                         for s in dataset_seeds},
            "test_episodes": [int(len(np.unique(e))) for e in episodes],
            "test_rows": int(sum(len(v) for v in y.values())),
            "unseen_test_states": {str(s): sorted(set(y[s]) - set(firsts[(methods[0], s)]["seen_states"]))
                                   for s in dataset_seeds},
            "metrics": stats, "means": means, "by_seed": by_seed, "training_spread": spread,
            "reliability": {m: _reliability([frames[(m, s)] for s in dataset_seeds]) for m in methods},
            "confusions": {m: _confusions([frames[(m, s)] for s in dataset_seeds]) for m in methods}}
    results["shifts"] = shift_differences(out, config, results)
    results["tuning"] = tuning_summary(out, config)
    return results


# each family against each before it in FAMILIES: ("learned", "analytic"), ("hybrid", "analytic"), ("hybrid", "learned")
FAMILY_PAIRS = tuple((b, a) for a, b in combinations(FAMILIES, 2))


def _family_differences(sums: dict, stats: dict, balanced: bool, n_boot: int) -> dict:
    """Each family's best method on a metric (by its value) and the paired differences between
    the families' bests (:data:`FAMILY_PAIRS`: ``"learned-analytic"`` is the best learned less
    the best analytic), by the same hierarchical bootstrap: who wins where, with its interval."""
    kinds: dict[str, list[str]] = {}
    for m in sums:
        kinds.setdefault(method(m).kind, []).append(m)
    value = {m: e["value"] for m, e in stats["methods"].items()}
    best = {k: max(ns, key=lambda n: value[n] if np.isfinite(value[n]) else -np.inf) for k, ns in kinds.items()}
    differences = {}
    for a, b in FAMILY_PAIRS:
        if a in best and b in best:
            r = hierarchical_bootstrap({best[b]: sums[best[b]], best[a]: sums[best[a]]}, balanced=balanced,
                                       n_boot=n_boot, seed=0, reference=best[b])["methods"][best[a]]
            differences[f"{a}-{b}"] = {"of": best[a], "less": best[b],
                                       **{k: r[k] for k in ("diff", "diff_lo", "diff_hi", "p", "significant")}}
    return {"best": best, "differences": differences}


SHIFT_METRICS = ("accuracy", "hard_ambiguity_accuracy")


def _matched_twin(config: StudyConfig, cond: str) -> str | None:
    """A field condition's matched twin: the condition that is not field and shares its datasets."""
    mine = config.data_condition(cond)
    return next((c.name for c in config.conditions
                 if not config.field(c.name) and config.data_condition(c.name) == mine), None)


def shift_differences(out: Path, config: StudyConfig, results: StudyResults) -> dict:
    """What each method loses under each condition (not a transfer), paired: ``label`` →
    ``against`` (``vs_nominal`` / ``vs_matched`` → the group compared with), ``seeds`` and
    ``methods``: method → ``vs_nominal`` (the condition less the model's conditions, on the same dataset seeds and
    episodes) and, for a field condition, ``vs_matched`` (field less matched, on the very same
    test rows) → metric → ``diff``, ``diff_lo``, ``diff_hi``, ``p``, ``significant``: the paired
    hierarchical bootstrap over the condition's dataset seeds and their episodes, of the first
    training seed (conditions run no other)."""
    import pandas as pd

    first = config.training_seeds[0]
    found = results["tasks"]
    shifts: dict = {}
    for label, _, cond, seeds in config.groups():
        # a labelled log's trials are no shift of the nominal episodes: nothing to pair them with
        if cond is None or config.transfer(cond) or config.execute(cond) or config.log(cond) or label not in found:
            continue
        base = label.split("@", 1)[0]
        twin = _matched_twin(config, cond) if config.field(cond) else None
        refs = {"vs_nominal": base, **({"vs_matched": f"{base}@{twin}"} if twin else {})}
        for m in found[label]["methods"]:
            for key, ref in refs.items():
                if not all(cell_file(out, ref, s, m, first, ".parquet").exists() for s in seeds):
                    continue
                frames = [(pd.read_parquet(cell_file(out, ref, s, m, first, ".parquet")),
                           pd.read_parquet(cell_file(out, label, s, m, first, ".parquet"))) for s in seeds]
                if config.holdout(cond):     # the nominal models on the held-out family's episodes only
                    frames = [(a[a["episode"].isin(b["episode"].unique())], b) for a, b in frames]
                for metric in SHIFT_METRICS:
                    sums: dict = {"reference": [], "shifted": []}
                    for pair in frames:
                        keys = np.union1d(pair[0]["episode"].unique(), pair[1]["episode"].unique())
                        for name, f in zip(sums, pair):
                            rows = _hard_rows(f) if metric == "hard_ambiguity_accuracy" else np.ones(len(f), bool)
                            ok = f["pred"].to_numpy(object)[rows] == f["true"].to_numpy(object)[rows]
                            sums[name].append([episode_sums(ok, f["episode"].to_numpy()[rows], None, keys)])
                    r = hierarchical_bootstrap(sums, n_boot=config.n_boot, seed=0, reference="reference")
                    d = r["methods"]["shifted"]
                    entry = shifts.setdefault(label, {"against": refs, "seeds": list(seeds), "methods": {}})
                    entry["methods"].setdefault(m, {}).setdefault(key, {})[metric] = {
                        k: d[k] for k in ("diff", "diff_lo", "diff_hi", "p", "significant")}
    return shifts


def tuning_summary(out: Path, config: StudyConfig) -> dict:
    """The validation search's choices (name → ``best``, ``best_score``, ``default_score``,
    ``trials``, ``seconds``) with its rows and its configuration; empty without one."""
    if not config.tuning:
        return {}
    label = config.groups()[0][0]
    record, *further = tuning_files(out, config)
    if not record.exists():
        return {}
    r = json.loads(record.read_text("utf-8"))
    names = _tuning_names(r)
    for kept in further:    # a further search's names replace the earlier ones, parameter by parameter
        for n, e in _tuning_names(json.loads(kept.read_text("utf-8"))).items():
            names[n] = {**e, "best": {**names.get(n, {}).get("best", {}), **e["best"]}, "search": kept.name}
    return {"task": label, "dataset_seed": config.dataset_seeds[0], "rows": r.get("rows", {}),
            "select": r["config"]["select"], "trials": r["config"]["trials"], "episodes": r["config"]["episodes"],
            "names": names, "seconds": float(sum(e["seconds"] for e in names.values()))}


def _tuning_names(r: dict) -> dict:
    """A search record's finished names: each one's choice, its score, its first candidate's."""
    return {n: {"best": e["best"], "best_score": e["best_score"], "default_score": e["default_score"],
                "default": e["trials"][0]["params"], "trials": len(e["trials"]), "seconds": e["seconds"],
                "fitted": e["trials"][int(np.argmax([t["score"] for t in e["trials"]]))]["fitted"]}
            for n, e in r["names"].items() if "best" in e}
