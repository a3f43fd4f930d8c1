"""The cell in each engine (friction, resting gap, wrench signs) and the geometric labeller."""

from __future__ import annotations

import numpy as np
import pytest

from contactbench.datasets.calibration import press_and_slide
from contactbench.datasets.cell import wrist_wrench
from contactbench.datasets.engines import ENGINES, open_cell
from contactbench.datasets.labels import OTHER, TOLERANCE, Labeller, contact_wrench
from contactbench.contacts import contact_features
from contactbench.geometry import point_segment_distance, rotate, segment_distance


def _engine(name):
    """An engine's parameter, skipped with the reason where its library is not installed."""
    module = {"pybullet": "pybullet", "mujoco": "mujoco"}[name]
    try:
        __import__(module)
    except ImportError:
        return pytest.param(name, marks=pytest.mark.skip(reason=f"{module} is not installed"))
    return name


ENGINE = pytest.mark.parametrize("engine", [_engine(e) for e in ENGINES])


@ENGINE
@pytest.mark.parametrize("mu", [0.1, 0.3])
def test_sliding_friction_ratio_is_the_simulated_mu(paper, mu, engine):
    m = press_and_slide(paper.nominal_geometry(), mu, engine=engine)
    f = m.sliding_force
    # sliding right: friction on the peg points left, the normal force up (about the 8 N pressed)
    assert 7.0 < f[1] < 9.0 and f[0] < 0.0
    assert abs(-f[0] / f[1] - mu) < 0.02 * mu
    # steps with no contact force while sliding: PyBullet none; MuJoCo 4 % (μ 0.1) and 10 % (μ 0.3),
    # its convex contact model's lift (engines/mujoco.py)
    assert m.lost < (0.01 if engine == "pybullet" else 0.2)


@ENGINE
def test_resting_gap_is_below_the_labelling_tolerance(paper, engine):
    gap = press_and_slide(paper.nominal_geometry(), paper.mu, engine=engine).rest_gap
    assert abs(gap) < TOLERANCE          # measured: 0.10 mm above (PyBullet's margins), 0.011 mm deep (MuJoCo)
    assert abs(gap) < 2e-4               # the cap on the tolerance


@ENGINE
def test_contact_wrench_is_in_the_gripper_frame_about_p_r(paper, engine):
    m = press_and_slide(paper.nominal_geometry(), paper.mu, engine=engine)
    f_world, w, q = m.force_world, m.wrench, m.pose
    # at phi = -90° the gripper's x_s points down: the upward normal force is -fx_s
    np.testing.assert_allclose(w[:2], rotate(-q[2], f_world), atol=1e-9)
    assert w[0] < -5.0
    # the same forces about another point change the torque by r × f
    pts = np.array([[q[0] + 0.01, q[1] - 0.07]])
    f = np.array([[0.0, 2.0]])
    tau = contact_wrench(q, pts, f)[2]
    assert tau == pytest.approx(0.01 * 2.0)


