"""The compiled tests of one sample (contactbench.analytic.kernel) give the numpy reference's
answers: the force test for every state of both tasks, every option (contact, block), samples of
the independent ground truth inside the bounds and on their rim, and the bare cones (DGr); the
configuration test likewise, and beyond the workspace."""

from __future__ import annotations

import numpy as np
import pytest

from contactbench.analytic import AnalyticClassifier, ForceDomains
from contactbench.testing import catalogued, samples

pytestmark = pytest.mark.requires("numba")


@pytest.mark.parametrize("task_name", ["paper", "chamfered"])
@pytest.mark.parametrize("block", ["per-vertex", "rigid"])
def test_the_compiled_force_test_answers_as_the_reference(task_name, block, paper, chamfered):
    task = {"paper": paper, "chamfered": chamfered}[task_name]
    states = [s.contacts for s in task.states]
    tested = 0
    for rim in (False, True):
        X, _, _ = samples(task, 6, 40, seed=3 + 2 * rim + 4 * (block == "rigid"), rim=rim, block=block)
        for fd in (ForceDomains(task, contact="conditioned", block=block), ForceDomains(task, contact="paper", block=block),
                   ForceDomains(task, block=block, robot=False, sensor=False)):
            for x in X:
                fast = fd.compatible(x[None], states, compiled=True)
                reference = fd.compatible(x[None], states, compiled=False)
                assert np.array_equal(fast, reference), (task_name, block, rim, fd.contact, x.tolist())
                tested += fast.size
    assert tested > 10_000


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


def test_the_classifier_s_candidates_are_the_same_one_sample_at_a_time_and_in_a_batch(paper):
    """A stream's rows take the compiled path, a batch the numpy one: the same candidates."""
    X, y = catalogued(paper, *samples(paper, 8, 60, seed=11)[:2])
    clf = AnalyticClassifier(paper).fit(X, None)
    batch = clf.candidates(X)
    assert np.array_equal(np.array([clf.candidates(x[None])[0] for x in X]), batch)
    assert batch[np.arange(len(y)), y].all() and len(y) > 200    # sound on the ground truth, as the reference is
