"""The shapes of a bootstrap's answer (:mod:`~contactbench.evaluation.statistics`): what the
bootstraps return (:class:`BootstrapResult`, one :class:`MethodInterval` per method), and what
result files record of it — a metric with its interval (:class:`Estimate`, :func:`estimate`) and a
paired difference to the reference (:class:`Difference`, :func:`difference`) — so that no caller
rebuilds them by hand.
"""

from __future__ import annotations

from typing import TypedDict

from numpy.typing import NDArray

__all__ = ["MethodInterval", "BootstrapResult", "Estimate", "Difference", "estimate", "difference"]


class MethodInterval(TypedDict, total=False):
    """One method's entry of a :class:`BootstrapResult`."""

    value: float                  # the metric on all rows
    lo: float                     # the interval's bounds (NaN: one episode, nothing to resample)
    hi: float
    saturated: bool               # 1 on every draw
    p_best: float                 # the share of draws in which the method scores highest
    diff: float                   # method − reference (every method but the reference)
    diff_lo: float                # its interval, at the level of the Holm step deciding it (diff_level)
    diff_hi: float
    diff_level: float             # 1 − (1 − level) / (k − r): the r-th smallest p of k, frozen from
                                  # the first comparison Holm keeps on
    p: float                      # two-sided, statistics.two_sided_p
    p_holm: float                 # Holm-corrected over the methods compared with the reference
    significant: bool             # the interval excludes 0 (so p_holm < 1 − level), and enough episodes
    models: int                   # hierarchical_bootstrap: the method's trained models
    spread: float                 # hierarchical_bootstrap: the range of its models' own values


class BootstrapResult(TypedDict, total=False):
    """What :func:`~contactbench.evaluation.statistics.ratio_bootstrap` and
    :func:`~contactbench.evaluation.statistics.paired_bootstrap` return (the study adds ``rows``
    and ``seeds``)."""

    best: str
    reference: str                # the method the others are compared with (the best by default)
    level: float
    episodes: int                 # the resampled episodes, all seeds
    few_episodes: bool            # fewer than MIN_EPISODES: nothing is called significant
    seeds: int                    # hierarchical_bootstrap: the dataset seeds resampled
    methods: dict[str, MethodInterval]
    draws: dict[str, NDArray]     # with keep_draws only; never written to a result file


class Estimate(TypedDict):
    """A metric with its interval, as a result file records it (:func:`estimate`)."""

    value: float
    interval: list[float]         # [lo, hi]


class Difference(TypedDict):
    """A paired difference to the reference, as a result file records it (:func:`difference`)."""

    difference: float             # method − reference
    interval: list[float]         # [lo, hi], at the Holm step's level
    p: float                      # two-sided
    p_holm: float                 # Holm-corrected over the methods compared with the reference
    significant: bool


def estimate(e: MethodInterval) -> Estimate:
    """A method's value and interval from a bootstrap's entry (the one shape results record).

    Parameters
    ----------
    e : MethodInterval
        One method's entry of a bootstrap's ``methods``.

    Returns
    -------
    Estimate

    Examples
    --------
    >>> estimate({"value": 0.9, "lo": 0.85, "hi": 0.94})
    {'value': 0.9, 'interval': [0.85, 0.94]}
    """
    return {"value": float(e["value"]), "interval": [float(e["lo"]), float(e["hi"])]}


def difference(e: MethodInterval) -> Difference:
    """A method's paired difference to the bootstrap's reference, from its entry.

    Parameters
    ----------
    e : MethodInterval
        One method's entry, the reference's excepted (it has no difference to itself).

    Returns
    -------
    Difference

    Examples
    --------
    >>> difference({"diff": -0.02, "diff_lo": -0.05, "diff_hi": 0.01, "p": 0.2, "p_holm": 0.4,
    ...             "significant": False})["interval"]
    [-0.05, 0.01]
    """
    return {"difference": float(e["diff"]), "interval": [float(e["diff_lo"]), float(e["diff_hi"])],
            "p": float(e["p"]), "p_holm": float(e["p_holm"]), "significant": bool(e["significant"])}
