"""The learning curve as a study axis: the same methods trained on fewer episodes, scored on the
same test rows, and the size from which a method stays above the analytic classifier.

A condition with ``train_episodes = N`` (:class:`~contactbench.study.config.StudyConfig`) trains
every method on ``N`` episodes of the nominal dataset's training split (:func:`first_episodes`:
the first ``N`` of a random order fixed by the dataset seed, so that a smaller size's episodes
are part of every larger one's), with the whole validation split, and scores it on the whole
nominal test split: a size's rows are the nominal group's rows. The nominal group is the curve's
last point, every training episode (``"all"``).

:func:`~contactbench.study.verdicts.verdicts` reads the intervals table (:mod:`~contactbench.study.tables`): per task, metric
and method, the difference to :data:`REFERENCE` at each size, paired within the size's group
(``comparison = "vs-analytic"``), and gives the smallest size from which every larger size's
difference is significantly above zero — by the one rule of
:func:`~contactbench.evaluation.statistics.hierarchical_bootstrap` at each size; ``never`` when
not even every training episode gets it there.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

__all__ = ["first_episodes", "REFERENCE", "COMPARISON", "CURVE_METRICS", "ALL"]

REFERENCE = "analytic"          # the method the curve's methods are compared with, at each size
COMPARISON = f"vs-{REFERENCE}"  # the intervals table's comparison of that difference
CURVE_METRICS = ("accuracy", "hard_ambiguity_accuracy", "prior_defeating_accuracy")
ALL = "all"                     # the curve's last point: the nominal group, every training episode


def first_episodes(rows, n: int, seed: int):
    """The rows of the first ``n`` episodes of a random order of ``rows``' episodes.

    Parameters
    ----------
    rows : ScoredRows
        A split's rows (:class:`~contactbench.evaluation.scoring.ScoredRows`).
    n : int
        Episodes to keep.
    seed : int
        The order's seed (the dataset seed: each size's episodes hold every smaller size's).

    Returns
    -------
    ScoredRows
        Those rows, in their order (their counts of left-out rows as ``rows``').

    Raises
    ------
    ValueError
        When ``rows`` holds fewer than ``n`` episodes.

    Examples
    --------
    >>> from contactbench.evaluation.scoring import ScoredRows
    >>> rows = ScoredRows(np.zeros((6, 1)), np.array(list("aabbcc")), np.array([1, 1, 2, 2, 3, 3]), 6, 0, 0)
    >>> small, large = first_episodes(rows, 1, seed=0), first_episodes(rows, 2, seed=0)
    >>> set(small.episode) <= set(large.episode), len(large)
    (True, 4)
    """
    episodes = np.unique(rows.episode)
    if n > len(episodes):
        raise ValueError(f"{n} training episodes asked for, the split holds {len(episodes)}")
    kept = np.random.default_rng(seed).permutation(episodes)[:n]
    keep = np.isin(rows.episode, kept)
    return replace(rows, X=rows.X[keep], y=rows.y[keep], episode=rows.episode[keep],
                   step=None if rows.step is None else rows.step[keep],
                   kept=None if rows.kept is None else np.flatnonzero(rows.kept)[keep])
