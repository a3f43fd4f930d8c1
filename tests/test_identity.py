"""One task identity: a task with replaced bounds (or μ) stays itself across a worker process,
a resumed generation and a model file (issue: one canonical serialisation, one digest)."""

from __future__ import annotations

import dataclasses
import json
import multiprocessing

import numpy as np
import pytest

from contactbench import Task
from contactbench.analytic import AnalyticClassifier
from contactbench.datasets import generate, load
from contactbench.learned import load_model, save_model


@pytest.fixture(scope="module")
def replaced(paper):
    """The paper's task with a wider sensor box and another μ (the catalogue is the file's:
    neither enters it)."""
    return dataclasses.replace(paper, mu=0.2, bounds=dataclasses.replace(paper.bounds, sensor_force=0.3,
                                                                          robot_angle=np.radians(1.0)))


def test_canonical_form_round_trips_and_separates(paper, replaced):
    back = Task.from_json(replaced.to_json())
    assert back == replaced and hash(back) == hash(replaced) and back.digest == replaced.digest
    assert (back.bounds, back.mu) == (replaced.bounds, replaced.mu)        # bit for bit
    assert replaced != paper and replaced.digest != paper.digest
    assert Task.load(replaced.to_json()) == replaced
    assert Task.from_json(paper.to_json()) == paper == Task.paper()


def _worker_bounds(text: str) -> tuple:
    t = Task.from_json(text)
    return t.digest, t.mu, t.bounds.sensor_force


@pytest.mark.slow
def test_replaced_bounds_survive_a_worker_process(replaced):
    ctx = multiprocessing.get_context("spawn")     # a fresh interpreter: nothing shared but the text
    with ctx.Pool(1) as pool:
        digest, mu, force = pool.apply(_worker_bounds, (replaced.to_json(),))
    assert (digest, mu, force) == (replaced.digest, 0.2, 0.3)


def test_replaced_bounds_survive_generation_and_resume(tmp_path, paper, replaced):
    """The workers draw the sensor noise from the replaced box (up to 0.3 N, beyond the file's
    0.1 N); a resumed run keeps the task; another task is refused for the same folder."""
    out = tmp_path / "wide"
    ds = generate(out, 3, 5, task=replaced, workers=2, episodes_per_shard=1, progress=False)
    assert ds.task == replaced and load(out).task == replaced
    f = ds.frame
    noise = np.abs(f[["fx", "fy"]].to_numpy() - f[["true_fx", "true_fy"]].to_numpy())
    assert noise.max() > paper.bounds.sensor_force and noise.max() <= 0.3 + 1e-12
    (out / "data" / "shard-00001.parquet").unlink()                      # interrupted: resume
    (out / "dataset.json").unlink()
    again = generate(out, 3, 5, task=replaced, workers=2, episodes_per_shard=1, progress=False)
    assert again.content_hash == ds.content_hash and again.task == replaced
    with pytest.raises(ValueError, match="other arguments"):
        generate(out, 3, 5, task=paper, episodes_per_shard=1, progress=False)
    assert json.loads((out / "generate.json").read_text())["task_digest"] == replaced.digest


def test_replaced_bounds_survive_a_model_file(tmp_path, paper, replaced, tiny_splits):
    X, y, _ = tiny_splits["train"]
    clf = AnalyticClassifier(replaced).fit(X, y)
    back = load_model(save_model(clf, tmp_path / "analytic"))
    assert Task.load(back.task) == replaced
    assert (back.candidates(X) == clf.candidates(X)).all()
    assert (clf.candidates(X) != AnalyticClassifier(paper).fit(X, y).candidates(X)).any()   # the box matters
