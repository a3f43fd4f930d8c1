"""The study's claims from its intervals table alone (contactbench.study.verdicts), on small
synthetic tables: an interval that excludes zero is a claim that holds, one that does not is
"not significantly", and every number a sentence quotes is its row's."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from contactbench.evaluation.statistics import ratio_bootstrap
from contactbench.study.verdicts import VERDICT_COLUMNS, verdicts

NAN = math.nan


def _row(method, value, reference, difference=NAN, low=NAN, high=NAN, p_holm=NAN, significant=False,
         comparison="best", kind="learned", group="paper", condition="nominal", metric="accuracy", episodes=100):
    return dict(group=group, task="paper", condition=condition, metric=metric, comparison=comparison, method=method,
                kind=kind, value=value, low=value - 0.01, high=value + 0.01, reference=reference,
                difference=difference, difference_low=low, difference_high=high, p=p_holm, p_holm=p_holm,
                significant=significant, rows=1000, episodes=episodes, dataset_seeds=3)


def test_an_interval_that_excludes_zero_is_a_claim_that_holds_and_one_that_does_not_is_not():
    table = pd.DataFrame([
        _row("hybrid", 0.98, "hybrid", kind="hybrid"),
        _row("mlp", 0.95, "hybrid", -0.03, -0.05, -0.01, 0.004, True),
        _row("svm", 0.90, "hybrid", -0.08, -0.10, -0.06, 0.001, True),
        _row("hybrid", 0.91, "hybrid", kind="hybrid", metric="prior_defeating_accuracy"),
        _row("mlp", 0.90, "hybrid", -0.01, -0.03, +0.01, 0.30, False, metric="prior_defeating_accuracy"),
    ])
    out = verdicts(table)
    assert list(out.columns) == VERDICT_COLUMNS and len(out) == 2
    acc, pd_ = out.iloc[0], out.iloc[1]
    assert (acc.claim, acc.winner, acc.runner_up, acc.holds) == ("best", "hybrid", "mlp", True)   # the runner-up, not svm
    assert (acc.difference, acc.low, acc.high, acc.p_holm) == (-0.03, -0.05, -0.01, 0.004)
    assert acc.text == ("paper, accuracy: `hybrid` is best, 0.980, significantly above `mlp` "
                        "(0.950; -0.030 [-0.050, -0.010], Holm p = 0.004)")
    assert not pd_.holds and "not significantly above `mlp`" in pd_.text and "[-0.030, +0.010]" in pd_.text


def test_too_few_episodes_are_said_and_a_family_claim_names_its_winner():
    table = pd.DataFrame([
        _row("hybrid", 0.98, "hybrid", kind="hybrid", condition="bias-2x-field", group="paper@bias-2x-field", episodes=8),
        _row("analytic", 0.90, "hybrid", -0.08, -0.12, -0.04, 0.01, False, kind="analytic",
             condition="bias-2x-field", group="paper@bias-2x-field", episodes=8),
        # the best learned below the best analytic: the analytic family wins that claim
        _row("mlp", 0.85, "analytic", -0.05, -0.07, -0.03, 0.002, True, comparison="learned-analytic",
             condition="bias-2x-field", group="paper@bias-2x-field"),
    ])
    out = verdicts(table).set_index("claim")
    assert not out.loc["best", "holds"] and out.loc["best", "text"].endswith("on 8 test episodes, too few to call it")
    assert out.loc["best", "text"].startswith("paper@bias-2x-field (bias-2x-field), accuracy:")
    family = out.loc["learned-analytic"]
    assert (family.winner, family.runner_up, family.holds) == ("analytic", "mlp", True)
    assert "the best analytic method (`analytic`) is significantly above the best learned (`mlp`)" in family.text


def test_claims_from_a_real_bootstrap_hold_exactly_when_their_interval_excludes_zero():
    """From the statistics' own output: the one rule carries through the table to the claim."""
    rng = np.random.default_rng(3)
    rows = []
    for g in range(12):
        sums = {m: [(rng.binomial(20, p, 40).astype(float), np.full(40, 20.0))]
                for m, p in (("a", 0.92), ("b", 0.92 - 0.004 * g), ("c", 0.80))}
        boot = ratio_bootstrap(sums, n_boot=500, seed=g)
        for name, e in boot["methods"].items():
            ref = boot["reference"]
            rows.append(_row(name, e["value"], ref, *((e["diff"], e["diff_lo"], e["diff_hi"], e["p_holm"],
                                                      e["significant"]) if name != ref else ()), group=f"g{g}"))
    out = verdicts(pd.DataFrame(rows))
    assert len(out) == 12
    for _, claim in out.iterrows():
        assert claim.holds == (claim.low > 0 or claim.high < 0) == (claim.p_holm < 0.05)
    assert out.holds.any() and not out.holds.all()


