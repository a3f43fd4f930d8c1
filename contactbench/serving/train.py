"""Train one method for use outside a comparison: a model folder (docs/architecture.md §9).

:func:`train` fits a method of :data:`~contactbench.evaluation.methods.METHODS` on a dataset's
trainable rows and writes a model folder: the model files of
:mod:`~contactbench.learned.persistence` and ``manifest.json`` (method, task digest, the
dataset's ``content_hash``, the package version, training accuracy). :mod:`~contactbench.serving.models`
reads one back, for :mod:`~contactbench.serving.classify`, streams, execution and the pyfunc model.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from contactbench import __version__
from contactbench.datasets import load
from contactbench.errors import ContactBenchError
from contactbench.evaluation.methods import Settings, method
from contactbench.files import recorded_path, write_json
from contactbench.learned.persistence import save_model
from contactbench.outputs import claim_folder

__all__ = ["train"]


def train(data: str | Path, method_name: str, out: str | Path, *, settings: Settings | None = None,
          overwrite: bool = False) -> Path:
    """Fit ``method_name`` on the train split of dataset ``data`` (trainable rows; early stopping
    on val where the method has it) and write the model folder ``out``; returns ``out``.

    ``out`` is a new or empty folder, or with ``overwrite`` an earlier model folder of ``train``
    (the write rule of :mod:`contactbench.outputs`). It is written in a stage and moved into place
    complete: a failed fit leaves the old model, or no folder.
    """
    m = method(method_name)
    if m.missing() is not None:   # before any work (an svm fits without skops, but is not saved)
        raise m.missing()
    output = claim_folder(out, "train", overwrite=overwrite, staged=True, inputs=(("--data", data),))
    ds = load(data)
    task = ds.task
    X, y, e = ds.X("train", trainable=True), ds.y("train", trainable=True), ds.episode("train", trainable=True)
    if not len(y):
        raise ContactBenchError(f"dataset {ds.path}: no trainable row in its train split")
    kw = {"episode": e} if m.history else {}
    if m.eval_set:
        Xv, yv, ev = ds.X("val", trainable=True), ds.y("val", trainable=True), ds.episode("val", trainable=True)
        if len(yv):
            kw["eval_set"] = (Xv, yv, ev) if m.history else (Xv, yv)
    out = Path(out)   # the manifest records the dataset relative to its folder (the stage is its sibling)
    with output:
        t0 = time.perf_counter()
        model = m.build(task, settings or Settings()).fit(X, y, **kw)
        seconds = time.perf_counter() - t0
        pred = model.predict(X, **({"episode": e} if m.history else {}))
        saved = save_model(model, output.work / "model")
        manifest = {
            "method": m.name, "kind": m.kind, "history": m.history, "task": task.name, "task_digest": task.digest,
            "task_json": task.to_json(), "dataset": recorded_path(ds.path, out), "content_hash": ds.content_hash,
            "version": __version__, "model": saved.name, "train_rows": int(len(y)),
            "train_accuracy": float(np.mean(pred == y)), "train_seconds": seconds, "rate": float(ds.meta["rate"]),
            "settings": (settings or Settings()).as_params()}
        write_json(output.work / "manifest.json", manifest)
    return out