def _outward(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Unit outward normal of the side a -> b of a counter-clockwise polygon."""
    d = b - a
    return np.array([d[1], -d[0]]) / np.hypot(*d)


def _synthetic_points(task, geometry, state, q, per_contact=True):
    """PyBullet-like contact points of ``state`` at pose ``q``, worked out here from the
    polygons (not by the labeller): at each contact's vertex, normal from the block toward
    the peg, 1 N each; or one mid-face point."""
    peg = geometry.peg_world(q)
    pos, nrm = [], []
    for name in sorted(state.contacts):
        c = task.contact(name)
        if c.kind == 1:      # a peg vertex on a block side: the block's outward normal
            n = len(geometry.block)
            pos.append(peg[c.vertex_index])
            nrm.append(_outward(geometry.block[c.edge_index], geometry.block[(c.edge_index + 1) % n]))
        else:                # a block vertex on a peg side: into the peg
            n = len(peg)
            pos.append(geometry.block[c.vertex_index])
            nrm.append(-_outward(peg[c.edge_index], peg[(c.edge_index + 1) % n]))
    pos, nrm = np.array(pos), np.array(nrm)
    if not per_contact:
        pos, nrm = pos.mean(axis=0, keepdims=True), nrm[:1]
    return pos, nrm, np.ones(len(pos))


@pytest.mark.parametrize("name", ["E1", "E2", "E3", "E4", "E5", "E6"])
def test_labeller_names_each_paper_state_at_its_witness(paper, name):
    state = paper.state(name)
    w = state.witness
    lab = Labeller(paper, w.geometry)
    assert set(lab.holding(w.pose)) == set(state.contacts)
    contacts, got = lab.label(w.pose, *_synthetic_points(paper, w.geometry, state, w.pose))
    assert got == name
    assert contacts == ",".join(sorted(state.contacts))


def test_a_face_on_a_face_is_its_two_vertex_edge_contacts(paper):
    goal = next(s for s in paper.states if s.contacts == paper.goal)
    w = goal.witness
    lab = Labeller(paper, w.geometry)
    # PyBullet gives a flat peg one point mid-edge: both contacts still carry the force
    contacts, got = lab.label(w.pose, *_synthetic_points(paper, w.geometry, goal, w.pose, per_contact=False))
    assert got == goal.name
    assert contacts.split(",") == sorted(paper.goal)


def test_labeller_other_for_forces_nothing_explains_and_below_threshold(paper):
    state = paper.state("E1")
    w = state.witness
    lab = Labeller(paper, w.geometry)
    pos, nrm, fn = _synthetic_points(paper, w.geometry, state, w.pose)
    far = pos + 0.02
    contacts, got = lab.label(w.pose, np.r_[pos, far], np.r_[nrm, nrm], np.r_[fn, fn])
    assert got == OTHER and contacts.endswith("?")
    # free space is no force at all (PyBullet's numerical zero); a faint touch is a contact
    assert lab.label(w.pose, pos, nrm, fn * 1e-7) == ("", "E0")
    assert lab.label(w.pose, pos, nrm, fn * 0.01) == (",".join(sorted(state.contacts)), "E1")


def test_the_labeller_s_frame_holds_what_the_world_features_hold(paper):
    """The labeller tests every basic contact in one computation per sample: it holds the
    contacts whose vertex is within the tolerance of their edge, on the episode's geometry,
    as the contact features placed in the world say, around every state's witness."""
    rng = np.random.default_rng(5)
    held = 0
    for state in paper.states[1:]:
        w = state.witness
        lab = Labeller(paper, w.geometry)
        features = contact_features(paper.all_contacts, w.geometry.block, w.geometry.peg)
        for q in w.pose + rng.normal(0.0, [1e-4, 1e-4, 1e-3], (5, 3)):
            point, a, b, _ = features.in_world(q, w.geometry.grasp)
            near = point_segment_distance(point, a, b) <= TOLERANCE
            assert lab.holding(q) == tuple(np.array([c.name for c in paper.all_contacts])[near])
            held += int(near.sum())
    assert held > len(paper.states)          # the perturbed poses keep most of their contacts


def test_one_point_distance_is_the_batch_s_to_the_bit():
    rng = np.random.default_rng(2)
    p, a, b = rng.normal(0.0, 0.05, (3, 4000, 2))
    b[:100] = a[:100]                                     # degenerate segments: the distance to their point
    p[100:200] = a[100:200] + 0.3 * (b[100:200] - a[100:200])   # on the segment
    batch = point_segment_distance(p, a, b)
    one = [segment_distance(*pi, *ai, *bi) for pi, ai, bi in zip(p.tolist(), a.tolist(), b.tolist())]
    assert np.array_equal(batch, one)


def test_the_contact_wrench_of_a_few_points_is_the_batch_formula_s(paper):
    """A sample's few points go through floats; eight or more through numpy's pairwise sums:
    the same wrench (zero forces added to reach eight change nothing but the summation)."""
    rng = np.random.default_rng(3)
    for n in range(1, 8):
        q = np.r_[rng.normal(0.0, 0.05, 2), rng.uniform(-np.pi, np.pi)]
        pos, force = rng.normal(0.0, 0.05, (n, 2)), rng.normal(0.0, 10.0, (n, 2))
        padded = contact_wrench(q, np.r_[pos, np.zeros((8 - n + 1, 2))], np.r_[force, np.zeros((8 - n + 1, 2))])
        np.testing.assert_allclose(contact_wrench(q, pos, force), padded, rtol=1e-12, atol=1e-12)


@ENGINE
@pytest.mark.parametrize("mass", [None, 0.5])
def test_wrist_wrench_matches_the_contact_wrench_at_rest_at_a_tilt(paper, mass, engine):
    """At a rotated pose, once the pressed peg is at rest, the wrist reading (the controller's
    force negated, gripper frame) equals the quasi-static contact wrench: the signs agree. Under
    gravity (a 0.5 kg peg, its nominal load compensated by the controller) it reads the contact
    wrench plus the peg's weight at that angle."""
    from contactbench.datasets.episodes import _start_pose
    from contactbench.datasets.payload import nominal_payload

    g = paper.nominal_geometry()
    payload = nominal_payload(paper, mass) if mass else None
    q0 = _start_pose(paper, g, g.block[:, 0].min() + 0.06, np.radians(20.0), 0.002)
    with open_cell(g, paper.mu, engine=engine, payload=payload, compensated=payload) as cell:
        cell.reset(q0)
        for _ in range(1500):
            _, applied = cell.step([0.0, -0.02, 0.0])
        q = cell.pose()
        pts = cell.contact_points()
        contact = contact_wrench(q, pts.position, pts.force)
    wrist = wrist_wrench(q, applied)   # the function the episodes record the wrist columns with
    weight = payload.wrench(q[2:3])[0] if payload else np.zeros(3)
    assert abs(q[2] - q0[2]) < np.radians(5)       # still tilted
    assert np.linalg.norm(contact[:2]) > 5.0
    np.testing.assert_allclose(wrist, contact + weight, atol=0.05)


@pytest.mark.requires("pybullet")
def test_a_reused_pybullet_client_gives_a_fresh_client_s_episodes(tmp_path, monkeypatch):
    """A closed cell's emptied client serves the process's next cell (connecting costs a tenth of
    an episode); the episodes are, to the bit, those of a new client per cell."""
    from contactbench.datasets import generate
    from contactbench.datasets.engines import pybullet as engine

    class Counted(list):
        reused = 0

        def pop(self, *args):
            Counted.reused += 1
            return super().pop(*args)

    monkeypatch.setattr(engine, "_IDLE", Counted())
    reused = generate(tmp_path / "reused", 4, seed=3, workers=1, progress=False)
    assert Counted.reused >= 3                       # the in-process episodes took the kept client

    def disconnect(cell):
        cell.client.disconnect()

    monkeypatch.setattr(engine.PyBulletCell, "close", disconnect)
    fresh = generate(tmp_path / "fresh", 4, seed=3, workers=1, progress=False)
    assert reused.content_hash == fresh.content_hash
