"""The second engine: MuJoCo datasets are made, labelled and checked as PyBullet's are."""

from __future__ import annotations

import json

import numpy as np
import pytest

from contactbench.analytic import AnalyticClassifier
from contactbench.cli.main import main
from contactbench.datasets import generate
from contactbench.datasets.conditions import Conditions
from contactbench.datasets.engines import DEFAULT_ENGINE, ENGINES, engine_version, open_cell
from contactbench.errors import ContactBenchError

pytest.importorskip("mujoco", reason="the MuJoCo engine is an extra: pip install 'contactbench[mujoco]'")

MUJOCO = Conditions(engine="mujoco")


@pytest.fixture(scope="module")
def mujoco_dataset(tmp_path_factory):
    return generate(tmp_path_factory.mktemp("mujoco") / "ds", 24, seed=7, conditions=MUJOCO, progress=False)


def test_a_mujoco_dataset_records_its_engine_and_keeps_the_schema(mujoco_dataset, tiny_dataset):
    meta = mujoco_dataset.meta
    assert meta["engine"] == {"name": "mujoco", "version": engine_version("mujoco")}
    assert meta["conditions"] == {"engine": "mujoco"}
    assert tiny_dataset.meta["engine"]["name"] == DEFAULT_ENGINE      # the install's default
    assert list(mujoco_dataset.frame.columns) == list(tiny_dataset.frame.columns)
    states = set(mujoco_dataset.frame["state"])
    assert {"E0", "E3", "E4"} <= states                             # the scripts reach contact


def test_the_analytic_classifier_accepts_the_mujoco_labels(mujoco_dataset, paper):
    """Labels drawn inside the bounds in another contact solver: the model's domains still hold
    every one (measured on 60 episodes of seed 7: all 10,521)."""
    X, y = mujoco_dataset.X(trainable=True), mujoco_dataset.y(trainable=True)
    model = AnalyticClassifier(paper).fit(X, y)
    idx = {s: i for i, s in enumerate(model.classes_)}
    held = model.candidates(X)[np.arange(len(y)), [idx[s] for s in y]]
    assert held.mean() >= 0.999 and len(y) > 2000


def test_a_mujoco_dataset_is_the_same_from_one_or_two_workers(mujoco_dataset, tmp_path):
    two = generate(tmp_path / "two", 24, seed=7, conditions=MUJOCO, workers=2, progress=False)
    assert two.content_hash == mujoco_dataset.content_hash


@pytest.mark.slow
@pytest.mark.requires("pybullet")
def test_the_engines_give_other_contact_physics_from_the_same_draws(mujoco_dataset, tmp_path):
    """The same seed draws the same deviations and scripts in both engines (the conditions draw
    nothing of their own for an engine); the samples differ where the contact physics does."""
    bullet = generate(tmp_path / "pb", 24, seed=7, conditions=Conditions(engine="pybullet"), progress=False)
    assert ([m["deviations"] for m in bullet.meta["episodes_meta"]]
            == [m["deviations"] for m in mujoco_dataset.meta["episodes_meta"]])
    assert bullet.content_hash != mujoco_dataset.content_hash
    a, b = bullet.frame, mujoco_dataset.frame
    assert len(a) == len(b)                                        # the same scripts, sample for sample
    assert (a["state"] == b["state"]).mean() > 0.8


def test_generate_takes_the_engine_option_and_refuses_an_unknown_one(tmp_path, capsys):
    assert main(["generate", "--out", str(tmp_path / "ds"), "--episodes", "3", "--seed", "2", "--engine", "mujoco",
                 "--quiet"]) == 0
    assert json.loads((tmp_path / "ds" / "dataset.json").read_text())["engine"]["name"] == "mujoco"
    with pytest.raises(SystemExit):
        main(["generate", "--out", str(tmp_path / "x"), "--episodes", "3", "--engine", "ode"])
    assert "mujoco" in capsys.readouterr().err
    with pytest.raises(ContactBenchError, match="known: pybullet, mujoco"):
        open_cell(None, 0.1, engine="ode")
    assert ENGINES == ("pybullet", "mujoco")


@pytest.mark.slow
def test_a_mujoco_generation_killed_between_shards_resumes_to_the_same_hash(mujoco_dataset, tmp_path):
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "contactbench.cli.main", "generate", "--episodes", "24", "--seed", "7", "--out",
           str(out), "--episodes-per-shard", "6", "--engine", "mujoco", "--quiet"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while time.time() < deadline and not list((out / "data").glob("shard-*.parquet")) and proc.poll() is None:
        time.sleep(0.01)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert 1 <= len(list((out / "data").glob("shard-*.parquet"))) < 4, "the run should be killed between shards"
    assert not (out / "dataset.json").exists()
    resumed = generate(out, 24, 7, episodes_per_shard=6, conditions=MUJOCO, progress=False)
    assert resumed.content_hash == mujoco_dataset.content_hash


@pytest.mark.slow
@pytest.mark.requires("pybullet")
def test_the_planner_rolls_out_in_mujoco_and_records_it(paper):
    from contactbench.execution.planner import make_plan, rollout

    plan = make_plan(paper, batch=2, sweeps=0, evaluate=2, workers=1, progress=False, engine="mujoco",
                     log=lambda *_: None)
    assert plan.meta["engine"] == "mujoco"
    assert "engine" not in make_plan(paper, batch=1, sweeps=0, evaluate=1, workers=1, progress=False, engine="pybullet",
                                     log=lambda *_: None).meta      # the reference engine is not written
    a, b = rollout(plan, 0, 3, "mujoco"), rollout(plan, 0, 3, "pybullet")
    assert a["states"][0] == b["states"][0] == "E0"                  # the same start, another solver
