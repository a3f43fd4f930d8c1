"""A trained model folder read back (docs/architecture.md §9): its manifest and its model, the
folder :func:`contactbench.serving.train.train` writes.

A plain analytic classifier is served as its saved state
(:class:`~contactbench.analytic.model.AnalyticAnswers`: the same answers, without importing
scikit-learn), so that ``contactbench classify`` of a short log waits on its work, not on
imports; every other model is read by :func:`~contactbench.learned.persistence.load_model`.
"""

from __future__ import annotations

import json
from pathlib import Path

from contactbench.analytic.model import AnalyticAnswers
from contactbench.errors import ContactBenchError

__all__ = ["read_manifest", "load_trained", "load_served"]


def read_manifest(path: str | Path) -> dict:
    """The manifest of a model folder (``manifest.json``: method, task, dataset, training)."""
    path = Path(path)
    if not (path / "manifest.json").exists():
        raise ContactBenchError(f"{path} is not a trained model folder (no manifest.json); make one with "
                                "`contactbench train`")
    return json.loads((path / "manifest.json").read_text("utf-8"))


def load_trained(path: str | Path, trusted: tuple[str, ...] = ()) -> tuple[object, dict]:
    """A model folder written by :func:`~contactbench.serving.train.train`: ``(model, manifest)``,
    the model the estimator it was saved as; ``trusted``: the modules a user's classifier's file
    may hold types of (:func:`~contactbench.learned.persistence.load_model`)."""
    # imported here, not above: the persistence of every model kind imports scikit-learn, which a
    # plain analytic model served by load_served does not need (it is most of a short log's time)
    from contactbench.learned.persistence import load_model

    manifest = read_manifest(path)
    return load_model(Path(path) / manifest["model"], trusted), manifest


def load_served(path: str | Path, trusted: tuple[str, ...] = ()) -> tuple[object, dict]:
    """A model folder for answering: ``(model, manifest)`` as :func:`load_trained` gives it, but a
    plain analytic classifier as :class:`~contactbench.analytic.model.AnalyticAnswers` (its
    ``predict_proba``, ``candidates`` and ``stream`` the estimator's, to the bit)."""
    manifest = read_manifest(path)
    saved = Path(path) / manifest["model"] / "manifest.json"
    if saved.is_file():
        state = json.loads(saved.read_text("utf-8"))
        if state.get("kind") == "AnalyticClassifier":
            return AnalyticAnswers(state), manifest
    return load_trained(path, trusted)
