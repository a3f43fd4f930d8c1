"""A trained model in MLflow's registry: loaded by mlflow.pyfunc, served by `mlflow models serve`."""

from __future__ import annotations

import json
import os
import shutil
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from contactbench.cli.main import main
from contactbench.schema import SENSED

pytestmark = pytest.mark.slow   # an MLflow registry and a served model


@pytest.fixture(scope="module")
def registered(tiny_dataset, tmp_path_factory):
    base = tmp_path_factory.mktemp("registry")
    uri = f"sqlite:///{base / 'mlflow.db'}"
    out = base / "model"
    assert main(["train", "--data", str(tiny_dataset.path), "--method", "analytic+hmm", "--out", str(out),
                 "--register", "contact-hmm", "--tracking-uri", uri]) == 0
    return base, uri, out


def _rows(ds, n=40):
    test = ds.rows("test")
    test = test[test["state"].isin(ds.task.state_order)].head(n)
    return test


def test_the_registered_model_loads_with_pyfunc_and_answers_a_dataframe(registered, tiny_dataset):
    import mlflow

    from contactbench.serving.models import load_trained
    from contactbench.evaluation.tracking import point_mlflow

    base, uri, out = registered
    point_mlflow(uri)
    loaded = mlflow.pyfunc.load_model("models:/contact-hmm/1")
    rows = _rows(tiny_dataset)
    frame = rows[list(SENSED)].assign(trial=rows["episode"].to_numpy())
    answer = loaded.predict(frame)
    model, _ = load_trained(out)
    expected = model.predict(rows[list(SENSED)].to_numpy(), episode=rows["episode"].to_numpy())
    assert list(answer["state"]) == list(expected)
    assert np.all(np.diff(answer[["p1", "p2", "p3"]].to_numpy(), axis=1) <= 0)
    # no pickle in the model's artifacts: our own files, read by the loader module
    local = Path(mlflow.artifacts.download_artifacts(artifact_uri="models:/contact-hmm/1"))
    assert not list(local.rglob("*.pkl")) and not list(local.rglob("*.pickle"))
    assert "loader_module: contactbench.serving.pyfunc" in (local / "MLmodel").read_text()


def test_classify_takes_a_registered_model(registered, tiny_dataset, tmp_path):
    base, uri, out = registered
    log = tmp_path / "log.csv"
    assert main(["export", "--data", str(tiny_dataset.path), "--out", str(log), "--split", "test"]) == 0
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    assert main(["classify", "--model", str(out), "--log", str(log), "--out", str(a), "--prefix", "pred_"]) == 0
    assert main(["classify", "--model", "models:/contact-hmm/1", "--tracking-uri", uri, "--log", str(log),
                 "--out", str(b), "--prefix", "pred_"]) == 0
    pd.testing.assert_frame_equal(pd.read_csv(a), pd.read_csv(b))
    assert main(["classify", "--model", "models:/no-such-model/1", "--tracking-uri", uri, "--log", str(log),
                 "--prefix", "pred_"]) == 2


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.skipif(shutil.which("mlflow", path=str(Path(sys.executable).parent)) is None,
                    reason="the mlflow command is not installed beside this Python")
def test_mlflow_models_serve_answers_a_post(registered, tiny_dataset):
    base, uri, _ = registered
    port = _free_port()
    # mlflow starts its server (uvicorn) from PATH: the environment's bin first, as when activated
    bin_dir = str(Path(sys.executable).parent)
    env = {**os.environ, "MLFLOW_TRACKING_URI": uri, "MLFLOW_DISABLE_TELEMETRY": "true",
           "PATH": bin_dir + os.pathsep + os.environ.get("PATH", "")}
    server = subprocess.Popen([str(Path(sys.executable).parent / "mlflow"), "models", "serve", "-m",
                               "models:/contact-hmm/1", "--env-manager", "local", "--host", "127.0.0.1",
                               "--port", str(port), "--workers", "1"],
                              env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, cwd=base)
    try:
        deadline = time.monotonic() + 120
        while True:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/ping", timeout=2) as r:
                    if r.status == 200:
                        break
            except OSError:
                pass
            if server.poll() is not None or time.monotonic() > deadline:
                pytest.fail("the server did not start: " + server.stdout.read().decode(errors="replace")[-2000:])
            time.sleep(0.5)
        rows = _rows(tiny_dataset, 12)
        body = {"dataframe_split": {"columns": list(SENSED) + ["trial"],
                                    "data": rows[list(SENSED)].assign(trial=rows["episode"]).to_numpy().tolist()}}
        request = urllib.request.Request(f"http://127.0.0.1:{port}/invocations", data=json.dumps(body).encode(),
                                         headers={"Content-Type": "application/json"})
        with urllib.request.urlopen(request, timeout=60) as r:
            answer = json.loads(r.read())
        predictions = answer["predictions"]
        assert len(predictions) == 12
        assert {p["state"] for p in predictions} <= set(tiny_dataset.task.state_order)
    finally:
        server.terminate()
        try:
            server.wait(timeout=20)
        except subprocess.TimeoutExpired:
            server.kill()


def test_a_user_s_classifier_is_served_with_its_module_trusted_by_whoever_serves_it(tiny_dataset, tmp_path,
                                                                                   monkeypatch):
    import mlflow

    from contactbench.evaluation.tracking import point_mlflow
    from contactbench.learned.persistence import UnsafeModelFile
    from contactbench.serving.pyfunc import TRUST_VARIABLE

    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    assert main(["train", "--data", str(tiny_dataset.path), "--method", "user_classifiers:MajorityOfNeighbours",
                 "--out", str(tmp_path / "mine"), "--register", "mine", "--tracking-uri", uri]) == 0
    point_mlflow(uri)
    monkeypatch.delenv(TRUST_VARIABLE, raising=False)
    with pytest.raises(UnsafeModelFile, match="user_classifiers"):
        mlflow.pyfunc.load_model("models:/mine/1")
    monkeypatch.setenv(TRUST_VARIABLE, "user_classifiers")
    rows = _rows(tiny_dataset)
    answer = mlflow.pyfunc.load_model("models:/mine/1").predict(rows[list(SENSED)])
    assert set(answer["state"]) <= set(tiny_dataset.task.state_order)
