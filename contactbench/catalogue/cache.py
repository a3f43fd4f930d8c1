"""The catalogue cache: in memory, and on disk as JSON keyed by what the catalogue is computed from.

The key (:func:`catalogue_key`) is the SHA-256 of the task's canonical form less what the
catalogue does not read (μ and every bound but ``shape`` and ``block_position``), so a task
with replaced deviation bounds gets its own catalogue, while one with another μ or sensor box
shares its file's. Files live in ``$CONTACTBENCH_CACHE`` or ``$XDG_CACHE_HOME/contactbench``
(``~/.cache/contactbench``); ``CONTACTBENCH_CACHE=off`` disables the disk cache. A damaged
file is recomputed and replaced; an unwritable folder only costs time.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
import numpy as np

from contactbench.catalogue.build import ALGORITHM_VERSION, compute_catalogue
from contactbench.catalogue.states import Catalogue, State, StateGraph, TaskModel, Witness
from contactbench.files import write_text_atomic
from contactbench.geometry import Geometry


__all__ = ["catalogue", "catalogue_key", "is_cached", "cache_dir"]

# the bounds the catalogue's deviated geometries are drawn with (build.py); no other is read
_USED_BOUNDS = ("shape", "block_position")
_MEMORY: dict[str, Catalogue] = {}


def cache_dir() -> Path | None:
    """The folder of the disk cache.

    Returns
    -------
    Path or None
        ``CONTACTBENCH_CACHE`` (or the user cache folder by default); ``None`` when that
        variable switches the disk cache off.
    """
    env = os.environ.get("CONTACTBENCH_CACHE")
    if env is not None and env.lower() in ("", "0", "off", "no", "false"):
        return None
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "contactbench"


def catalogue_key(task: TaskModel) -> str:
    """SHA-256 (hex) of everything the catalogue of ``task`` is computed from.

    Parameters
    ----------
    task : Task
        The task.

    Returns
    -------
    str
        64 hexadecimal digits: equal for tasks whose catalogue is the same."""
    d = task.to_dict()
    d.pop("mu")
    d["bounds"] = {k: d["bounds"][k] for k in _USED_BOUNDS}
    d["algorithm"] = ALGORITHM_VERSION
    return hashlib.sha256(json.dumps(d, sort_keys=True, separators=(",", ":")).encode("utf-8")).hexdigest()


def _cache_path(key: str) -> Path | None:
    folder = cache_dir()
    return folder / f"catalogue-{key[:16]}-v{ALGORITHM_VERSION}.json" if folder else None


def _to_json(cat: Catalogue) -> dict:
    return {
        "version": ALGORITHM_VERSION,
        "states": [{"name": s.name, "contacts": sorted(s.contacts),
                    "witness": {"geometry": s.witness.geometry.to_dict(), "pose": s.witness.pose.tolist()}}
                   for s in cat.states],
        "edges": sorted(sorted(e) for e in cat.graph.edges),
    }


def _from_json(d: dict) -> Catalogue:
    states = tuple(State(s["name"], frozenset(s["contacts"]),
                         Witness(Geometry.from_dict(s["witness"]["geometry"]), np.array(s["witness"]["pose"])))
                   for s in d["states"])
    graph = StateGraph(tuple(s.name for s in states), frozenset(frozenset(e) for e in d["edges"]))
    return Catalogue(states, graph)


def is_cached(task: TaskModel) -> bool:
    """Whether the task's catalogue is in memory or on disk, so that loading it computes nothing.

    Parameters
    ----------
    task : Task
        The task.

    Returns
    -------
    bool
    """
    key = catalogue_key(task)
    path = _cache_path(key)
    return key in _MEMORY or (path is not None and path.exists())


def catalogue(task: TaskModel) -> Catalogue:
    """The task's catalogue and G-Nom (E0 first), cached in memory and on disk.

    Parameters
    ----------
    task : Task
        The task.

    Returns
    -------
    Catalogue
        Computed by :func:`~contactbench.catalogue.build.compute_catalogue` once per
        :func:`catalogue_key`."""
    key = catalogue_key(task)
    if key in _MEMORY:
        return _MEMORY[key]
    path = _cache_path(key)
    cat = None
    if path is not None and path.exists():
        try:
            cat = _from_json(json.loads(path.read_text("utf-8")))
        except (ValueError, KeyError, TypeError):
            cat = None  # a damaged cache file is recomputed and replaced
    if cat is None:
        cat = compute_catalogue(task)
        if path is not None:
            try:
                write_text_atomic(path, json.dumps(_to_json(cat)))
            except OSError:
                pass  # an unwritable cache only costs time
    _MEMORY[key] = cat
    return cat
