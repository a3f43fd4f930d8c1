"""Scores of candidate sets and predictions (docs/architecture.md §7), on numpy arrays.

``candidates`` is an ``(N, S)`` bool matrix over the catalogue (``states``, its column
order); ``y`` the true labels ``(N,)``. Rows whose label is not a catalogue state (``other``,
``outside``) are the caller's to drop: these functions refuse them.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from contactbench.errors import ContactBenchError

__all__ = ["label_columns", "soundness", "candidate_summary", "expected_calibration_error", "hard_ambiguous", "prior_defeating",
           "prediction_metrics", "subset_accuracy", "per_state_recall", "confusion", "balanced_accuracy", "detection_scores",
           "detection_delays", "separating_metrics", "state_mix", "total_variation", "recall_with_counts", "reliability", "reliability_bins"]


def label_columns(y: Sequence[str], states: Sequence[str]) -> NDArray[np.int64]:
    """The column of each label in ``states``; a label outside the catalogue is an error."""
    index = {s: i for i, s in enumerate(states)}
    try:
        return np.array([index[s] for s in y], dtype=np.int64)
    except KeyError as exc:
        raise ContactBenchError(f"label {exc.args[0]!r} is not a catalogue state; drop other/outside rows "
                                "before scoring") from None


def soundness(candidates: NDArray[np.bool_], y: Sequence[str], states: Sequence[str]) -> float:
    """Share of rows whose true state is among their candidates."""
    cols = label_columns(y, states)
    if len(cols) == 0:
        return float("nan")
    return float(candidates[np.arange(len(cols)), cols].mean())


def candidate_summary(candidates: NDArray[np.bool_], y: Sequence[str] | None = None,
                      states: Sequence[str] | None = None) -> dict[str, float]:
    """``mean_candidates``, ``unique_rate`` (exactly one), ``empty_rate`` (none), and with
    labels ``soundness``; the analytic methods' metrics of docs/architecture.md §7."""
    n = candidates.sum(axis=1)
    out = {"mean_candidates": float(n.mean()) if len(n) else float("nan"),
           "unique_rate": float(np.mean(n == 1)) if len(n) else float("nan"),
           "empty_rate": float(np.mean(n == 0)) if len(n) else float("nan")}
    if y is not None:
        out["soundness"] = soundness(candidates, y, states)
    return out


# ------------------------------------------------------------- predictions
def expected_calibration_error(confidence: NDArray[np.float64], right: NDArray[np.bool_], bins: int = 15) -> float:
    """ECE: the mean over equal-width confidence bins (:func:`reliability_bins`) of
    |accuracy − confidence|, weighted by the bins' shares of the rows; NaN without rows.

    ``confidence`` is each row's top probability, ``right`` whether its top state is the true one.

    Examples
    --------
    >>> expected_calibration_error(np.array([0.9, 0.9, 0.6, 0.6]), np.array([True, True, True, False]), bins=10)
    0.1
    """
    right = np.asarray(right, dtype=bool)
    if not len(right):
        return float("nan")
    r = reliability_bins(confidence, right, bins)
    return float(round(sum(n / len(right) * abs(a - c) for c, a, n in zip(r["confidence"], r["accuracy"], r["count"])),
                       15))


def hard_ambiguous(n_candidates: NDArray[np.integer], y: Sequence[str], free: str = "E0") -> NDArray[np.bool_]:
    """``(N,)`` bool: the **hard-ambiguity** rows, where the analysis alone cannot decide — in
    contact (the true state is not free space) and with more than one state among the reference
    analytic classifier's candidates (``n_candidates``, per row). Free-space rows are left out:
    their ambiguity is trivial (a near-zero wrench), and counting them made the earlier
    "ambiguity-resolution accuracy" equal plain accuracy on small datasets. The comparison and
    the study both score ``hard_ambiguity_accuracy`` on these rows."""
    return (np.asarray(n_candidates) > 1) & (np.asarray(y, dtype=object) != free)


