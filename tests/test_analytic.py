"""The analytic DC/DG classifier: soundness, the fast path, the paper's situations, the API."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import linprog

from contactbench import ContactBenchError
from contactbench.analytic import AnalyticClassifier, ConfigurationDomains, ForceDomains, in_cone_plus_box
from contactbench.analytic.cones import in_plane_projection
from contactbench.analytic.filters import HistoryFilter
from estimator_checks import CATALOGUE_LABELS, SIX_COLUMNS, assert_checks
from contactbench.testing import CONFIG_BOUNDS, FORCE_BOUNDS, catalogued, config_worst_cases, samples, shrunk, wrenches



@pytest.fixture(scope="module")
def random_cases(paper):
    """At least 10,000 sensed samples over the catalogue's states, deviations drawn in the bounds."""
    X, sets, _ = samples(paper, 36, 400, seed=7)
    return catalogued(paper, X, sets)


@pytest.fixture(scope="module")
def worst_cases(paper):
    X, names = config_worst_cases(paper)
    cols = [[c.name for c in paper.contacts].index(n) for n in names]
    return X, np.array(cols)


@pytest.mark.slow
def test_sound_on_random_deviations(paper, random_cases):
    X, y = random_cases
    assert len(X) >= 10_000
    assert len(set(y)) >= 30  # E1–E6 and most other states are represented
    for name in ("E1", "E2", "E3", "E4", "E5", "E6"):
        assert (y == paper.state_order.index(name)).sum() >= 50, name
    cand = AnalyticClassifier(paper).candidates(X)
    missed = ~cand[np.arange(len(y)), y]
    assert missed.sum() == 0, [paper.state_order[i] for i in y[missed][:10]]


def test_sound_on_configuration_worst_cases(paper, worst_cases):
    X, cols = worst_cases
    assert len(X) >= 50 and len(set(cols)) >= 5
    kinds = np.array([paper.contacts[c].kind for c in cols])
    assert (kinds == 1).sum() >= 30 and (kinds == 2).sum() >= 20   # both types of basic contact
    inside = ConfigurationDomains(paper).contains(X)[np.arange(len(X)), cols]
    assert inside.all()


@pytest.mark.parametrize("bound", CONFIG_BOUNDS)
def test_mutation_shrunk_bound_is_caught(paper, worst_cases, bound):
    """With one bound shrunk by 5 % in the classifier (data still at the full bounds), misses appear."""
    X, cols = worst_cases
    mutated = shrunk(paper, bound)
    inside = ConfigurationDomains(mutated).contains(X)[np.arange(len(X)), cols]
    kinds = np.array([paper.contacts[c].kind for c in cols])
    assert (~inside[kinds == 1]).sum() > 0 and (~inside[kinds == 2]).sum() > 0   # each type's cases bite


@pytest.fixture(scope="module")
def multi_cases(paper):
    """The closed-form worst cases of the multi-contact states (configuration and force)."""
    from contactbench.testing import multi_config_worst_cases, multi_force_worst_cases

    Xc, nc = multi_config_worst_cases(paper)
    Xf, nf = multi_force_worst_cases(paper)
    return (Xc, np.array([paper.state_order.index(n) for n in nc]),
            Xf, np.array([paper.state_order.index(n) for n in nf]))


@pytest.mark.slow
def test_sound_on_multi_contact_worst_cases(paper, multi_cases):
    """Every multi-contact state of the catalogue, pushed to its DC's edge (aligned translations)
    and to its friction edges (every side, grasp and box corner): zero misses."""
    Xc, cc, Xf, cf = multi_cases
    multi = {i for i, s in enumerate(paper.states) if len(s.contacts) >= 2}
    assert set(cc) == multi and set(cf) == multi
    clf = AnalyticClassifier(paper)
    assert clf.config_compatible(Xc)[np.arange(len(Xc)), cc].all()
    assert clf.candidates(Xf)[np.arange(len(Xf)), cf].all()


