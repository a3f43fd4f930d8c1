"""Scores of plan execution per method, with intervals over episodes and paired differences.

Every method runs the same episodes (same deviations, start and sensor noise, see
:mod:`~contactbench.execution.control`), so a method's difference to the oracle is paired:
one bootstrap draw resamples episode indices, shared by all methods and all scores
(:func:`~contactbench.evaluation.statistics.ratio_bootstrap`, the study's bootstrap and p-value
rule). Per method (:class:`MethodScores`):

* ``success_rate`` (share of episodes that held the goal), with its 95 % interval, and its
  paired difference to the oracle (interval and a two-sided bootstrap p-value, Holm-corrected
  over the methods);
* ``time_to_goal`` [s] (mean over the method's successful episodes; the time the goal was
  entered), ``wrong_periods`` (control periods acted on a wrongly identified state, per
  episode), ``wrong_operator_periods`` (periods whose operator differs from the oracle's for
  the true state), ``peak_force`` [N] (mean of the episodes' peak period-mean contact force),
  ``jams_entered`` and ``jams_recovered`` (per episode), ``test_moves`` (per episode);
* ``gap_closed``: the share of the success-rate gap between the lower bound
  (``analytic-config``) and the oracle that the method closes (1: as the oracle; 0: as the
  lower bound; undefined when the gap is under one episode in a hundred).

**Closed-loop identification** (:func:`closed_loop_scores`, the ``closed_loop`` entry of
:class:`ExecutionScores`): every control period of every episode is a sample the method
identified inside the loop it steers. Over the periods whose true state is a catalogue state
and whose sensed pose lies in the workspace (the classifiers are not asked outside it), per
method: ``accuracy``, ``hard_ambiguity_accuracy`` and ``prior_defeating_accuracy`` as the
study defines them (:func:`~contactbench.evaluation.metrics.hard_ambiguous`,
:func:`~contactbench.evaluation.metrics.prior_defeating`: the reference analytic classifier fitted
on the execution's training rows), each with its interval over episodes, beside the same
model's **open-loop** value on the training dataset's scripted test split, and the change from
open to closed loop (its interval from the two independent bootstraps). The confusions that
remain in the loop are listed per method. The oracle, right by definition, is left out.
"""

from __future__ import annotations

from typing import TypedDict

import numpy as np
import pandas as pd

from contactbench.evaluation.intervals import Difference, difference
from contactbench.evaluation.statistics import interval, ratio_bootstrap

__all__ = ["summarize", "closed_loop_scores", "identification_sums", "MEAN_FIELDS", "LOWER", "UPPER",
           "LOOP_METRICS", "ExecutionScores", "MethodScores", "ToOracle", "ClosedLoop", "LoopScores"]

UPPER = "oracle"
LOWER = "analytic-config"
MEAN_FIELDS = ("wrong_periods", "wrong_operator_periods", "peak_force", "jams_entered", "jams_recovered",
               "test_moves", "safe_periods")
# the identification metrics of the closed loop, in the study's order of importance
LOOP_METRICS = ("accuracy", "hard_ambiguity_accuracy", "prior_defeating_accuracy")
CONFUSIONS = 5      # the most frequent closed-loop confusions kept per method


ToOracle = Difference   # a method's success rate against the oracle's, on the same episodes


class MethodScores(TypedDict, total=False):
    """One method's execution scores (see the module docstring); ``*_interval`` are [lo, hi]."""

    success_rate: float
    success_interval: list[float]
    time_to_goal: float           # [s]
    time_interval: list[float]
    outcomes: dict[str, int]      # outcome → episodes
    by_start: dict[str, float]    # start situation → success rate
    wrong_periods: float
    wrong_operator_periods: float
    peak_force: float             # [N]
    jams_entered: float
    jams_recovered: float
    test_moves: float
    safe_periods: float
    to_oracle: ToOracle           # every method but the oracle
    gap_closed: float


