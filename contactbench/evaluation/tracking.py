"""The MLflow store of a comparison (docs/architecture.md §7). mlflow is imported here, lazily.

Store, by precedence: the ``tracking_uri`` argument (``--tracking-uri``), the
``MLFLOW_TRACKING_URI`` environment variable, then ``sqlite:///<folder>/mlflow.db`` with
artifacts in ``<folder>/mlartifacts`` (``folder``: the working folder, or the demo's
``--out``). The experiment is created with its ``artifact_location`` set explicitly, since
MLflow would otherwise write a stray ``./mlruns`` (or keep using an old one). A fresh sqlite
database runs its migrations on first use; :func:`open_store` does that once, before any
other work, because concurrent first use races in MLflow's migrations. MLflow's usage
telemetry is switched off (``MLFLOW_DISABLE_TELEMETRY``) unless the caller set it.
"""

from __future__ import annotations

import os
from contextlib import contextmanager
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from contactbench.errors import ContactBenchError
from contactbench.extras import require

__all__ = ["Store", "open_store", "resolve_tracking_uri", "log_comparison", "log_params"]

PARAMS_PER_CALL = 100   # MLflow's limit on parameters in one log_params call


@dataclass(frozen=True)
class Store:
    tracking_uri: str
    experiment: str
    experiment_id: str
    artifact_location: str | None


def resolve_tracking_uri(tracking_uri: str | None, folder: str | Path | None = None) -> tuple[str, str | None]:
    """The tracking URI to use and, for the default sqlite store, its artifact folder URI."""
    if tracking_uri:
        return tracking_uri, None
    env = os.environ.get("MLFLOW_TRACKING_URI")
    if env:
        return env, None
    base = Path(folder or Path.cwd()).resolve()
    base.mkdir(parents=True, exist_ok=True)
    return f"sqlite:///{base / 'mlflow.db'}", (base / "mlartifacts").as_uri()


def point_mlflow(uri: str) -> None:
    """Make ``uri`` mlflow's tracking store in this process, leaving ``$MLFLOW_TRACKING_URI`` as
    the user set it: mlflow's ``set_tracking_uri`` also writes the variable (for its
    subprocesses), and a second comparison or study in the same process would then take the
    first one's store for the user's choice."""
    mlflow = require("mlflow")

    saved = os.environ.get("MLFLOW_TRACKING_URI")
    mlflow.set_tracking_uri(uri)
    if saved is None:
        os.environ.pop("MLFLOW_TRACKING_URI", None)
    else:
        os.environ["MLFLOW_TRACKING_URI"] = saved


def open_store(experiment: str, tracking_uri: str | None = None, folder: str | Path | None = None) -> Store:
    """Point mlflow at the store, migrate a new database, and get or create the experiment.

    An unreachable or unusable store raises :class:`~contactbench.ContactBenchError` naming it.
    """
    # a research run should not phone home: MLflow's usage telemetry is off unless asked for
    os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")
    mlflow = require("mlflow")

    uri, default_artifacts = resolve_tracking_uri(tracking_uri, folder)
    point_mlflow(uri)
    # probe without MLflow's long retry loop: an unreachable server should fail in seconds
    probe = {"MLFLOW_HTTP_REQUEST_MAX_RETRIES": "0", "MLFLOW_HTTP_REQUEST_TIMEOUT": "10"}
    with environ(**{k: os.environ.get(k, v) for k, v in probe.items()}):
        found = _experiment(uri, experiment, default_artifacts)
    mlflow.set_experiment(experiment_id=found.experiment_id)
    return Store(uri, experiment, found.experiment_id, found.artifact_location)


