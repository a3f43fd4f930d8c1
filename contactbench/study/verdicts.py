"""The study's claims, computed from its intervals table alone (:mod:`~contactbench.study.tables`),
one row each, with the sentence a results page quotes.

Two kinds of claim, per group and headline metric:

``best``
    The best method (``winner``) against the runner-up (the next highest value):
    ``difference`` = runner-up − winner with its interval (``low``, ``high``) and Holm's p from
    the comparison with the best. It ``holds`` — the winner is significantly above the
    runner-up — when the comparison is significant: its interval excludes zero (the one rule of
    :func:`~contactbench.evaluation.statistics.hierarchical_bootstrap`, which Holm's p agrees
    with) on enough test episodes; a winner that does not beat its runner-up is reported as "not
    significantly above", and an interval that excludes zero on too few episodes says so.
``learned-analytic``, ``hybrid-analytic``, ``hybrid-learned``
    The best of one family against the best of the other (``winner`` the higher of the two):
    ``holds`` when their difference is significant by the same rule.
``oracle-gap``
    In an execution group (:mod:`~contactbench.study.loop`), the best method against the oracle
    (which identifies the true state): ``holds`` when it is significantly below it.
``safe-under-shift``
    Per task and metric, over the task's field groups (its models trained on the nominal rows,
    scored under a shift: ``trained_on = "nominal"``, not a transfer or an execution group): the
    methods never significantly below a group's best, by the same rule in each; the safe choice
    (``winner``) is the one of them with the highest worst value, and the numbers are those of
    its worst group (``condition``). ``holds`` when some method is never significantly below;
    else ``winner`` is the method with the highest worst value, named as not safe.
``crossing``
    On the learning curve (:mod:`~contactbench.study.curve`), per task, metric and method: the
    smallest number of training episodes from which the method (``winner``) stays significantly
    above ``analytic`` (``runner_up``) at every larger size, by the same rule at each size
    (``condition``: that size, ``all`` or ``never``; the numbers are those at that size, or with
    every training episode when never). ``holds`` when there is one.

A claim compares numbers of one study run only: the table it reads is one study's. Every number
a sentence quotes is a column of the same row.
"""

from __future__ import annotations

import math

from contactbench.study.config import ORACLE
from contactbench.study.curve import ALL, COMPARISON, REFERENCE

__all__ = ["verdicts", "VERDICT_COLUMNS", "METRIC_NAMES"]

# the metrics as users know them (the tables' names, in code font, beside them on the page)
METRIC_NAMES = {"success": "success rate in the loop", "loop_accuracy": "accuracy in the loop",
                "loop_hard_ambiguity_accuracy": "ambiguity-resolution accuracy in the loop",
                "accuracy": "accuracy", "hard_ambiguity_accuracy": "ambiguity-resolution accuracy",
                "prior_defeating_accuracy": "prior-defeating accuracy", "balanced_accuracy": "balanced accuracy",
                "hard_ambiguity_balanced": "balanced ambiguity-resolution accuracy", "e5_recall": "E5 recall",
                "e6_recall": "E6 recall", "two_contact_recall": "two-contact recall"}

VERDICT_COLUMNS = ["claim", "group", "task", "condition", "metric", "winner", "runner_up", "winner_value",
                   "runner_up_value", "difference", "low", "high", "p_holm", "holds", "text"]


def _few(row, holds: bool) -> str:
    """The words for an interval that excludes zero on too few test episodes to be called."""
    excludes = row["difference_low"] > 0 or row["difference_high"] < 0
    return f"; on {int(row['episodes'])} test episodes, too few to call it" if excludes and not holds else ""


def _number(x: float, sign: bool = False) -> str:
    if not math.isfinite(x):
        return "–"
    return f"{x:+.3f}" if sign else f"{x:.3f}"


def _where(group: str, condition: str) -> str:
    return f"{group}" if condition == "nominal" else f"{group} ({condition})"


