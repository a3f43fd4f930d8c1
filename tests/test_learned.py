"""Learned classifiers, hybrids, history filters, streams and model files."""

from __future__ import annotations

import pickle
import warnings

import numpy as np
import pytest

from contactbench.analytic import AnalyticClassifier
from contactbench.analytic.tare import TaredClassifier
from contactbench.analytic.filters import HistoryFilter, transition_matrix
from contactbench.learned import (HGBClassifier, HybridClassifier, MLPClassifier, SequenceClassifier,
                                  SVMClassifier, load_model, save_model)
from contactbench.learned.features import SensedFeatures
from estimator_checks import CATALOGUE_LABELS, SIX_COLUMNS, assert_checks
from contactbench.learned.persistence import UnsafeModelFile

FAST = {"mlp": dict(hidden=(64,), epochs=40), "gru": dict(hidden=32, epochs=20, window=4),
        "gru-episode": dict(hidden=32, epochs=30, window=None, episodes_per_batch=4, chunk=10, lr=1e-2)}


def _models(task):
    return {
        "svm": SVMClassifier(task, max_train=1500),
        "hgb": HGBClassifier(task, max_iter=60),
        "mlp": MLPClassifier(task, **FAST["mlp"]),
        "gru": SequenceClassifier(task, **FAST["gru"]),
        "hybrid-mlp": HybridClassifier(MLPClassifier(task, **FAST["mlp"])),
        "hybrid-mlp-bits": HybridClassifier(MLPClassifier(task, **FAST["mlp"]), mode="bits"),
        "hybrid-gru": HybridClassifier(SequenceClassifier(task, **FAST["gru"])),
        "gru-episode": SequenceClassifier(task, **FAST["gru-episode"]),
        "hybrid-gru-bits": HybridClassifier(SequenceClassifier(task, **FAST["gru-episode"]), mode="bits"),
        "analytic+hmm": HistoryFilter(mode="hmm", task=task),
        "analytic+graph": HistoryFilter(mode="graph", task=task),
        "analytic+keep": HistoryFilter(mode="keep", task=task),
        "analytic+bayes": HistoryFilter(mode="hmm", task=task, emission="likelihood"),
        "analytic+tare": TaredClassifier(task=task),
        "analytic+online-tare": TaredClassifier(task=task, online=True),
        "hybrid-mlp+hmm": HistoryFilter(HybridClassifier(MLPClassifier(task, **FAST["mlp"])), task=task,
                                        emission="posterior"),
        "hybrid-gru+hmm": HistoryFilter(HybridClassifier(SequenceClassifier(task, **FAST["gru"])), task=task,
                                        emission="posterior", classifier_history=True),
        # the robust gates and the ablations (issue 44)
        "hybrid-mlp+online-tare": HybridClassifier(MLPClassifier(task, **FAST["mlp"]),
                                                   TaredClassifier(task=task, online=True)),
        "hybrid-gru+online-tare+hmm": HistoryFilter(HybridClassifier(SequenceClassifier(task, **FAST["gru"]),
                                                                     TaredClassifier(task=task, online=True)),
                                                    task=task, emission="posterior", classifier_history=True),
        "hybrid-mlp-soft": HybridClassifier(MLPClassifier(task, **FAST["mlp"]), mode="soft"),
        "hybrid-gru-soft+hmm": HistoryFilter(HybridClassifier(SequenceClassifier(task, **FAST["gru"]), mode="soft"),
                                             task=task, emission="posterior", classifier_history=True),
        "mlp+hmm": HistoryFilter(MLPClassifier(task, **FAST["mlp"]), task=task, emission="posterior"),
        "gru+hmm": HistoryFilter(SequenceClassifier(task, **FAST["gru"]), task=task, emission="posterior",
                                 classifier_history=True),
    }


HISTORY = {"gru", "hybrid-gru", "gru-episode", "hybrid-gru-bits", "analytic+hmm", "analytic+graph", "analytic+keep",
           "analytic+bayes", "analytic+tare", "analytic+online-tare",
           "hybrid-mlp+hmm", "hybrid-gru+hmm", "hybrid-mlp+online-tare", "hybrid-gru+online-tare+hmm",
           "hybrid-gru-soft+hmm", "mlp+hmm", "gru+hmm"}


