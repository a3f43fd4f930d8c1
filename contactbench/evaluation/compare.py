"""The comparison (docs/architecture.md §7): every method on the same rows, scored on the test split.

The rows, the fits and the scores are the scoring core's (:mod:`~contactbench.evaluation.scoring`:
which rows train, tune and score, and the hard-ambiguity and prior-defeating rows). ``ood=`` scores the same fitted models on every episode of a second dataset (metrics
prefixed ``ood_``). The intervals, the differences to the best method and P(best) come from one
paired bootstrap over the test episodes
(:func:`~contactbench.evaluation.statistics.paired_bootstrap`), as in the study.

The results are written to ``out`` first — ``results.json``, ``report.md`` and its figures,
the models under ``models/`` — through a staged folder moved into place at the end (the write rule
of :mod:`contactbench.outputs`: a user's folder is refused, an earlier comparison replaced only with
``overwrite``), and then
logged to MLflow: one parent run (parameters, the dataset as its input with its
``content_hash`` as digest, the report) and one nested run per method (parameters, metrics,
figures, model files).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from contactbench import __version__
from contactbench.datasets.labelled import load_data
from contactbench.errors import ContactBenchError
from contactbench.evaluation.methods import Method, Settings, left_out_text, resolve_methods, runnable
from contactbench.evaluation.metrics import confusion, label_columns, per_state_recall, reliability
from contactbench.evaluation.report import write_report
from contactbench.evaluation.results import ComparisonResults, EfficiencyCurve, MethodResult
from contactbench.evaluation.scoring import (PAIRED_METRICS, Setup, fit_method, fitted_facts, left_out, pair_accuracy,
                                             predict_rows, score, single_latency, subset_episodes)
from contactbench.evaluation.statistics import paired_bootstrap
from contactbench.evaluation.tracking import log_comparison, open_store
from contactbench.files import recorded_path
from contactbench.learned.persistence import save_model
from contactbench.outputs import claim_folder
from contactbench.task import Task

__all__ = ["compare", "Comparison", "EFFICIENCY_POINTS"]

EFFICIENCY_POINTS = (0.1, 0.3, 1.0)   # shares of the training episodes for the data-efficiency curve


@dataclass
class Comparison:
    """What :func:`compare` produced: per-method metrics, the paths written, the MLflow runs."""

    out: Path
    results: ComparisonResults
    parent_run_id: str | None = None
    run_ids: dict = field(default_factory=dict)
    tracking_uri: str | None = None

    @property
    def report(self) -> Path:
        return self.out / "report.md"


def compare(data: str | Path, *, ood: str | Path | None = None, methods=None, out: str | Path = "comparison",
            tracking_uri: str | None = None, experiment: str = "contactbench", settings: Settings | None = None,
            efficiency: tuple[float, ...] | None = EFFICIENCY_POINTS, efficiency_methods=None,
            store_folder: str | Path | None = None, n_boot: int = 1000, note: str = "", overwrite: bool = False,
            task: Task | str | None = None, reading: dict | None = None, log=print) -> Comparison:
    """Train, tune and score ``methods`` on dataset ``data`` (see the module docstring).

    ``efficiency``: shares of the training episodes for the data-efficiency curve (None: no
    curve), run for ``efficiency_methods`` (default: every method; the analytic ones learn
    their tie-break prior, and the filters their transitions, from the training rows).
    ``store_folder``: where the default sqlite store goes (default: the working folder).
    ``note``: a sentence the report opens with (the demo says that it is a demo).
    ``overwrite``: an earlier comparison in ``out`` may be replaced (its own files only).
    ``data`` and ``ood`` may be labelled robot logs (:mod:`~contactbench.datasets.labelled`: split
    by trial, or for ``ood`` every trial a test row), read with ``reading`` (the log reader's
    options) for ``task`` (a log's; default: the training dataset's).
    """
    settings = settings or Settings()
    names, left_out = runnable(methods)
    if left_out:   # before any work: the user's own list is refused, the defaults run what they can
        if methods is not None:
            raise ContactBenchError(f"cannot run {left_out_text(left_out)}")
        warnings.warn(f"left out, their packages not installed: {left_out_text(left_out)}", stacklevel=2)
    chosen = resolve_methods(names)
    # the output first: a folder it may not write is refused before anything loads
    output = claim_folder(out, "compare", overwrite=overwrite, staged=True, inputs=(("--data", data), ("--ood", ood)))
    ds = load_data(data, None if task is None else Task.load(task), reading=reading)
    ood_ds = load_data(ood, ds.task, split="test", reading=reading) if ood is not None else None
    # the store first (its sqlite migrations once, before any other work): an unusable one
    # fails here, before anything is trained or written
    store = open_store(experiment, tracking_uri, store_folder)
    out = Path(out)
    with output:   # written in a stage, moved into place complete, so nothing half-written looks complete
        stage = output.work
        setup = Setup.of(ds, ood_ds, log)
        results = _results(setup, ds, ood_ds, settings, out)
        results.note = note
        shared: dict = {}     # learners fitted once for the methods built on them
        right: dict = {}      # name -> (test rows right, OOD rows right or None)
        for method in chosen:
            results.methods[method.name], right[method.name] = _run_method(method, setup, settings, stage, shared)
            m = results.methods[method.name].metrics
            log(f"{method.name:<16} accuracy {m['accuracy']:.3f}  hard-ambiguity "
                f"{m['hard_ambiguity_accuracy']:.3f}  train {m['train_seconds']:6.1f} s")
        results.paired = _paired(setup, right, results, n_boot, settings.seed)
        results.efficiency = _efficiency(chosen, efficiency, efficiency_methods, setup, settings, results, log)
        results.write(stage / "results.json")
        write_report(stage, results)
    comparison = Comparison(out, results)
    log_comparison(comparison, ds, store, log)
    return comparison


def _run_method(method: Method, setup: Setup, settings: Settings, stage: Path,
                shared: dict) -> tuple[MethodResult, tuple]:
    """Fit one method on the training rows and score it on the test rows (and the OOD rows);
    returns its result and which test (and OOD) rows it got right, for the paired bootstrap."""
    states, test = setup.task.state_order, setup.test
    model, train_seconds = fit_method(method, setup.task, settings, setup.train, setup.val, shared)
    m, pred, proba = score(model, method, test, setup.hard, setup.defeating, states)
    m.update(left_out(test))
    m["train_seconds"] = train_seconds
    m["latency_single_us"] = single_latency(model, method, test.X[0])
    params = {k: (v if isinstance(v, (int, float, str, bool, type(None))) else str(v))
              for k, v in _flat_params(model).items()}
    params.update(fitted_facts(model))
    labels = _labels(test.y, pred, states)
    ood_right = None
    if setup.ood is not None:
        om, ood_pred, _ = score(model, method, setup.ood, setup.ood_hard, setup.ood_defeating, states)
        om.update(left_out(setup.ood))
        m.update({f"ood_{k}": v for k, v in om.items()})
        ood_right = ood_pred == setup.ood.y
    result = MethodResult(
        method.name, method.kind, method.description, metrics=m, params=params,
        recall=per_state_recall(test.y, pred, states), confusion_labels=labels,
        confusion=confusion(test.y, pred, labels).tolist(),
        pair_accuracy=pair_accuracy(setup.hard_sets, test.y[setup.hard], pred[setup.hard]),
        model=str(save_model(model, stage / "models" / method.name).relative_to(stage)),
        reliability=reliability(proba, label_columns(test.y, states)))
    return result, (pred == test.y, ood_right)


def _paired(setup: Setup, right: dict, results: ComparisonResults, n_boot: int, seed: int) -> dict:
    """The paired bootstrap of :data:`PAIRED_METRICS` over the test episodes (and, with an OOD
    dataset, over its episodes: ``ood_`` keys), every method on the same draws; each method's
    ``_lo``/``_hi`` interval bounds are written into its metrics. Returns metric → the
    bootstrap's result (with ``rows``)."""
    out = {}
    parts = [("", setup.test, setup.hard, setup.defeating, 0)]
    if setup.ood is not None:
        parts.append(("ood_", setup.ood, setup.ood_hard, setup.ood_defeating, 1))
    for prefix, rows, hard, defeating, k in parts:
        for metric, subset in zip(PAIRED_METRICS, (np.ones(len(rows), bool), hard, defeating)):
            if not subset.any():
                continue
            stats = paired_bootstrap({n: r[k][subset] for n, r in right.items()}, [rows.episode[subset]],
                                     n_boot=n_boot, seed=seed)
            stats["rows"] = int(subset.sum())
            out[prefix + metric] = stats
            for n, e in stats["methods"].items():
                results.methods[n].metrics[f"{prefix}{metric}_lo"] = e["lo"]
                results.methods[n].metrics[f"{prefix}{metric}_hi"] = e["hi"]
    return out


