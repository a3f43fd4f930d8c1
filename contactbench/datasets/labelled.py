"""Labelled robot logs as data: a real cell's log with a ``state`` column, read as a dataset that
``compare`` trains on or scores like a generated one.

A labelled log is the robot-log schema (:mod:`~contactbench.datasets.robotlog`, read with its
options: sensor pose, tare, angles, payload) plus ``state``, a catalogue state's name for each row
(``other`` for a contact set the catalogue does not hold); each ``trial`` is an episode. A state
that is neither is refused by name. Its splits are by trial, as a generated dataset's are by
episode (:data:`~contactbench.datasets.generate.SPLIT_FRACTIONS`, a permutation fixed by ``seed``),
or every trial in one split (``split="test"``: the log as a test set beside a generated training
set, ``compare --ood LOG``).
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np

from contactbench.datasets.generate import SPLIT_FRACTIONS
from contactbench.datasets.resample import RATE_TOLERANCE, held_rows, log_rate, resample
from contactbench.datasets.robotlog import LogError, read_log
from contactbench.datasets.store import SPLITS, Dataset, load
from contactbench.schema import SENSED
from contactbench.taring import tare
from contactbench.task import Task

__all__ = ["labelled_log", "load_data", "LOG_SUFFIXES"]

LOG_SUFFIXES = (".csv", ".parquet", ".pq")


def labelled_log(log: str | Path, task: Task, *, split: str | None = None, seed: int = 0,
                 reading: dict | None = None, rate: float | None = None) -> Dataset:
    """A labelled log as a :class:`~contactbench.datasets.store.Dataset` (see the module docstring).

    Parameters
    ----------
    log : str or Path
        A CSV or Parquet file of the robot-log schema with a ``state`` column.
    task : Task
        The cell's task: the catalogue the states must belong to.
    split : {"train", "val", "test"}, optional
        Every trial in this split (default: by trial, as a generated dataset).
    seed : int
        The permutation of the trials into splits.
    reading : dict, optional
        :func:`~contactbench.datasets.robotlog.read_log`'s options.
    rate : float, optional, [Hz]
        The rate the rows are brought to when the log's own differs by more than
        :data:`~contactbench.datasets.resample.RATE_TOLERANCE` (:func:`~contactbench.datasets.resample.resample`,
        before the tare: its K samples are at this rate), each resampled row labelled with the
        state of the logged row at or before its time. Default: the log's own rate.

    Returns
    -------
    Dataset
        Its frame has the columns the comparison reads (``episode``, ``step``, ``time``, the
        sensed columns, ``state``, ``split``); ``meta`` records the log, its SHA-256 (as the
        ``content_hash``), the task and the rate.
    """
    import pandas as pd

    if split is not None and split not in SPLITS:
        raise LogError(f"unknown split {split!r}; the splits are {', '.join(SPLITS)}")
    path = Path(log)
    options = dict(reading or {})
    bias = int(options.pop("bias", 0))
    read = read_log(path, **options)      # the tare after resampling (below)
    if "state" not in read.frame.columns:
        raise LogError(f"{path}: a labelled log needs a 'state' column (a catalogue state's name for each row)")
    states = read.frame["state"].astype(str).to_numpy(object)
    unknown = sorted(set(states) - set(task.state_order) - {"other"})
    if unknown:
        raise LogError(f"{path}: states outside the task {task.name!r}'s catalogue: {', '.join(unknown[:8])}"
                       f"{' …' if len(unknown) > 8 else ''} (its states: contactbench task show --task {task.name})")
    time, sensed, trial = read.frame["time"].to_numpy(float), read.sensed, read.trial
    own = log_rate(time, trial)
    resampled = rate is not None and own is not None and abs(own - rate) > RATE_TOLERANCE * rate
    if resampled:
        held = held_rows(time, trial, rate)
        began = time[np.r_[True, trial[1:] != trial[:-1]]]        # each trial's first time stamp
        sensed, trial, _ = resample(time, sensed, trial, rate)
        states = states[held]
        starts = np.r_[True, trial[1:] != trial[:-1]]
        which = np.cumsum(starts) - 1                                  # each resampled row's trial, 0, 1, ...
        time = began[which] + (np.arange(len(trial)) - np.flatnonzero(starts)[which]) / rate
    if bias:       # causal, as the live converter zeroes one row at a time
        sensed = np.c_[sensed[:, :3], tare(sensed[:, 3:6], trial, bias)]
    episode, trials = pd.factorize(trial, sort=False)
    n = len(trials)
    step = pd.Series(episode).groupby(episode).cumcount().to_numpy()
    if split is None:
        order = np.random.default_rng(seed).permutation(n)
        # at least one trial each to validate and test on, when there are three
        n_val, n_test = (max(int(n >= 3), round(SPLIT_FRACTIONS[s] * n)) for s in ("val", "test"))
        of = np.empty(n, dtype=object)
        of[order[:n_test]], of[order[n_test:n_test + n_val]], of[order[n_test + n_val:]] = "test", "val", "train"
        splits = of[episode]
    else:
        splits = np.full(len(episode), split, dtype=object)
    frame = pd.DataFrame({"episode": episode.astype(np.int64), "step": step.astype(np.int64), "time": time,
                          **{c: sensed[:, i] for i, c in enumerate(SENSED)},
                          "state": states, "split": splits})
    digest = hashlib.sha256(path.read_bytes()).hexdigest()
    meta = {"source": "log", "log": str(path), "content_hash": digest, "seed": seed, "episodes": int(n),
            "trials": [str(t) for t in trials], "deviations": "log", "split": split or "by trial",
            "rate": float(rate) if resampled else own, "reading": reading or {},
            **({"resampled": {"from_hz": own, "to_hz": float(rate)}} if resampled else {}),
            "task": {"json": task.to_json(), "source": task.source or task.name, "name": task.name}}
    return Dataset(path, meta, frame)


def load_data(path: str | Path, task: Task | None = None, *, split: str | None = None,
              reading: dict | None = None) -> Dataset:
    """A dataset folder (:func:`~contactbench.datasets.store.load`), or a labelled log file
    (:func:`labelled_log`, which needs ``task``).

    Parameters
    ----------
    path : str or Path
        A dataset folder, or a ``.csv``/``.parquet`` labelled log.
    task : Task, optional
        A log's task.
    split : str, optional
        A log's split (:func:`labelled_log`).
    reading : dict, optional
        A log's reading options.

    Returns
    -------
    Dataset
    """
    path = Path(path)
    if path.is_file() and path.suffix.lower() in LOG_SUFFIXES:
        if task is None:
            raise LogError(f"{path}: a labelled log is read for a task: give --task")
        return labelled_log(path, task, split=split, reading=reading)
    return load(path)
