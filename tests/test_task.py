"""The task model: loading, features, basic contacts, and refusal of bad files."""

from __future__ import annotations

import math
import tomllib
from importlib import resources

import numpy as np
import pytest

from contactbench import ContactBenchError, Task, TaskError
from contactbench.geometry import peg_frame, peg_vertices_world


def test_paper_features_follow_design(paper):
    b, p = paper.block, paper.peg
    assert b.vertex_names == ("hv_7", "hv_6", "hv_5", "hv_2", "hv_4", "hv_3", "hv_1", "hv_8")
    assert set(b.edge_names) == {f"he_{i}" for i in range(1, 9)}
    assert set(p.vertex_names) == {f"pv_{i}" for i in range(1, 5)}
    assert set(p.edge_names) == {f"pe_{i}" for i in range(1, 5)}
    concave = {v for v, c in zip(b.vertex_names, b.convex) if not c}
    assert concave == {"hv_3", "hv_4"}
    assert p.convex.all()
    assert b.passive == {"he_6", "he_7", "he_8", "hv_5", "hv_6", "hv_7", "hv_8"}


def test_normals_point_out_of_the_owning_body(paper):
    b = paper.block
    # he_3 (hole bottom) faces up into the hole, he_2 (left wall) faces +x, he_4 faces -x
    np.testing.assert_allclose(b.normals[b.edge_index("he_3")], [0, 1], atol=1e-12)
    np.testing.assert_allclose(b.normals[b.edge_index("he_2")], [1, 0], atol=1e-12)
    np.testing.assert_allclose(b.normals[b.edge_index("he_4")], [-1, 0], atol=1e-12)
    p = paper.peg
    np.testing.assert_allclose(p.normals[p.edge_index("pe_1")], [1, 0], atol=1e-12)  # +x_p


def test_frames_put_pv1_bottom_right_at_minus_90(paper):
    q = np.array([0.0, 0.2, -math.pi / 2])
    w = peg_vertices_world(q, paper.peg.vertices, paper.grasp)
    i1, i2 = paper.peg.vertex_index("pv_1"), paper.peg.vertex_index("pv_2")
    assert w[i1, 0] > w[i2, 0] and abs(w[i1, 1] - w[i2, 1]) < 1e-12
    origin, theta = peg_frame(q, paper.grasp)
    np.testing.assert_allclose(origin, q[:2] + np.array([0, -paper.grasp[0]]), atol=1e-12)
    assert theta == pytest.approx(q[2])


def test_numbers_come_from_the_file(paper):
    data = tomllib.loads(resources.files("contactbench").joinpath("tasks/paper.toml").read_text())
    u = data["uncertainty"]
    b = paper.bounds
    assert b.shape == u["shape"] and b.block_position == u["block_position"]
    assert b.robot_angle == pytest.approx(math.radians(u["robot_angle_deg"]))
    assert b.sensor_force == u["sensor_force"] and b.sensor_torque == u["sensor_torque"]
    assert paper.mu == data["friction"]["mu"]
    np.testing.assert_allclose(paper.workspace.low[:2], [data["workspace"]["x"][0], data["workspace"]["y"][0]])
    assert paper.state_names["E5"] == frozenset(data["states"]["E5"])


def test_basic_contacts_enumerated_from_geometry(paper):
    names = {c.name for c in paper.contacts}
    # type 1: 4 convex peg vertices x 5 active block edges; type 2: 2 active convex block vertices x 4
    assert len([c for c in paper.contacts if c.kind == 1]) == 20
    assert len([c for c in paper.contacts if c.kind == 2]) == 8
    assert {"pv_1-he_4", "pv_2-he_3", "pv_2-he_1", "hv_1-pe_3"} <= names
    assert not any(c.passive for c in paper.contacts)
    assert "pv_1-he_8" not in names and paper.contact("pv_1-he_8").passive
    assert not any("hv_3" in n or "hv_4" in n for n in names)  # concave: no type 2
    with pytest.raises(ContactBenchError, match="did you mean 'pv_1-he_4'"):
        paper.contact("pv_1-he4")


def test_workspace_contains_is_vectorized(paper):
    q = np.array([[0, 0.1, -math.pi / 2], [0, 0.1, 0.0], [0.5, 0.1, -math.pi / 2]])
    assert paper.workspace.contains(q).tolist() == [True, False, False]


def test_second_task_loads_and_differs(chamfered, paper):
    assert chamfered.name == "chamfered"
    assert chamfered.mu != paper.mu
    assert len(chamfered.block.vertex_names) == 10
    assert chamfered.goal == {"pv_1-he_4", "pv_2-he_4"}


