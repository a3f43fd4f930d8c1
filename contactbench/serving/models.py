"""A trained model folder read back (docs/architecture.md §9): its manifest and its model, the
folder :func:`contactbench.serving.train.train` writes.

A plain analytic classifier is served as its saved state
(:class:`~contactbench.analytic.model.AnalyticAnswers`: the same answers, without importing
scikit-learn), an MLP and an exact SVM as their arrays (:mod:`~contactbench.learned.answers`: the
same probabilities, to float32's precision for the network and to 1e-12 for the SVM, without torch
or scikit-learn), so that ``contactbench classify`` of a short log waits on its work, not on
imports; every other model (and one saved before its arrays were) is read by
:func:`~contactbench.learned.persistence.load_model`.
"""

from __future__ import annotations

import json
from pathlib import Path

from contactbench.analytic.model import AnalyticAnswers
from contactbench.errors import ContactBenchError
from contactbench.learned.answers import load_answers

__all__ = ["read_manifest", "load_trained", "load_served", "SHORT_LOG", "SHORT_STREAM"]

# a log this short is tested by numpy rather than the compiled kernel, whose code takes longer to
# load (0.3-0.6 s) than numpy's test of these rows (25 µs a row, measured): the same answers
SHORT_LOG = 5000
# a stream known to be this short (a file's rows at most) likewise: numpy's test of one row at a
# time costs about 1 ms, twenty times the kernel's, so the load pays from about 500 rows on
SHORT_STREAM = 400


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
    ``predict_proba``, ``candidates`` and ``stream`` the estimator's, to the bit), an MLP and an
    exact SVM as their saved arrays (:func:`~contactbench.learned.answers.load_answers`)."""
    manifest = read_manifest(path)
    model = Path(path) / manifest["model"]
    if model.suffix in (".pt", ".skops") and model.with_suffix(".npz").is_file():
        return load_answers(model.with_suffix(".npz")), manifest
    saved = model / "manifest.json"
    if saved.is_file():
        state = json.loads(saved.read_text("utf-8"))
        if state.get("kind") == "AnalyticClassifier":
            return AnalyticAnswers(state), manifest
    return load_trained(path, trusted)
