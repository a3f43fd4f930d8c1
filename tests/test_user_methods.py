"""A user's classifier beside the built-in methods (issue 45): by import path or published name,
the conformance check, and the worked example of docs/your-classifier.md."""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

import numpy as np
import pytest

from contactbench.cli.main import main
from contactbench.errors import ContactBenchError
from contactbench.evaluation.conformance import CHECK_SETTINGS, check_method
from contactbench.evaluation.scoring import scored_rows
from contactbench.evaluation.methods import METHODS, method

ROOT = Path(__file__).resolve().parents[1]
KNN = "sklearn.neighbors:KNeighborsClassifier"


@pytest.fixture(scope="module")
def rows(tiny_dataset):
    task = tiny_dataset.task
    return task, tuple(scored_rows(tiny_dataset.rows(s), task) for s in ("train", "val", "test"))


def test_a_scikit_learn_classifier_is_a_method_by_its_import_path(rows):
    task, (train, val, test) = rows
    m = method(KNN)
    assert m.kind == "learned" and not m.history and m.name == KNN
    model = m.build(task, CHECK_SETTINGS).fit(train.X, train.y)
    p = model.predict_proba(test.X)
    assert p.shape == (len(test.X), len(task.state_order)) and np.allclose(p.sum(axis=1), 1)
    seen = set(train.y)
    assert (p[:, [s not in seen for s in task.state_order]] == 0).all()      # states it never saw: 0
    hybrid = method(f"hybrid:{KNN}")
    assert hybrid.kind == "hybrid" and hybrid.learner == KNN
    # the mask: a hybrid never answers outside a non-empty candidate set
    h = hybrid.build(task, CHECK_SETTINGS).fit(train.X, train.y)
    cand = h.candidates(test.X)
    col = [task.state_order.index(s) for s in h.predict(test.X)]
    assert cand[np.arange(len(col)), col][cand.any(axis=1)].all()


def test_a_classifier_written_for_the_framework_gets_the_task_and_the_episodes(rows):
    task, (train, val, test) = rows
    m = method("user_classifiers:EpisodeMemory")
    assert m.history
    model = m.build(task, CHECK_SETTINGS)
    assert model.estimator.task is task                    # its constructor takes task: given
    model.fit(train.X, train.y, episode=train.episode)
    assert model.inputs_ == "sensed" and model.history_
    assert all(c.passed for c in check_method("user_classifiers:EpisodeMemory", train, val, test, task,
                                              trusted=("user_classifiers",)))


def test_a_factory_s_history_is_what_it_declares_or_what_it_builds():
    assert method("user_classifiers:episode_memory").history         # read from the EpisodeMemory it builds
    assert method("user_classifiers:declared_memory").history        # declared: not built to find out


def test_bad_specs_are_one_clear_line(capsys):
    for spec, said in (("sklearn.neighbors:Nope", "has no 'Nope'"), ("nosuchpackage.x:Y", "cannot import"),
                       ("hybrid:sklearn.neighbors:", "package.module:Name"), ("no-such-method", "unknown method")):
        with pytest.raises(ContactBenchError, match=re.escape(said) if spec != "no-such-method" else "method"):
            method(spec)


def test_the_check_says_what_a_broken_classifier_must_change(rows):
    task, (train, val, test) = rows
    checks = {c.name: c for c in check_method("user_classifiers:Forgetful", train, val, test, task,
                                              trusted=("user_classifiers",))}
    assert not checks["the same random_state gives the same answer"].passed
    assert "random_state" in checks["the same random_state gives the same answer"].advice
    assert not checks["causal: later rows do not change an answer"].passed
    # what the framework's wrapper gives any classifier holds
    assert checks["refuses a NaN row"].passed and checks["classes_ is the catalogue"].passed