def test_the_learning_curve_crosses_where_every_larger_size_is_significantly_above_analytic():
    def point(method, size, difference, significant, group=None):
        return {**_row(method, 0.9 + difference, "analytic", difference, difference - 0.01, difference + 0.01, 0.01,
                       significant, comparison="vs-analytic",
                       group=group or ("paper" if size == "all" else f"paper@train-{size}"),
                       condition="nominal" if size == "all" else f"train-{size}"), "train_episodes": size}

    table = pd.DataFrame([
        # mlp: below at 10, above from 50 on -> crosses at 50
        point("mlp", "10", -0.05, True), point("mlp", "50", 0.02, True), point("mlp", "all", 0.04, True),
        # gru: above at 10, not at 50, above with all -> only with every episode
        point("gru", "10", 0.03, True), point("gru", "50", 0.01, False), point("gru", "all", 0.03, True),
        # svm: never significantly above (a significant difference below is not above)
        point("svm", "10", -0.02, True), point("svm", "50", 0.00, False), point("svm", "all", -0.01, True),
        # hgb: no last point, no curve
        point("hgb", "10", 0.05, True), point("hgb", "50", 0.05, True),
    ])
    out = verdicts(table).set_index("winner")
    assert set(out.index) == {"mlp", "gru", "svm"} and set(out["claim"]) == {"crossing"}
    assert (out.loc["mlp", "condition"], out.loc["mlp", "holds"], out.loc["mlp", "difference"]) == ("50", True, 0.02)
    assert out.loc["mlp", "group"] == "paper@train-50" and "from 50 training episodes on" in out.loc["mlp", "text"]
    assert "10: -0.050 [-0.060, -0.040]; 50: +0.020 [+0.010, +0.030]; all: +0.040" in out.loc["mlp", "text"]
    assert (out.loc["gru", "condition"], out.loc["gru", "holds"]) == ("all", True)
    assert "only with every training episode" in out.loc["gru", "text"]
    assert (out.loc["svm", "condition"], out.loc["svm", "holds"], out.loc["svm", "difference"]) == ("never", False, -0.01)
    assert "never significantly above `analytic`" in out.loc["svm", "text"]


def test_the_safe_choice_under_shift_is_never_significantly_below_a_shifts_best():
    def shifted(method, condition, value, significant, best=False):
        return {**_row(method, value, "top" if not best else method, NAN if best else value - 0.95,
                       NAN if best else value - 0.96, NAN if best else value - 0.94, 0.01, significant,
                       group=f"paper@{condition}", condition=condition), "train_episodes": "", "trained_on": "nominal"}

    table = pd.DataFrame([
        # bias: a best, b within it, c below
        shifted("a", "bias", 0.95, False, best=True), shifted("b", "bias", 0.94, False), shifted("c", "bias", 0.90, True),
        # drift: b best, a within, c below
        shifted("b", "drift", 0.93, False, best=True), shifted("a", "drift", 0.92, False), shifted("c", "drift", 0.80, True),
        # a transfer (scored on another task) does not count
        {**shifted("c", "to-chamfered", 0.99, False, best=True), "task": "chamfered", "group": "paper@to-chamfered"},
    ])
    out = verdicts(table)
    safe = out[out["claim"] == "safe-under-shift"]
    assert len(safe) == 1
    row = safe.iloc[0]
    # a and b are never below; b's worst (0.93 under drift) beats a's (0.92 under drift)
    assert (row.winner, row.condition, row.holds, row.winner_value) == ("b", "drift", True, 0.93)
    assert "`b` is the safe choice" in row.text and "also never below: `a`" in row.text
    # when every method is below somewhere, the best worst is named, and the claim does not hold
    table.loc[table["method"].isin(["a", "b"]) & ~table["method"].eq(table["reference"]), "significant"] = True
    row = verdicts(table).query("claim == 'safe-under-shift'").iloc[0]
    assert not row.holds and "no method is safe" in row.text
