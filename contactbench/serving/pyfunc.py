"""A trained model folder as an MLflow ``python_function`` model, in MLflow's registry.

:func:`register` logs a folder written by :func:`~contactbench.serving.train.train` as a
pyfunc model whose *loader module* is this module (``mlflow.pyfunc.log_model(loader_module=...,
data_path=...)``): MLflow copies the folder into the model's artifacts and, to load it, calls
:func:`_load_pyfunc` on the copy, which reads our own files (skops and torch state dicts, see
:mod:`~contactbench.learned.persistence`). Nothing is pickled; loading needs contactbench
installed (the model's ``requirements.txt`` names it).

``mlflow.pyfunc.load_model("models:/NAME/1").predict(df)`` takes a pandas DataFrame of the six
sensed columns ``x, y, phi, fx, fy, tau`` in the simulator's convention (the task's world frame
for the pose, the contact wrench on the peg in the gripper frame about P_r; docs/architecture.md §2 — a
robot log in its own sensor frame goes through ``contactbench classify`` instead) and, for a
history method, an optional ``trial`` column (rows of a trial contiguous, in time order; one
trial without it). It answers a DataFrame with ``state``, ``top1..3`` and ``p1..3``. The same
model behind ``mlflow models serve`` answers a POST of those columns.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from contactbench import __version__
from contactbench.serving.classify import TOP
from contactbench.serving.models import load_trained
from contactbench.errors import ContactBenchError
from contactbench.schema import SENSED, check_sensed
from contactbench.extras import require

__all__ = ["ContactStateModel", "register", "model_folder", "LOADER_MODULE", "TRUST_VARIABLE"]

LOADER_MODULE = __name__
# the modules a served user's classifier may hold types of (comma-separated): set by whoever serves
# it (``CONTACTBENCH_TRUST=mypackage mlflow models serve ...``), never read from the model's files
TRUST_VARIABLE = "CONTACTBENCH_TRUST"


class ContactStateModel:
    """A trained model folder answering DataFrames (see the module docstring)."""

    def __init__(self, path: str | Path):
        trusted = tuple(m.strip() for m in os.environ.get(TRUST_VARIABLE, "").split(",") if m.strip())
        self.model, self.manifest = load_trained(path, trusted)

    def predict(self, model_input, params=None):
        import pandas as pd

        frame = pd.DataFrame(model_input)
        missing = [c for c in SENSED if c not in frame.columns]
        if missing:
            raise ContactBenchError(f"the input has no column {', '.join(missing)} (expected {', '.join(SENSED)})")
        X = check_sensed(frame[list(SENSED)].to_numpy(dtype=np.float64))
        kw = {}
        if self.manifest["history"]:
            trial = frame["trial"].to_numpy() if "trial" in frame.columns else np.zeros(len(X), dtype=np.int64)
            kw["episode"] = pd.factorize(trial)[0]
        proba = self.model.predict_proba(X, **kw)
        classes = np.asarray(self.model.classes_, dtype=object)
        order = np.argsort(-proba, axis=1, kind="stable")[:, :TOP]
        out = {"state": classes[order[:, 0]].astype(str)}
        for k in range(TOP):
            out[f"top{k + 1}"] = classes[order[:, k]].astype(str)
            out[f"p{k + 1}"] = proba[np.arange(len(proba)), order[:, k]]
        return pd.DataFrame(out)


def _load_pyfunc(data_path: str) -> ContactStateModel:
    """MLflow's entry point for a loader-module model: the model folder it copied."""
    return ContactStateModel(data_path)


def register(model_dir: str | Path, name: str, *, tracking_uri: str | None = None,
             trusted: tuple[str, ...] = ()) -> tuple[str, int]:
    """Log the model folder ``model_dir`` as a pyfunc model and register it as ``name``; returns
    ``(the model's URI, models:/NAME/VERSION)`` — the version MLflow gave it. ``trusted``: the
    modules a user's classifier's file may hold types of (to read its manifest's model)."""
    mlflow = require("mlflow")
    import pandas as pd

    from contactbench.evaluation.tracking import open_store, point_mlflow

    model_dir = Path(model_dir)
    _, manifest = load_trained(model_dir, trusted)
    store = open_store("contactbench-models", tracking_uri, Path.cwd())
    point_mlflow(store.tracking_uri)
    mlflow.set_experiment(experiment_id=store.experiment_id)
    example = pd.DataFrame(np.zeros((1, len(SENSED))), columns=list(SENSED))
    with mlflow.start_run(run_name=f"train {manifest['method']}"):
        mlflow.log_params({"method": manifest["method"], "task": manifest["task"], "task_digest": manifest["task_digest"],
                           "content_hash": manifest["content_hash"], "version": manifest["version"]})
        mlflow.log_metrics({"train_accuracy": manifest["train_accuracy"], "train_seconds": manifest["train_seconds"]})
        info = mlflow.pyfunc.log_model(name="model", loader_module=LOADER_MODULE, data_path=str(model_dir),
                                       registered_model_name=name, input_example=example,
                                       pip_requirements=[f"contactbench=={__version__}"])
    version = info.registered_model_version
    if version is None:
        raise ContactBenchError(f"MLflow did not register {name!r} (store {store.tracking_uri})")
    return info.model_uri, int(version)


def model_folder(spec: str | Path, *, tracking_uri: str | None = None) -> Path:
    """The local model folder of ``spec``: a folder as it is, or a registered model
    (``models:/NAME/VERSION``) downloaded from the store (our files inside its artifacts)."""
    if not str(spec).startswith("models:/"):
        return Path(spec)
    mlflow = require("mlflow")
    import yaml

    from contactbench.evaluation.tracking import open_store, point_mlflow

    store = open_store("contactbench-models", tracking_uri, Path.cwd())
    point_mlflow(store.tracking_uri)
    try:
        local = Path(mlflow.artifacts.download_artifacts(artifact_uri=str(spec)))
    except Exception as exc:   # mlflow raises several kinds for an unknown name or version
        raise ContactBenchError(f"{spec}: not in the model registry of {store.tracking_uri} "
                                f"({str(exc).splitlines()[0] if str(exc) else type(exc).__name__})") from None
    flavor = yaml.safe_load((local / "MLmodel").read_text("utf-8"))["flavors"].get("python_function", {})
    if flavor.get("loader_module") != LOADER_MODULE:
        raise ContactBenchError(f"{spec} is not a contactbench model (its loader is {flavor.get('loader_module')!r})")
    return local / flavor["data"]