def prior_defeating(hard: NDArray[np.bool_], prior_answer: Sequence[str], y: Sequence[str]) -> NDArray[np.bool_]:
    """``(N,)`` bool: the **prior-defeating** rows — the :func:`hard_ambiguous` rows where the
    training prior over the reference candidates names the wrong state. ``prior_answer`` is that
    prior's choice per row: the reference analytic classifier's prediction (the unique candidate,
    else the candidate most frequent in training), which is what the ``analytic`` method answers.

    The prior alone solves most hard-ambiguity rows (about 94 % in the committed study), so
    hard-ambiguity accuracy is mostly a frequency prior; these rows are where the methods differ.
    By construction the ``analytic`` method scores 0 on them."""
    return np.asarray(hard, dtype=bool) & (np.asarray(prior_answer, dtype=object) != np.asarray(y, dtype=object))


def subset_accuracy(right: NDArray[np.bool_], rows: NDArray[np.bool_]) -> float:
    """Accuracy on a subset of the scored rows (hard-ambiguity, prior-defeating, contact, seen
    states): the share of ``rows`` where ``right``; NaN when the subset is empty.

    Examples
    --------
    >>> subset_accuracy(np.array([True, False, True]), np.array([True, True, False]))
    0.5
    """
    rows = np.asarray(rows, dtype=bool)
    return float(np.asarray(right, dtype=bool)[rows].mean()) if rows.any() else float("nan")


def prediction_metrics(y: Sequence[str], pred: Sequence[str], proba: NDArray[np.float64] | None,
                       states: Sequence[str], hard: NDArray[np.bool_], defeating: NDArray[np.bool_] | None = None, *,
                       free: str = "E0") -> dict[str, float]:
    """The prediction metrics of one method on scored rows (catalogue labels only):
    ``accuracy``, ``contact_accuracy`` (rows not in free space), ``macro_f1`` (over the states
    present in ``y``), ``ece``, on the :func:`hard_ambiguous` rows ``hard`` the
    ``hard_ambiguity_accuracy``, ``hard_ambiguity_count`` and ``hard_ambiguity_fraction``, and on
    the :func:`prior_defeating` rows ``defeating`` (when given) ``prior_defeating_accuracy`` and
    ``prior_defeating_count``.
    The intervals are the comparison's paired bootstrap's
    (:func:`~contactbench.evaluation.statistics.paired_bootstrap`), over all methods at once."""
    from sklearn.metrics import accuracy_score, f1_score

    y = np.asarray(y, dtype=object)
    pred = np.asarray(pred, dtype=object)
    correct = y == pred
    out: dict[str, float] = {}
    out["accuracy"] = float(accuracy_score(y, pred)) if len(y) else float("nan")
    contact = y != free
    out["contact_accuracy"] = subset_accuracy(correct, contact)
    present = sorted(set(y.tolist()))
    out["macro_f1"] = float(f1_score(y, pred, labels=present, average="macro", zero_division=0)) if len(y) else float("nan")
    if proba is not None and len(y):
        out["ece"] = expected_calibration_error(proba.max(axis=1), proba.argmax(axis=1) == label_columns(y, states))
    else:
        out["ece"] = float("nan")
    hard = np.asarray(hard, dtype=bool)
    out["hard_ambiguity_count"] = float(hard.sum())
    out["hard_ambiguity_fraction"] = float(hard.mean()) if len(hard) else float("nan")
    out["hard_ambiguity_accuracy"] = subset_accuracy(correct, hard)
    if defeating is not None:
        defeating = np.asarray(defeating, dtype=bool)
        out["prior_defeating_count"] = float(defeating.sum())
        out["prior_defeating_accuracy"] = subset_accuracy(correct, defeating)
    return out


def per_state_recall(y: Sequence[str], pred: Sequence[str], states: Sequence[str]) -> dict[str, float]:
    """Recall of each state present in ``y`` (catalogue order): :func:`sklearn.metrics.recall_score`
    per state."""
    from sklearn.metrics import recall_score

    y = np.asarray(y, dtype=object)
    present = [s for s in states if np.any(y == s)]
    if not present:
        return {}
    values = recall_score(y, np.asarray(pred, dtype=object), labels=present, average=None, zero_division=0)
    return {s: float(v) for s, v in zip(present, values)}


def confusion(y: Sequence[str], pred: Sequence[str], labels: Sequence[str]) -> NDArray[np.int64]:
    """Counts ``(L, L)``: row = true state, column = predicted, over ``labels`` (others dropped)."""
    from sklearn.metrics import confusion_matrix

    return confusion_matrix(np.asarray(y, dtype=object), np.asarray(pred, dtype=object), labels=list(labels))