def verdicts(intervals):
    """Every claim of an intervals table (see the module docstring) as one tidy frame.

    Parameters
    ----------
    intervals : pandas.DataFrame
        :func:`~contactbench.study.tables.interval_table`'s frame (``intervals.parquet``).

    Returns
    -------
    pandas.DataFrame
        One row per claim, the columns of :data:`VERDICT_COLUMNS`.

    Examples
    --------
    >>> import pandas as pd
    >>> nan = float("nan")
    >>> table = pd.DataFrame([
    ...     dict(group="paper", task="paper", condition="nominal", metric="accuracy", comparison="best",
    ...          method="a", kind="hybrid", value=0.98, reference="a", difference=nan, difference_low=nan,
    ...          difference_high=nan, p_holm=nan, significant=False, episodes=100),
    ...     dict(group="paper", task="paper", condition="nominal", metric="accuracy", comparison="best",
    ...          method="b", kind="learned", value=0.95, reference="a", difference=-0.03, difference_low=-0.05,
    ...          difference_high=-0.01, p_holm=0.004, significant=True, episodes=100)])
    >>> print(verdicts(table).loc[0, "text"])
    paper, accuracy: `a` is best, 0.980, significantly above `b` (0.950; -0.030 [-0.050, -0.010], Holm p = 0.004)
    """
    import pandas as pd

    rows = []
    for (group, metric), part in intervals.groupby(["group", "metric"], sort=False):
        first = part.iloc[0]
        common = {"group": group, "task": first["task"], "condition": first["condition"], "metric": metric}
        where = f"{_where(group, first['condition'])}, {METRIC_NAMES.get(metric, metric)}"
        best = part[part["comparison"] == "best"]
        winner = best[best["method"] == best["reference"]]
        others = best[best["method"] != best["reference"]].sort_values("value", ascending=False, kind="stable")
        if len(winner) and len(others):
            w, r = winner.iloc[0], others.iloc[0]
            holds = bool(r["significant"])
            text = (f"{where}: `{w['method']}` is best, {_number(w['value'])}, "
                    f"{'significantly' if holds else 'not significantly'} above `{r['method']}` "
                    f"({_number(r['value'])}; {_number(r['difference'], True)} [{_number(r['difference_low'], True)}, "
                    f"{_number(r['difference_high'], True)}], Holm p = {r['p_holm']:.3g})"
                    + _few(r, holds))
            rows.append({**common, "claim": "best", "winner": w["method"], "runner_up": r["method"],
                         "winner_value": w["value"], "runner_up_value": r["value"], "difference": r["difference"],
                         "low": r["difference_low"], "high": r["difference_high"], "p_holm": r["p_holm"],
                         "holds": holds, "text": text})
            # in an execution group: how far the best is from the oracle, which identifies the true state
            gap = part[(part["comparison"] == f"vs-{ORACLE}") & (part["method"] == w["method"])]
            if len(gap):
                g = gap.iloc[0]
                below = bool(g["significant"]) and g["difference"] < 0
                rows.append({**common, "claim": "oracle-gap", "winner": ORACLE, "runner_up": w["method"],
                             "winner_value": g["value"] - g["difference"], "runner_up_value": g["value"],
                             "difference": g["difference"], "low": g["difference_low"], "high": g["difference_high"],
                             "p_holm": g["p_holm"], "holds": below,
                             "text": f"{where}: the best, `{w['method']}`, is {'significantly' if below else 'not significantly'} "
                                     f"below the oracle (the true state identifies): {_number(g['difference'], True)} "
                                     f"[{_number(g['difference_low'], True)}, {_number(g['difference_high'], True)}]"})
        for _, f in part[(part["comparison"] != "best") & ~part["comparison"].str.startswith("vs-")].iterrows():
            a, b = f["comparison"].split("-", 1)
            higher = f["difference"] >= 0
            winner_family, loser_family = (a, b) if higher else (b, a)
            winner_name, loser_name = (f["method"], f["reference"]) if higher else (f["reference"], f["method"])
            lookup = dict(zip(best["method"], best["value"]))
            holds = bool(f["significant"])
            text = (f"{where}: the best {winner_family} method (`{winner_name}`) is "
                    f"{'significantly' if holds else 'not significantly'} above the best {loser_family} "
                    f"(`{loser_name}`): {a} − {b} {_number(f['difference'], True)} "
                    f"[{_number(f['difference_low'], True)}, {_number(f['difference_high'], True)}]" + _few(f, holds))
            rows.append({**common, "claim": f["comparison"], "winner": winner_name, "runner_up": loser_name,
                         "winner_value": lookup.get(winner_name, math.nan),
                         "runner_up_value": lookup.get(loser_name, math.nan), "difference": f["difference"],
                         "low": f["difference_low"], "high": f["difference_high"], "p_holm": f["p_holm"],
                         "holds": holds, "text": text})
    if "train_episodes" in intervals:
        rows += _crossings(intervals)
    if "trained_on" in intervals:
        rows += _safe_choices(intervals)
    return pd.DataFrame(rows, columns=VERDICT_COLUMNS)


def _size(value) -> float:
    return math.inf if value == ALL else float(value)


