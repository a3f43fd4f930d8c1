"""Datasets: content, determinism across workers, resume after SIGKILL, corruption, versions, CLI."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pandas as pd
import pytest

from contactbench.analytic import AnalyticClassifier
from contactbench.cli.main import main
from contactbench.datasets import SENSED, Dataset, DatasetError, generate, load
from contactbench.datasets.deviations import draw_deviations
from contactbench.datasets.generate import assign_splits
from contactbench.datasets.store import COLUMNS, content_hash
from contactbench.errors import ContactBenchError

SEED = 11


@pytest.fixture(scope="module")
def small(tmp_path_factory) -> Dataset:
    return generate(tmp_path_factory.mktemp("ds") / "small", 8, SEED, episodes_per_shard=3, progress=False)


@pytest.mark.slow
def test_dataset_columns_units_and_noise(small, paper):
    f = small.frame
    assert tuple(f.columns) == COLUMNS
    assert f["episode"].dtype == np.int64 and f["x"].dtype == np.float64
    b = paper.bounds
    # sensed = actual + one robot error per episode, inside its bound
    for ep, g in f.groupby("episode"):
        err = g[["x", "y", "phi"]].to_numpy() - g[["true_x", "true_y", "true_phi"]].to_numpy()
        np.testing.assert_allclose(err, err[:1].repeat(len(err), 0), atol=1e-12)
        assert np.hypot(*err[0, :2]) <= b.robot_position + 1e-12 and abs(err[0, 2]) <= b.robot_angle + 1e-12
        assert g["split"].nunique() == 1
        assert np.all(np.diff(g["step"].to_numpy()) > 0)
    noise = f[["fx", "fy", "tau"]].to_numpy() - f[["true_fx", "true_fy", "true_tau"]].to_numpy()
    assert np.all(np.abs(noise[:, :2]) <= b.sensor_force) and np.all(np.abs(noise[:, 2]) <= b.sensor_torque)
    assert noise.std() > 0  # the noise is there
    # free space carries no contact force; contact states carry some
    e0 = f["state"] == "E0"
    assert np.abs(f.loc[e0, ["true_fx", "true_fy"]].to_numpy()).max() < 0.1
    assert np.linalg.norm(f.loc[~e0, ["true_fx", "true_fy"]].to_numpy(), axis=1).mean() > 1.0
    # the quasi-static contact wrench and the wrist's estimate agree while the peg is slow
    slow = ~e0 & (np.abs(f["cmd_w"]) == 0)
    assert np.median(np.abs(f.loc[slow, "fy"] - f.loc[slow, "wrist_fy"])) < 1.0
    assert set(f["state"]) - set(paper.state_order) <= {"other"}
    assert small.X("train").shape[1] == len(SENSED) == 6
    assert len(small.y("test")) == len(small.episode("test")) > 0


def test_metadata_is_complete(small, paper):
    m = small.meta
    assert m["format_version"] == 1 and m["episodes"] == 8 and m["seed"] == SEED
    assert m["task"]["text"] == paper.text
    assert len(m["episodes_meta"]) == 8 and {e["episode"] for e in m["episodes_meta"]} == set(range(8))
    assert all(len(e["deviations"]["block"]) == len(paper.block.vertices) for e in m["episodes_meta"])
    assert sum(m["counts"]["per_split"].values()) == m["rows"] == len(small.frame)
    assert [s["episodes"] for s in m["shards"]] == [[0, 3], [3, 6], [6, 8]]
    # pandas reads the shards without contactbench
    raw = pd.read_parquet(small.path / "data")
    assert len(raw) == len(small.frame)
    assert content_hash(raw) == m["content_hash"]


def test_a_motion_family_held_out_leaves_training_and_is_all_the_test(tiny_dataset):
    from contactbench.datasets.store import DatasetError, episode_kinds, held_out

    kinds = episode_kinds(tiny_dataset)
    assert set(kinds.values()) <= {"tilted", "jam", "miss", "straight"} and len(kinds) == tiny_dataset.meta["episodes"]
    held = held_out(tiny_dataset, "tilted")
    of = {split: {kinds[e] for e in held.rows(split)["episode"]} for split in ("train", "val", "test")}
    assert of["test"] == {"tilted"} and "tilted" not in of["train"] | of["val"] and of["train"]
    test = tiny_dataset.rows("test")
    assert len(held.rows("test")) == int(test["episode"].map(kinds).eq("tilted").sum())
    assert held.content_hash == tiny_dataset.content_hash and len(tiny_dataset.frame) > len(held.frame)
    with pytest.raises(DatasetError, match="kind"):
        held_out(tiny_dataset, "wiggle")


def test_splits_are_by_episode_and_fixed_by_the_seed():
    a = assign_splits(3, 20)
    assert a == assign_splits(3, 20) and a != assign_splits(4, 20)
    assert a.count("val") == 3 and a.count("test") == 3
    assert {"val", "test"} <= set(assign_splits(0, 3))


def test_deviations_stay_inside_the_bounds(paper):
    rng = np.random.default_rng(0)
    b = paper.bounds
    for mode, block_bound in (("rigid", b.shape + b.block_position), ("per-vertex", b.shape + b.block_position)):
        for _ in range(200):
            d = draw_deviations(paper, rng, mode)
            g = d.geometry
            assert np.linalg.norm(g.block - paper.block.vertices, axis=1).max() <= block_bound + 1e-12
            assert np.linalg.norm(g.peg - paper.peg.vertices, axis=1).max() <= b.shape + 1e-12
            assert np.linalg.norm(g.grasp[:2] - paper.grasp[:2]) <= b.grasp_position + 1e-12
            assert abs(g.grasp[2] - paper.grasp[2]) <= b.grasp_angle + 1e-12
            assert np.hypot(*d.robot[:2]) <= b.robot_position + 1e-12 and abs(d.robot[2]) <= b.robot_angle
    with pytest.raises(ContactBenchError, match="per-vertex"):
        draw_deviations(paper, rng, "wobbly")


def _rigid_fit_rms(nominal: np.ndarray, moved: np.ndarray) -> float:
    """RMS residual [m] of the least-squares rigid motion nominal -> moved (Kabsch, 2-D)."""
    a, b = nominal - nominal.mean(0), moved - moved.mean(0)
    u, _, vt = np.linalg.svd(a.T @ b)
    r = (u @ vt).T
    if np.linalg.det(r) < 0:
        u[:, -1] *= -1
        r = (u @ vt).T
    return float(np.sqrt(np.mean(np.sum((a @ r.T - b) ** 2, axis=1))))


def test_the_block_modes_differ_as_documented(paper):
    """rigid: one motion plus the shape error, so the best rigid fit leaves at most the shape
    error (in RMS); per-vertex: the vertices move independently by up to shape + placement,
    which no rigid motion explains."""
    b, nominal = paper.bounds, paper.block.vertices
    rms = {mode: [_rigid_fit_rms(nominal, draw_deviations(paper, np.random.default_rng(i), mode).geometry.block)
                  for i in range(100)] for mode in ("rigid", "per-vertex")}
    assert max(rms["rigid"]) <= b.shape + 1e-12
    assert np.mean(np.array(rms["per-vertex"]) > b.shape) > 0.9
    assert all(draw_deviations(paper, np.random.default_rng(0), m).mode == m for m in rms)


@pytest.mark.slow
def test_same_seed_same_hash_whatever_the_workers(tmp_path, small):
    two = generate(tmp_path / "w2", 8, SEED, workers=2, episodes_per_shard=3, progress=False)
    assert two.content_hash == small.content_hash
    # another shard size: other files, the same data
    other = generate(tmp_path / "w1", 8, SEED, episodes_per_shard=5, progress=False)
    assert other.content_hash == small.content_hash
    assert generate(tmp_path / "s2", 8, SEED + 1, episodes_per_shard=3, progress=False).content_hash != \
        small.content_hash


@pytest.mark.slow
def test_resume_after_sigkill_gives_the_same_hash(tmp_path, small):
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "contactbench.cli.main", "generate", "--episodes", "8", "--seed", str(SEED),
           "--out", str(out), "--episodes-per-shard", "3", "--workers", "1", "--quiet"]   # one: shard by shard
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while time.time() < deadline and not list((out / "data").glob("shard-*.parquet")) and proc.poll() is None:
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    shards = list((out / "data").glob("shard-*.parquet"))
    assert 1 <= len(shards) < 3, "the run should be killed between shards"
    assert not (out / "dataset.json").exists()
    with pytest.raises(DatasetError, match="incomplete"):
        load(out)
    resumed = generate(out, 8, SEED, episodes_per_shard=3, progress=False)
    assert resumed.content_hash == small.content_hash
    keys = resumed.frame[["episode", "step"]]
    assert not keys.duplicated().any() and set(keys["episode"]) == set(range(8))
    assert not list((out / "data").glob(".*.tmp"))


@pytest.mark.slow
def test_corrupted_or_truncated_shard_is_named_and_rebuilt(tmp_path, small):
    out = tmp_path / "copy"
    generate(out, 8, SEED, episodes_per_shard=3, progress=False)
    shard = out / "data" / "shard-00001.parquet"
    data = bytearray(shard.read_bytes())
    data[len(data) // 2] ^= 0xFF
    shard.write_bytes(bytes(data))
    with pytest.raises(DatasetError, match="shard-00001.parquet is corrupted") as info:
        load(out)
    # the message prints the command that repairs it: run it as printed
    import shlex

    command = str(info.value).rsplit(": ", 1)[1]
    assert command.startswith("contactbench generate ") and "--episodes-per-shard 3" in command
    assert main(shlex.split(command)[1:] + ["--quiet"]) == 0
    assert load(out).content_hash == small.content_hash
    shard.write_bytes(shard.read_bytes()[:100])
    with pytest.raises(DatasetError, match="shard-00001.parquet"):
        load(out)
    assert generate(out, 8, SEED, episodes_per_shard=3, progress=False).content_hash == small.content_hash


def test_unknown_format_version_and_other_arguments_are_refused(tmp_path, small):
    out = tmp_path / "v"
    generate(out, 3, SEED, progress=False)
    meta = json.loads((out / "dataset.json").read_text())
    meta["format_version"] = 99
    (out / "dataset.json").write_text(json.dumps(meta))
    with pytest.raises(DatasetError, match="format_version 99.*regenerate"):
        load(out)
    with pytest.raises(ContactBenchError, match="other arguments.*seed"):
        generate(out, 3, SEED + 1, progress=False)
    with pytest.raises(DatasetError, match="no dataset"):
        load(tmp_path / "nothing")
    with pytest.raises(ContactBenchError, match="episodes"):
        generate(tmp_path / "zero", 0, SEED)


def test_labels_agree_with_the_analytic_classifier(small, paper):
    """Drawn inside the bounds, every labelled state is among the analytic candidates: E0
    included, since E0 means a zero true wrench (labels.py) and the noise stays in the box."""
    f = small.frame[small.frame["state"] != "other"]
    clf = AnalyticClassifier(paper)
    cand = clf.candidates(f[list(SENSED)].to_numpy())
    col = np.array([clf.states.index(s) for s in f["state"]])
    missed = f[~cand[np.arange(len(f)), col]]
    assert len(missed) == 0, missed[["episode", "step", "state", "fx", "fy", "tau"]]
    e0 = f["state"] == "E0"
    assert np.abs(f.loc[e0, ["true_fx", "true_fy", "true_tau"]].to_numpy()).max() <= 1e-5   # one definition of E0
    assert (f["state"] == "E0").sum() > 100 and (~e0).sum() > 100


def test_a_second_task_generates_too(tmp_path, chamfered):
    ds = generate(tmp_path / "ch", 3, SEED, task=chamfered, deviations="per-vertex", progress=False)
    assert ds.task == chamfered and ds.meta["deviations"] == "per-vertex"
    assert (ds.frame["state"] != "E0").sum() > 20


def test_cli_generate_info_plot(tmp_path, capsys, drawn):
    out = tmp_path / "cli"
    assert main(["generate", "--episodes", "2", "--seed", "5", "--out", str(out), "--quiet", "--rate", "25"]) == 0
    text = capsys.readouterr().out
    assert "content_hash" in text and "transitions" in text
    assert main(["dataset", "info", str(out), "--analytic"]) == 0
    text = capsys.readouterr().out
    assert "E0" in text and "among the candidates" in text
    png = tmp_path / "ep.png"
    assert main(["dataset", "plot", str(out), "--episode", "1", "--out", str(png)]) == 0
    # the episode's path coloured by state, its labels over time and its wrench, from its own rows
    (fig,) = drawn
    rows = load(out).frame.query("episode == 1")
    path_axis, states_axis = fig.axes[:2]
    assert len(path_axis.collections[-1].get_offsets()) == len(rows)
    assert np.allclose(path_axis.collections[-1].get_offsets()[:, 0], rows["true_x"])
    assert {t.get_text() for t in states_axis.get_yticklabels()} == set(rows["state"])
    assert png.read_bytes()[:4] == b"\x89PNG"
    assert main(["dataset", "plot", str(out), "--episode", "7"]) == 2
    assert "no episode 7" in capsys.readouterr().err
    assert main(["dataset", "info", str(tmp_path / "missing")]) == 2


def test_written_files_follow_the_umask(tmp_path):
    """Atomic writes (shards, dataset.json, the catalogue cache) get the mode a plain open()
    would: 0644 under umask 022, not mkstemp's private 0600."""
    import stat

    from contactbench.files import write_text_atomic

    old = os.umask(0o022)
    try:
        f = write_text_atomic(tmp_path / "a" / "x.json", "{}")
        g = tmp_path / "plain.txt"
        g.write_text("{}")
    finally:
        os.umask(old)
    assert stat.S_IMODE(f.stat().st_mode) == stat.S_IMODE(g.stat().st_mode) == 0o644
    assert f.read_text() == "{}" and not list(f.parent.glob(".*.tmp"))