class LoopScores(TypedDict):
    """One identification metric of one method: closed loop, open loop, and the change."""

    closed: float
    closed_interval: list[float]
    closed_periods: int           # the periods scored (the metric's subset)
    open: float
    open_interval: list[float]
    open_rows: int
    change: float                 # closed − open
    change_interval: list[float]


class ClosedLoop(TypedDict, total=False):
    """The closed-loop identification scores (see the module docstring)."""

    periods: int                              # scored periods, all methods
    open_test_episodes: int                   # episodes of the scripted test split
    methods: dict[str, dict[str, LoopScores]]  # method → metric of LOOP_METRICS → scores
    confusions: dict[str, list[list]]         # method → [true, identified, periods], most frequent first
    best: dict[str, str]                      # metric → the method best in the closed loop
    state_mix: dict                           # scripted, executed: state → share of contact rows;
                                              # total_variation; by_method: method → distance


class ExecutionScores(TypedDict, total=False):
    """``execution.json``: what :func:`~contactbench.execution.run.run_execution` writes."""

    task: str
    plan: str                     # relative to the file's folder
    seed: int
    rate: float                   # [Hz]
    test_move: bool
    episodes: int
    n_boot: int
    methods: dict[str, MethodScores]
    gap: float                    # oracle − analytic-config success rate
    closed_loop: ClosedLoop
    command: str
    invocation_seconds: float


def _pair(lo: float, hi: float) -> list[float]:
    return [float(lo), float(hi)]


def summarize(records: pd.DataFrame, *, n_boot: int = 2000, seed: int = 0) -> ExecutionScores:
    """Per method, the scores of the module docstring; ``records`` has one row per method and
    episode (:data:`~contactbench.execution.policy.EPISODE_FIELDS`)."""
    methods = list(dict.fromkeys(records["method"]))
    episodes = np.array(sorted(set(records["episode"])))
    table = {m: records[records["method"] == m].set_index("episode").reindex(episodes) for m in methods}
    ones = np.ones(len(episodes))

    def boot(sums, reference=None):      # the same seed: every score on the same draws
        return ratio_bootstrap(sums, n_boot=n_boot, seed=seed, reference=reference)["methods"]

    def mean_sums(values):               # a mean over the episodes where the value is defined
        v = np.asarray(values, dtype=float)
        return [(np.nan_to_num(v), np.isfinite(v).astype(float))]

    success = {m: table[m]["success"].astype(float).to_numpy() for m in methods}
    rate = boot({m: [(success[m], ones)] for m in methods}, UPPER if UPPER in methods else None)
    ok = {m: table[m]["success"].astype(bool).to_numpy() for m in methods}
    times = boot({m: [(np.where(ok[m], table[m]["time_to_goal"].to_numpy(dtype=float), 0.0), ok[m].astype(float))]
                  for m in methods})
    fields = {f: boot({m: mean_sums(table[m][f]) for m in methods}) for f in MEAN_FIELDS}
    out: ExecutionScores = {"episodes": int(len(episodes)), "n_boot": n_boot, "methods": {}}
    for m in methods:
        t = table[m]
        row: MethodScores = {"success_rate": rate[m]["value"], "success_interval": _pair(rate[m]["lo"], rate[m]["hi"]),
                             "time_to_goal": times[m]["value"], "time_interval": _pair(times[m]["lo"], times[m]["hi"]),
                             "outcomes": {k: int(v) for k, v in t["outcome"].value_counts().items()},
                             "by_start": {k: float(v) for k, v in t.groupby("kind")["success"].mean().items()}}
        for f in MEAN_FIELDS:
            row[f] = fields[f][m]["value"]
            row[f + "_interval"] = _pair(fields[f][m]["lo"], fields[f][m]["hi"])
        if m != UPPER and UPPER in methods:
            row["to_oracle"] = difference(rate[m])
        out["methods"][m] = row
    if UPPER in methods and LOWER in methods:
        hi, lo = out["methods"][UPPER]["success_rate"], out["methods"][LOWER]["success_rate"]
        out["gap"] = hi - lo
        for m in methods:
            out["methods"][m]["gap_closed"] = (float((out["methods"][m]["success_rate"] - lo) / (hi - lo))
                                               if hi - lo >= 0.01 else float("nan"))
    return out


