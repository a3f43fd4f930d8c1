"""The compiled tests (contactbench.analytic.kernel) give the numpy reference's answers, one
sample at a time and in batches: the force test for every state of both tasks, every option
(contact, block), samples of the independent ground truth inside the bounds and on their rim, the
closed-form worst cases and the bare cones (DGr); the configuration test likewise, and beyond the
workspace."""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import pytest

from contactbench.analytic import AnalyticClassifier, ForceDomains
from contactbench.testing import (catalogued, config_worst_cases, force_worst_cases, multi_config_worst_cases,
                                  multi_force_worst_cases, samples)

pytestmark = pytest.mark.requires("numba")


@lru_cache(maxsize=None)
def _ground_truth(task, block: str, rim: bool) -> np.ndarray:
    """Samples of the independent ground truth (drawn once: both force tests use them)."""
    return samples(task, 6, 40, seed=3 + 2 * rim + 4 * (block == "rigid"), rim=rim, block=block)[0]


@lru_cache(maxsize=None)
def _force_worst_cases(task) -> np.ndarray:
    """The force worst cases, single-contact and a fixed draw of 1,500 multi-contact ones (the
    chamfered task has 119,000)."""
    multi = multi_force_worst_cases(task)[0]
    multi = multi[np.random.default_rng(7).choice(len(multi), min(len(multi), 1500), replace=False)]
    return np.vstack([force_worst_cases(task)[0], multi])


@pytest.mark.slow
@pytest.mark.parametrize("task_name", ["paper", "chamfered"])
@pytest.mark.parametrize("block", ["per-vertex", "rigid"])
def test_the_compiled_force_test_answers_as_the_reference(task_name, block, paper, chamfered):
    task = {"paper": paper, "chamfered": chamfered}[task_name]
    states = [s.contacts for s in task.states]
    tested = 0
    for rim in (False, True):
        X = _ground_truth(task, block, rim)
        for fd in (ForceDomains(task, contact="conditioned", block=block), ForceDomains(task, contact="paper", block=block),
                   ForceDomains(task, block=block, robot=False, sensor=False)):
            for x in X:
                fast = fd.compatible(x[None], states, compiled=True)
                reference = fd.compatible(x[None], states, compiled=False)
                assert np.array_equal(fast, reference), (task_name, block, rim, fd.contact, x.tolist())
                tested += fast.size
    assert tested > 10_000


@pytest.mark.slow
@pytest.mark.parametrize("task_name", ["paper", "chamfered"])
def test_the_compiled_configuration_test_answers_as_the_reference(task_name, paper, chamfered):
    """Every state's DC, inside the bounds, on their rim, and at poses drawn over the workspace
    and beyond it (outside: no candidate)."""
    task = {"paper": paper, "chamfered": chamfered}[task_name]
    model = AnalyticClassifier(task)._model()
    X = np.vstack([samples(task, 6, 60, seed=17 + rim, rim=rim)[0] for rim in (False, True)])
    w = task.workspace
    rng = np.random.default_rng(5)
    poses = rng.uniform(w.low - 0.05 * (w.high - w.low), w.high + 0.05 * (w.high - w.low), (300, 3))
    X = np.vstack([X[:, :3], poses])
    fast = np.array([model.config(x[None], compiled=True)[0] for x in X])
    reference = np.array([model.config(x[None], compiled=False)[0] for x in X])
    assert np.array_equal(fast, reference)
    assert fast[:-300].any(1).mean() > 0.9 and (~fast[-300:].any(1)).any()     # both answers occur


@pytest.mark.slow
def test_the_classifier_s_candidates_are_the_same_one_sample_at_a_time_and_in_a_batch(paper):
    """A stream's rows take the compiled path, a batch the numpy one: the same candidates."""
    X, y = catalogued(paper, *samples(paper, 8, 60, seed=11)[:2])
    clf = AnalyticClassifier(paper).fit(X, None)
    batch = clf.candidates(X)
    assert np.array_equal(np.array([clf.candidates(x[None])[0] for x in X]), batch)
    assert batch[np.arange(len(y)), y].all() and len(y) > 200    # sound on the ground truth, as the reference is


@pytest.mark.slow
@pytest.mark.parametrize("task_name", ["paper", "chamfered"])
@pytest.mark.parametrize("block", ["per-vertex", "rigid"])
def test_the_compiled_batch_answers_as_the_numpy_batch(task_name, block, paper, chamfered):
    """The whole batch in one compiled call against numpy's batch path (its chunks, plane
    projections and sub-state shortcut): the soundness data of the suite and of
    benchmarks/analytic_soundness.py, every option, the candidates and each test alone."""
    task = {"paper": paper, "chamfered": chamfered}[task_name]
    X = np.vstack([_ground_truth(task, block, False), _ground_truth(task, block, True), _force_worst_cases(task)])
    Xc = np.vstack([config_worst_cases(task)[0], multi_config_worst_cases(task)[0]])
    for contact in ("conditioned", "paper"):
        clf = AnalyticClassifier(task, contact=contact, block=block)
        fast = clf.candidates(X, compiled=True)
        assert np.array_equal(fast, clf.candidates(X, compiled=False)), (task_name, block, contact)
        assert np.array_equal(clf.force_compatible(X, compiled=True), clf.force_compatible(X, compiled=False))
        assert 1 < fast.sum(1).mean() < len(task.states) / 2        # neither all nor nothing: a real test
    clf = AnalyticClassifier(task, block=block)
    for Y in (X, Xc):
        assert np.array_equal(clf.config_compatible(Y, compiled=True), clf.config_compatible(Y, compiled=False))
    bare = ForceDomains(task, block=block, robot=False, sensor=False)
    states = [s.contacts for s in task.states]
    assert np.array_equal(bare.compatible(X, states, compiled=True), bare.compatible(X, states, compiled=False))