def test_from_toml_and_builtin_agree(tmp_path, paper):
    text = resources.files("contactbench").joinpath("tasks/paper.toml").read_text()
    f = tmp_path / "mine.toml"
    f.write_text(text)
    t = Task.from_toml(f)
    assert t.sha256 == paper.sha256
    np.testing.assert_array_equal(t.block.vertices, paper.block.vertices)
    assert Task.load(str(f)).sha256 == paper.sha256 and Task.load(None).name == "paper"
    with pytest.raises(ContactBenchError, match="unknown task 'papr'; did you mean 'paper'"):
        Task.builtin("papr")


# --------------------------------------------------------------- bad files
def _vertex(d, body, name):
    return next(v for v in d[body]["vertices"] if v["name"] == name)


def _bad_cases():
    def self_intersecting(d):
        a, b = _vertex(d, "block", "hv_3"), _vertex(d, "block", "hv_4")
        a["at"], b["at"] = b["at"], a["at"]

    def clockwise(d):
        d["peg"]["vertices"].reverse()

    def name_twice(d):
        _vertex(d, "peg", "pv_3")["name"] = "hv_1"

    def negative_bound(d):
        d["uncertainty"]["shape"] = -0.001

    def negative_mu(d):
        d["friction"]["mu"] = -0.1

    def grasp_outside(d):
        d["grasp"]["position"] = [0.200, 0.0]

    def peg_too_wide(d):
        _vertex(d, "peg", "pv_1")["at"] = [0.0, 0.07]
        _vertex(d, "peg", "pv_4")["at"] = [-0.12, 0.07]

    def unknown_key(d):
        d["friction"]["mu_static"] = 0.2

    def wrong_type(d):
        d["workspace"]["x"] = "wide"

    def missing_key(d):
        del d["uncertainty"]["sensor_torque"]

    def unnamed_side(d):
        del d["block"]["edges"]["he_3"]

    def edge_not_a_side(d):
        d["block"]["edges"]["he_3"] = ["hv_1", "hv_4"]

    def unknown_contact(d):
        d["states"]["E1"] = ["pv_1-he_9"]

    def passive_contact(d):
        d["states"]["E1"] = ["pv_1-he_8"]

    def bad_interval(d):
        d["workspace"]["phi_deg"] = [-30.0, -150.0]

    def bad_feature_name(d):
        _vertex(d, "peg", "pv_1")["name"] = "pv-1"

    return [
        (self_intersecting, "block.vertices", "intersects itself"),
        (clockwise, "peg.vertices", "clockwise"),
        (name_twice, r"peg.vertices\[3\].name", "used twice"),
        (negative_bound, "uncertainty.shape", ">= 0"),
        (negative_mu, "friction.mu", ">= 0"),
        (grasp_outside, "grasp.position", "outside the peg"),
        (peg_too_wide, "insertion.walls", "not narrower than the hole"),
        (unknown_key, "friction.mu_static", "unknown key"),
        (wrong_type, "workspace.x", "expected a list of two numbers"),
        (missing_key, "uncertainty.sensor_torque", "is missing"),
        (unnamed_side, "block.edges", "has no name"),
        (edge_not_a_side, "block.edges.he_3", "two consecutive vertices"),
        (unknown_contact, r"states.E1\[0\]", "not a basic contact"),
        (passive_contact, r"states.E1\[0\]", "passive"),
        (bad_interval, "workspace.phi_deg", "low < high"),
        (bad_feature_name, r"peg.vertices\[1\].name", "not a valid feature name"),
    ]


@pytest.mark.parametrize("mutate, field, reason", _bad_cases(), ids=lambda x: getattr(x, "__name__", None))
def test_bad_file_refused_naming_the_field(paper_dict, mutate, field, reason):
    mutate(paper_dict)
    with pytest.raises(TaskError, match=rf"task bad\.toml: {field}: .*{reason}") as info:
        Task.from_dict(paper_dict, source="bad.toml")
    assert isinstance(info.value, ValueError)


def test_unreadable_and_invalid_toml(tmp_path):
    with pytest.raises(TaskError, match="cannot be read"):
        Task.from_toml(tmp_path / "missing.toml")
    f = tmp_path / "broken.toml"
    f.write_text("name = \n")
    with pytest.raises(TaskError, match="not valid TOML"):
        Task.from_toml(f)


def test_unchanged_paper_dict_is_accepted(paper_dict, paper):
    t = Task.from_dict(paper_dict)
    np.testing.assert_array_equal(t.peg.vertices, paper.peg.vertices)