def _kw(name, episode):
    return {"episode": episode} if name in HISTORY else {}


@pytest.fixture(scope="module")
def fitted(learned_extra, paper, tiny_splits):
    X, y, e = tiny_splits["train"]
    out = {}
    for name, model in _models(paper).items():
        out[name] = model.fit(X, y, **_kw(name, e))
    return out


@pytest.mark.slow
def test_every_method_fits_and_predicts_over_the_catalogue(paper, fitted, tiny_splits):
    X, y, e = tiny_splits["test"]
    majority = np.mean(y == max(set(y), key=list(y).count))
    for name, model in fitted.items():
        assert tuple(model.classes_) == paper.state_order, name
        p = model.predict_proba(X, **_kw(name, e))
        assert p.shape == (len(X), len(paper.state_order))
        np.testing.assert_allclose(p.sum(axis=1), 1.0, atol=1e-9, err_msg=name)
        pred = model.predict(X, **_kw(name, e))
        assert set(pred) <= set(paper.state_order)
        acc = np.mean(pred == y)
        assert acc > majority, (name, acc, majority)   # each learns more than the majority class


def test_hybrid_mask_never_leaves_nonempty_candidates(paper, fitted, tiny_splits):
    X, _, e = tiny_splits["test"]
    for name in ("hybrid-mlp", "hybrid-gru"):
        model = fitted[name]
        cand = model.candidates(X)
        pred = model.predict(X, **_kw(name, e))
        col = np.array([paper.state_order.index(s) for s in pred])
        has = cand.any(axis=1)
        assert cand[np.arange(len(X)), col][has].all(), name
        # where there are no candidates, the learned answer stands
        learned = model.learned_.predict(X, **_kw(name, e))
        np.testing.assert_array_equal(pred[~has], learned[~has])


def test_features_are_the_documented_ones():
    X = np.array([[0.1, 0.2, -np.pi / 2, 3.0, 4.0, 0.12 * 12.0]])
    F = SensedFeatures().fit(X).transform(X)
    np.testing.assert_allclose(F[0, :4], [0.1, 0.2, 0.0, -1.0], atol=1e-12)
    np.testing.assert_allclose(F[0, 4:7], np.array([3, 4, 12]) / 13.0)
    np.testing.assert_allclose(F[0, 7], np.log(13.0 + 1e-3))
    # extra columns (candidate bits) pass through
    assert SensedFeatures().fit(np.c_[X, [[1.0]]]).transform(np.c_[X, [[1.0]]])[0, -1] == 1.0


def test_one_row_s_features_are_the_batch_s_to_the_bit():
    """The streams' one-row features (row_features) against the batch's, on wrenches from zero
    (the log's floor) to large, with extra columns and with another length."""
    from contactbench.learned.features import row_features, sensed_features

    rng = np.random.default_rng(2)
    n = 20_000
    X = np.column_stack([rng.uniform(-0.1, 0.1, (n, 2)), rng.uniform(-4, 4, n),
                         rng.normal(size=(n, 3)) * rng.choice([0.0, 1e-4, 1.0, 30.0], (n, 3)),
                         rng.integers(0, 2, (n, 2)).astype(float)])
    for length, cols in ((0.12, 6), (0.07, 8)):
        assert np.array_equal(np.array([row_features(x, length) for x in X[:, :cols]]),
                              sensed_features(X[:, :cols], length))


def test_label_outside_the_catalogue_is_refused(paper, tiny_splits):
    X, y, _ = tiny_splits["train"]
    bad = y.copy()
    bad[0] = "other"
    with pytest.raises(ValueError, match="not states of the task's catalogue"):
        SVMClassifier(paper).fit(X, bad)


def test_svm_size_strategy_is_chosen_and_recorded(paper, tiny_splits):
    X, y, _ = tiny_splits["train"]
    small = SVMClassifier(paper, max_train=10 * len(X)).fit(X, y)
    assert small.strategy_ == "exact" and small.n_train_ <= len(X)
    sub = SVMClassifier(paper, max_train=300).fit(X, y)
    assert sub.strategy_ == "subsample" and sub.n_train_ < 0.5 * len(X)
    ny = SVMClassifier(paper, max_train=300, large="nystroem", n_components=100).fit(X, y)
    assert ny.strategy_ == "nystroem"
    assert np.mean(ny.predict(X) == y) > 0.5