@pytest.mark.parametrize("bound", CONFIG_BOUNDS)
def test_mutation_is_caught_by_multi_contact_cases(paper, multi_cases, bound):
    """The multi-contact configuration cases reach their domains' edges: each configuration
    bound shrunk by 5 % in the classifier misses some of them."""
    Xc, cc, _, _ = multi_cases
    mutated = shrunk(paper, bound)
    assert (~AnalyticClassifier(mutated).config_compatible(Xc)[np.arange(len(Xc)), cc]).sum() > 0


def _lp_in_cone_plus_box(w, G, box):
    """Reference: is there λ >= 0 with |G^T λ - w| <= box (componentwise)?"""
    n = len(G)
    A = np.vstack([G.T, -G.T])
    bnd = np.concatenate([w + box, box - w])
    res = linprog(np.zeros(n), A_ub=A, b_ub=bnd, bounds=[(0, None)] * n, method="highs")
    return res.status == 0


def test_fast_force_test_equals_lp_near_the_boundary(paper, random_cases):
    X, y = random_cases
    fd = ForceDomains(paper)
    rng = np.random.default_rng(3)
    rows = rng.choice(len(X), 300, replace=False)
    gens = fd.generators(X[rows])
    agree, n_in, n_out = 0, 0, 0
    for r_i, r in enumerate(rows):
        G = fd.state_generators(gens, paper.states[y[r]].contacts)[r_i]
        # a point of the cone pushed out of it by about the box size: near the boundary
        lam = rng.exponential(size=len(G))
        base = lam @ G
        base /= np.linalg.norm(base)
        for _ in range(4):
            w = base + rng.normal(size=3) * fd.box * rng.uniform(0.5, 3)
            fast = bool(in_cone_plus_box(w[None], G[None], fd.box)[0])
            ref = _lp_in_cone_plus_box(w, G, fd.box)
            agree += fast == ref
            n_in += ref
            n_out += not ref
    assert agree == 1200
    assert n_in > 100 and n_out > 100  # both sides of the boundary were exercised


def _dc_only(clf, X, names):
    conf = clf.config_compatible(X)[0]
    return {n for n, c in zip(clf.states, conf) if c and n in names}


def test_paper_configuration_alone_identifies_e3_and_e4(paper):
    clf = AnalyticClassifier(paper)
    paper_states = {"E1", "E2", "E3", "E4", "E5", "E6"}
    for name in ("E3", "E4"):
        q = paper.state(name).witness.pose
        assert _dc_only(clf, q[None], paper_states) == {name}


def test_paper_force_resolves_e5_among_e1_e4_e5(paper):
    clf = AnalyticClassifier(paper)
    s = paper.state("E5")
    q = s.witness.pose
    assert {"E1", "E4", "E5"} <= _dc_only(clf, q[None], {"E1", "E4", "E5"})
    names = [c.name for c in paper.all_contacts]
    holds = np.zeros((500, len(names)), bool)
    for c in s.contacts:
        holds[:, names.index(c)] = True
    qs = np.repeat(q[None], 500, 0)
    X = np.concatenate([qs, wrenches(paper, s.witness.geometry, holds, qs, np.random.default_rng(0))], 1)
    f = clf.force_compatible(X)
    e1, e4, e5 = (clf.states.index(n) for n in ("E1", "E4", "E5"))
    assert f[:, e5].all()
    assert (f[:, e5] & ~f[:, e4] & ~f[:, e1]).any()   # the paper's picture C-3
    assert (f[:, e5] & f[:, e4]).any()                # ... and C-2: not always resolvable


def test_paper_contact_type2_force_domain_is_invariant_with_phi(paper):
    fd = ForceDomains(paper, contact="paper", robot=False, sensor=False)
    phis = np.linspace(-2.4, -0.7, 7)
    X = np.stack([np.zeros(7), np.full(7, 0.1), phis, *np.zeros((3, 7))], 1)
    gens = fd.generators(X)
    for k, c in enumerate(fd.contacts):
        spread = np.ptp(gens[k], axis=0).max()
        if c.kind == 2:
            assert spread < 1e-12, c.name
        else:
            assert spread > 1e-3, c.name   # type 1 turns with the gripper
    cond = ForceDomains(paper, contact="conditioned", robot=False, sensor=False).generators(X)
    k2 = next(k for k, c in enumerate(fd.contacts) if c.kind == 2)
    assert np.ptp(cond[k2], axis=0).max() > 1e-6  # the conditioned point moves with the pose


