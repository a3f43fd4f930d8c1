"""A study's fitted models, made once and loaded wherever the same fit is asked for again.

A fit is the same when its training rows, the task it is built on, the method and the settings
(the training seed among them) are: :func:`fit_key` hashes those, the rows by their content
(:func:`rows_hash`: a held-out motion family or a subset of the training episodes is another fit
of the same dataset). The cells that share a fit —
a field condition scored with the nominal model, the nominal cells of a rerun after a lost
record, a condition trained on another's rows — load it (:func:`load_fit`) and predict only, and
each cell's record says whether it fitted or reused (``"fit"``). The models live in
``OUT/fits/KEY/`` (:mod:`contactbench.learned.persistence`'s files, no pickle) with ``fit.json``:
the method, the training seconds of the fit that made it, the key's parts.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import tempfile
from pathlib import Path

import numpy as np

from contactbench.errors import ContactBenchError
from contactbench.evaluation.methods import Settings
from contactbench.files import write_json
from contactbench.learned.persistence import load_model, save_model

__all__ = ["fit_key", "rows_hash", "load_fit", "save_fit", "FITS"]

FITS = "fits"


def rows_hash(*parts) -> str:
    """SHA-256 of the rows a method is fitted on: each part's (a
    :class:`~contactbench.evaluation.scoring.ScoredRows`: the train split, then the val split)
    features, labels, episodes and steps, in order; 64 hexadecimal digits."""
    h = hashlib.sha256()
    for rows in parts:
        h.update(np.ascontiguousarray(rows.X, dtype=np.float64).tobytes())
        h.update("\x1f".join(map(str, rows.y)).encode("utf-8"))
        h.update(np.ascontiguousarray(rows.episode, dtype=np.int64).tobytes())
        if rows.step is not None:
            h.update(np.ascontiguousarray(rows.step, dtype=np.int64).tobytes())
        h.update(b"\x1e")
    return h.hexdigest()


def fit_key(train_hash: str, task_digest: str, method_name: str, settings: Settings) -> str:
    """The key of a fit: SHA-256 over the training rows' hash, the task's digest, the method and
    every setting (the training seed and the searched parameters included), shortened to 24
    hexadecimal digits.

    Parameters
    ----------
    train_hash : str
        The hash of the rows the method is fitted on (:func:`rows_hash` of its train and val
        rows).
    task_digest : str
        The digest of the task the method is built on.
    method_name : str
        The method.
    settings : Settings
        The settings it is built with (``seed`` is the training seed).

    Returns
    -------
    str
    """
    text = json.dumps([train_hash, task_digest, method_name, settings.as_params()], sort_keys=True, default=str)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:24]


def load_fit(out: str | Path, key: str, trusted: tuple[str, ...] = ()) -> tuple[object, float] | None:
    """The model and training seconds of fit ``key`` of study folder ``out``, or None when it has
    not been made (or was left incomplete); ``trusted``: the modules a user's classifier's fit
    may hold types of."""
    folder = Path(out) / FITS / key
    record = folder / "fit.json"
    if not record.exists():
        return None
    facts = json.loads(record.read_text("utf-8"))
    try:
        return load_model(folder / facts["model"], trusted), float(facts["train_seconds"])
    except (ContactBenchError, OSError, KeyError, ValueError):
        return None        # a damaged fit is made again, as a missing one


def save_fit(out: str | Path, key: str, model, seconds: float, method_name: str) -> None:
    """Keep fit ``key`` in study folder ``out``: written in a temporary folder and renamed into
    place, so a reader sees a whole fit or none; when another worker made the same fit first,
    its copy is kept and this one dropped (both are the same fit)."""
    fits = Path(out) / FITS
    fits.mkdir(parents=True, exist_ok=True)
    stage = Path(tempfile.mkdtemp(prefix=f".{key}.", dir=fits))
    try:
        saved = save_model(model, stage / "model")
        write_json(stage / "fit.json", {"method": method_name, "model": saved.name, "train_seconds": float(seconds)})
        try:
            stage.rename(fits / key)
        except OSError:
            if not (fits / key / "fit.json").exists():
                raise
    finally:
        shutil.rmtree(stage, ignore_errors=True)