def _efficiency(chosen, points, which, setup: Setup, settings, results: ComparisonResults, log) -> EfficiencyCurve:
    """Accuracy and hard-ambiguity accuracy against the number of training episodes.

    Every method is refitted on the same subsets, the analytic ones too: their tie-break prior
    (and a filter's transitions) are learned from the training rows."""
    if not points:
        return EfficiencyCurve()
    names = [m.name for m in chosen] if which is None else list(which)
    train, test, amb = setup.train, setup.test, setup.hard
    n_eps = len(np.unique(train.episode))
    subsets = [subset_episodes(train, share, settings.seed) for share in points]
    curve = EfficiencyCurve([int(len(np.unique(sub.episode))) for sub in subsets])
    shared: list[dict] = [{} for _ in subsets]     # per subset: learners fitted once
    for method in chosen:
        m = results.methods[method.name].metrics
        if method.name not in names:
            curve.methods[method.name] = {"flat": True, "accuracy": m["accuracy"],
                                          "hard_ambiguity_accuracy": m["hard_ambiguity_accuracy"]}
            continue
        accs, aras = [], []
        for sub, k, fitted in zip(subsets, curve.points, shared):
            if k >= n_eps:  # all the episodes: the full run's numbers
                accs.append(m["accuracy"])
                aras.append(m["hard_ambiguity_accuracy"])
                continue
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                model, _ = fit_method(method, setup.task, settings, sub, setup.val, fitted)
            pred, _, _ = predict_rows(model, method, test)
            right = pred == test.y
            accs.append(float(right.mean()))
            aras.append(float(right[amb].mean()) if amb.any() else float("nan"))
        curve.methods[method.name] = {"flat": False, "accuracy": accs, "hard_ambiguity_accuracy": aras}
        log(f"data efficiency {method.name:<16} " + ", ".join(f"{k} ep: {a:.3f}" for k, a in zip(curve.points, accs)))
    return curve