def test_a_user_s_model_file_needs_the_user_s_trust(rows, tmp_path):
    from contactbench.learned.persistence import UnsafeModelFile, load_model, save_model

    task, (train, _, test) = rows
    model = method("user_classifiers:MajorityOfNeighbours").build(task, CHECK_SETTINGS).fit(train.X, train.y)
    path = save_model(model, tmp_path / "mine")
    with pytest.raises(UnsafeModelFile, match="--trust user_classifiers"):
        load_model(path)
    np.testing.assert_allclose(load_model(path, trusted=("user_classifiers",)).predict_proba(test.X),
                               model.predict_proba(test.X))


def test_a_published_method_is_found_by_its_name(rows, tmp_path, monkeypatch):
    """A package publishes a method under the entry-point group contactbench.methods."""
    import importlib.metadata

    dist = tmp_path / "mypkg-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: mypkg\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text("[contactbench.methods]\nneighbours = user_classifiers:MajorityOfNeighbours\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    importlib.invalidate_caches()
    task, (train, _, test) = rows
    m = method("neighbours")
    assert m.name == "neighbours" and method("hybrid:neighbours").learner == "neighbours"
    assert set(m.build(task, CHECK_SETTINGS).fit(train.X, train.y).predict(test.X)) <= set(task.state_order)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(METHODS))
def test_every_built_in_method_passes_the_check(name, rows, learned_extra):
    task, (train, val, test) = rows
    failed = [c.line() for c in check_method(name, train, val, test, task) if not c.passed]
    assert failed == []


@pytest.mark.slow
def test_a_study_runs_a_user_s_classifier_with_its_parameters(tmp_path):
    config = tmp_path / "study.toml"
    config.write_text(f'''
tasks = ["paper"]
dataset_seeds = [3]
episodes = 10
training_seeds = [0, 1]
methods = ["analytic", "{KNN}", "hybrid:{KNN}"]
n_boot = 100
workers = 1

[settings.params."{KNN}"]
n_neighbors = 7
''')
    assert main(["study", "run", str(config), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    results = json.loads((tmp_path / "out" / "study.json").read_text())
    assert {KNN, f"hybrid:{KNN}"} <= set(results["tasks"]["paper"]["methods"])
    from contactbench.learned.persistence import load_model

    fits = [p for p in (tmp_path / "out" / "fits").glob("*/fit.json") if json.loads(p.read_text())["method"] == KNN]
    assert len(fits) == 2                                   # one per training seed
    model = load_model(fits[0].parent / json.loads(fits[0].read_text())["model"])
    assert model.estimator_.n_neighbors == 7                # its parameters from the settings


def _blocks(text: str, tag: str) -> str:
    return text.split(f"<!-- {tag} -->", 1)[1].split("```", 2)[1].split("\n", 1)[1]


@pytest.mark.slow
@pytest.mark.requires("torch")          # the example compares with hybrid-gru+hmm
def test_the_worked_example_runs_as_written(tmp_path, monkeypatch, capsys):
    """docs/your-classifier.md: its commands run as written (the settings file it shows), the
    comparison's table holds the methods it shows, and the check prints what it shows."""
    doc = (ROOT / "docs" / "your-classifier.md").read_text()
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MLFLOW_TRACKING_URI", f"sqlite:///{tmp_path / 'mlflow.db'}")
    (tmp_path / "knn.toml").write_text(doc.split("```toml\n", 1)[1].split("```", 1)[0])
    commands = [line.split() for line in _blocks(doc, "example commands").splitlines() if line.strip()]
    outputs = []
    for words in commands:
        assert words[0] == "contactbench"
        capsys.readouterr()
        assert main(words[1:]) == 0, words
        outputs.append(capsys.readouterr().out)
    shown = _blocks(doc, "example comparison").splitlines()
    table = outputs[1][outputs[1].index("method "):].splitlines()
    assert [r.split()[0] for r in table[2:5]] == [r.split()[0] for r in shown[2:5]]
    assert shown[0] == table[0]
    check = [line for line in outputs[2].splitlines() if line.startswith(("PASS", "FAIL", KNN))]
    assert check == _blocks(doc, "example check").strip().splitlines()
