"""The particle filter over (contact formation, geometric deviations)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from contactbench.analytic import kernel
from contactbench.analytic.particles import DEVIATION_NAMES, ParticleFilter
from contactbench.analytic.plotting import example_sample
from contactbench.learned.persistence import load_model, save_model


@pytest.fixture(scope="module")
def fitted(paper, tiny_splits):
    X, y, e = tiny_splits["train"]
    return ParticleFilter(paper, n_particles=300).fit(X, y, episode=e)


def test_the_residual_is_zero_on_the_true_geometry_and_grows_off_it(paper, fitted):
    """At a state's witness (nominal geometry, no errors) a particle with zero deviations
    explains the configuration exactly; moving the block by 2 mm costs that residual."""
    x = example_sample(paper, "E5")
    states = np.full(2, paper.state_order.index("E5"))
    dev = np.zeros((2, len(DEVIATION_NAMES)))
    w = paper.state("E5").witness
    if np.allclose(w.geometry.block, paper.block.vertices):   # the witness is on the nominal geometry
        dev[1, 0] = 0.002
        r2 = fitted.residual2(x, dev, states)
        assert r2[0] == pytest.approx(0.0, abs=1e-12)
        assert r2[1] > 1e-6
    free = fitted.residual2(x, dev, np.zeros(2, int))
    assert (free == 0).all()                                      # free space has no contact to explain


def _residual2_through_geometry(pf, x, dev, states):
    """The residual written with geometry.rotate and geometry.point_segment_distance, as the
    particle filter's first version had it: the reference for the unrolled one."""
    from contactbench.geometry import point_segment_distance, rotate

    f = pf.features_
    idx = pf.state_contacts_[states]
    used = idx >= 0
    k = np.where(used, idx, 0)
    q = x[:3][None, :] - dev[:, 6:9]
    origin = q[:, :2] + rotate(q[:, 2], pf.grasp_[None, :2] + dev[:, 3:5])
    theta = (q[:, 2] + pf.grasp_[2] + dev[:, 5])[:, None]
    ba = dev[:, 2][:, None]

    def moved(v):
        return pf.centroid_ + rotate(ba, v - pf.centroid_) + dev[:, None, 0:2]

    def peg(v):
        return origin[:, None, :] + rotate(theta, v)

    one = f.type1[k][..., None]
    pt, ea, eb = f.point[k], f.edge_a[k], f.edge_b[k]
    point, a, b = np.where(one, peg(pt), moved(pt)), np.where(one, moved(ea), peg(ea)), np.where(one, moved(eb), peg(eb))
    return np.sum(np.where(used, point_segment_distance(point, a, b) ** 2, 0.0), axis=1)


def test_the_residual_has_the_geometry_functions_bits(fitted, tiny_splits):
    """The weighing step's residual, unrolled for speed, gives exactly (bit for bit: the filter's
    resampling must not move) what the geometry functions give, for particles drawn from the
    prior in every state, on test samples."""
    rng = np.random.default_rng(4)
    X = tiny_splits["test"][0][::97][:30]
    for x in X:
        dev = fitted.prior_particles(rng)
        states = rng.integers(0, len(fitted.classes_), size=len(dev))
        reference = _residual2_through_geometry(fitted, x, dev, states)
        np.testing.assert_array_equal(fitted.residual2(x, dev, states, compiled=False), reference)
        if kernel.AVAILABLE:       # the compiled step too: to the bit where numpy's cos and sin are libm's
            fast = fitted.residual2(x, dev, states, compiled=True)
            angles = np.concatenate([x[2] - dev[:, 8], dev[:, 2]])
            if np.array_equal(np.c_[np.cos(angles), np.sin(angles)], [[math.cos(a), math.sin(a)] for a in angles]):
                np.testing.assert_array_equal(fast, reference)
            else:                  # numpy's own SIMD cos (some AVX-512 builds): the last digits differ
                np.testing.assert_allclose(fast, reference, rtol=1e-9, atol=1e-18)


def test_stream_gives_the_batch_numbers_and_sums_to_one(fitted, tiny_splits):
    X, _, e = tiny_splits["test"]
    first = e == e[0]
    batch = fitted.predict_proba(X[first], episode=e[first])
    np.testing.assert_allclose(batch.sum(axis=1), 1.0)
    s = fitted.stream()
    online = np.array([s.update(x)[1] for x in X[first]])
    np.testing.assert_allclose(online, batch)
    assert s.deviations.shape == (len(DEVIATION_NAMES),)


def test_it_beats_chance_and_its_calibration_stays_in_the_bounds(paper, fitted, tiny_splits):
    X, y, e = tiny_splits["test"]
    pred = fitted.predict(X, episode=e)
    assert np.mean(pred == y) > 0.8
    s = fitted.stream()
    for x in X[e == e[0]]:
        s.update(x)
    b = paper.bounds
    reach = b.block_position + b.grasp_position + b.robot_position
    assert np.linalg.norm(s.relative_placement(X[e == e[0]][-1, 2])) <= reach + 1e-9
    # how well it calibrates is measured, not asserted: benchmarks/particle_filter.py


def test_model_file_round_trip(tmp_path, fitted, tiny_splits):
    X, _, e = tiny_splits["test"]
    again = load_model(save_model(fitted, tmp_path / "pf"))
    np.testing.assert_allclose(again.predict_proba(X[:50], episode=e[:50]), fitted.predict_proba(X[:50], episode=e[:50]))


@pytest.mark.requires("numba")
def test_the_compiled_move_draws_the_numpy_move_s_states(fitted):
    """The move step's states, compiled, are numpy's: the same draws give the same states."""
    rng = np.random.default_rng(8)
    cum = np.cumsum(fitted.transitions_, axis=1)
    state = rng.integers(0, len(fitted.classes_), 5000)
    u = rng.random(5000)
    u[:10] = 1.0                       # beyond every row's last entry (rounding): the last state
    expected = np.minimum((cum[state] < u[:, None]).sum(axis=1), len(fitted.classes_) - 1)
    np.testing.assert_array_equal(kernel.moved_states(cum, state, u), expected)
    assert len(set(expected.tolist())) > 5
