"""Scores of candidate sets and predictions (DESIGN.md §7), on numpy arrays.

``candidates`` is an ``(N, S)`` bool matrix over the catalogue (``states``, its column
order); ``y`` the true labels ``(N,)``. Rows whose label is not a catalogue state (``other``,
``outside``) are the caller's to drop: these functions refuse them.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from contactbench.errors import ContactBenchError

__all__ = ["label_columns", "soundness", "candidate_summary", "expected_calibration_error", "bootstrap_interval",
           "prediction_metrics", "per_state_recall", "confusion"]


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
    labels ``soundness``; the analytic methods' metrics of DESIGN.md §7."""
    n = candidates.sum(axis=1)
    out = {"mean_candidates": float(n.mean()) if len(n) else float("nan"),
           "unique_rate": float(np.mean(n == 1)) if len(n) else float("nan"),
           "empty_rate": float(np.mean(n == 0)) if len(n) else float("nan")}
    if y is not None:
        out["soundness"] = soundness(candidates, y, states)
    return out


# ------------------------------------------------------------- predictions
def expected_calibration_error(proba: NDArray[np.float64], y_idx: NDArray[np.int64], bins: int = 15) -> float:
    """ECE: the mean over equal-width confidence bins of |accuracy − confidence|, weighted by
    the bins' shares (confidence = the highest probability of a row)."""
    if len(y_idx) == 0:
        return float("nan")
    conf = proba.max(axis=1)
    right = proba.argmax(axis=1) == y_idx
    edges = np.linspace(0.0, 1.0, bins + 1)
    which = np.clip(np.digitize(conf, edges[1:-1]), 0, bins - 1)
    total = 0.0
    for b in range(bins):
        m = which == b
        if m.any():
            total += m.mean() * abs(right[m].mean() - conf[m].mean())
    return float(total)


def bootstrap_interval(correct: NDArray[np.bool_], episode: NDArray, *, n: int = 1000, seed: int = 0,
                       level: float = 0.95) -> tuple[float, float]:
    """A percentile bootstrap interval of the accuracy, resampling whole episodes (rows of an
    episode are not independent). ``(nan, nan)`` without rows."""
    if len(correct) == 0:
        return float("nan"), float("nan")
    eps, inv = np.unique(episode, return_inverse=True)
    hits = np.bincount(inv, weights=correct.astype(float), minlength=len(eps))
    counts = np.bincount(inv, minlength=len(eps)).astype(float)
    rng = np.random.default_rng(seed)
    draws = rng.integers(0, len(eps), size=(n, len(eps)))
    acc = hits[draws].sum(axis=1) / np.maximum(counts[draws].sum(axis=1), 1.0)
    lo, hi = np.quantile(acc, [(1 - level) / 2, 1 - (1 - level) / 2])
    return float(lo), float(hi)


def prediction_metrics(y: Sequence[str], pred: Sequence[str], proba: NDArray[np.float64] | None,
                       states: Sequence[str], episode: NDArray, ambiguous: NDArray[np.bool_], *,
                       free: str = "E0", seed: int = 0, n_boot: int = 1000) -> dict[str, float]:
    """The prediction metrics of DESIGN.md §7 on scored rows (catalogue labels only):
    ``accuracy`` (with ``accuracy_lo/hi``), ``contact_accuracy`` (rows not in free space),
    ``macro_f1`` (over the states present in ``y``), ``ece``, and on the ``ambiguous`` rows
    ``ambiguity_resolution_accuracy`` (with ``_lo/_hi``), ``ambiguous_count`` and
    ``ambiguous_fraction``."""
    from sklearn.metrics import f1_score

    y = np.asarray(y, dtype=object)
    pred = np.asarray(pred, dtype=object)
    correct = y == pred
    out: dict[str, float] = {}
    out["accuracy"] = float(correct.mean()) if len(y) else float("nan")
    out["accuracy_lo"], out["accuracy_hi"] = bootstrap_interval(correct, episode, n=n_boot, seed=seed)
    contact = y != free
    out["contact_accuracy"] = float(correct[contact].mean()) if contact.any() else float("nan")
    present = sorted(set(y.tolist()))
    out["macro_f1"] = float(f1_score(y, pred, labels=present, average="macro", zero_division=0)) if len(y) else float("nan")
    out["ece"] = expected_calibration_error(proba, label_columns(y, states)) if proba is not None else float("nan")
    amb = np.asarray(ambiguous, dtype=bool)
    out["ambiguous_count"] = float(amb.sum())
    out["ambiguous_fraction"] = float(amb.mean()) if len(amb) else float("nan")
    out["ambiguity_resolution_accuracy"] = float(correct[amb].mean()) if amb.any() else float("nan")
    lo, hi = bootstrap_interval(correct[amb], np.asarray(episode)[amb], n=n_boot, seed=seed)
    out["ambiguity_resolution_accuracy_lo"], out["ambiguity_resolution_accuracy_hi"] = lo, hi
    return out


def per_state_recall(y: Sequence[str], pred: Sequence[str], states: Sequence[str]) -> dict[str, float]:
    """Recall of each state present in ``y`` (catalogue order)."""
    y = np.asarray(y, dtype=object)
    pred = np.asarray(pred, dtype=object)
    return {s: float(np.mean(pred[y == s] == s)) for s in states if np.any(y == s)}


def confusion(y: Sequence[str], pred: Sequence[str], labels: Sequence[str]) -> NDArray[np.int64]:
    """Counts ``(L, L)``: row = true state, column = predicted, over ``labels`` (others dropped)."""
    from sklearn.metrics import confusion_matrix

    return confusion_matrix(np.asarray(y, dtype=object), np.asarray(pred, dtype=object), labels=list(labels))
