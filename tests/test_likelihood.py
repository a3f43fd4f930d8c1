"""The observation model p(w | state, q), checked by hand against its formula (1)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from contactbench.analytic import AnalyticClassifier
from contactbench.analytic.likelihood import WrenchLikelihood, fibonacci_sphere, solid_angle
from contactbench.analytic.plotting import example_sample


@pytest.fixture(scope="module")
def model(paper):
    return WrenchLikelihood(paper).fit()


def _ll(paper, model, X):
    X = np.atleast_2d(X)
    cand = AnalyticClassifier(paper).candidates(X)
    return model.log_likelihood(X, cand), cand


def test_solid_angles_of_known_cones():
    dirs = fibonacci_sphere(40000)
    assert solid_angle(np.eye(3), dirs) == pytest.approx(math.pi / 2, rel=0.01)        # an octant
    half = np.array([[1, 0, 0], [0, 1, 0], [-1, 0, 0], [0, -1, 0], [0, 0, 1.0]])
    assert solid_angle(half, dirs) == pytest.approx(2 * math.pi, rel=0.01)              # a half-space
    # a round cone of half-angle 10° (many generators): 2π(1 − cos 10°)
    t = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    a = np.radians(10)
    cone = np.stack([np.sin(a) * np.cos(t), np.sin(a) * np.sin(t), np.full_like(t, np.cos(a))], -1)
    # the 24-sided cone inscribed in it: its area is the polygon's share of the circle's, 0.989
    assert solid_angle(cone, dirs) == pytest.approx(2 * math.pi * (1 - math.cos(a)) * 0.989, rel=0.05)


def test_zero_wrench_favours_free_space_by_the_formula(paper, model):
    """E0 against E1 at E1's witness with no force: both are candidates (a cone holds its apex);
    p(0 | E0) = 1/vol(B), p(0 | E1) = p_r(ρ) / (ρ² Ω_1)."""
    X = np.r_[paper.state("E1").witness.pose, 0.0, 0.0, 0.0]
    ll, cand = _ll(paper, model, X)
    i1 = paper.state_order.index("E1")
    assert cand[0, 0] and cand[0, i1]
    b = np.array([paper.bounds.sensor_force, paper.bounds.sensor_force, paper.bounds.sensor_torque / model.fd.length])
    assert ll[0, 0] == pytest.approx(-math.log(np.prod(2 * b)))                      # 1/vol(B)
    rho = math.sqrt(np.sum(b ** 2) / 3)
    mu, s = model.log_median_, model.log_spread_
    p_r = math.exp(-0.5 * ((math.log(rho) - mu) / s) ** 2) / (rho * s * math.sqrt(2 * math.pi))
    assert ll[0, i1] == pytest.approx(math.log(p_r / (rho ** 2 * model.solid_angle_[i1])))
    assert ll[0, 0] > ll[0, i1] + 2          # free space, by more than e² to 1


def test_a_sub_state_is_preferred_where_both_cones_hold_the_wrench(paper, model):
    """E1 (one contact) against E5 (E1's contact and another) at a wrench inside DG_1: the
    ratio of densities is the ratio of the cones' solid angles, Ω_5 / Ω_1 > 1."""
    ll, cand = _ll(paper, model, example_sample(paper, "E1"))
    i1, i5 = paper.state_order.index("E1"), paper.state_order.index("E5")
    assert cand[0, i1] and cand[0, i5]
    assert model.solid_angle_[i5] > model.solid_angle_[i1]
    assert ll[0, i1] - ll[0, i5] == pytest.approx(math.log(model.solid_angle_[i5] / model.solid_angle_[i1]))


def test_a_wrench_only_the_jam_explains(paper, model):
    ll, cand = _ll(paper, model, example_sample(paper, "E5"))
    i1, i5 = paper.state_order.index("E1"), paper.state_order.index("E5")
    assert not cand[0, i1] and cand[0, i5]
    assert ll[0, i1] == -np.inf and np.isfinite(ll[0, i5])
    assert ll[0, 0] == -np.inf                   # five newtons are not free space


def test_the_magnitude_prior_is_fitted_on_contact_rows(paper):
    rng = np.random.default_rng(3)
    r = np.exp(rng.normal(math.log(4.0), 0.5, 400))                 # N
    X = np.zeros((400, 6))
    X[:, 4] = -r                                                     # pushing along -y: |w| = r
    y = np.array(["E1"] * 400, dtype=object)
    X = np.r_[X, np.zeros((50, 6))]
    y = np.r_[y, ["E0"] * 50]                                        # free-space rows do not count
    m = WrenchLikelihood(paper).fit(X, y)
    assert m.log_median_ == pytest.approx(math.log(4.0), abs=0.06)
    assert m.log_spread_ == pytest.approx(0.5, abs=0.05)


def test_gaussian_noise_gives_e0_a_gaussian_density(paper):
    m = WrenchLikelihood(paper, noise="gaussian")
    X = np.r_[paper.state("E1").witness.pose, 0.05, 0.0, 0.0][None]
    cand = np.zeros((1, len(paper.state_order)), bool)
    cand[0, 0] = True
    b = m.fd.box
    sigma = b / 2
    expected = -np.sum(np.log(np.sqrt(2 * np.pi) * sigma)) - 0.5 * (0.05 / sigma[0]) ** 2
    assert m.log_likelihood(X, cand)[0, 0] == pytest.approx(expected)
    with pytest.raises(ValueError, match="noise"):
        WrenchLikelihood(paper, noise="laplace")


def test_the_occam_exponent_and_the_configuration_density(paper):
    """occam=0 drops the solid angles (contact states then differ by nothing but their support);
    the configuration density makes a thin superset's domain pay for the extra contact less."""
    from contactbench.analytic.likelihood import configuration_volumes

    X = np.r_[paper.state("E5").witness.pose, 0.5, 0.2, 0.0][None]
    cand = np.ones((1, len(paper.states)), dtype=bool)
    full = WrenchLikelihood(paper).fit().log_likelihood(X, cand)[0]
    flat = WrenchLikelihood(paper, occam=0.0).fit().log_likelihood(X, cand)[0]
    half = WrenchLikelihood(paper, occam=0.5).fit().log_likelihood(X, cand)[0]
    e1, e5 = paper.state_order.index("E1"), paper.state_order.index("E5")
    assert flat[e1] == pytest.approx(flat[e5])
    omega = WrenchLikelihood(paper).solid_angle_
    assert full[e1] - full[e5] == pytest.approx(np.log(omega[e5] / omega[e1]))
    assert half[e1] - half[e5] == pytest.approx(0.5 * np.log(omega[e5] / omega[e1]))
    vol = configuration_volumes(paper, samples=20000)
    assert vol[0] == 1.0                                     # E0: the whole workspace
    assert vol[e5] < min(vol[e1], vol[paper.state_order.index("E4")])   # two constraints: thinner
    # (2): the configuration's density adds -log vol(DC_S) to each state
    with_q = WrenchLikelihood(paper, configuration=True).fit()
    conf = with_q.log_likelihood(X, cand)[0]
    assert conf[e5] - conf[e1] == pytest.approx(full[e5] - full[e1] + np.log(with_q.volume_[e1] / with_q.volume_[e5]))
    with pytest.raises(ValueError, match="occam"):
        WrenchLikelihood(paper, occam=2.0)
