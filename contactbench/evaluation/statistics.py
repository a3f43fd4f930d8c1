"""Paired statistics over episodes: every method is scored on the same rows, so compare them
on the same resampled episodes.

A metric here is a ratio of per-episode sums (accuracy: right rows / rows; on a subset of rows:
the same sums over that subset; balanced accuracy: a mean over states of such ratios), so one
bootstrap draw — a multiset of episodes — is a weighted sum, and all methods share the draws.
Across dataset seeds the draws are stratified (episodes resampled within each seed) and the
metric is the mean over seeds.

* :func:`paired_bootstrap` gives, per method, the metric's interval, its difference to the
  best method (interval and a two-sided bootstrap p-value), and the probability of being best
  (the share of draws in which the method scores highest, ties shared).
* :func:`holm` adjusts the p-values of the comparisons to the best (Holm–Bonferroni).
* :func:`hierarchical_bootstrap` adds the spread over training: models trained on several
  datasets (dataset seeds) with several training seeds each, scored on episodes; a draw
  resamples the dataset seeds, then each one's episodes, then its training seeds.

Intervals are percentile intervals and cannot pass 1; a metric that is 1 on every draw is
reported ``saturated`` instead of given an interval of zero width without comment, and a metric
whose rows lie in one episode gets no interval (NaN): there is nothing to resample.

Examples
--------
>>> rng = np.random.default_rng(0)
>>> episode = np.repeat(np.arange(40), 10)
>>> a = rng.random(400) < 0.9
>>> b = a & (rng.random(400) < 0.8)          # b is right only where a is, and less often
>>> out = paired_bootstrap({"a": a, "b": b}, [episode], n_boot=500)
>>> out["best"], out["methods"]["b"]["significant"]
('a', True)
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from contactbench.evaluation.intervals import BootstrapResult

__all__ = ["paired_bootstrap", "ratio_bootstrap", "hierarchical_bootstrap", "episode_draws", "interval", "difference_interval", "two_sided_p", "holm", "episode_sums", "MIN_EPISODES", "MIN_SUBSET_ROWS"]

# Fewer test episodes than this cannot support a finding: a bootstrap over a handful of clusters
# understates the spread (its draws repeat the same few episodes), so nothing is called significant.
MIN_EPISODES = 20
MIN_SUBSET_ROWS = 500   # a subset metric (hard ambiguity) on fewer rows is not meaningful


def episode_sums(correct: NDArray[np.bool_], episode: NDArray, groups: NDArray | None = None,
                 episodes: NDArray | None = None) -> tuple[NDArray, NDArray]:
    """Per-episode (and per-group) sums of right rows and of rows.

    Parameters
    ----------
    correct : ndarray of shape (N,), bool
    episode : ndarray of shape (N,)
    groups : ndarray of shape (N,), int, optional
        A group per row (the true state's index, for balanced accuracy).
    episodes : ndarray, optional
        The episodes to index by (default: ``np.unique(episode)``), so that several methods
        share the indexing.

    Returns
    -------
    hits, rows : ndarray of shape (E,) or (E, G)
    """
    episodes = np.unique(episode) if episodes is None else episodes
    e = np.searchsorted(episodes, episode)
    if groups is None:
        return (np.bincount(e, weights=correct.astype(float), minlength=len(episodes)),
                np.bincount(e, minlength=len(episodes)).astype(float))
    g = np.asarray(groups)
    G = int(g.max()) + 1 if len(g) else 1
    hits = np.zeros((len(episodes), G))
    rows = np.zeros((len(episodes), G))
    np.add.at(hits, (e, g), correct.astype(float))
    np.add.at(rows, (e, g), 1.0)
    return hits, rows


def _ratio(hits: NDArray, rows: NDArray, balanced: bool) -> NDArray:
    """The metric of summed counts: accuracy, or (``balanced``) the mean over the groups (the
    last axis) that have rows of the groups' accuracies.

    A bootstrap draw is scored as the metric would score that set of episodes: a group the draw
    leaves out is left out of its mean, as ``sklearn.metrics.balanced_accuracy_score`` leaves out
    a class with no sample. Keeping a left-out group at its accuracy on all the rows instead
    (the rule of earlier releases) took the group's variation out of the interval: a group seen
    in one episode has that one accuracy in every draw that holds it, so a method right or wrong
    on whole groups got an interval of zero width although its value changes with the test
    episodes. The price is honest: with a rare, hard group the draws that miss it score higher,
    and the interval's upper end shows how much the value rests on those few episodes.
    """
    with np.errstate(invalid="ignore", divide="ignore"):
        r = hits / rows
        if not balanced:
            return r
        r = np.where(rows > 0, r, 0.0)
        return r.sum(axis=-1) / (rows > 0).sum(axis=-1)


def paired_bootstrap(correct: dict[str, NDArray[np.bool_] | Sequence[NDArray[np.bool_]]], episodes: Sequence[NDArray],
                     *, groups: Sequence[NDArray] | None = None, n_boot: int = 1000, seed: int = 0,
                     level: float = 0.95, min_episodes: int = MIN_EPISODES, reference: str | None = None) -> BootstrapResult:
    """Paired, episode-level bootstrap of one metric for several methods on the same rows.

    Parameters
    ----------
    correct : dict
        Method name → per-row correctness, one array per dataset seed (or one array).
    episodes : sequence of ndarray
        Per dataset seed, the episode of each row (the same rows for every method).
    groups : sequence of ndarray, optional
        Per seed, a group per row: the metric is then the mean over groups of the group's
        accuracy (balanced accuracy with the true state as group).
    n_boot, seed, level, min_episodes, reference
        As in :func:`ratio_bootstrap`.

    Returns
    -------
    dict
        As :func:`ratio_bootstrap`.
    """
    per_seed = {n: (list(v) if isinstance(v, (list, tuple)) else [v]) for n, v in correct.items()}
    keys = [np.unique(e) for e in episodes]
    sums = {n: [episode_sums(np.asarray(per_seed[n][k], dtype=bool), episodes[k],
                             None if groups is None else groups[k], keys[k]) for k in range(len(episodes))]
            for n in correct}
    return ratio_bootstrap(sums, balanced=groups is not None, n_boot=n_boot, seed=seed, level=level,
                           min_episodes=min_episodes, reference=reference)


def episode_draws(n_episodes: int, n_boot: int, rng: np.random.Generator) -> NDArray[np.float64]:
    """``(n_boot, n_episodes)``: how many times each episode is drawn in each bootstrap draw
    (a draw resamples ``n_episodes`` episodes with replacement). Every metric and method scored
    with the same matrix is scored on the same draws: the pairing."""
    W = np.zeros((n_boot, n_episodes))
    draws = rng.integers(0, n_episodes, size=(n_boot, n_episodes))
    np.add.at(W, (np.repeat(np.arange(n_boot), n_episodes), draws.ravel()), 1.0)
    return W


def interval(draws: NDArray, level: float = 0.95) -> tuple[float, float]:
    """The percentile interval of bootstrap draws (NaN draws left out; NaN bounds without any)."""
    draws = np.asarray(draws, dtype=float)
    draws = draws[np.isfinite(draws)]
    if not len(draws):
        return float("nan"), float("nan")
    q = [(1 - level) / 2, 1 - (1 - level) / 2]
    lo, hi = np.quantile(draws, q)
    return float(lo), float(hi)


def difference_interval(d: NDArray, level: float) -> tuple[float, float]:
    """The interval of draws ``d`` of a difference that excludes zero exactly when
    :func:`two_sided_p` is below ``1 − level``: the ``K``-th draw from each end, ``K`` the most
    draws that may lie beyond a bound while ``(2K + 1) / (n + 1) < 1 − level`` (NaN draws left
    out; NaN bounds without any). A percentile interval with its ranks matched to the p-value's
    count, so that the interval and the test are one rule.

    Examples
    --------
    >>> d = np.arange(1, 1001) / 1000 - 0.004       # 4 of 1000 draws at or below zero
    >>> lo, hi = difference_interval(d, 0.99)
    >>> lo > 0, two_sided_p(d) < 0.01
    (True, True)
    >>> lo, hi = difference_interval(d, 0.995)
    >>> lo > 0, two_sided_p(d) < 0.005
    (False, False)
    """
    d = np.sort(np.asarray(d, dtype=float)[np.isfinite(d)])
    n = len(d)
    if not n or (1 - level) * (n + 1) <= 1:    # no draw count could pass: no interval at this level
        return float("nan"), float("nan")
    K = min(int(np.ceil(((1 - level) * (n + 1) - 1) / 2)) - 1, (n - 1) // 2)  # the largest K: 2K + 1 < (1 − level)(n + 1)
    return float(d[K]), float(d[n - 1 - K])


def two_sided_p(d: NDArray) -> float:
    """The two-sided bootstrap p-value of draws ``d`` of a difference (NaN draws left out):
    twice the smaller share of draws on either side of zero, and never below what the draws can
    show, ``(2k + 1) / (n + 1)`` — a p-value of 0 would claim more than ``n`` draws can.

    Examples
    --------
    >>> two_sided_p(np.ones(999))          # every draw above zero: the smallest p 999 draws show
    0.001
    """
    d = np.asarray(d, dtype=float)
    d = d[np.isfinite(d)]
    k = min(np.sum(d >= 0), np.sum(d <= 0))
    return float(min(1.0, (2 * k + 1) / (len(d) + 1)))


def ratio_bootstrap(sums: dict[str, Sequence[tuple[NDArray, NDArray]]], *, balanced: bool = False,
                    n_boot: int = 1000, seed: int = 0, level: float = 0.95, min_episodes: int = MIN_EPISODES,
                    reference: str | None = None, keep_draws: bool = False) -> BootstrapResult:
    """Paired, episode-level bootstrap of a ratio of per-episode sums for several methods.

    The core of :func:`paired_bootstrap`, for metrics whose rows differ by method but whose
    episodes do not — a closed-loop execution visits other states under each method, but every
    method runs the same episodes — and for means of per-episode values (a share of successful
    episodes: numerator the success, denominator 1).

    Parameters
    ----------
    sums : dict
        Method name → per dataset seed ``(numerator, denominator)``, each of shape ``(E,)`` (or
        ``(E, G)`` with groups), indexed by the same ``E`` episodes for every method.
    balanced : bool
        The metric is the mean over groups (the last axis) of the groups' ratios.
    n_boot : int
        Draws.
    seed : int
        The draws' seed (the same seed gives the same draws, so two calls are paired).
    level : float
        The intervals' level.
    min_episodes : int
        The fewest episodes (over all seeds) whose resampling can support a finding: with fewer,
        the intervals are still given but no difference is called significant (``few_episodes``).
    reference : str, optional
        The method every other is compared with (an upper bound, e.g. the execution's oracle);
        default: the best.
    keep_draws : bool
        Also return each method's draws of the metric (``draws``: name → ``(n_boot,)``), to
        combine with another bootstrap's.

    Returns
    -------
    dict
        ``best`` (the method with the highest point value; ties: the first), ``reference``,
        ``level``, ``episodes`` (the resampled episodes, all seeds), ``few_episodes``,
        ``methods``: name → ``value``, ``lo``, ``hi``, ``saturated``, ``p_best`` and, but for
        the reference, ``diff`` (method − reference), ``diff_lo``, ``diff_hi`` (its interval at
        the level of the Holm step that decides it, ``diff_level``), ``p`` (two-sided,
        :func:`two_sided_p`), ``p_holm`` and ``significant`` (the interval excludes zero, which
        is Holm's decision at ``level``, and enough episodes). Across dataset seeds the episodes are resampled within each seed
        and the value is the mean over seeds.
    """
    names = list(sums)
    n_seeds = len(next(iter(sums.values())))
    rng = np.random.default_rng(seed)
    values = {n: np.zeros(n_boot) for n in names}
    point = {n: 0.0 for n in names}
    n_episodes = 0
    for k in range(n_seeds):
        E = len(sums[names[0]][k][0])
        n_episodes += E
        W = episode_draws(E, n_boot, rng)
        for n in names:
            num, den = (np.asarray(a, dtype=float) for a in sums[n][k])
            point[n] += float(_ratio(num.sum(axis=0), den.sum(axis=0), balanced)) / n_seeds
            values[n] += _ratio(W @ num, W @ den, balanced) / n_seeds
    return _summary(names, point, values, n_episodes, level=level, min_episodes=min_episodes, reference=reference,
                    keep_draws=keep_draws)


def _summary(names: list[str], point: dict[str, float], values: dict[str, NDArray], n_episodes: int, *, level: float,
             min_episodes: int, reference: str | None, keep_draws: bool) -> BootstrapResult:
    """The result of a paired bootstrap from each method's point value and draws (shared draws):
    the best, the intervals, the differences to the reference, their p-values and Holm's correction."""
    # an undefined value (no row of the metric) is never the best
    best = max(names, key=lambda n: (point[n] if np.isfinite(point[n]) else -np.inf, -names.index(n)))
    ref = best if reference is None else reference
    stack = np.stack([values[n] for n in names])                       # (M, n_boot)
    with warnings.catch_warnings():     # a draw with no row of the subset has no value (NaN) for anyone
        warnings.simplefilter("ignore", RuntimeWarning)
        top = np.nanmax(stack, axis=0)
    winners = np.isclose(stack, top[None, :], rtol=0, atol=1e-12)
    p_best = (winners / np.maximum(winners.sum(axis=0, keepdims=True), 1)).mean(axis=1)
    few = n_episodes < min_episodes
    out = {"best": best, "reference": ref, "level": level, "episodes": n_episodes, "few_episodes": few,
           "methods": {}}
    nan2 = (float("nan"), float("nan"))
    for i, n in enumerate(names):
        # one episode has no spread to resample: no interval rather than one of zero width
        v = values[n]
        lo, hi = interval(v, level) if n_episodes > 1 else nan2
        finite = v[np.isfinite(v)]
        e = {"value": point[n], "lo": lo, "hi": hi,
             "saturated": bool(n_episodes > 1 and len(finite) and finite.min() >= 1.0 - 1e-12),
             "p_best": float(p_best[i])}
        if n != ref:
            e["diff"] = point[n] - point[ref]
            e["p"] = two_sided_p(v - values[ref])
        out["methods"][n] = e
    # one rule: a difference is significant when its interval excludes zero, and each interval is
    # taken at the level of the Holm step that decides its comparison — the r-th smallest of k
    # p-values at 1 − (1 − level) / (k − r), and every comparison from the first that Holm keeps on
    # at that one's level (the step-down stops there) — so an interval and Holm's p never disagree
    # (difference_interval: its ranks are the p-value's count)
    others = [n for n in names if n != ref]
    p = [out["methods"][n]["p"] for n in others]
    adjusted = holm(p)
    alpha, stopped = 1 - level, False
    for rank, i in enumerate(np.argsort(np.nan_to_num(p, nan=np.inf), kind="stable")):
        if not stopped:
            step = alpha / (len(others) - rank)
        stopped = stopped or not adjusted[i] < alpha
        e = out["methods"][others[i]]
        e["diff_lo"], e["diff_hi"] = (difference_interval(values[others[i]] - values[ref], 1 - step)
                                      if n_episodes > 1 else nan2)
        e["diff_level"] = 1 - step
        e["p_holm"] = adjusted[i]
        e["significant"] = bool(e["diff_lo"] > 0 or e["diff_hi"] < 0) and not few and not np.isnan(adjusted[i])
    if keep_draws:
        out["draws"] = values
    return out


def hierarchical_bootstrap(sums: dict[str, Sequence[Sequence[tuple[NDArray, NDArray]]]], *, balanced: bool = False,
                           n_boot: int = 2000, seed: int = 0, level: float = 0.95, min_episodes: int = MIN_EPISODES,
                           reference: str | None = None, keep_draws: bool = False) -> BootstrapResult:
    """Paired bootstrap of a ratio of per-episode sums over dataset seeds, episodes and training seeds.

    Each method has, per dataset seed ``s`` (a training set), one entry per training seed: the
    per-episode sums of the model trained on that set with that seed, scored on the episodes of
    seed ``s`` (the same episodes for every method and training seed of ``s``). A deterministic
    method gives one training seed. A draw resamples the ``S`` dataset seeds with replacement;
    for each seed drawn, its episodes with replacement and its training seeds with replacement
    (a fresh resample for every copy of a seed drawn twice). The seed's value is the ratio of
    the sums pooled over the drawn episodes and models, and the draw's value the mean over the
    ``S`` seeds drawn. All methods share the draws, so a difference is paired by dataset seed,
    episode and training seed's index: a hybrid wraps the learner trained with the same seed, so
    its model ``r`` is paired with the learner's ``r``; for models that are independent the
    pairing by index changes nothing on average.

    With one dataset seed and one training seed this is :func:`ratio_bootstrap`'s episode
    bootstrap. Resampling the dataset seeds makes the interval include the spread over training
    sets; with 3 of them a percentile interval is coarse (its draws hold 10 combinations of
    seeds), which is the honest price of few training sets.

    Parameters
    ----------
    sums : dict
        Method name → per dataset seed → per training seed ``(numerator, denominator)``, each of
        shape ``(E_s,)`` (the seed's episodes, in the same order for every method), or
        ``(E_s, G)`` with groups.
    balanced, n_boot, seed, level, min_episodes, reference, keep_draws
        As in :func:`ratio_bootstrap`.

    Returns
    -------
    dict
        As :func:`ratio_bootstrap`, with ``seeds`` (dataset seeds) and, per method,
        ``models`` (its training seeds summed over dataset seeds) and ``spread`` (the range of
        its models' own values: the training noise the interval includes).

    Examples
    --------
    >>> rng = np.random.default_rng(1)
    >>> def model(p):                                  # 30 episodes of 10 rows, right with p
    ...     return (rng.binomial(10, p, 30).astype(float), np.full(30, 10.0))
    >>> sums = {"steady": [[model(0.9)], [model(0.9)], [model(0.9)]],
    ...         "noisy": [[model(0.8), model(0.95), model(0.85)] for _ in range(3)]}
    >>> out = hierarchical_bootstrap(sums, n_boot=500, reference="steady")
    >>> out["seeds"], out["methods"]["noisy"]["models"], out["methods"]["noisy"]["spread"] > 0.1
    (3, 9, True)
    """
    names = list(sums)
    S = len(sums[names[0]])
    if any(len(sums[n]) != S for n in names):
        raise ValueError("every method needs the same dataset seeds")
    sizes = [len(sums[names[0]][s][0][0]) for s in range(S)]
    for n in names:
        for s in range(S):
            if not sums[n][s] or any(len(num) != sizes[s] or len(den) != sizes[s] for num, den in sums[n][s]):
                raise ValueError(f"{n!r}, dataset seed {s}: every model is scored on the seed's {sizes[s]} episodes")
    rng = np.random.default_rng(seed)

    def grouped(a) -> NDArray:                # (E,) or (E, G) → (E, G)
        a = np.asarray(a, dtype=float)
        return a[:, None] if a.ndim == 1 else a

    # per method and seed: (R, E, G) numerators and denominators
    stacked = {n: [(np.stack([grouped(a) for a, _ in sums[n][s]]), np.stack([grouped(b) for _, b in sums[n][s]]))
                   for s in range(S)] for n in names}

    def ratio(hits: NDArray, rows: NDArray) -> NDArray:
        return _ratio(hits, rows, True) if balanced else _ratio(hits[..., 0], rows[..., 0], False)

    with np.errstate(invalid="ignore", divide="ignore"):
        point = {n: float(np.mean([ratio(num.sum(axis=(0, 1)), den.sum(axis=(0, 1))) for num, den in stacked[n]]))
                 for n in names}
        values = {n: np.zeros(n_boot) for n in names}
        picks = rng.integers(0, S, size=(n_boot, S)) if S > 1 else np.zeros((n_boot, 1), dtype=int)
        for slot in range(S):
            for s in range(S):
                chosen = picks[:, slot] == s
                if not chosen.any():
                    continue
                W = episode_draws(sizes[s], n_boot, rng)                       # (n_boot, E)
                trained: dict[int, NDArray] = {}       # the training seeds' draw, shared by index
                for n in names:
                    num, den = stacked[n][s]                                  # (R, E, G)
                    R = len(num)
                    if R not in trained:
                        trained[R] = episode_draws(R, n_boot, rng) if R > 1 else np.ones((n_boot, 1))
                    T = trained[R][:, :, None]                                # (n_boot, R, 1)
                    hits = (np.einsum("be,reg->brg", W, num) * T).sum(axis=1)  # (n_boot, G)
                    rows = (np.einsum("be,reg->brg", W, den) * T).sum(axis=1)
                    v = ratio(hits, rows)
                    values[n][chosen] += v[chosen] / S
    n_episodes = int(sum(sizes))
    out = _summary(names, point, values, n_episodes, level=level, min_episodes=min_episodes, reference=reference,
                   keep_draws=keep_draws)
    out["seeds"] = S
    for n in names:
        with np.errstate(invalid="ignore", divide="ignore"):
            own = [float(ratio(num[r].sum(axis=0), den[r].sum(axis=0))) for num, den in stacked[n] for r in range(len(num))]
        out["methods"][n].update(models=len(own), spread=float(np.nanmax(own) - np.nanmin(own)))
    return out


def holm(p: Sequence[float]) -> list[float]:
    """Holm–Bonferroni adjusted p-values (same order as ``p``).

    Parameters
    ----------
    p : sequence of float
        Unadjusted p-values of a family of comparisons.

    Returns
    -------
    list of float

    Examples
    --------
    >>> holm([0.01, 0.04, 0.03])
    [0.03, 0.06, 0.06]
    """
    p = np.asarray(p, dtype=float)
    order = np.argsort(p)
    m = len(p)
    adjusted = np.empty(m)
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * p[i]))
        adjusted[i] = running
    # not rounded: a rounding down could put an adjusted p below its raw p, and a comparison the
    # raw test keeps would be rejected (found by tests/test_properties.py)
    return [float(a) for a in adjusted]