def test_opposite_single_domains_combine_to_every_direction(paper):
    """Two single-contact DGr of opposite sign that overlap in the dual plane span every direction.

    With ``contact="paper"`` the block's corners hv_1 and hv_2 may touch anywhere along the
    peg's sides pe_3 and pe_2: both DGr hold forces along one line across the peg, in
    opposite senses (opposite torque signs, overlapping dual points).
    """
    fd = ForceDomains(paper, contact="paper", robot=False, sensor=False)
    X = np.array([[0.0, 0.1, -np.pi / 2, 0, 0, 0]])
    gens = fd.generators(X)
    a, b = (fd.state_generators(gens, {c})[0] for c in ("hv_1-pe_3", "hv_2-pe_2"))
    d = np.random.default_rng(1).normal(size=(3000, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    inside = lambda G: in_cone_plus_box(d, np.repeat(G[None], len(d), 0), np.zeros(3))  # noqa: E731
    assert inside(a).mean() < 0.1 and inside(b).mean() < 0.1
    assert inside(np.concatenate([a, b])).all()
    # the overlap with opposite signs: a force across the peg along y_s through P_r (hv_1
    # pushing on pe_3) and its opposite (hv_2 pushing on pe_2), one in each cone
    f = np.array([[0.0, 1.0, 0.0]])
    has = lambda G, w: bool(in_cone_plus_box(w, G[None], np.zeros(3))[0])  # noqa: E731
    assert has(a, f) and has(b, -f) and not has(a, -f) and not has(b, f)


# ---------------------------------------------------------------------------- API
def test_estimator_contract(paper, random_cases):
    from sklearn.base import clone

    X, y = random_cases
    names = np.array(paper.state_order, dtype=object)[y]
    clf = AnalyticClassifier(paper)
    assert clf.states == paper.state_order
    assert clone(clf).get_params() == clf.get_params()
    fitted = clf.fit(X[:2000], names[:2000])
    assert fitted is clf
    assert list(clf.classes_) == list(paper.state_order)
    assert clf.prior_.sum() == pytest.approx(1)
    proba = clf.predict_proba(X[:500])
    assert proba.shape == (500, len(paper.states))
    np.testing.assert_allclose(proba.sum(1), 1)
    pred = clf.predict(X[:500])
    cand = clf.candidates(X[:500])
    unique = cand.sum(1) == 1
    assert (pred[unique] == np.array(paper.state_order, dtype=object)[cand[unique].argmax(1)]).all()
    # the prior's tie-break: among candidates, the most frequent training label
    many = np.flatnonzero(cand.sum(1) > 1)
    for r in many[:50]:
        c = np.flatnonzero(cand[r])
        assert pred[r] == clf.classes_[c[np.argmax(clf.prior_[c])]]
    assert (pred == names[:500]).mean() > 0.3


def test_outside_the_workspace(paper):
    clf = AnalyticClassifier(paper).fit(np.zeros((1, 6)) + [0, 0.1, -1.5, 0, 0, 0], ["E0"])
    X = np.array([[0.5, 0.1, -1.57, 0, 0, 0], [0.0, 0.2, -1.57, 0, 0, 0]])
    assert not clf.candidates(X)[0].any()
    assert list(clf.predict(X)) == ["outside", "E0"]
    assert clf.inside(X).tolist() == [False, True]


def test_bad_input_is_refused(paper):
    clf = AnalyticClassifier(paper)
    with pytest.raises(ValueError, match="X contains NaN"):
        clf.candidates(np.array([[0, 0.1, np.nan, 0, 0, 0]]))
    with pytest.raises(ValueError, match="X contains infinity"):
        clf.candidates(np.array([[0, 0.1, 0, np.inf, 0, 0]]))
    with pytest.raises(ValueError, match=r"shape \(n_samples, 6\)"):
        clf.candidates(np.zeros((3, 4)))
    with pytest.raises(ContactBenchError, match="'contact' parameter of AnalyticClassifier"):
        AnalyticClassifier(paper, contact="exact").candidates(np.zeros((1, 6)))
    from sklearn.exceptions import NotFittedError

    with pytest.raises(NotFittedError):
        AnalyticClassifier(paper).predict(np.zeros((1, 6)))


def test_options_change_the_domains(paper, random_cases):
    X, y = random_cases
    X = X[:3000]
    base = AnalyticClassifier(paper).candidates(X).sum()
    paper_contact = AnalyticClassifier(paper, contact="paper").candidates(X).sum()
    rigid = AnalyticClassifier(paper, block="rigid").candidates(X).sum()
    assert paper_contact >= base   # the conditioned contact point is the tighter
    assert rigid <= base           # a rigid block tilts its edges less


@pytest.fixture(scope="module")
def force_cases(paper):
    from contactbench.testing import force_worst_cases

    X, names = force_worst_cases(paper)
    return X, np.array([paper.state_order.index(n) for n in names])


def test_sound_on_force_worst_cases(paper, force_cases):
    X, cols = force_cases
    assert len(X) >= 500 and len(set(cols)) >= 10
    kinds = {paper.contact(c).kind for i in set(cols) for c in paper.states[i].contacts}
    assert kinds == {1, 2}
    clf = AnalyticClassifier(paper)
    assert clf.force_compatible(X)[np.arange(len(X)), cols].all()
    assert clf.candidates(X)[np.arange(len(X)), cols].all()


@pytest.mark.parametrize("bound", FORCE_BOUNDS)
def test_mutation_shrunk_force_bound_is_caught(paper, force_cases, bound):
    """μ or a sensor bound shrunk by 5 % in the classifier: the force worst cases find misses."""
    X, cols = force_cases
    ok = AnalyticClassifier(shrunk(paper, bound)).force_compatible(X)[np.arange(len(X)), cols]
    assert (~ok).sum() > 0


def test_scikit_learn_estimator_checks(paper):
    assert_checks(AnalyticClassifier(paper), {**SIX_COLUMNS, **CATALOGUE_LABELS}, min_passed=20)


def test_the_history_filter_passes_scikit_learn_estimator_checks(paper):
    assert_checks(HistoryFilter(task=paper), {**SIX_COLUMNS, **CATALOGUE_LABELS}, min_passed=20)


@pytest.mark.slow
def test_prefilters_never_reject_a_compatible_wrench(paper, random_cases):
    """The 2-D necessary conditions run before the H-form (the force plane, and the two torque
    planes of multi-contact states): sound on every state, and each prunes."""
    X, _ = random_cases
    X = X[:3000].copy()
    rng = np.random.default_rng(4)
    X[:, 3:6] = rng.normal(size=(len(X), 3)) * [5.0, 5.0, 0.5]
    fd = ForceDomains(paper)
    w = X[:, 3:6] / np.array([1.0, 1.0, fd.length])
    wrong = dict.fromkeys([(0, 1), (1, 2), (0, 2)], 0)
    pruned = dict.fromkeys(wrong, 0)
    for s in paper.states:
        if not s.contacts:
            continue
        G = fd.state_generators(fd.generators(X), s.contacts)
        full = in_cone_plus_box(w, G, fd.box)
        for axes in wrong:
            pre = in_plane_projection(w, G, fd.box, axes)
            wrong[axes] += int(np.sum(full & ~pre))
            pruned[axes] += int(np.sum(~pre))
        # one generator per friction-cone edge gives the same force-plane answer
        np.testing.assert_array_equal(in_plane_projection(w, G[:, ::2], fd.box, (0, 1)),
                                      in_plane_projection(w, G, fd.box, (0, 1)))
    assert all(v == 0 for v in wrong.values()), wrong
    assert pruned[(0, 1)] > 0.3 * len(X) * (len(paper.states) - 1)
    assert min(pruned.values()) > 0.1 * len(X) * (len(paper.states) - 1), pruned


@pytest.mark.slow
@pytest.mark.parametrize("contact", ["conditioned", "paper"])
def test_force_test_equals_an_lp_on_every_path(paper, random_cases, contact):
    """``compatible`` as a whole — the sub-state shortcut, the prefilters and the H-form of a
    batch, and the one padded call of a single sample — answers as an LP on the same cones."""
    X, y = random_cases
    rng = np.random.default_rng(8)
    X = X[rng.choice(len(X), 100, replace=False)].copy()   # over GROUP_BELOW: the batch path
    X[::2, 3:6] += rng.normal(size=(50, 3)) * [0.3, 0.3, 0.01]
    fd = ForceDomains(paper, contact=contact)
    states = [s.contacts for s in paper.states]
    batch = fd.compatible(X, states)
    single = np.concatenate([fd.compatible(X[r:r + 1], states) for r in range(len(X))])
    gens = fd.generators(X)
    w = X[:, 3:6] / np.array([1.0, 1.0, fd.length])
    lp = np.zeros_like(batch)
    for j, s in enumerate(states):
        if not s:
            lp[:, j] = np.all(np.abs(w) <= fd.box + 1e-12, axis=1)
            continue
        G = fd.state_generators(gens, s)
        lp[:, j] = [_lp_in_cone_plus_box(w[r], G[r], fd.box) for r in range(len(X))]
    assert 0.05 < lp.mean() < 0.95
    np.testing.assert_array_equal(batch, lp)
    np.testing.assert_array_equal(single, lp)


@pytest.fixture(scope="module")
def rim_cases(paper):
    X, sets, _ = samples(paper, 16, 300, seed=21, rim=True)
    return catalogued(paper, X, sets)


@pytest.mark.slow
def test_sound_on_deviations_at_their_bounds(paper, rim_cases):
    """Every deviation on the rim of its bound (random directions), over every state the search
    finds on those geometries — type-2 and multi-contact states included."""
    X, y = rim_cases
    assert len(set(y)) >= 25 and len(X) >= 3000
    kinds = {paper.contact(c).kind for i in set(y) for c in paper.states[i].contacts}
    assert kinds == {1, 2}
    cand = AnalyticClassifier(paper).candidates(X)
    missed = ~cand[np.arange(len(y)), y]
    assert missed.sum() == 0, [paper.state_order[i] for i in y[missed][:10]]


@pytest.mark.slow
@pytest.mark.parametrize("rim", [False, True])
def test_rigid_option_is_sound_on_rigid_deviations(paper, rim):
    """``block="rigid"`` on blocks moved by one rigid motion (plus per-vertex shape error),
    inside the bounds and on their rim: zero misses, with both contact options."""
    X, sets, _ = samples(paper, 10, 300, seed=13, rim=rim, block="rigid")
    X, y = catalogued(paper, X, sets)
    assert len(set(y)) >= 25 and len(X) >= 2000
    for contact in ("conditioned", "paper"):
        cand = AnalyticClassifier(paper, contact=contact, block="rigid").candidates(X)
        assert cand[np.arange(len(y)), y].all(), contact


@pytest.mark.slow      # its rim samples take 10 s on 2 cores (the slow rim test's fixture)
def test_rigid_option_relies_on_a_rigid_block(paper, rim_cases):
    """The rigid model is tighter than per-vertex deviations allow: on blocks whose vertices
    move each on its own (at their bounds) it misses some samples, the default none."""
    X, y = rim_cases
    assert (~AnalyticClassifier(paper, block="rigid").candidates(X)[np.arange(len(y)), y]).sum() > 0


@pytest.mark.parametrize("contact", ["conditioned", "paper"])
def test_generators_of_few_samples_equal_the_batch_ones(paper, random_cases, contact):
    """Few samples take the path batched over contacts; it gives the per-contact loop's numbers."""
    X, _ = random_cases
    fd = ForceDomains(paper, contact=contact)
    few, many = fd.generators(X[:7]), fd.generators(X[:300])
    for a, b in zip(few, many):
        np.testing.assert_array_equal(a, b[:7])


@pytest.mark.slow
def test_a_tared_classifier_removes_a_sensor_offset_the_plain_one_cannot(paper, tiny_splits):
    """A constant offset per episode, larger than the sensor box, breaks the plain analytic
    force test on every row; tared on each episode's free start, the offset is gone."""
    from contactbench.analytic.tare import TaredClassifier

    X, y, e = tiny_splits["train"]
    Xt, yt, et = tiny_splits["test"]
    rng = np.random.default_rng(0)
    offsets = {k: rng.uniform(-1, 1, 3) * [0.6, 0.6, 0.006] for k in np.unique(et)}    # 6× the box
    biased = Xt.copy()
    biased[:, 3:6] += np.array([offsets[k] for k in et])
    plain = AnalyticClassifier(paper).fit(X, y)
    tared = TaredClassifier(task=paper).fit(X, y, episode=e)
    idx = {s: i for i, s in enumerate(plain.classes_)}
    cols = np.array([idx[s] for s in yt])
    sound_plain = plain.candidates(biased)[np.arange(len(yt)), cols].mean()
    sound_tared = tared.candidates(biased, episode=et)[np.arange(len(yt)), cols].mean()
    assert sound_tared > 0.99 > 0.8 > sound_plain
    assert np.mean(tared.predict(biased, episode=et) == yt) > np.mean(plain.predict(biased) == yt) + 0.2
    # without an offset the tare changes little (the noise of the first samples)
    assert np.mean(tared.predict(Xt, episode=et) == yt) >= np.mean(plain.predict(Xt) == yt) - 0.02


def test_the_online_tare_follows_a_drift_through_a_contact_the_first_tare_cannot(paper):
    """Free space, a jam, free space again, the sensor having drifted by three boxes meanwhile:
    the tare of the first samples leaves the offset in the last free rows (E0 no longer a
    candidate); the online tare takes it again where the configuration test confirms free space."""
    from contactbench.analytic.plotting import example_sample
    from contactbench.analytic.tare import TaredClassifier

    free, jam = example_sample(paper, "E0"), example_sample(paper, "E5")
    X = np.stack([free] * 5 + [jam] * 3 + [free] * 4)
    X[5:, 3] += 3 * paper.bounds.sensor_force
    y = ["E0"] * 5 + ["E5"] * 3 + ["E0"] * 4
    plain = TaredClassifier(task=paper).fit(X, y)
    online = TaredClassifier(task=paper, online=True).fit(X, y)
    np.testing.assert_array_equal(online.free(X), [True] * 5 + [False] * 3 + [True] * 4)
    e0 = paper.state_order.index("E0")
    assert not plain.candidates(X)[8:, e0].any()
    assert online.candidates(X)[8:, e0].all()
    # the offset is the mean of the last 3 confirmed free rows: it lags the drift by up to 2 rows
    box = paper.bounds.sensor_force
    np.testing.assert_allclose(online.tared(X)[8:, 3], [2 * box, box, 0.0, 0.0], atol=1e-12)
    # before the drift, and wherever free space is not confirmed again, it is the plain tare
    np.testing.assert_array_equal(online.tared(X)[:8], plain.tared(X)[:8])


def test_the_free_space_tare_of_the_first_rows_alone_is_the_tare():
    from contactbench.taring import free_space_tare, tare

    rng = np.random.default_rng(3)
    w = rng.normal(size=(30, 3))
    e = np.repeat([0, 1, 2], 10)
    first = np.tile(np.arange(10) < 4, 3)
    np.testing.assert_allclose(free_space_tare(w, e, first, 4), tare(w, e, 4), atol=1e-12)
    with pytest.raises(ValueError):
        free_space_tare(w, e, first[:5], 4)


def test_the_tared_classifier_passes_scikit_learn_estimator_checks(paper):
    from contactbench.analytic.tare import TaredClassifier

    assert_checks(TaredClassifier(task=paper), {**SIX_COLUMNS, **CATALOGUE_LABELS}, min_passed=20)


def test_the_gaussian_region_keeps_the_test_sound_under_gaussian_noise(paper, tiny_dataset):
    """Noise of σ = half the box leaves the box on 13 % of samples; the matched region (1.79
    boxes, 99.9 % of the noise) keeps every true state a candidate that the box loses."""
    from contactbench.analytic.regions import gaussian_task
    from contactbench.evaluation.methods import Settings, method

    rows = tiny_dataset.trainable("test")
    y = rows["state"].to_numpy(object)
    X = rows[["x", "y", "phi", "true_fx", "true_fy", "true_tau"]].to_numpy(float).copy()
    box = np.array([paper.bounds.sensor_force, paper.bounds.sensor_force, paper.bounds.sensor_torque])
    X[:, 3:] += np.random.default_rng(4).normal(size=(len(X), 3)) * 0.5 * box
    train = tiny_dataset.trainable("train")
    Xa, ya = train[["x", "y", "phi", "fx", "fy", "tau"]].to_numpy(float), train["state"].to_numpy(object)
    plain = AnalyticClassifier(paper).fit(Xa, ya)
    matched = method("analytic-gauss").build(paper, Settings()).fit(Xa, ya)
    assert matched.task.bounds.sensor_force == pytest.approx(gaussian_task(paper, 0.5).bounds.sensor_force)
    idx = {s: i for i, s in enumerate(plain.classes_)}
    cols = np.array([idx[s] for s in y])

    def unsound(model):
        return 1 - model.candidates(X)[np.arange(len(y)), cols].mean()

    assert unsound(matched) <= 0.002 and unsound(plain) > 5 * max(unsound(matched), 1e-3)
    # the price: more candidates on the same rows
    assert matched.candidates(X).sum() > plain.candidates(X).sum()


@pytest.mark.slow
@pytest.mark.parametrize("tie_break", ["prior", "uniform"])
def test_the_analytic_stream_gives_predict_proba_s_numbers(paper, tie_break):
    """One sample at a time (contactbench stream's path): the batch's probabilities to the bit,
    and its state wherever the pose is inside the workspace."""
    from contactbench.learned.streaming import stream

    X, sets, _ = samples(paper, 4, 60, seed=29)
    X, y = catalogued(paper, X, sets)
    labels = np.asarray(paper.state_order, dtype=object)[y]
    clf = AnalyticClassifier(paper, tie_break=tie_break).fit(X, labels)
    online = stream(clf)
    answers = [online.update(x) for x in X]
    assert np.array_equal(np.array([p for _, p in answers]), clf.predict_proba(X))
    assert [s for s, _ in answers] == list(clf.predict(X))
    assert len(set(labels)) > 5 and (clf.candidates(X).sum(1) > 1).mean() > 0.3   # priors and ties both matter


@pytest.mark.slow      # computes the table anew twice (14 s on 2 cores)
def test_the_swept_support_table_is_kept_on_disk_and_read_back_to_the_bit(paper, monkeypatch, tmp_path):
    """A task's domains built twice: the second reads the table the first wrote (nothing is
    computed: the support loop is not called) and tests every sample alike; a damaged file is
    computed again and replaced; another bound is another file; the cache off writes nothing."""
    import dataclasses

    import contactbench.analytic.domains as domains

    monkeypatch.setenv("CONTACTBENCH_CACHE", str(tmp_path))
    first = ConfigurationDomains(paper)
    (path,) = tmp_path.glob("domains-*.npy")
    calls = []
    original = domains._max_support
    monkeypatch.setattr(domains, "_max_support", lambda *a, **k: calls.append(1) or original(*a, **k))
    second = ConfigurationDomains(paper)
    assert calls == [] and np.array_equal(first._table, second._table)
    q = samples(paper, 20, 10, 3)[0][:, :3]
    assert np.array_equal(first.contains(q), second.contains(q))
    path.write_bytes(b"not an array")
    again = ConfigurationDomains(paper)
    assert calls and np.array_equal(again._table, first._table) and np.array_equal(np.load(path), first._table)
    wider = dataclasses.replace(paper, bounds=dataclasses.replace(paper.bounds, grasp_angle=paper.bounds.grasp_angle * 2))
    ConfigurationDomains(wider)
    assert len(list(tmp_path.glob("domains-*.npy"))) == 2
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))      # where it would go by default
    monkeypatch.setenv("CONTACTBENCH_CACHE", "off")
    before = len(calls)
    ConfigurationDomains(paper)
    assert len(calls) > before and not (tmp_path / "xdg").exists()