class _Stub:
    """A classifier whose candidates and probabilities are given (for the hand-made chain)."""

    def __init__(self, task, cand):
        self.task, self.cand = task, cand

    def get_params(self, deep=True):
        return {"task": self.task, "cand": self.cand}

    def set_params(self, **p):
        for k, v in p.items():
            setattr(self, k, v)
        return self

    def fit(self, X, y):
        self.classes_ = np.array(self.task.state_order, dtype=object)
        return self

    def candidates(self, X):
        return self.cand[X[:, 0].astype(int)]

    def predict_proba(self, X):
        c = self.candidates(X).astype(float)
        c[~c.any(1)] = 1.0
        return c / c.sum(1, keepdims=True)


def test_hmm_on_a_hand_made_chain(paper):
    S = len(paper.state_order)
    i = {s: paper.state_order.index(s) for s in ("E0", "E1", "E5", "E3")}
    # training chain: E0 E0 E1 E1 E1 E5 | E0 E0 (two episodes)
    y = np.array(["E0", "E0", "E1", "E1", "E1", "E5", "E0", "E0"], dtype=object)
    ep = np.array([0, 0, 0, 0, 0, 0, 1, 1])
    cand = np.zeros((6, S), dtype=bool)
    cand[0, [i["E0"]]] = True                      # row kinds: 0 only E0
    cand[1, [i["E1"], i["E5"]]] = True            # 1: E1 or E5
    cand[2, [i["E3"]]] = True                      # 2: only E3 (never seen, not adjacent to E1)
    # 3: no candidate at all
    f = HistoryFilter(_Stub(paper, cand), mode="hmm", task=paper, smoothing=1.0, floor=1e-3)
    X = np.zeros((len(y), 6))
    f.fit(X, y, episode=ep)
    A = paper.graph.matrix() | np.eye(S, dtype=bool)
    counts = np.where(A, 1.0, 1e-3)
    for a, b in [("E0", "E0"), ("E0", "E1"), ("E1", "E1"), ("E1", "E1"), ("E1", "E5"), ("E0", "E0")]:
        counts[i[a], i[b]] += 1
    T = counts / counts.sum(1, keepdims=True)
    np.testing.assert_allclose(f.transitions_, T)
    np.testing.assert_allclose(transition_matrix(np.array([i[s] for s in y]), ep, paper.graph.matrix(), 1.0, 1e-3), T)
    # the known posterior of the sequence E0-only, then {E1, E5}, then {E1, E5}
    seq = np.array([[0], [1], [1], [2], [3]]) * np.ones((1, 6))
    post = f.predict_proba(seq)
    b = f.initial_ * cand[0]
    b = b / b.sum()
    expect = [b]
    for k in (1, 1):
        b = (b @ T) * cand[k]
        b = b / b.sum()
        expect.append(b)
    np.testing.assert_allclose(post[:3], np.array(expect), rtol=1e-12, atol=1e-15)
    assert post[2, i["E1"]] > post[2, i["E5"]]     # E0 -> E1 was seen, E0 -> E5 was not
    # a transition never seen (E1 -> E3): the floor lets the filter follow the evidence
    assert np.argmax(post[3]) == i["E3"] and np.isfinite(post[3]).all()
    # no candidate: the posterior vanishes and restarts from the classifier's own answer
    np.testing.assert_allclose(post[4], np.full(S, 1.0 / S))