# ------------------------------------------------------------- metrics that separate
def balanced_accuracy(y: Sequence[str], pred: Sequence[str]) -> float:
    """Mean recall over the true states present in ``y`` (NaN without rows):
    :func:`sklearn.metrics.balanced_accuracy_score`, whose warning about predicted states absent
    from ``y`` is expected here (a method may name a state the test rows do not hold).

    Examples
    --------
    >>> round(balanced_accuracy(["E0", "E0", "E0", "E1"], ["E0", "E0", "E1", "E1"]), 4)
    0.8333
    """
    from sklearn.metrics import balanced_accuracy_score

    if not len(y):
        return float("nan")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        return float(balanced_accuracy_score(np.asarray(y, dtype=object), np.asarray(pred, dtype=object)))


def detection_scores(y: Sequence[str], pred: Sequence[str], positive: Sequence[str]) -> dict[str, float]:
    """Precision, recall and F1 of detecting the states ``positive`` (a row is positive when
    its state is one of them; a prediction of another positive state counts as detected).

    Returns
    -------
    dict
        ``precision``, ``recall``, ``f1`` (NaN where undefined: no positive row or prediction)
        and ``support`` (positive rows).
    """
    truth = np.isin(np.asarray(y, dtype=object), list(positive))
    said = np.isin(np.asarray(pred, dtype=object), list(positive))
    tp = float((truth & said).sum())
    precision = tp / said.sum() if said.any() else float("nan")
    recall = tp / truth.sum() if truth.any() else float("nan")
    f1 = 2 * precision * recall / (precision + recall) if precision + recall > 0 else float("nan")
    return {"precision": float(precision), "recall": float(recall), "f1": float(f1), "support": float(truth.sum())}


def detection_delays(y: Sequence[str], pred: Sequence[str], episode: NDArray, step_ms: float,
                     hold: int = 3) -> tuple[NDArray[np.float64], int]:
    """How long a method takes to follow each true state change.

    For every change of the true state inside an episode (row ``i`` where ``y[i] != y[i-1]``),
    the delay is the time from ``i`` to the first row ``j >= i`` from which the estimate equals
    the new state for ``hold`` consecutive rows, all before the next change.

    Parameters
    ----------
    y, pred : sequence of str, shape (N,)
        True and estimated states of consecutive rows.
    episode : ndarray of shape (N,)
        Their episodes (rows of an episode contiguous, in time order).
    step_ms : float, [ms]
        The time between rows.
    hold : int
        Rows the estimate must hold the new state.

    Returns
    -------
    delays : ndarray, [ms]
        One per detected change.
    missed : int
        Changes never detected before the next change (or the episode's end).
    """
    y = np.asarray(y, dtype=object)
    pred = np.asarray(pred, dtype=object)
    episode = np.asarray(episode)
    change = np.flatnonzero((y[1:] != y[:-1]) & (episode[1:] == episode[:-1])) + 1
    # the end of each segment: the next change or the episode's end
    boundary = np.r_[np.flatnonzero((y[1:] != y[:-1]) | (episode[1:] != episode[:-1])) + 1, len(y)]
    right = pred == y
    # run[k]: consecutive correct rows starting at k (within the array; cut at segment ends below)
    run = np.zeros(len(y) + 1, dtype=np.int64)
    for k in range(len(y) - 1, -1, -1):
        run[k] = run[k + 1] + 1 if right[k] else 0
    delays, missed = [], 0
    for i in change:
        end = boundary[np.searchsorted(boundary, i, side="right")]
        ok = np.flatnonzero(np.minimum(run[i:end], end - np.arange(i, end)) >= hold)
        if len(ok):
            delays.append(ok[0] * step_ms)
        else:
            missed += 1
    return np.asarray(delays, dtype=float), missed


