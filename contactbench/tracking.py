"""The MLflow store of a comparison (DESIGN.md §7). mlflow is imported here, lazily.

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
from dataclasses import dataclass
from pathlib import Path

from contactbench.errors import ContactBenchError

__all__ = ["Store", "open_store", "resolve_tracking_uri"]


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


def open_store(experiment: str, tracking_uri: str | None = None, folder: str | Path | None = None) -> Store:
    """Point mlflow at the store, migrate a new database, and get or create the experiment.

    An unreachable or unusable store raises :class:`~contactbench.ContactBenchError` naming it.
    """
    # a research run should not phone home: MLflow's usage telemetry is off unless asked for
    os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")
    import mlflow
    from mlflow.tracking import MlflowClient

    uri, default_artifacts = resolve_tracking_uri(tracking_uri, folder)
    mlflow.set_tracking_uri(uri)
    # probe without MLflow's long retry loop: an unreachable server should fail in seconds
    probe = {"MLFLOW_HTTP_REQUEST_MAX_RETRIES": "0", "MLFLOW_HTTP_REQUEST_TIMEOUT": "10"}
    saved = {k: os.environ.get(k) for k in probe}
    for k, v in probe.items():
        os.environ.setdefault(k, v)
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
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    mlflow.set_experiment(experiment_id=found.experiment_id)
    return Store(uri, experiment, found.experiment_id, found.artifact_location)
