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

__all__ = ["label_columns", "soundness", "candidate_summary"]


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
