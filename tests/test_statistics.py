"""The one bootstrap of the comparison, the study and the execution (evaluation/statistics.py)."""

from __future__ import annotations

import numpy as np
import pytest

from contactbench.evaluation.statistics import (episode_sums, hierarchical_bootstrap, interval, paired_bootstrap,
                                                 ratio_bootstrap, two_sided_p)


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


# ------------------------------------------------------------ training noise
def _model(rng, p, episodes=40, rows=20):
    return rng.binomial(rows, p, episodes).astype(float), np.full(episodes, float(rows))


def test_one_training_set_and_seed_is_the_episode_bootstrap():
    rng = np.random.default_rng(3)
    a, b = _model(rng, 0.9), _model(rng, 0.8)
    h = hierarchical_bootstrap({"a": [[a]], "b": [[b]]}, n_boot=4000)
    r = ratio_bootstrap({"a": [a], "b": [b]}, n_boot=4000)
    for n in ("a", "b"):
        assert h["methods"][n]["value"] == r["methods"][n]["value"]
        assert h["methods"][n]["lo"] == pytest.approx(r["methods"][n]["lo"], abs=0.005)
        assert h["methods"][n]["hi"] == pytest.approx(r["methods"][n]["hi"], abs=0.005)
    assert h["methods"]["b"]["significant"] == r["methods"]["b"]["significant"] is True
    assert h["seeds"] == 1 and h["methods"]["a"]["models"] == 1 and h["methods"]["a"]["spread"] == 0
    # with groups: balanced accuracy, as the episode bootstrap scores it
    groups = rng.integers(0, 4, 800)
    episode = np.repeat(np.arange(40), 20)
    right = {"a": rng.random(800) < 0.9, "b": rng.random(800) < 0.6 + 0.1 * groups}
    sums = {n: episode_sums(v, episode, groups) for n, v in right.items()}
    hb = hierarchical_bootstrap({n: [[v]] for n, v in sums.items()}, balanced=True, n_boot=4000)
    rb = ratio_bootstrap({n: [v] for n, v in sums.items()}, balanced=True, n_boot=4000)
    for n in right:
        assert hb["methods"][n]["value"] == pytest.approx(rb["methods"][n]["value"])
        assert hb["methods"][n]["lo"] == pytest.approx(rb["methods"][n]["lo"], abs=0.006)


def test_the_spread_over_training_seeds_and_sets_widens_the_interval():
    rng = np.random.default_rng(5)
    # three training seeds per set whose models differ by several points, on three sets
    noisy = [[_model(rng, p) for p in (0.82, 0.9, 0.96)] for _ in range(3)]
    pooled = [[(sum(m[0] for m in models), sum(m[1] for m in models))] for models in noisy]
    wide = hierarchical_bootstrap({"m": noisy}, n_boot=2000)["methods"]["m"]
    narrow = hierarchical_bootstrap({"m": pooled}, n_boot=2000)["methods"]["m"]
    assert wide["value"] == pytest.approx(narrow["value"])       # the same rows: the same value
    assert wide["hi"] - wide["lo"] > 1.5 * (narrow["hi"] - narrow["lo"])
    assert wide["models"] == 9 and wide["spread"] > 0.1
    # training sets that differ: resampling them widens it again, beyond the per-set episode bootstrap
    sets = [[_model(rng, p)] for p in (0.7, 0.9, 0.95)]
    across = hierarchical_bootstrap({"m": sets}, n_boot=2000)["methods"]["m"]
    within = ratio_bootstrap({"m": [s[0] for s in sets]}, n_boot=2000)["methods"]["m"]
    assert across["value"] == pytest.approx(within["value"])
    assert across["hi"] - across["lo"] > 2 * (within["hi"] - within["lo"])