def separating_metrics(y: Sequence[str], pred: Sequence[str], episode: NDArray, hard: NDArray[np.bool_],
                       seen: Sequence[str], multi: Sequence[str], step_ms: float) -> dict[str, float]:
    """The metrics that separate methods (issue 12 §3), on scored rows.

    ``hard``: rows in contact whose analytic candidate set has more than one state;
    ``seen``: the states that occur in training; ``multi``: the two-contact states.
    Returns ``balanced_accuracy``, ``hard_ambiguity_accuracy`` (+ ``_count``, ``_episodes``,
    ``_balanced``), ``seen_accuracy``, the detection scores of E5, E6 and any two-contact
    state (``e5_recall``, ``e5_precision``, ``e5_f1``, ...) and the detection delays
    (``delay_median_ms``, ``delay_p95_ms``, ``delay_missed_share``, ``changes``).
    """
    y = np.asarray(y, dtype=object)
    pred = np.asarray(pred, dtype=object)
    hard = np.asarray(hard, dtype=bool)
    right = y == pred
    out = {"balanced_accuracy": balanced_accuracy(y, pred)}
    out["hard_ambiguity_accuracy"] = subset_accuracy(right, hard)
    out["hard_ambiguity_count"] = float(hard.sum())
    out["hard_ambiguity_episodes"] = float(len(np.unique(np.asarray(episode)[hard])))
    out["hard_ambiguity_balanced"] = balanced_accuracy(y[hard], pred[hard])
    in_seen = np.isin(y, list(seen))
    out["seen_accuracy"] = subset_accuracy(right, in_seen)
    for key, positive in (("e5", ["E5"]), ("e6", ["E6"]), ("two_contact", list(multi))):
        for k, v in detection_scores(y, pred, positive).items():
            out[f"{key}_{k}"] = v
    delays, missed = detection_delays(y, pred, episode, step_ms)
    changes = len(delays) + missed
    out["changes"] = float(changes)
    out["delay_median_ms"] = float(np.median(delays)) if len(delays) else float("nan")
    out["delay_p95_ms"] = float(np.quantile(delays, 0.95)) if len(delays) else float("nan")
    out["delay_missed_share"] = missed / changes if changes else float("nan")
    return out


def recall_with_counts(y: Sequence[str], pred: Sequence[str], states: Sequence[str]) -> dict[str, dict]:
    """``{state: {"recall", "count"}}`` of each state present in ``y`` (catalogue order)."""
    y = np.asarray(y, dtype=object)
    return {s: {"recall": r, "count": int(np.sum(y == s))} for s, r in per_state_recall(y, pred, states).items()}


def reliability(proba: NDArray[np.float64], y_idx: NDArray[np.int64], bins: int = 15) -> dict[str, list]:
    """The reliability diagram's points of probabilities ``(N, S)`` against the true columns
    ``y_idx``: see :func:`reliability_bins` (the confidence is the top probability)."""
    return reliability_bins(proba.max(axis=1), proba.argmax(axis=1) == y_idx, bins)


def reliability_bins(confidence: NDArray[np.float64], right: NDArray[np.bool_], bins: int = 15) -> dict[str, list]:
    """Per equal-width confidence bin: its mean confidence, its accuracy and its rows
    (``confidence``, ``accuracy``, ``count``; bins without rows left out)."""
    confidence = np.asarray(confidence, dtype=float)
    right = np.asarray(right, dtype=bool)
    which = np.clip(np.digitize(confidence, np.linspace(0.0, 1.0, bins + 1)[1:-1]), 0, bins - 1)
    out = {"confidence": [], "accuracy": [], "count": []}
    for b in range(bins):
        m = which == b
        if m.any():
            out["confidence"].append(float(confidence[m].mean()))
            out["accuracy"].append(float(right[m].mean()))
            out["count"].append(int(m.sum()))
    return out


def state_mix(y: Sequence[str], free: str = "E0") -> dict[str, float]:
    """The share of each contact state among the contact rows of ``y`` (free space left out:
    how much of a dataset or an execution is spent in each contact), most frequent first."""
    y = np.asarray(y, dtype=object)
    states, counts = np.unique(y[y != free], return_counts=True)
    order = np.argsort(-counts, kind="stable")
    total = counts.sum()
    return {str(states[i]): float(counts[i] / total) for i in order} if total else {}


def total_variation(a: dict[str, float], b: dict[str, float]) -> float:
    """The total-variation distance of two state mixes (:func:`state_mix`): half the summed
    absolute differences of the shares, 0 for the same mix, 1 for mixes with no state in common.

    Examples
    --------
    >>> total_variation({"E1": 0.5, "E2": 0.5}, {"E1": 1.0})
    0.5
    """
    return float(0.5 * sum(abs(a.get(s, 0.0) - b.get(s, 0.0)) for s in set(a) | set(b)))