def test_streams_give_the_batch_numbers(paper, fitted, tiny_splits):
    X, _, e = tiny_splits["test"]
    first = e == e[0]
    from contactbench.learned.streaming import stream as stream_of

    for name in ("gru", "analytic+hmm", "analytic+graph", "analytic+keep", "hybrid-gru", "hybrid-mlp",
                 "hybrid-mlp-bits", "svm", "analytic+bayes", "hybrid-mlp+hmm", "hybrid-gru+hmm", "gru-episode",
                 "hybrid-gru-bits", "analytic+tare", "analytic+online-tare", "hgb", "mlp",
                 "hybrid-mlp+online-tare", "hybrid-gru+online-tare+hmm", "hybrid-mlp-soft", "hybrid-gru-soft+hmm",
                 "mlp+hmm", "gru+hmm"):
        model = fitted[name]
        batch = model.predict_proba(X[first], **_kw(name, e[first]))
        stream = stream_of(model)
        online = np.array([stream.update(x)[1] for x in X[first]])
        np.testing.assert_allclose(online, batch, rtol=1e-5, atol=1e-6, err_msg=name)
        stream.reset()
        state, p = stream.update(X[first][0])
        assert state == model.classes_[np.argmax(batch[0])]
    with pytest.raises(ValueError, match="NaN"):     # the MLP's numpy stream refuses what the batch refuses
        stream_of(fitted["mlp"]).update([np.nan, 0, 0, 0, 0, 0])


def test_the_tabular_streams_give_scikit_learns_numbers(paper, tiny_splits):
    """One sample at a time through the trees' flat arrays (contactbench.learned.forest) and the
    calibrated SVM's (contactbench.learned.svc): the same
    probabilities as scikit-learn's batch, over the catalogue, with the features and without, for
    many classes and for two; a sample that is not finite is refused as the batch refuses it."""
    from contactbench.learned.streaming import stream as stream_of
    from contactbench.learned.tabular import TabularStream

    X, y, _ = tiny_splits["train"]
    T = tiny_splits["test"][0][:200]
    two = np.where(y == "E0", "E0", "E3")
    for model, rows in ((HGBClassifier(paper, max_iter=40), y), (HGBClassifier(paper, max_iter=40), two),
                        (HGBClassifier(paper, features=None, max_iter=20), y),
                        (SVMClassifier(paper, max_train=800), y), (SVMClassifier(paper, max_train=800), two),
                        (SVMClassifier(paper, features=None, max_train=800), y)):
        model.fit(X, rows)
        s = stream_of(model)
        assert isinstance(s, TabularStream) and s._fast is not None
        online = np.array([s.update(x)[1] for x in T])
        np.testing.assert_allclose(online, model.predict_proba(T), rtol=0, atol=1e-12)
        assert [s.update(x)[0] for x in T[:20]] == list(model.predict(T[:20]))
    with pytest.raises(ValueError, match="NaN"):
        s.update([np.nan, 0, 0, 0, 0, 0])
    # missing values go where each split sent the training's
    from sklearn.ensemble import HistGradientBoostingClassifier

    from contactbench.learned.forest import Forest

    rng = np.random.default_rng(0)
    Z = rng.normal(size=(400, 3))
    Z[rng.random(Z.shape) < 0.2] = np.nan
    hgb = HistGradientBoostingClassifier(max_iter=15).fit(Z, np.nan_to_num(Z[:, 0]) + np.nan_to_num(Z[:, 1]) > 0)
    forest = Forest(hgb)
    np.testing.assert_allclose([forest.predict_proba(z) for z in Z[:100]], hgb.predict_proba(Z[:100]), rtol=0, atol=1e-12)


def test_history_methods_are_causal(fitted, tiny_splits):
    """The estimate at sample t does not change when any later sample of its episode changes
    (here: every sample after t replaced by another episode's samples, and by noise)."""
    X, _, e = tiny_splits["test"]
    ep = e == e[0]
    Xe = X[ep]
    t = len(Xe) // 2
    rng = np.random.default_rng(0)
    other = X[~ep][:len(Xe) - t - 1] if (~ep).sum() >= len(Xe) - t - 1 else Xe[::-1][:len(Xe) - t - 1]
    noisy = Xe[t + 1:] + rng.normal(size=Xe[t + 1:].shape) * [0.002, 0.002, 0.02, 2.0, 2.0, 0.05]
    for name in sorted(HISTORY):
        model = fitted[name]
        base = model.predict_proba(Xe, episode=np.zeros(len(Xe), int))[:t + 1]
        for tail in (other, noisy):
            changed = np.concatenate([Xe[:t + 1], tail])
            again = model.predict_proba(changed, episode=np.zeros(len(changed), int))[:t + 1]
            np.testing.assert_allclose(again, base, rtol=1e-9, atol=1e-12, err_msg=name)