def test_hierarchical_differences_are_paired_and_refuse_mismatched_episodes():
    rng = np.random.default_rng(7)
    sets = [[_model(rng, 0.9) for _ in range(3)] for _ in range(3)]
    same = hierarchical_bootstrap({"a": sets, "b": sets}, n_boot=500, reference="a")["methods"]["b"]
    assert same["diff"] == 0 and same["diff_lo"] == same["diff_hi"] == 0 and not same["significant"]
    worse = [[(num * (rng.random(len(num)) < 0.8), den) for num, den in models] for models in sets]
    out = hierarchical_bootstrap({"a": sets, "b": worse}, n_boot=500, reference="a")["methods"]["b"]
    assert out["diff_hi"] < 0 and out["significant"]
    with pytest.raises(ValueError, match="episodes"):
        hierarchical_bootstrap({"a": sets, "b": [[_model(rng, 0.9, episodes=39)]] * 3})
    with pytest.raises(ValueError, match="dataset seeds"):
        hierarchical_bootstrap({"a": sets, "b": sets[:2]})


def test_one_rule_an_interval_that_excludes_zero_is_significant_and_holm_s_p_agrees():
    """Across many paired bootstraps of five close methods, every difference to the best is
    significant exactly when its reported interval excludes zero, and exactly when Holm's p is
    below 0.05: the interval is taken at the level of the Holm step that decides it."""
    from contactbench.evaluation.statistics import ratio_bootstrap

    rng = np.random.default_rng(0)
    seen = {True: 0, False: 0}
    for trial in range(40):
        base = rng.uniform(0.85, 0.95)
        sums = {f"m{j}": [(rng.binomial(20, base - rng.uniform(0, 0.05), 40).astype(float), np.full(40, 20.0))]
                for j in range(5)}
        out = ratio_bootstrap(sums, n_boot=1000, seed=trial)
        levels = []
        for name, e in out["methods"].items():
            if name == out["reference"]:
                continue
            excludes = e["diff_lo"] > 0 or e["diff_hi"] < 0
            assert e["significant"] == excludes == (e["p_holm"] < 0.05), (trial, name, e)
            assert 0.95 <= e["diff_level"] <= 1 - 0.05 / 4 + 1e-12
            levels.append(e["diff_level"])
            seen[excludes] += 1
    assert seen[True] > 20 and seen[False] > 20          # both kinds of comparison were met


def _episodes(rng, p, episodes=40, effect=0.0):
    """Per-episode sums of right rows of two methods on the same episodes: each episode has its own
    difficulty (a Beta around p), its rows 20-60, the second method right with the probability
    moved by ``effect``."""
    rows = rng.integers(20, 61, episodes).astype(float)
    difficulty = rng.beta(p * 20, (1 - p) * 20, episodes)
    a = rng.binomial(rows.astype(int), difficulty).astype(float)
    b = rng.binomial(rows.astype(int), np.clip(difficulty + effect, 0, 1)).astype(float)
    return a, b, rows


def test_the_95_percent_intervals_cover_the_truth_about_95_percent_of_the_time():
    """Coverage, measured: 300 simulated comparisons of known accuracy (0.8) and known paired
    difference (+0.05, and 0: then the difference is called significant in about 5 % of them);
    the episode bootstrap's intervals cover the truth in 95 % ± the simulation's error (and a
    percentile bootstrap's small undercoverage on 40 episodes)."""
    rng = np.random.default_rng(0)
    covered, covered_diff, false_alarms = 0, 0, 0
    n = 300
    for k in range(n):
        a, b, rows = _episodes(rng, 0.8, effect=0.05)
        r = ratio_bootstrap({"a": [(a, rows)], "b": [(b, rows)]}, n_boot=500, seed=k, reference="a")["methods"]
        # the truth is the population's pooled ratio: the mean difficulty's (the rows are independent of it)
        covered += r["a"]["lo"] <= 0.8 <= r["a"]["hi"]
        covered_diff += r["b"]["diff_lo"] <= 0.05 <= r["b"]["diff_hi"]
        a0, b0, rows0 = _episodes(rng, 0.8, effect=0.0)
        null = ratio_bootstrap({"a": [(a0, rows0)], "b": [(b0, rows0)]}, n_boot=500, seed=k, reference="a")["methods"]
        false_alarms += bool(null["b"]["significant"])
    assert 0.90 <= covered / n <= 0.99, covered / n
    assert 0.90 <= covered_diff / n <= 0.99, covered_diff / n
    assert false_alarms / n <= 0.09, false_alarms / n
