"""The one bootstrap of the comparison, the study and the execution (evaluation/statistics.py)."""

from __future__ import annotations

import numpy as np
import pytest

from contactbench.evaluation.statistics import interval, paired_bootstrap, ratio_bootstrap, two_sided_p


def test_differences_are_to_the_reference_when_one_is_named():
    rng = np.random.default_rng(0)
    upper = (rng.random(60) < 0.95).astype(float)
    lower = upper * (rng.random(60) < 0.6)
    ones = np.ones(60)
    out = ratio_bootstrap({"oracle": [(upper, ones)], "method": [(lower, ones)]}, n_boot=500, reference="oracle")
    m = out["methods"]["method"]
    assert out["reference"] == "oracle" and "diff" not in out["methods"]["oracle"]
    assert m["diff"] == pytest.approx(lower.mean() - upper.mean()) and m["diff_hi"] < 0 and m["significant"]
    # the same seed draws the same episodes: two calls are paired, and keep_draws shows it
    a = ratio_bootstrap({"x": [(upper, ones)]}, n_boot=200, seed=4, keep_draws=True)["draws"]["x"]
    b = ratio_bootstrap({"x": [(upper, ones)], "y": [(lower, ones)]}, n_boot=200, seed=4, keep_draws=True)["draws"]["x"]
    assert np.array_equal(a, b)


def test_a_ratio_of_sums_per_episode_is_the_metric_over_the_rows():
    """Methods may score different rows of the same episodes (an execution's periods): the value
    is the ratio of the summed counts, as the metric over all rows."""
    right = {"a": np.array([3.0, 0.0, 5.0]), "b": np.array([1.0, 1.0, 1.0])}
    rows = {"a": np.array([4.0, 2.0, 5.0]), "b": np.array([1.0, 3.0, 1.0])}
    out = ratio_bootstrap({n: [(right[n], rows[n])] for n in right}, n_boot=300)
    assert out["methods"]["a"]["value"] == pytest.approx(8 / 11) and out["methods"]["b"]["value"] == pytest.approx(3 / 5)
    assert out["few_episodes"] and not out["methods"]["b"]["significant"]     # 3 episodes support no finding


def test_an_undefined_metric_is_never_best_nor_saturated():
    zero, one = np.zeros(30), np.ones(30)
    out = ratio_bootstrap({"empty": [(zero, zero)], "perfect": [(one, one)]}, n_boot=100)
    assert out["best"] == "perfect" and out["methods"]["perfect"]["saturated"]
    empty = out["methods"]["empty"]
    assert np.isnan(empty["value"]) and not empty["saturated"] and np.isnan(empty["lo"]) and empty["p"] == 1.0


def test_the_p_value_is_never_below_what_the_draws_can_show():
    assert two_sided_p(np.full(999, 0.3)) == pytest.approx(1 / 1000)
    assert two_sided_p(np.r_[np.full(500, 1.0), np.full(500, -1.0)]) == 1.0
    assert two_sided_p(np.array([np.nan, np.nan])) == 1.0
    lo, hi = interval(np.r_[np.arange(100.0), np.nan])
    assert lo == pytest.approx(2.475) and hi == pytest.approx(96.525)


def test_paired_bootstrap_is_the_ratio_bootstrap_of_its_episode_sums():
    rng = np.random.default_rng(2)
    episode = np.repeat(np.arange(25), 8)
    a, b = rng.random(200) < 0.8, rng.random(200) < 0.7
    p = paired_bootstrap({"a": a, "b": b}, [episode], n_boot=300, seed=1)
    sums = {n: [(np.bincount(episode, weights=v.astype(float)), np.bincount(episode).astype(float))]
            for n, v in (("a", a), ("b", b))}
    r = ratio_bootstrap(sums, n_boot=300, seed=1)
    assert p["methods"] == r["methods"]
