"""Scores of plan execution per method, with intervals over episodes and paired differences.

Every method runs the same episodes (same deviations, start and sensor noise, see
:mod:`~contactbench.execution.control`), so a method's difference to the oracle is paired:
one bootstrap draw resamples episode indices, shared by all methods. Per method:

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
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from contactbench.evaluation.statistics import holm

__all__ = ["summarize", "MEAN_FIELDS", "LOWER", "UPPER"]

UPPER = "oracle"
LOWER = "analytic-config"
MEAN_FIELDS = ("wrong_periods", "wrong_operator_periods", "peak_force", "jams_entered", "jams_recovered",
               "test_moves", "safe_periods")


def _interval(draws: np.ndarray) -> list[float]:
    draws = draws[np.isfinite(draws)]
    return [float(np.percentile(draws, 2.5)), float(np.percentile(draws, 97.5))] if len(draws) else [np.nan, np.nan]


def summarize(records: pd.DataFrame, *, n_boot: int = 2000, seed: int = 0) -> dict:
    """Per method, the scores of the module docstring; ``records`` has one row per method and
    episode (:data:`~contactbench.execution.policy.EPISODE_FIELDS`)."""
    methods = list(dict.fromkeys(records["method"]))
    episodes = np.array(sorted(set(records["episode"])))
    table = {m: records[records["method"] == m].set_index("episode").reindex(episodes) for m in methods}
    rng = np.random.default_rng(seed)
    draws = rng.integers(0, len(episodes), size=(n_boot, len(episodes)))
    success = {m: table[m]["success"].astype(float).to_numpy() for m in methods}
    out: dict = {"episodes": int(len(episodes)), "n_boot": n_boot, "methods": {}}
    boot = {m: np.nanmean(success[m][draws], axis=1) for m in methods}
    for m in methods:
        t = table[m]
        ok = t["success"].astype(bool).to_numpy()
        times = t["time_to_goal"].to_numpy(dtype=float)
        time_draws = np.array([np.nanmean(times[d][ok[d]]) if ok[d].any() else np.nan for d in draws[:500]])
        row = {"success_rate": float(np.nanmean(success[m])), "success_interval": _interval(boot[m]),
               "time_to_goal": float(np.nanmean(times[ok])) if ok.any() else float("nan"),
               "time_interval": _interval(time_draws),
               "outcomes": {k: int(v) for k, v in t["outcome"].value_counts().items()},
               "by_start": {k: float(v) for k, v in t.groupby("kind")["success"].mean().items()}}
        for f in MEAN_FIELDS:
            values = t[f].to_numpy(dtype=float)
            row[f] = float(np.nanmean(values))
            row[f + "_interval"] = _interval(np.nanmean(values[draws[:500]], axis=1))
        out["methods"][m] = row
    if UPPER in methods:
        diffs, ps = {}, []
        for m in methods:
            if m == UPPER:
                continue
            d = boot[m] - boot[UPPER]
            p = min(1.0, 2 * min(np.mean(d <= 0), np.mean(d >= 0))) if np.any(d != 0) else 1.0
            diffs[m] = {"difference": float(np.nanmean(success[m]) - np.nanmean(success[UPPER])),
                        "interval": _interval(d), "p": float(p)}
            ps.append(p)
        for (m, d), p in zip(diffs.items(), holm(ps)):
            d["p_holm"] = float(p)
            d["significant"] = bool(p < 0.05)
            out["methods"][m]["to_oracle"] = d
        if LOWER in methods:
            hi, lo = out["methods"][UPPER]["success_rate"], out["methods"][LOWER]["success_rate"]
            out["gap"] = hi - lo
            for m in methods:
                out["methods"][m]["gap_closed"] = (float((out["methods"][m]["success_rate"] - lo) / (hi - lo))
                                                   if hi - lo >= 0.01 else float("nan"))
    return out