def _crossings(intervals) -> list[dict]:
    """The learning curve's claims of an intervals table (see the module docstring): one per
    task, metric and method of the ``vs-analytic`` rows, in the verdict table's columns
    (:data:`VERDICT_COLUMNS`, ``claim = "crossing"``; ``condition`` the crossing's size, or
    ``never``).

    Parameters
    ----------
    intervals : pandas.DataFrame
        ``intervals.parquet``'s frame; its ``train_episodes`` column names each row's size
        (``"all"`` for the nominal group).

    Returns
    -------
    list of dict
    """
    rows = []
    curve = intervals[intervals["comparison"] == COMPARISON]
    for (task, metric, name), part in curve.groupby(["task", "metric", "method"], sort=False):
        part = part.assign(order=part["train_episodes"].map(_size)).sort_values("order", kind="stable")
        if ALL not in set(part["train_episodes"]) or len(part) < 2:
            continue                 # a curve needs its sizes and its last point
        above = [bool(r["significant"]) and r["difference"] > 0 for _, r in part.iterrows()]
        start = next((k for k in range(len(above)) if all(above[k:])), None)
        at = part.iloc[start] if start is not None else part.iloc[-1]
        where = str(at["train_episodes"]) if start is not None else "never"
        points = "; ".join(f"{r['train_episodes']}: {_number(r['difference'], True)} "
                           f"[{_number(r['difference_low'], True)}, {_number(r['difference_high'], True)}]"
                           for _, r in part.iterrows())
        if start is None:
            said = f"never significantly above `{REFERENCE}`, not even with every training episode"
        elif where == ALL:
            said = f"significantly above `{REFERENCE}` only with every training episode"
        else:
            said = f"significantly above `{REFERENCE}` from {where} training episodes on"
        text = (f"{task}, {METRIC_NAMES.get(metric, metric)}: `{name}` is {said} "
                f"(`{name}` − `{REFERENCE}` by training episodes: {points})")
        rows.append({"claim": "crossing", "group": at["group"], "task": task, "condition": where, "metric": metric,
                     "winner": name, "runner_up": REFERENCE, "winner_value": at["value"],
                     "runner_up_value": at["value"] - at["difference"], "difference": at["difference"],
                     "low": at["difference_low"], "high": at["difference_high"], "p_holm": at["p_holm"],
                     "holds": start is not None, "text": text})
    return rows


SHIFT_METRICS = ("accuracy", "hard_ambiguity_accuracy")


def _safe_choices(intervals) -> list[dict]:
    """The ``safe-under-shift`` claims of an intervals table (see the module docstring)."""
    rows = []
    best = intervals[(intervals["comparison"] == "best") & (intervals["trained_on"] == "nominal")
                     & (intervals["condition"] != "nominal")]
    for (task, metric), part in best.groupby(["task", "metric"], sort=False):
        if metric not in SHIFT_METRICS:
            continue
        part = part[part["group"].str.startswith(f"{task}@")]      # not a transfer: scored on its own task
        groups = list(dict.fromkeys(part["group"]))
        if len(groups) < 2:
            continue
        everywhere = [m for m, n in part.groupby("method").size().items() if n == len(groups)]
        if not everywhere:
            continue
        below = {m: bool(part[part["method"] == m]["significant"].any()) for m in everywhere}
        worst = {m: part[part["method"] == m].sort_values("value", kind="stable").iloc[0] for m in everywhere}
        safe = [m for m in everywhere if not below[m]]
        pool = safe or everywhere
        name = max(pool, key=lambda m: (worst[m]["value"], m))
        w = worst[name]
        conditions = ", ".join(f"`{g.split('@', 1)[1]}`" for g in groups)
        if safe:
            said = (f"`{name}` is the safe choice: never significantly below the best of any shift ({conditions}), "
                    f"its worst {_number(w['value'])} [{_number(w['low'])}, {_number(w['high'])}] under "
                    f"`{w['condition']}`" + (f"; also never below: {', '.join(f'`{m}`' for m in safe if m != name)}"
                                             if len(safe) > 1 else ""))
        else:
            said = (f"no method is safe: each is significantly below the best under some shift ({conditions}); "
                    f"`{name}` has the highest worst value, {_number(w['value'])} [{_number(w['low'])}, "
                    f"{_number(w['high'])}] under `{w['condition']}`")
        rows.append({"claim": "safe-under-shift", "group": w["group"], "task": task, "condition": w["condition"],
                     "metric": metric, "winner": name, "runner_up": w["reference"], "winner_value": w["value"],
                     "runner_up_value": w["value"] - (0.0 if math.isnan(w["difference"]) else w["difference"]),
                     "difference": w["difference"], "low": w["difference_low"], "high": w["difference_high"],
                     "p_holm": w["p_holm"], "holds": bool(safe),
                     "text": f"{task} under shift, {METRIC_NAMES.get(metric, metric)}: {said}"})
    return rows