@pytest.mark.slow
def test_models_save_and_load_without_pickle(tmp_path, paper, fitted, tiny_splits):
    X, _, e = tiny_splits["test"]
    for name, model in fitted.items():
        path = save_model(model, tmp_path / name)
        again = load_model(path)
        np.testing.assert_allclose(again.predict_proba(X, **_kw(name, e)), model.predict_proba(X, **_kw(name, e)),
                                   rtol=1e-6, atol=1e-9, err_msg=name)
    an = AnalyticClassifier(paper).fit(X, tiny_splits["test"][1])
    assert (load_model(save_model(an, tmp_path / "analytic")).predict(X) == an.predict(X)).all()


def test_a_file_that_needs_unpickling_is_refused(tmp_path, fitted):
    import torch

    evil = tmp_path / "evil.pt"
    torch.save({"kind": "MLPClassifier", "payload": _Stub}, evil)   # a class: only pickle can carry it
    with pytest.raises(UnsafeModelFile, match="unpickling"):
        load_model(evil)
    raw = tmp_path / "model.pkl"
    raw.write_bytes(pickle.dumps(fitted["svm"]))
    with pytest.raises(UnsafeModelFile, match="pickle files are refused"):
        load_model(raw)


# scikit-learn's estimator checks, with tiny settings; what cannot apply, and why
NOT_APPLICABLE = {
    "svm": {"check_class_weight_classifiers": "the probabilities (and predict, their argmax) are Platt-calibrated "
                                              "on the unweighted labels, which undoes an extreme weighting "
                                              "(1000 : 0.0001); the weights move the SVM's boundary only"},
    "hgb": {},
    "mlp": {},
    "gru": {"check_methods_sample_order_invariance": "a row's prediction depends on the rows before it in "
                                                     "its episode (the model's history, by design)",
            "check_methods_subset_invariance": "the same: a subset changes each row's history"},
}


@pytest.mark.requires("torch")
def test_the_hybrid_passes_scikit_learn_estimator_checks(paper):
    hybrid = HybridClassifier(MLPClassifier(paper, hidden=(16,), epochs=5))
    # the hybrid's fit passes keyword arguments on (eval_set), so scikit-learn also feeds it
    # sample weights with integer labels: refused for the labels, like the checks above
    labels = CATALOGUE_LABELS["check_dtype_object"]
    assert_checks(hybrid, {**SIX_COLUMNS, **CATALOGUE_LABELS, "check_classifiers_one_label_sample_weights": labels},
                  min_passed=20)


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.requires("torch") if n in ("mlp", "gru") else ())
                                  for n in NOT_APPLICABLE])
@pytest.mark.slow
def test_scikit_learn_estimator_checks(name):
    from sklearn.utils.estimator_checks import check_estimator

    est = {"svm": SVMClassifier(features=None), "hgb": HGBClassifier(features=None, max_iter=20),
           "mlp": MLPClassifier(features=None, epochs=40, hidden=(32,), lr=1e-2, patience=40),
           "gru": SequenceClassifier(features=None, epochs=40, hidden=16, window=3, lr=1e-2, patience=40)}[name]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        results = check_estimator(est, on_fail=None, expected_failed_checks=NOT_APPLICABLE[name])
    status = {}
    for r in results:
        status.setdefault(r["check_name"], set()).add(r["status"])
    assert sorted(n for n, s in status.items() if "failed" in s) == []
    assert {n for n, s in status.items() if "xfail" in s} == set(NOT_APPLICABLE[name])
    assert sum(s == {"passed"} for s in status.values()) >= 40


@pytest.mark.requires("torch")
def test_traps_are_said(paper, tiny_splits):
    """A scaler in front of the sensed features, and history without episodes, are warned about."""
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    X, y, e = tiny_splits["train"]
    with pytest.warns(UserWarning, match="look standardized"):
        make_pipeline(StandardScaler(), SVMClassifier(paper, max_train=500)).fit(X, y)
    with warnings.catch_warnings():
        warnings.simplefilter("error")            # SI input: no warning
        SVMClassifier(paper, max_train=500).fit(X, y)
    gru = SequenceClassifier(paper, **FAST["gru"]).fit(X, y, episode=e)
    with pytest.warns(UserWarning, match="episode=None treats all"):
        gru.predict(X)
    with pytest.warns(UserWarning, match="episode=None treats all"):
        HistoryFilter(task=paper).fit(X, y).predict(X)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gru.predict(X, episode=e)
    bad = X.copy()
    bad[3, 4] = np.nan
    for model in (HGBClassifier(paper, max_iter=5), MLPClassifier(paper, **FAST["mlp"])):
        with pytest.raises(ValueError, match="^X: Input X contains NaN"):
            model.fit(bad, y)


