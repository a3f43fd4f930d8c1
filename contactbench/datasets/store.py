"""Contact-episode datasets on disk (docs/architecture.md §6): Parquet shards plus ``dataset.json``.

Layout of a dataset folder ``DIR``::

    DIR/dataset.json               metadata, written last (a folder without it is incomplete)
    DIR/data/shard-00000.parquet   episodes [0, EPISODES_PER_SHARD), then the next range, ...

Any Parquet reader opens the shards (``pandas.read_parquet(DIR / "data")``). Columns are SI
(``COLUMNS``); ``split`` is fixed per episode by the master seed. ``content_hash`` is the
SHA-256 of the data alone — columns in ``COLUMNS`` order, rows in (episode, step) order,
floats as float64 little-endian, integers as int64, strings UTF-8 each with an int64 length
prefix — so it does not depend on file bytes, timestamps, shard sizes or worker counts.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from contactbench.errors import ContactBenchError
from contactbench.files import atomic_write, file_sha256
from contactbench.schema import SENSED
from contactbench.task import Task

from contactbench.datasets.conditions import Conditions

__all__ = ["FORMAT_VERSION", "COLUMNS", "SENSED", "SPLITS", "Dataset", "DatasetError", "load", "content_hash", "column_bytes", "held_out",
           "episode_kinds",
           "shard_name", "write_shard", "read_shard_meta", "file_sha256"]

FORMAT_VERSION = 1
SPLITS = ("train", "val", "test")
_INT = ("episode", "step")
_STR = ("contacts", "state", "split")
COLUMNS = ("episode", "step", "time", *SENSED, "true_x", "true_y", "true_phi", "true_fx", "true_fy", "true_tau",
           "wrist_fx", "wrist_fy", "wrist_tau", "contacts", "state", "cmd_vx", "cmd_vy", "cmd_w", "split")
META_KEY = b"contactbench.episodes"


class DatasetError(ContactBenchError):
    """A dataset folder that cannot be read as it is (missing, incomplete, corrupted, too new)."""


def shard_name(index: int) -> str:
    return f"shard-{index:05d}.parquet"


def write_shard(path: Path, columns: dict[str, NDArray], episodes_meta: list[dict], run_key: str) -> None:
    """Write one shard atomically; its episodes' metadata and the run's key ride in the
    Parquet schema metadata, so a resumed run can rebuild ``dataset.json`` from the shards."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    arrays = []
    for name in COLUMNS:
        col = columns[name]
        if name in _INT:
            arrays.append(pa.array(np.asarray(col, dtype=np.int64)))
        elif name in _STR:
            arrays.append(pa.array([str(v) for v in col], type=pa.string()))
        else:
            arrays.append(pa.array(np.asarray(col, dtype=np.float64)))
    meta = {META_KEY: json.dumps(episodes_meta).encode(), b"contactbench.run": run_key.encode()}
    table = pa.Table.from_arrays(arrays, names=list(COLUMNS)).replace_schema_metadata(meta)
    atomic_write(path, lambda tmp: pq.write_table(table, tmp, compression="zstd"))


def read_shard_meta(path: Path) -> tuple[str, list[dict]] | None:
    """The run key and episode metadata of a shard, or ``None`` if it is unreadable."""
    import pyarrow.parquet as pq

    try:
        pq.read_table(path)  # a truncated or corrupted file fails here
        meta = pq.read_schema(path).metadata or {}
        return meta[b"contactbench.run"].decode(), json.loads(meta[META_KEY])
    except Exception:
        return None


def column_bytes(name: str, col) -> bytes:
    """The bytes of column ``name`` of a pandas frame as :func:`content_hash` reads them:
    little-endian int64 or float64 values, or each string's UTF-8 after its length."""
    if name in _INT:
        return np.ascontiguousarray(col.to_numpy(dtype=np.int64)).astype("<i8").tobytes()
    if name in _STR:
        parts = []
        for v in col:
            e = str(v).encode("utf-8")
            parts += (len(e).to_bytes(8, "little", signed=True), e)
        return b"".join(parts)
    return np.ascontiguousarray(col.to_numpy(dtype=np.float64)).astype("<f8").tobytes()