@contextmanager
def environ(**values: str):
    """Set environment variables for the duration of a block, then put back what was there."""
    saved = {k: os.environ.get(k) for k in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _experiment(uri: str, experiment: str, default_artifacts):
    """The experiment of that name in the store, created when missing (its artifacts beside a
    sqlite file unless given)."""
    from mlflow.tracking import MlflowClient

    try:
        client = MlflowClient(tracking_uri=uri)
        found = client.get_experiment_by_name(experiment)
        if found is None:
            location = default_artifacts
            if location is None and uri.startswith("sqlite:///"):
                location = (Path(uri[len("sqlite:///"):]).resolve().parent / "mlartifacts").as_uri()
            exp_id = client.create_experiment(experiment, artifact_location=location)
            found = client.get_experiment(exp_id)
    except Exception as exc:  # mlflow raises many kinds (connection, REST, SQL)
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ContactBenchError(f"the MLflow tracking store {uri!r} cannot be used: {first}") from None
    return found


def log_comparison(comparison, ds, store: Store, log=print) -> bool:
    """Log a finished comparison to MLflow: one parent run (parameters, the dataset as its
    input with its ``content_hash`` as digest, the report) and a nested run per method
    (parameters, metrics, per-state results, figures, model files).

    The results are on disk already, so a logging failure (a store gone away, a locked
    database) is a warning, not an error: returns whether everything was logged.
    """
    try:
        _log(comparison, ds, store, log)
        return True
    except Exception as exc:   # mlflow raises many kinds (REST, SQL, OS)
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        warnings.warn(f"the comparison is in {comparison.out}, but logging it to MLflow {store.tracking_uri!r} "
                      f"failed: {first}", stacklevel=2)
        return False


def log_params(params: dict) -> None:
    """``mlflow.log_params`` in batches under MLflow's limit of 100 per call (none dropped)."""
    mlflow = require("mlflow")

    items = list(params.items())
    for k in range(0, len(items), PARAMS_PER_CALL):
        mlflow.log_params(dict(items[k:k + PARAMS_PER_CALL]))


def _log(comparison, ds, store: Store, log) -> None:
    mlflow = require("mlflow")

    t0 = time.perf_counter()
    point_mlflow(store.tracking_uri)
    mlflow.set_experiment(experiment_id=store.experiment_id)
    res = comparison.results
    out = comparison.out
    with warnings.catch_warnings():  # schema hints about integer columns and source kinds
        warnings.simplefilter("ignore")
        # MLflow caps a digest at 36 characters: the content_hash's first 36 (the whole is a parameter)
        dataset = mlflow.data.from_pandas(ds.frame, source=str(Path(ds.path).resolve()), targets="state",
                                          name=f"{ds.task.name}-{ds.meta['episodes']}ep",
                                          digest=ds.content_hash[:36])
    with mlflow.start_run(run_name=f"compare {Path(ds.path).name}") as parent, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        log_params({"content_hash": ds.content_hash, "task": ds.task.name, "task_digest": ds.task.digest,
                           "split": "train/val/test by episode (dataset)", "dataset_seed": ds.meta["seed"],
                           "episodes": ds.meta["episodes"], "deviations": ds.meta["deviations"],
                    "version": res.version, "methods": ",".join(res.methods),
                    **{f"settings.{k}": v for k, v in res.settings.items()}})
        if res.ood:
            log_params({"ood_content_hash": res.ood["content_hash"], "ood_deviations": res.ood["deviations"]})
        mlflow.log_input(dataset, context="training")
        mlflow.log_metrics({"hard_ambiguity_count": res.hard_ambiguity_count,
                            "hard_ambiguity_episodes": res.hard_ambiguity_episodes})
        for f in sorted(out.iterdir()):
            if f.is_file():
                mlflow.log_artifact(str(f), artifact_path="report")
        for name, entry in res.methods.items():
            with mlflow.start_run(run_name=name, nested=True) as child:
                log_params({"method": name, "kind": entry.kind, **entry.params})
                mlflow.log_metrics({k: float(v) for k, v in entry.metrics.items() if np.isfinite(v)})
                mlflow.log_dict({"recall": entry.recall, "labels": entry.confusion_labels,
                                 "confusion": entry.confusion, "pair_accuracy": entry.pair_accuracy},
                                "per_state.json")
                figure = out / f"confusion-{name}.png"
                if figure.exists():
                    mlflow.log_artifact(str(figure), artifact_path="figures")
                model_path = out / entry.model
                if model_path.is_dir():
                    mlflow.log_artifacts(str(model_path), artifact_path="model")
                else:
                    mlflow.log_artifact(str(model_path), artifact_path="model")
                comparison.run_ids[name] = child.info.run_id
        comparison.parent_run_id = parent.info.run_id
    comparison.tracking_uri = store.tracking_uri
    log(f"logged to MLflow {store.tracking_uri} (experiment {store.experiment!r}) [{time.perf_counter() - t0:.1f} s]")