def _flat_params(model) -> dict:
    try:
        params = model.get_params(deep=True)
    except Exception:  # pragma: no cover
        return {}
    return {k: (v.name if isinstance(v, Task) else v) for k, v in params.items()
            if not hasattr(v, "get_params")}


def _labels(y, pred, states) -> list[str]:
    present = set(y) | set(pred)
    return [s for s in states if s in present]


def _results(setup: Setup, ds, ood_ds, settings: Settings, out: Path) -> ComparisonResults:
    """The run's facts, with no method scored yet; the datasets recorded relative to ``out``,
    the folder ``results.json`` is written to."""
    return ComparisonResults(
        dataset=recorded_path(ds.path, out), content_hash=ds.content_hash, task=setup.task.name, task_sha256=setup.task.sha256,
        task_digest=setup.task.digest, version=__version__, settings=settings.as_params(),
        rows={"train": len(setup.train), "val": len(setup.val), "test": len(setup.test)},
        test_episodes=int(len(np.unique(setup.test.episode))),
        hard_ambiguity_count=int(setup.hard.sum()), hard_ambiguity_episodes=setup.hard_episodes,
        hard_ambiguity_meaningful=setup.meaningful, prior_defeating_count=int(setup.defeating.sum()),
        unseen_test_states=setup.unseen, states=list(setup.task.state_order),
        state_rows={split: {str(k): int(v) for k, v in zip(*np.unique(part.y, return_counts=True))}
                    for split, part in (("train", setup.train), ("test", setup.test))},
        ood=None if ood_ds is None else {"dataset": recorded_path(ood_ds.path, out), "content_hash": ood_ds.content_hash,
                                         "rows": len(setup.ood), "deviations": ood_ds.meta["deviations"]})
