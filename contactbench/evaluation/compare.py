"""The comparison (docs/architecture.md §7): every method on the same rows, scored on the test split.

Rows: ``train`` trains, ``val`` tunes (early stopping of the neural models), ``test``
scores; rows labelled ``other`` (or with a state outside the training task's catalogue) and
rows whose sensed pose is outside the workspace neither train nor score — they are counted
(``other_fraction``, ``outside_fraction``). The *hard-ambiguity* rows
(:func:`~contactbench.evaluation.metrics.hard_ambiguous`, the study's definition) are those in
contact where the default analytic classifier of the training task has more than one
candidate. ``ood=`` scores the same fitted models on every episode of a second dataset (metrics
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

import time
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from contactbench import __version__
from contactbench.analytic import AnalyticClassifier
from contactbench.evaluation.methods import METHODS, Method, Settings, left_out_text, resolve_methods, runnable
from contactbench.evaluation.methods import method as find_method
from contactbench.learned.user import is_spec
from contactbench.evaluation.metrics import (candidate_summary, confusion, hard_ambiguous, label_columns,
                                             per_state_recall, prediction_metrics, prior_defeating, reliability)
from contactbench.evaluation.report import write_report
from contactbench.evaluation.results import ComparisonResults, EfficiencyCurve, MethodResult
from contactbench.evaluation.statistics import MIN_EPISODES, MIN_SUBSET_ROWS, paired_bootstrap
from contactbench.evaluation.tracking import log_comparison, open_store
from contactbench.outputs import claim_folder
from contactbench.datasets.labelled import load_data
from contactbench.errors import ContactBenchError
from contactbench.files import recorded_path
from contactbench.learned.persistence import save_model
from contactbench.schema import SENSED, most_probable
from contactbench.task import Task

__all__ = ["compare", "Comparison", "ScoredRows", "scored_rows", "Setup", "fit_kwargs", "fit_method", "shared_learner",
           "fitted_facts", "subset_episodes", "predict_rows", "reference_subsets", "EFFICIENCY_POINTS", "METRIC_NAMES", "PAIRED_METRICS"]

EFFICIENCY_POINTS = (0.1, 0.3, 1.0)   # shares of the training episodes for the data-efficiency curve
METRIC_NAMES = ("accuracy", "contact_accuracy", "macro_f1", "ece", "hard_ambiguity_accuracy",
                "hard_ambiguity_fraction", "hard_ambiguity_count", "prior_defeating_accuracy", "prior_defeating_count",
                "other_fraction", "outside_fraction", "latency_us",
                "latency_single_us", "train_seconds")
# bootstrapped together: intervals, Δ best, P(best)
PAIRED_METRICS = ("accuracy", "hard_ambiguity_accuracy", "prior_defeating_accuracy")
ANALYTIC_METRICS = ("soundness", "unique_rate", "mean_candidates", "empty_rate")


@dataclass
class ScoredRows:
    """The rows of one split that take part, and the counts of those that do not."""

    X: np.ndarray
    y: np.ndarray
    episode: np.ndarray
    n_total: int
    n_other: int
    n_outside: int
    step: np.ndarray | None = None      # the rows' steps in their episodes (for per-row records)
    kept: np.ndarray | None = None      # (n_total,) bool: which rows of the frame these are

    def __len__(self) -> int:
        return len(self.y)


def scored_rows(frame, task) -> ScoredRows:
    """Rows of a frame with a catalogue label and a sensed pose inside the workspace."""
    X = frame[list(SENSED)].to_numpy(dtype=np.float64)
    y = frame["state"].to_numpy(dtype=object)
    e = frame["episode"].to_numpy()
    labelled = np.isin(y, task.state_order)
    inside = task.workspace.contains(X[:, :3])
    keep = labelled & inside
    step = frame["step"].to_numpy() if "step" in frame else np.zeros(len(y), dtype=np.int64)
    return ScoredRows(X[keep], y[keep], e[keep], len(y), int((~labelled).sum()), int((labelled & ~inside).sum()),
                      step[keep], keep)


def _test_facts(reference, test: ScoredRows) -> tuple:
    """What :class:`Setup` knows of its test rows from the reference classifier: the
    hard-ambiguity and prior-defeating masks, the most frequent hard candidate sets, the test
    episodes holding hard rows, whether that is enough to score (said when not) and every row's
    candidates."""
    ref_cand, hard, defeating = reference_subsets(reference, test.X, test.y)
    n_eps = len(np.unique(test.episode[hard]))
    meaningful = hard.sum() >= MIN_SUBSET_ROWS and n_eps >= MIN_EPISODES
    if not meaningful:
        short = [f"{int(hard.sum())} hard-ambiguity test rows (fewer than {MIN_SUBSET_ROWS})"] \
            if hard.sum() < MIN_SUBSET_ROWS else []
        short += [f"hard-ambiguity rows in {n_eps} test episodes (fewer than {MIN_EPISODES})"] \
            if n_eps < MIN_EPISODES else []
        warnings.warn(f"only {' and '.join(short)}: hard-ambiguity accuracy is not meaningful", stacklevel=4)
    return hard, defeating, _candidate_sets(reference.classes_, ref_cand[hard]), n_eps, bool(meaningful), ref_cand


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


def fit_kwargs(method: Method, part: ScoredRows, val: ScoredRows | None) -> dict:
    """``episode=`` for history methods and ``eval_set=`` (with the episodes, for history
    methods) for those that stop early on the validation split."""
    kw = {}
    if method.history:
        kw["episode"] = part.episode
    if method.eval_set and val is not None and len(val):
        kw["eval_set"] = (val.X, val.y, val.episode) if method.history else (val.X, val.y)
    return kw


def fit_method(method: Method, task: Task, settings: Settings, train: ScoredRows, val: ScoredRows | None,
               shared: dict | None = None) -> tuple[object, float]:
    """Build and fit a method on ``train`` (``val`` for early stopping); returns the model and
    its training time in seconds.

    ``shared`` (a dict kept across the methods of one training set) holds fitted learners by
    name: a method built on a learner (``Method.learner``) takes it from there, or fits it and
    leaves it there, and a learner's own method leaves its model there. The model is then the
    same as if fitted alone (the learner's fit is seeded and sees the same rows); its time
    counts the learner's fit, measured once.
    """
    learner, learner_seconds = shared_learner(method, task, settings, train, val, shared)
    t0 = time.perf_counter()
    model = method.build(task, settings, learner=learner)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", category=UserWarning)
        model.fit(train.X, train.y, **fit_kwargs(method, train, val))
    seconds = time.perf_counter() - t0 + learner_seconds
    if shared is not None and method.learner is None and (is_spec(method.name) or
                                                          any(m.learner == method.name for m in METHODS.values())):
        shared[method.name] = (model, seconds)
    return model, seconds


def shared_learner(method: Method, task: Task, settings: Settings, train: ScoredRows, val: ScoredRows | None,
                   shared: dict | None) -> tuple[object | None, float]:
    """The fitted learner a method is built on (``Method.learner``) and its fit's seconds,
    from ``shared`` or fitted there on first use; ``(None, 0.0)`` without one."""
    if method.learner is None or shared is None:
        return None, 0.0
    if method.learner not in shared:
        shared[method.learner] = fit_method(find_method(method.learner), task, settings, train, val)
    return shared[method.learner]


def predict_rows(model, method: Method, rows: ScoredRows) -> tuple[np.ndarray, np.ndarray, float]:
    kw = {"episode": rows.episode} if method.history else {}
    t0 = time.perf_counter()
    proba = model.predict_proba(rows.X, **kw)
    seconds = time.perf_counter() - t0
    pred = most_probable(np.asarray(model.classes_, dtype=object), proba)
    return pred, proba, seconds


def _single_latency(model, method: Method, x: np.ndarray, repeats: int = 20) -> float:
    kw = {"episode": np.zeros(1, dtype=np.int64)} if method.history else {}
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        model.predict_proba(x[None, :], **kw)
        times.append(time.perf_counter() - t0)
    return float(np.median(times) * 1e6)


def _score(model, method: Method, rows: ScoredRows, hard: np.ndarray, defeating: np.ndarray,
           states) -> tuple[dict, np.ndarray, np.ndarray]:
    cand = None
    if method.candidates and not method.history:
        # the analytic classifier: its predict_proba is these two steps; the candidates are kept
        t0 = time.perf_counter()
        cand = model.candidates(rows.X)
        proba = model.proba_from_candidates(cand, rows.X)
        seconds = time.perf_counter() - t0
        pred = most_probable(np.asarray(model.classes_, dtype=object), proba)
    else:
        pred, proba, seconds = predict_rows(model, method, rows)
    m = prediction_metrics(rows.y, pred, proba, states, hard, defeating)
    m["latency_us"] = seconds / max(len(rows), 1) * 1e6
    if method.analytic:
        if cand is None:
            cand = method.candidate_sets(model, rows.X, rows.episode)
        m.update(candidate_summary(cand, rows.y, states))
    return m, pred, proba


def subset_episodes(part: ScoredRows, share: float, seed: int) -> ScoredRows:
    """The rows of a seeded random ``share`` of the episodes of ``part`` (at least one)."""
    eps = np.unique(part.episode)
    rng = np.random.default_rng(seed)
    k = max(1, int(round(share * len(eps))))
    pick = np.sort(rng.permutation(eps)[:k])
    m = np.isin(part.episode, pick)
    return ScoredRows(part.X[m], part.y[m], part.episode[m], int(m.sum()), 0, 0,
                      None if part.step is None else part.step[m])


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
        results = setup.results(ds, ood_ds, settings, out)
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


@dataclass
class Setup:
    """The rows every method sees, and the reference analytic classifier's ambiguity (the
    default analytic classifier of the training task, fitted on the training rows)."""

    task: Task
    train: ScoredRows
    val: ScoredRows
    test: ScoredRows
    hard: np.ndarray                      # (n_test,) bool: the hard-ambiguity rows (metrics.hard_ambiguous)
    defeating: np.ndarray                 # (n_test,) bool: those the training prior gets wrong (metrics.prior_defeating)
    hard_sets: dict                       # their most frequent candidate sets -> row masks
    hard_episodes: int
    meaningful: bool
    unseen: list
    candidates: np.ndarray | None = None  # (n_test, S) bool: the reference candidates
    reference: AnalyticClassifier | None = None   # the reference analytic classifier, fitted on train
    ood: ScoredRows | None = None
    ood_hard: np.ndarray | None = None
    ood_defeating: np.ndarray | None = None

    @classmethod
    def of(cls, ds, ood_ds, log) -> "Setup":
        task = ds.task
        parts = {s: scored_rows(ds.rows(s), task) for s in ("train", "val", "test")}
        for s in ("train", "test"):
            if not len(parts[s]):
                raise ContactBenchError(f"dataset {ds.path}: the {s!r} split has no rows to "
                                        f"{'train' if s == 'train' else 'score'} (every row is other, outside, "
                                        "or the split is empty); generate more episodes")
        train, val, test = parts["train"], parts["val"], parts["test"]
        missing = sorted(set(test.y) - set(train.y))
        if missing:
            warnings.warn(f"states in the test split never seen in training: {', '.join(missing)}", stacklevel=3)
        reference = AnalyticClassifier(task).fit(train.X, train.y)
        t0 = time.perf_counter()
        hard, defeating, hard_sets, n_eps, meaningful, ref_cand = _test_facts(reference, test)
        setup = cls(task, train, val, test, hard, defeating, hard_sets, n_eps, meaningful, missing, ref_cand, reference)
        if ood_ds is not None:
            setup.ood = scored_rows(ood_ds.frame, task)
            if not len(setup.ood):
                raise ContactBenchError(f"dataset {ood_ds.path}: no row to score (none has a state of the "
                                        "training task)")
            _, setup.ood_hard, setup.ood_defeating = reference_subsets(reference, setup.ood.X, setup.ood.y)
        log(f"rows: train {len(train)}, val {len(val)}, test {len(test)} ({int(hard.sum())} hard-ambiguity rows from "
            f"{n_eps} episodes){'' if setup.ood is None else f', ood {len(setup.ood)}'} "
            f"[{time.perf_counter() - t0:.1f} s]")
        return setup

    def scored_on(self, ds) -> "Setup":
        """This setup (its task, training and validation rows, reference classifier) with every
        row of ``ds`` as the test split: a labelled log scored by models trained on a generated
        dataset (the study's ``log`` groups with ``field``)."""
        test = scored_rows(ds.rows(), self.task)
        if not len(test):
            raise ContactBenchError(f"dataset {ds.path}: no row to score (none has a state of the task "
                                    f"{self.task.name!r} and a sensed pose inside its workspace)")
        hard, defeating, hard_sets, n_eps, meaningful, candidates = _test_facts(self.reference, test)
        return replace(self, test=test, hard=hard, defeating=defeating, hard_sets=hard_sets, hard_episodes=n_eps,
                       meaningful=meaningful, unseen=sorted(set(test.y) - set(self.train.y)), candidates=candidates,
                       ood=None, ood_hard=None, ood_defeating=None)

    def results(self, ds, ood_ds, settings: Settings, out: Path) -> ComparisonResults:
        """The run's facts, with no method scored yet; the datasets recorded relative to ``out``,
        the folder ``results.json`` is written to."""
        return ComparisonResults(
            dataset=recorded_path(ds.path, out), content_hash=ds.content_hash, task=self.task.name, task_sha256=self.task.sha256,
            task_digest=self.task.digest, version=__version__, settings=settings.as_params(),
            rows={"train": len(self.train), "val": len(self.val), "test": len(self.test)},
            test_episodes=int(len(np.unique(self.test.episode))),
            hard_ambiguity_count=int(self.hard.sum()), hard_ambiguity_episodes=self.hard_episodes,
            hard_ambiguity_meaningful=self.meaningful, prior_defeating_count=int(self.defeating.sum()),
            unseen_test_states=self.unseen, states=list(self.task.state_order),
            state_rows={split: {str(k): int(v) for k, v in zip(*np.unique(part.y, return_counts=True))}
                        for split, part in (("train", self.train), ("test", self.test))},
            ood=None if ood_ds is None else {"dataset": recorded_path(ood_ds.path, out), "content_hash": ood_ds.content_hash,
                                             "rows": len(self.ood), "deviations": ood_ds.meta["deviations"]})


def _run_method(method: Method, setup: Setup, settings: Settings, stage: Path,
                shared: dict) -> tuple[MethodResult, tuple]:
    """Fit one method on the training rows and score it on the test rows (and the OOD rows);
    returns its result and which test (and OOD) rows it got right, for the paired bootstrap."""
    states, test = setup.task.state_order, setup.test
    model, train_seconds = fit_method(method, setup.task, settings, setup.train, setup.val, shared)
    m, pred, proba = _score(model, method, test, setup.hard, setup.defeating, states)
    m.update(_left_out(test))
    m["train_seconds"] = train_seconds
    m["latency_single_us"] = _single_latency(model, method, test.X[0])
    params = {k: (v if isinstance(v, (int, float, str, bool, type(None))) else str(v))
              for k, v in _flat_params(model).items()}
    params.update(fitted_facts(model))
    labels = _labels(test.y, pred, states)
    ood_right = None
    if setup.ood is not None:
        om, ood_pred, _ = _score(model, method, setup.ood, setup.ood_hard, setup.ood_defeating, states)
        om.update(_left_out(setup.ood))
        m.update({f"ood_{k}": v for k, v in om.items()})
        ood_right = ood_pred == setup.ood.y
    result = MethodResult(
        method.name, method.kind, method.description, metrics=m, params=params,
        recall=per_state_recall(test.y, pred, states), confusion_labels=labels,
        confusion=confusion(test.y, pred, labels).tolist(),
        pair_accuracy=_pair_accuracy(setup.hard_sets, test.y[setup.hard], pred[setup.hard]),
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


def fitted_facts(model) -> dict:
    """What fitting chose: the SVM's strategy and rows, the neural models' epochs (and whether
    they stopped on the validation loss, ``converged``, or at the epoch cap)."""
    inner = model
    while hasattr(inner, "learned_") or hasattr(inner, "classifier_"):   # a filter's hybrid, a hybrid's learner
        inner = inner.learned_ if hasattr(inner, "learned_") else inner.classifier_
    facts = {}
    for attr in ("strategy_", "n_train_", "n_iter_"):
        if hasattr(inner, attr):
            facts[f"fitted.{attr.rstrip('_')}"] = getattr(inner, attr)
    history = getattr(inner, "history_", None)
    if history:
        facts["fitted.best_epoch"] = history["best_epoch"]
        facts["fitted.converged"] = bool(history.get("converged", False))
    return facts


def _labels(y, pred, states) -> list[str]:
    present = set(y) | set(pred)
    return [s for s in states if s in present]


def reference_subsets(reference: AnalyticClassifier, X: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The reference analytic classifier's view of rows ``X`` with true states ``y``: its
    candidates ``(N, S)``, the :func:`~contactbench.evaluation.metrics.hard_ambiguous` rows and
    the :func:`~contactbench.evaluation.metrics.prior_defeating` rows — the subsets the
    comparison, the study and the closed loop score."""
    cand = reference.candidates(X)
    hard = hard_ambiguous(cand.sum(axis=1), y)
    return cand, hard, prior_defeating(hard, _prior_answer(reference, cand), y)


def _prior_answer(reference: AnalyticClassifier, cand: np.ndarray) -> np.ndarray:
    """The fitted reference's answer on rows whose candidates ``cand`` it already gave: the
    unique candidate, else the most frequent in training (its ``predict``, without testing the
    rows again)."""
    return most_probable(reference.classes_, reference.proba_from_candidates(cand))


def _candidate_sets(classes, cand: np.ndarray, top: int = 8) -> dict[str, np.ndarray]:
    """The most frequent candidate sets among the rows of ``cand``, each with its row mask."""
    names = np.asarray(classes, dtype=object)
    keys = np.array(["|".join(names[row]) for row in cand], dtype=object)
    if not len(keys):
        return {}
    uniq, counts = np.unique(keys, return_counts=True)
    return {str(k): keys == k for k in uniq[np.argsort(-counts, kind="stable")][:top]}


def _pair_accuracy(sets: dict[str, np.ndarray], y, pred) -> dict:
    """Accuracy on each frequent hard-ambiguity candidate set (where the ambiguity lies)."""
    return {k: {"count": int(m.sum()), "accuracy": float(np.mean(pred[m] == y[m]))} for k, m in sets.items()}


def _left_out(rows: ScoredRows) -> dict[str, float]:
    """Shares of a split's rows that take no part: labelled ``other``, or sensed outside."""
    return {"other_fraction": rows.n_other / max(rows.n_total, 1),
            "outside_fraction": rows.n_outside / max(rows.n_total, 1)}
