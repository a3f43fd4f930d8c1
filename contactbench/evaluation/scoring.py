"""The scoring core (docs/architecture.md §7): the rows every method is fitted and scored on, a
method's fit on them, and the scores of one fitted model — what the comparison
(:mod:`~contactbench.evaluation.compare`), the study and the closed loop share.

Rows: ``train`` trains, ``val`` tunes (early stopping of the neural models), ``test``
scores; rows labelled ``other`` (or with a state outside the training task's catalogue) and
rows whose sensed pose is outside the workspace neither train nor score — they are counted
(``other_fraction``, ``outside_fraction``): :class:`ScoredRows`. The *hard-ambiguity* rows
(:func:`~contactbench.evaluation.metrics.hard_ambiguous`, the study's definition) are those in
contact where the default analytic classifier of the training task (the *reference*, fitted
on the training rows) has more than one candidate, and the *prior-defeating* rows those of
them its training prior answers wrongly: :class:`Setup` holds them with the rows.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, replace

import numpy as np

from contactbench.analytic import AnalyticClassifier
from contactbench.errors import ContactBenchError
from contactbench.evaluation.methods import METHODS, Method, Settings
from contactbench.evaluation.methods import method as find_method
from contactbench.evaluation.metrics import candidate_summary, hard_ambiguous, prediction_metrics, prior_defeating
from contactbench.evaluation.statistics import MIN_EPISODES, MIN_SUBSET_ROWS
from contactbench.learned.user import is_spec
from contactbench.schema import SENSED, most_probable
from contactbench.task import Task

__all__ = ["ScoredRows", "scored_rows", "Setup", "fit_kwargs", "fit_method", "shared_learner", "predict_rows",
           "score", "single_latency", "subset_episodes", "fitted_facts", "reference_subsets", "pair_accuracy",
           "left_out", "METRIC_NAMES", "PAIRED_METRICS", "ANALYTIC_METRICS"]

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


def single_latency(model, method: Method, x: np.ndarray, repeats: int = 20) -> float:
    kw = {"episode": np.zeros(1, dtype=np.int64)} if method.history else {}
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        model.predict_proba(x[None, :], **kw)
        times.append(time.perf_counter() - t0)
    return float(np.median(times) * 1e6)


def score(model, method: Method, rows: ScoredRows, hard: np.ndarray, defeating: np.ndarray,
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


def pair_accuracy(sets: dict[str, np.ndarray], y, pred) -> dict:
    """Accuracy on each frequent hard-ambiguity candidate set (where the ambiguity lies)."""
    return {k: {"count": int(m.sum()), "accuracy": float(np.mean(pred[m] == y[m]))} for k, m in sets.items()}


def left_out(rows: ScoredRows) -> dict[str, float]:
    """Shares of a split's rows that take no part: labelled ``other``, or sensed outside."""
    return {"other_fraction": rows.n_other / max(rows.n_total, 1),
            "outside_fraction": rows.n_outside / max(rows.n_total, 1)}