def test_trainable_rows_train_every_classifier_and_other_labels_are_refused_alike(small, paper):
    from contactbench.learned import SVMClassifier

    X, y = small.X("train", trainable=True), small.y("train", trainable=True)
    assert len(X) == len(y) == len(small.episode("train", trainable=True)) > 0
    assert set(y) <= set(paper.state_order)
    raw = small.y("train")
    assert len(raw) >= len(y)
    SVMClassifier(paper, max_train=300).fit(X, y)
    AnalyticClassifier(paper).fit(X, y)
    bad = np.r_[y[:-1], ["other"]].astype(object)
    messages = []
    for clf in (SVMClassifier(paper, max_train=300), AnalyticClassifier(paper)):
        with pytest.raises(ContactBenchError, match=r"labels \['other'\].*trainable=True") as info:
            clf.fit(X, bad)
        messages.append(str(info.value))
    assert messages[0] == messages[1]


def test_the_episode_plot_says_what_a_state_name_means(paper):
    from contactbench.datasets.plotting import _state_label

    assert _state_label(paper, "E0") == "E0: free space"
    assert _state_label(paper, "E3") == "E3: " + " + ".join(sorted(paper.state("E3").contacts))
    generated = next(s.name for s in paper.states if "+" in s.name)
    assert _state_label(paper, generated) == generated      # the name is its contacts already