def content_hash(frame) -> str:
    """SHA-256 of a dataset's data (see the module docstring); ``frame`` is a pandas frame."""
    frame = frame.sort_values(["episode", "step"], kind="stable")
    h = hashlib.sha256()
    for name in COLUMNS:
        h.update(name.encode("utf-8"))
        h.update(column_bytes(name, frame[name]))
    return h.hexdigest()


@dataclass(frozen=True, eq=False)
class Dataset:
    """A loaded dataset: ``frame`` (pandas, every row, ``COLUMNS``) and ``meta`` (dataset.json)."""

    path: Path
    meta: dict
    frame: "object"

    @cached_property
    def task(self) -> Task:
        """The task the dataset was generated on (its canonical form in the metadata: replaced
        bounds included; datasets written before it carry the file's text)."""
        t = self.meta["task"]
        if "json" in t:
            return Task.from_json(t["json"], source=t["source"])
        return Task.from_text(t["text"], source=t["source"])

    @property
    def content_hash(self) -> str:
        return self.meta["content_hash"]

    def rows(self, split: str | None = None):
        """The frame's rows of one split (``None``: all), in (episode, step) order."""
        if split is None:
            return self.frame
        if split not in SPLITS:
            raise DatasetError(f"unknown split {split!r}; the splits are {', '.join(SPLITS)}")
        return self.frame[self.frame["split"].to_numpy() == split]

    def trainable(self, split: str | None = None):
        """The rows of a split a classifier can learn from and be scored on: a catalogue state
        (not ``other``) and a sensed pose inside the task's workspace."""
        f = self.rows(split)
        keep = f["state"].isin(self.task.state_order).to_numpy() & \
            self.task.workspace.contains(f[["x", "y", "phi"]].to_numpy(dtype=np.float64))
        return f[keep]

    def _part(self, split: str | None, trainable: bool):
        return self.trainable(split) if trainable else self.rows(split)

    def X(self, split: str | None = None, *, trainable: bool = False) -> NDArray[np.float64]:
        """The six sensed columns ``(n, 6)`` = ``[x, y, phi, fx, fy, tau]`` of a split
        (``trainable``: of its :meth:`trainable` rows only)."""
        return self._part(split, trainable)[list(SENSED)].to_numpy(dtype=np.float64)

    def y(self, split: str | None = None, *, trainable: bool = False) -> NDArray[np.object_]:
        """The state labels ``(n,)`` of a split (catalogue names, or ``"other"``; ``trainable``:
        catalogue names only)."""
        return self._part(split, trainable)["state"].to_numpy(dtype=object)

    def episode(self, split: str | None = None, *, trainable: bool = False) -> NDArray[np.int64]:
        """The episode of each row ``(n,)`` of a split (rows of an episode are contiguous)."""
        return self._part(split, trainable)["episode"].to_numpy(dtype=np.int64)

    def __repr__(self) -> str:
        return f"Dataset({str(self.path)!r}, episodes={self.meta['episodes']}, rows={len(self.frame)})"


def episode_kinds(ds: Dataset) -> dict[int, str]:
    """Each episode's motion script kind (``tilted``, ``jam``, ``miss``, ``straight``: the
    families of :mod:`~contactbench.datasets.episodes`), from ``dataset.json``."""
    return {int(e["episode"]): e["script"]["kind"] for e in ds.meta["episodes_meta"]}