def identification_sums(frame: pd.DataFrame, episodes: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per metric of :data:`LOOP_METRICS`, the per-episode ``(right, rows)`` of one method's
    scored rows: ``frame`` has ``episode``, ``right`` and the subset flags ``hard`` and
    ``defeating``; ``episodes`` indexes the sums (shared by the methods)."""
    e = np.searchsorted(episodes, frame["episode"].to_numpy())
    right = frame["right"].to_numpy(dtype=float)
    out = {}
    for metric, mask in zip(LOOP_METRICS, (np.ones(len(frame), bool), frame["hard"].to_numpy(bool),
                                           frame["defeating"].to_numpy(bool))):
        out[metric] = (np.bincount(e, weights=right * mask, minlength=len(episodes)),
                       np.bincount(e, weights=mask.astype(float), minlength=len(episodes)))
    return out


def closed_loop_scores(closed: dict[str, pd.DataFrame], open_: dict[str, pd.DataFrame], *, n_boot: int = 2000,
                       seed: int = 0) -> ClosedLoop:
    """The closed-loop identification scores of the module docstring.

    Parameters
    ----------
    closed : dict
        Method → its scored control periods: ``episode``, ``state`` (true), ``identified``,
        ``right``, ``hard``, ``defeating`` (bool).
    open_ : dict
        Method → its rows of the scripted test split, with the same columns.
    n_boot, seed
        The bootstrap's draws (paired over the methods within each loop).
    """
    names = list(closed)
    out: ClosedLoop = {"periods": int(sum(len(f) for f in closed.values())), "open_test_episodes": 0,
                       "methods": {m: {} for m in names}, "confusions": {}, "best": {}}
    boots = {}
    for which, frames, draw_seed in (("closed", closed, seed), ("open", open_, seed + 1)):
        eps = np.unique(np.concatenate([f["episode"].to_numpy() for f in frames.values()]))
        if which == "open":
            out["open_test_episodes"] = int(len(eps))
        sums = {m: identification_sums(frames[m], eps) for m in names}
        boots[which] = {metric: ratio_bootstrap({m: [sums[m][metric]] for m in names}, n_boot=n_boot, seed=draw_seed,
                                                keep_draws=True)
                        for metric in LOOP_METRICS}
        counts = {m: {metric: int(sums[m][metric][1].sum()) for metric in LOOP_METRICS} for m in names}
        boots[which + "_counts"] = counts
    for metric in LOOP_METRICS:
        c, o = boots["closed"][metric], boots["open"][metric]
        out["best"][metric] = c["best"]
        for m in names:
            # the two loops' draws are independent samples: their difference's draws are too
            change = c["draws"][m] - o["draws"][m]
            out["methods"][m][metric] = {
                "closed": c["methods"][m]["value"], "closed_interval": _pair(c["methods"][m]["lo"], c["methods"][m]["hi"]),
                "closed_periods": boots["closed_counts"][m][metric],
                "open": o["methods"][m]["value"], "open_interval": _pair(o["methods"][m]["lo"], o["methods"][m]["hi"]),
                "open_rows": boots["open_counts"][m][metric],
                "change": c["methods"][m]["value"] - o["methods"][m]["value"], "change_interval": _pair(*interval(change))}
    for m in names:
        f = closed[m]
        wrong = f[~f["right"].to_numpy(bool)]
        counts = wrong.groupby(["state", "identified"]).size().sort_values(ascending=False, kind="stable")
        out["confusions"][m] = [[str(a), str(b), int(n)] for (a, b), n in counts.head(CONFUSIONS).items()]
    return out
