"""Start-up (issue 46): a saved analytic model answers without scikit-learn, numba or torch, an MLP
and an exact SVM from their saved arrays without torch or scikit-learn (benchmarks/startup.py times
them), each with the estimator's numbers."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from contactbench.analytic.model import AnalyticAnswers
from contactbench.datasets.robotlog import LOG_COLUMNS, export_log
from contactbench.serving.models import load_served, load_trained
from contactbench.task import Task

HEAVY = ("sklearn", "numba", "torch", "skops", "mlflow", "scipy")


def test_a_saved_analytic_model_answers_as_the_estimator(tiny_dataset, trained):
    served, _ = load_served(trained)
    model, _ = load_trained(trained)
    assert isinstance(served, AnalyticAnswers) and type(model).__name__ == "AnalyticClassifier"
    X = tiny_dataset.rows("test")[["x", "y", "phi", "fx", "fy", "tau"]].to_numpy(float)
    assert np.array_equal(served.predict_proba(X), model.predict_proba(X))
    assert np.array_equal(served.predict(X), model.predict(X))
    assert np.array_equal(served.candidates(X), model.candidates(X))
    served.compiled = False                                   # numpy's test, as a short log gets it
    assert np.array_equal(served.candidates(X), model.candidates(X, compiled=False))
    a, b = served.stream(), model.stream()
    for x in X[:20]:
        (sa, pa), (sb, pb) = a.update(x), b.update(x)
        assert sa == sb and np.array_equal(pa, pb)


def classified_in_a_new_process(model, dataset, folder) -> tuple[int, list[str], "pd.DataFrame"]:
    """``contactbench classify`` of ten rows of ``dataset``'s test split with ``model``, run as a
    user starts it (a new interpreter): its exit code, the heavy modules it imported, its output."""
    export_log(dataset, folder / "full.csv", split="test")
    pd.read_csv(folder / "full.csv")[["trial", *LOG_COLUMNS]].head(10).to_csv(folder / "log.csv", index=False)
    script = ("import sys, json; from contactbench.cli.main import main; "
              f"code = main(['classify', '--model', {str(model)!r}, '--log', {str(folder / 'log.csv')!r}, "
              f"'--out', {str(folder / 'out.csv')!r}]); "
              f"print(json.dumps([code, [m for m in {list(HEAVY)!r} if m in sys.modules]]))")
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True)
    code, heavy = json.loads(done.stdout.strip().splitlines()[-1])
    return code, heavy, pd.read_csv(folder / "out.csv")


def test_classifying_a_short_log_imports_only_what_an_analytic_model_needs(tiny_dataset, trained, tmp_path):
    code, heavy, out = classified_in_a_new_process(trained, tiny_dataset, tmp_path)
    assert code == 0 and heavy == []
    assert len(out) == 10 and out["state"].notna().all()


@pytest.fixture(scope="module")
def learners(learned_extra, tiny_dataset, tmp_path_factory):
    """Model folders of an MLP and an exact SVM trained on the tiny dataset (contactbench train)."""
    from contactbench.cli.main import main

    base = tmp_path_factory.mktemp("learners")
    for name in ("mlp", "svm"):
        assert main(["train", "--data", str(tiny_dataset.path), "--method", name, "--out", str(base / name)]) == 0
    return base


@pytest.mark.parametrize("name, kind, atol", [("mlp", "NetworkAnswers", 1e-5), ("svm", "SVMAnswers", 1e-12)])
def test_a_saved_learner_answers_from_its_arrays_as_the_estimator(learners, tiny_dataset, name, kind, atol, tmp_path):
    """An MLP and an exact SVM are served from the arrays saved beside them (no torch, no
    scikit-learn): the estimator's probabilities (to float32's precision for the network), its
    states, its stream's numbers and its refusal of a bad row; a folder saved before the arrays
    were is served by the estimator."""
    import shutil

    from contactbench.learned.streaming import stream

    served, _ = load_served(learners / name)
    model, _ = load_trained(learners / name)
    assert type(served).__name__ == kind and list(served.classes_) == list(model.classes_)
    X = tiny_dataset.rows("test")[["x", "y", "phi", "fx", "fy", "tau"]].to_numpy(float)
    np.testing.assert_allclose(served.predict_proba(X), model.predict_proba(X), rtol=0, atol=atol)
    assert (served.predict(X) == model.predict(X)).mean() > 0.999
    a, b = stream(served), stream(model)
    for x in X[:50]:
        (sa, pa), (sb, pb) = a.update(x), b.update(x)
        np.testing.assert_allclose(pa, pb, rtol=0, atol=atol)
    for bad in (np.full((1, 6), np.nan), np.zeros((2, 5))):
        with pytest.raises(ValueError):
            served.predict_proba(bad)
        with pytest.raises(ValueError):
            a.update(bad[0])
    old = tmp_path / "old"
    shutil.copytree(learners / name, old)
    next(old.glob("*.npz")).unlink()
    assert type(load_served(old)[0]).__name__ == type(model).__name__


@pytest.mark.parametrize("name", ["mlp", "svm"])
def test_classifying_a_short_log_with_a_learner_imports_neither_torch_nor_scikit_learn(learners, tiny_dataset,
                                                                                     name, tmp_path):
    model = learners / name
    code, heavy, out = classified_in_a_new_process(model, tiny_dataset, tmp_path)
    assert code == 0 and heavy == []
    served, _ = load_trained(model)
    X = out[["x", "y", "phi", "fx", "fy", "tau"]].to_numpy(float)
    inside = out["state"] != "outside"
    assert (out["top1"].to_numpy() == served.predict(X)).all() and inside.any()


def test_streaming_a_short_file_with_an_analytic_model_tests_it_by_numpy(tiny_dataset, trained, tmp_path):
    """A stream read from a file too small to hold SHORT_STREAM rows is answered without the
    compiled kernel (numba not imported), with the kernel's states; a pipe's rows have no known end."""
    import os

    from contactbench.serving.stream import rows_in_file

    export_log(tiny_dataset, tmp_path / "full.csv", split="test")
    rows = pd.read_csv(tmp_path / "full.csv")[["trial", *LOG_COLUMNS]]
    rows.head(10).to_csv(tmp_path / "log.csv", index=False)
    script = ("import sys, json; from contactbench.cli.main import main; "
              f"code = main(['stream', '--model', {str(trained)!r}]); "
              f"print(json.dumps([code, [m for m in {list(HEAVY)!r} if m in sys.modules]]), file=sys.stderr)")
    with open(tmp_path / "log.csv", "rb") as log:
        done = subprocess.run([sys.executable, "-c", script], stdin=log, capture_output=True, text=True, check=True)
    code, heavy = json.loads(done.stderr.strip().splitlines()[-1])
    assert code == 0 and heavy == []
    states = [line.split(",")[2] for line in done.stdout.strip().splitlines()[1:]]
    model, _ = load_trained(trained)
    X = rows.head(10)[["x", "y", "phi", "fx", "fy", "tau"]].to_numpy(float)
    inside = Task.load(model.task).workspace.contains(X[:, :3])
    expected = np.where(inside, model.predict(X), "outside")
    assert states == expected.tolist()
    with open(tmp_path / "log.csv") as f:
        assert 0 < rows_in_file(f) < 100
    read, write = os.pipe()
    with os.fdopen(read) as r, os.fdopen(write, "w"):
        assert rows_in_file(r) is None