def held_out(ds: Dataset, kind: str) -> Dataset:
    """``ds`` with one motion family held out of training: its ``train`` and ``val`` splits
    without the episodes of script ``kind``, its ``test`` split of those episodes only (the same
    ``meta``: the rows are a view of the same data).

    Raises
    ------
    DatasetError
        When no test episode, or every training episode, is of that kind.
    """
    kinds = episode_kinds(ds)
    if kind not in set(kinds.values()):
        raise DatasetError(f"dataset {ds.path}: no episode of motion kind {kind!r} (kinds: {sorted(set(kinds.values()))})")
    f = ds.frame
    of_kind = f["episode"].map(kinds).to_numpy(object) == kind
    test = f["split"].to_numpy() == "test"
    keep = np.where(test, of_kind, ~of_kind)
    if not (keep & test).any() or not (keep & (f["split"].to_numpy() == "train")).any():
        raise DatasetError(f"dataset {ds.path}: holding out {kind!r} leaves no test or no training episode")
    return Dataset(ds.path, ds.meta, f[keep])


def generate_command(path: str | Path, meta: dict) -> str:
    """The ``contactbench generate`` command that made a dataset, from its ``dataset.json``
    (the same arguments resume or repair it)."""
    import shlex

    task = meta["task"]
    source = task.get("source", "")
    where = source if source and Path(source).is_file() and "site-packages" not in source \
        and "/contactbench/tasks/" not in source else task["name"]
    words = ["contactbench", "generate", "--episodes", str(meta["episodes"]), "--seed", str(meta["seed"]),
             "--out", str(path), "--task", where, "--rate", f"{meta['rate']:g}", "--deviations", meta["deviations"]]
    if meta.get("episodes_per_shard", 25) != 25:
        words += ["--episodes-per-shard", str(meta["episodes_per_shard"])]
    words += Conditions.from_dict(meta.get("conditions")).options()
    return shlex.join(words)


def load(path: str | Path, *, verify: bool = True) -> Dataset:
    """Open a dataset folder. Checks its ``format_version`` and, with ``verify``, every
    shard's SHA-256 and the ``content_hash``; a problem raises :class:`DatasetError` naming
    what is wrong and what to do."""
    import pandas as pd
    import pyarrow.parquet as pq

    path = Path(path)
    meta_path = path / "dataset.json"
    if not meta_path.exists():
        if (path / "generate.json").exists():
            raise DatasetError(f"dataset {path} is incomplete (its generation stopped); rerun the same "
                               "`contactbench generate` command to resume it")
        raise DatasetError(f"no dataset at {path} (no dataset.json); create one with `contactbench generate`")
    try:
        meta = json.loads(meta_path.read_text("utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise DatasetError(f"dataset {path}: dataset.json cannot be read: {exc}") from None
    version = meta.get("format_version")
    if version != FORMAT_VERSION:
        raise DatasetError(f"dataset {path} has format_version {version!r}; this contactbench reads version "
                           f"{FORMAT_VERSION}: install the contactbench that wrote it, or regenerate the dataset "
                           "with this one")
    tables = []
    for shard in meta["shards"]:
        file = path / "data" / shard["file"]
        if not file.exists():
            raise DatasetError(f"dataset {path}: shard data/{shard['file']} is missing; rerunning the command that "
                               f"made it restores it (nothing else is recomputed): {generate_command(path, meta)}")
        if verify and file_sha256(file) != shard["sha256"]:
            raise DatasetError(f"dataset {path}: shard data/{shard['file']} is corrupted (its SHA-256 does not "
                               "match dataset.json); rerunning the command that made it rebuilds that shard alone: "
                               f"{generate_command(path, meta)}")
        try:
            tables.append(pq.read_table(file).to_pandas())
        except Exception as exc:
            raise DatasetError(f"dataset {path}: shard data/{shard['file']} cannot be read: {exc}") from None
    frame = pd.concat(tables, ignore_index=True) if tables else pd.DataFrame({c: [] for c in COLUMNS})
    frame = frame.sort_values(["episode", "step"], kind="stable").reset_index(drop=True)
    if verify and content_hash(frame) != meta["content_hash"]:
        raise DatasetError(f"dataset {path}: its data do not match its content_hash; regenerate it")
    return Dataset(path, meta, frame)
