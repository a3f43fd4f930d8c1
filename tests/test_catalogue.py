"""The contact-state catalogue (G-Nom's nodes) and its adjacency, from the geometry."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from contactbench.catalogue import compute_catalogue, contact_sets
from contactbench.geometry import Geometry

PAPER_TABLE = {
    "E1": {"pv_1-he_4"},
    "E2": {"pv_2-he_3"},
    "E3": {"pv_2-he_1"},
    "E4": {"hv_1-pe_3"},
    "E5": {"pv_1-he_4", "hv_1-pe_3"},
    "E6": {"pv_1-he_4", "pv_2-he_3"},
}
SEATED_PUSHED_RIGHT = frozenset({"pv_1-he_3", "pv_1-he_4", "pv_2-he_3", "hv_2-pe_2"})


def shapely_contacts(task, witness, tol=1e-7):
    """The basic contacts that hold at a witness, found with shapely alone, and the overlap area."""
    g = witness.geometry
    peg_w = g.peg_world(witness.pose)
    nb, npg = len(g.block), len(peg_w)
    found = set()
    for c in task.all_contacts:
        if c.kind == 1:
            v = shapely.Point(peg_w[c.vertex_index])
            e = shapely.LineString([g.block[c.edge_index], g.block[(c.edge_index + 1) % nb]])
        else:
            v = shapely.Point(g.block[c.vertex_index])
            e = shapely.LineString([peg_w[c.edge_index], peg_w[(c.edge_index + 1) % npg]])
        if v.distance(e) < tol:
            found.add(c.name)
    overlap = shapely.Polygon(g.block).intersection(shapely.Polygon(peg_w)).area
    return found, overlap


def test_paper_states_have_the_paper_contacts(paper):
    names = paper.state_order
    assert names[0] == "E0" and paper.states[0].contacts == frozenset()
    assert names[1:7] == ("E1", "E2", "E3", "E4", "E5", "E6")
    for name, contacts in PAPER_TABLE.items():
        assert paper.state(name).contacts == contacts


def test_generated_names_are_sorted_contacts(paper):
    for s in paper.states[7:]:
        assert s.name == "+".join(sorted(s.contacts))
    assert len(set(paper.state_order)) == len(paper.states)


@pytest.mark.parametrize("task_name", ["paper", "chamfered"])
def test_every_witness_has_exactly_its_contacts(task_name, request):
    task = request.getfixturevalue(task_name)
    for s in task.states:
        found, overlap = shapely_contacts(task, s.witness)
        assert found == set(s.contacts), s.name
        assert overlap < 1e-12, s.name
        assert task.workspace.contains(s.witness.pose), s.name


def test_witness_geometries_lie_inside_the_bounds(paper):
    b = paper.bounds
    for s in paper.states:
        g = s.witness.geometry
        assert np.linalg.norm(g.block - paper.block.vertices, axis=1).max() <= b.shape + b.block_position + 1e-12
        assert np.linalg.norm(g.peg - paper.peg.vertices, axis=1).max() <= b.shape + 1e-12


def test_seated_peg_pushed_right_and_its_deviated_subset(paper):
    assert SEATED_PUSHED_RIGHT in {s.contacts for s in paper.states}
    nominal = contact_sets(paper, paper.nominal_geometry())
    assert SEATED_PUSHED_RIGHT in nominal
    three = SEATED_PUSHED_RIGHT - {"hv_2-pe_2"}
    assert three not in nominal                     # nominally the side is flush with the wall
    assert three in {s.contacts for s in paper.states}
    # with the wall's top corner moved out, the side leaves hv_2: only the three contacts remain
    g = paper.nominal_geometry()
    block = g.block.copy()
    block[paper.block.vertex_index("hv_2"), 0] += paper.bounds.shape + paper.bounds.block_position
    wider = contact_sets(paper, Geometry(block, g.peg, g.grasp))
    assert three in wider and SEATED_PUSHED_RIGHT not in wider


def test_narrow_hole_state_needs_a_narrower_hole(paper):
    jam = frozenset({"pv_2-he_3", "hv_2-pe_2"})
    assert jam in {s.contacts for s in paper.states}
    assert jam not in contact_sets(paper, paper.nominal_geometry())
    g = paper.nominal_geometry()
    block = g.block.copy()
    block[paper.block.vertex_index("hv_2"), 0] -= paper.bounds.shape + paper.bounds.block_position
    assert jam in contact_sets(paper, Geometry(block, g.peg, g.grasp))


def test_impossible_and_passive_sets_are_absent(paper):
    sets = {s.contacts for s in paper.states}
    assert not any({"pv_1-he_2", "pv_2-he_4"} <= cs for cs in sets)
    passive = {c.name for c in paper.all_contacts if c.passive}
    assert not any(cs & passive for cs in sets)
    # a convex vertex on a convex vertex is a transition, never a state
    assert not any({"pv_2-he_1", "pv_2-he_2", "hv_1-pe_1"} <= cs for cs in sets)
    assert paper.goal in sets


def test_adjacency_of_the_paper_states(paper):
    g = paper.graph
    for a, b in [("E1", "E5"), ("E4", "E5"), ("E1", "E6"), ("E2", "E6"), ("E3", "E4")]:
        assert g.adjacent(a, b) and g.adjacent(b, a), (a, b)
    for a, b in [("E1", "E2"), ("E1", "E3")]:
        assert not g.adjacent(a, b), (a, b)
    assert set(g.neighbours("E0")) == set(paper.state_order[1:])
    m = g.matrix()
    assert (m == m.T).all() and not m.diagonal().any()
    assert m.sum() == 2 * len(g.edges)


@pytest.mark.slow
def test_catalogue_is_identical_on_every_run(paper):
    fresh = compute_catalogue(paper)
    assert [(s.name, s.contacts) for s in fresh.states] == [(s.name, s.contacts) for s in paper.states]
    for a, b in zip(fresh.states, paper.states):
        np.testing.assert_array_equal(a.witness.pose, b.witness.pose)
        np.testing.assert_array_equal(a.witness.geometry.block, b.witness.geometry.block)
    assert fresh.graph == paper.graph


def test_second_task_catalogue(chamfered):
    assert chamfered.state_order[0] == "E0"
    assert chamfered.goal in {s.contacts for s in chamfered.states}
    goal = "+".join(sorted(chamfered.goal))
    assert chamfered.graph.adjacent("E0", goal)
    passive = {c.name for c in chamfered.all_contacts if c.passive}
    assert not any(s.contacts & passive for s in chamfered.states)


def test_disk_cache_round_trips(tmp_path, monkeypatch, paper):
    import json

    from contactbench.catalogue import cache

    stored = cache._to_json(cache.catalogue(paper))      # the session's, from memory
    monkeypatch.setenv("CONTACTBENCH_CACHE", str(tmp_path))
    monkeypatch.setattr(cache, "_MEMORY", {})
    path = tmp_path / f"catalogue-{cache.catalogue_key(paper)[:16]}-v{cache.ALGORITHM_VERSION}.json"
    stored["states"][1]["witness"]["pose"][0] += 1e-3      # mark the file: is it what is read?
    path.write_text(json.dumps(stored))
    assert cache.is_cached(paper)
    back = cache.catalogue(paper)
    assert back.states[1].witness.pose[0] == pytest.approx(paper.states[1].witness.pose[0] + 1e-3)
    assert [s.contacts for s in back.states] == [s.contacts for s in paper.states]
    assert back.graph == paper.graph


def test_catalogue_key_follows_what_the_catalogue_reads(paper):
    """Replaced deviation bounds get their own catalogue; μ and the sensor box do not change it."""
    import dataclasses

    from contactbench.catalogue import catalogue_key

    b = paper.bounds
    assert catalogue_key(dataclasses.replace(paper, mu=0.3)) == catalogue_key(paper)
    assert catalogue_key(dataclasses.replace(paper, bounds=dataclasses.replace(b, sensor_force=1.0))) == \
        catalogue_key(paper)
    for bound in ("shape", "block_position"):
        wider = dataclasses.replace(paper, bounds=dataclasses.replace(b, **{bound: getattr(b, bound) * 2}))
        assert catalogue_key(wider) != catalogue_key(paper)


def test_contact_features_in_the_world_hold_at_each_witness(paper):
    """At a state's witness (its geometry and pose), each of its contacts' vertex lies on its
    edge's segment and the normal is a unit vector perpendicular to the edge, in the world."""
    from contactbench.contacts import contact_features
    from contactbench.geometry import point_segment_distance

    index = {c.name: k for k, c in enumerate(paper.all_contacts)}
    for s in paper.states[1:]:
        g = s.witness.geometry
        point, a, b, normal = contact_features(paper.all_contacts, g.block, g.peg).in_world(s.witness.pose, g.grasp)
        k = [index[c] for c in s.contacts]
        assert point_segment_distance(point[k], a[k], b[k]).max() < 1e-8
        np.testing.assert_allclose(np.linalg.norm(normal[k], axis=-1), 1.0)
        assert np.abs(np.sum(normal[k] * (b[k] - a[k]), -1)).max() < 1e-12