def test_a_taring_gate_keeps_the_true_state_among_its_candidates_under_a_sensor_offset(paper, fitted, tiny_splits):
    """Under an offset of four sensor boxes the plain gate's candidates lose the true state on most
    rows (the force test is unsound); the online-tare gate's, of the tared samples, keep it, and
    the hybrid then answers inside them."""
    X, y, e = tiny_splits["test"]
    biased = X.copy()
    biased[:, 3:6] += 4 * np.array([paper.bounds.sensor_force, paper.bounds.sensor_force, paper.bounds.sensor_torque])
    col = np.array([paper.state_order.index(s) for s in y])

    def soundness(cand):
        return cand[np.arange(len(y)), col].mean()

    plain, tared = fitted["hybrid-mlp"], fitted["hybrid-mlp+online-tare"]
    assert soundness(plain.candidates(biased)) < 0.6
    cand = tared.candidates(biased, episode=e)
    assert soundness(cand) > 0.99
    pred = tared.predict(biased, episode=e)
    has = cand.any(axis=1)
    assert cand[np.arange(len(y)), [paper.state_order.index(s) for s in pred]][has].all()
    assert not tared.mask_emissions and plain.mask_emissions


def test_the_soft_gate_spans_the_mask_and_the_learner(paper, fitted, tiny_splits):
    """epsilon 0 is the mask, 1 the learner alone; "auto" takes the weight of the grid whose worse
    accuracy on the validation rows, clean and offset by two sensor boxes, is the best."""
    from sklearn.frozen import FrozenEstimator

    from contactbench.learned.hybrid import SOFT_EPSILONS

    X, y, _ = tiny_splits["train"]
    Xv, yv, _ = tiny_splits["val"]
    T = tiny_splits["test"][0]
    mlp = fitted["hybrid-mlp"].learned_
    mask = HybridClassifier(FrozenEstimator(mlp)).fit(X, y)
    zero = HybridClassifier(FrozenEstimator(mlp), mode="soft", epsilon=0.0).fit(X, y)
    one = HybridClassifier(FrozenEstimator(mlp), mode="soft", epsilon=1.0).fit(X, y)
    np.testing.assert_allclose(zero.predict_proba(T), mask.predict_proba(T))
    np.testing.assert_allclose(one.predict_proba(T), mlp.predict_proba(T))
    auto = HybridClassifier(FrozenEstimator(mlp), mode="soft").fit(X, y, eval_set=(Xv, yv))
    assert auto.epsilon_ in SOFT_EPSILONS
    from contactbench.learned.hybrid import SOFT_OFFSET_BOXES

    b = paper.bounds
    shifted = np.c_[Xv[:, :3], Xv[:, 3:6] + SOFT_OFFSET_BOXES * np.array([b.sensor_force, b.sensor_force, b.sensor_torque])]
    worst = {eps: min(np.mean(m.predict(Xv) == yv), np.mean(m.predict(shifted) == yv))
             for eps in SOFT_EPSILONS
             for m in [HybridClassifier(FrozenEstimator(mlp), mode="soft", epsilon=eps).fit(X, y)]}
    assert worst[auto.epsilon_] == max(worst.values())
    with pytest.raises(Exception, match="epsilon"):
        HybridClassifier(FrozenEstimator(mlp), mode="soft", epsilon=2.0).fit(X, y)
    # a gate whose task is a name, as the study builds it (its first run failed here: 'str' has no bounds)
    named = HybridClassifier(FrozenEstimator(mlp), AnalyticClassifier("paper"), mode="soft").fit(X, y, eval_set=(Xv, yv))
    assert named.epsilon_ == auto.epsilon_
