"""A trained model on a live sensor stream: one row of the robot-log schema in, one state out.

:func:`classify_stream` runs a model folder's online form (``stream(model)``: the batch numbers
of a history method, one sample at a time; the filter restarts at each new trial) over rows
converted as :func:`~contactbench.datasets.robotlog.read_log` converts a log
(:class:`~contactbench.datasets.robotlog.LiveConverter`). Each answer carries its latency: the
time from the row's arrival to its state, conversion included; the model answers one
made-up sample before the first row, so that its loading does not fall on that row. A row that a log reader would
refuse is answered ``bad`` with the reason, and the stream goes on.

The stream runs on one thread (numpy's BLAS, OpenMP and torch limited to one while it runs):
a single sample is far too small to share out, and threads spinning beside a control loop
only add latency (measured: torch's two threads made one MLP row 3.5 ms instead of 0.1 ms
on this machine while another job ran).

Sources (``contactbench stream``): standard input, CSV with a header line; or UDP datagrams,
one CSV row each in the order of ``columns`` (the text ``END`` stops the stream).
"""

from __future__ import annotations

import csv
import socket
import time
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path

import numpy as np

from contactbench.serving.train import load_trained
from contactbench.datasets.robotlog import LOG_COLUMNS, LiveConverter, LogError
from contactbench.errors import ContactBenchError
from contactbench.learned.streaming import stream
from contactbench.task import Task
from contactbench.threads import one_thread

__all__ = ["classify_stream", "check_columns", "stdin_rows", "udp_rows", "UDP_COLUMNS", "OUTPUT_COLUMNS"]

UDP_COLUMNS = ("time", "trial", "x", "y", "phi", "fx", "fy", "tau")
OUTPUT_COLUMNS = ("time", "trial", "state", "p", "latency_us")


def classify_stream(model_dir: str | Path, rows: Iterable[Mapping], converter: LiveConverter | None = None, *,
                    task=None, trusted: tuple[str, ...] = ()) -> Iterator[dict]:
    """Answer each row as it comes: ``{"time", "trial", "state", "p", "latency_us"}`` (``p``
    the state's probability; ``state`` is ``outside`` for a pose outside the task's workspace,
    ``bad`` with ``error`` for a row that cannot be read). ``task``, when given, is the cell's:
    a model of another task is refused; ``trusted``: the modules a user's classifier's model
    file may hold types of."""
    model, manifest = load_trained(model_dir, trusted)
    trained = Task.from_json(manifest["task_json"])
    if task is not None and Task.load(task).digest != manifest["task_digest"]:
        raise ContactBenchError(f"the model was trained for task {manifest['task']!r}, not for {Task.load(task).name!r}")
    converter = converter or LiveConverter()
    with one_thread():
        yield from _answers(model, trained, converter, rows)


def _answers(model, trained: Task, converter: LiveConverter, rows: Iterable[Mapping]) -> Iterator[dict]:
    online = stream(model)
    # warm up before the first row arrives: lazy imports and caches (the likelihood's solid
    # angles, torch's first call) would otherwise land on it (measured: 0.6 s)
    centre = (trained.workspace.low + trained.workspace.high) / 2
    online.update(np.r_[centre, 0.0, 0.0, 0.0])
    online.reset()
    current = object()
    box = tuple(zip(trained.workspace.low.tolist(), trained.workspace.high.tolist()))   # Workspace.contains, per row
    for row in rows:
        t0 = time.perf_counter()
        try:
            trial, x = converter.convert(row)
        except LogError as exc:
            yield {"time": row.get("time"), "trial": row.get("trial", 0), "state": "bad", "p": float("nan"),
                   "latency_us": (time.perf_counter() - t0) * 1e6, "error": str(exc)}
            continue
        if trial != current:
            online.reset()
            current = trial
        state, p = online.update(x)
        prob = float(p.max())             # the stream's state is its most probable one
        if not all(low <= v <= high for v, (low, high) in zip(x[:3].tolist(), box)):
            state = "outside"
        yield {"time": row["time"], "trial": trial, "state": str(state), "p": prob,
               "latency_us": (time.perf_counter() - t0) * 1e6}


def check_columns(columns, what: str) -> None:
    """Refuse a header (or ``--columns``) without the log schema's columns, before any row."""
    missing = [c for c in LOG_COLUMNS if c not in columns]
    if missing:
        raise LogError(f"{what} has no column {', '.join(repr(c) for c in missing)}; the schema's columns are "
                       f"{', '.join(LOG_COLUMNS)} (and trial, optional); got {', '.join(columns) or 'nothing'}")


def stdin_rows(lines: Iterable[str]) -> Iterator[dict]:
    """Rows of CSV text with a header line (the robot-log columns, extra ones allowed); the
    header is read and checked (:func:`check_columns`) when this is called, before any row."""
    reader = csv.DictReader(lines)
    if reader.fieldnames is None:
        raise LogError(f"the stream is empty: it starts with a header line ({', '.join(LOG_COLUMNS)}), then rows")
    check_columns([c.strip() for c in reader.fieldnames], "the stream's header")
    return iter(reader)


def udp_rows(host: str, port: int, columns=UDP_COLUMNS, *, timeout: float | None = None,
             ready=None) -> Iterator[dict]:
    """Rows from UDP datagrams on ``host:port``, one CSV row each in the order of ``columns``
    (checked first, :func:`check_columns`); ``END`` stops. ``ready(port)`` is called once the
    socket listens (port 0: a free one)."""
    check_columns(columns, "--columns")
    return _datagrams(host, port, tuple(columns), timeout, ready)


def _datagrams(host: str, port: int, columns: tuple, timeout: float | None, ready) -> Iterator[dict]:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind((host, port))
        sock.settimeout(timeout)
        if ready is not None:
            ready(sock.getsockname()[1])
        while True:
            data, _ = sock.recvfrom(65535)
            text = data.decode("utf-8", errors="replace").strip()
            if text == "END":
                return
            yield dict(zip(columns, next(csv.reader([text]))))    # a short row lacks columns: answered 'bad'
