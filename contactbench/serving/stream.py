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
import os
import socket
import stat
import time
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path

import numpy as np

from contactbench.analytic.model import AnalyticAnswers
from contactbench.serving.models import SHORT_STREAM, load_served, load_trained
from contactbench.datasets.resample import MAX_GAP
from contactbench.datasets.robotlog import LOG_COLUMNS, LiveConverter, LogError
from contactbench.errors import ContactBenchError
from contactbench.learned.streaming import stream
from contactbench.task import Task
from contactbench.threads import one_thread

__all__ = ["classify_stream", "check_columns", "stdin_rows", "udp_rows", "rows_in_file", "UDP_COLUMNS",
           "OUTPUT_COLUMNS"]

UDP_COLUMNS = ("time", "trial", "x", "y", "phi", "fx", "fy", "tau")
OUTPUT_COLUMNS = ("time", "trial", "state", "p", "latency_us")


def classify_stream(model_dir: str | Path, rows: Iterable[Mapping], converter: LiveConverter | None = None, *,
                    task=None, trusted: tuple[str, ...] = (), rate: float | None = None, tare: int = 0,
                    calibrate: int = 0, rows_at_most: int | None = None) -> Iterator[dict]:
    """Answer each row as it comes: ``{"time", "trial", "state", "p", "latency_us"}`` (``p``
    the state's probability; ``state`` is ``outside`` for a pose outside the task's workspace,
    ``bad`` with ``error`` for a row that cannot be read). ``task``, when given, is the cell's:
    a model of another task is refused; ``trusted``: the modules a user's classifier's model
    file may hold types of.

    ``rate`` [Hz] (default the model's training rate; 0 the stream's own): a trial whose rows come
    at another rate is resampled online (:class:`Resampler`) before the tare and the model, and
    each row answered with the model's answer at the last resampled sample at or before it, as
    ``classify`` does a whole log; a trial at the model's rate goes through as it is. ``tare=K``:
    each trial's wrench tared on its first ``K`` samples at that rate (the converter's own tare is
    then left off). ``calibrate=K``: the sensor box measured on the first trial's first ``K``
    samples (:func:`~contactbench.analytic.calibration.measured_box`), the model's analytic parts
    tested against it from then on (its history replayed over those samples), every trial tared on
    its first ``K`` unless ``tare`` says otherwise; the rows before are answered with the task's
    box. ``rows_at_most``: a bound on the rows to come (a file's, :func:`rows_in_file`); under
    :data:`~contactbench.serving.models.SHORT_STREAM`, a plain analytic model tests them by numpy
    rather than loading the compiled kernel (the same answers), as ``classify`` a short log."""
    # a plain analytic model is answered without scikit-learn (start-up), unless calibrated
    model, manifest = (load_trained if calibrate else load_served)(model_dir, trusted)
    if isinstance(model, AnalyticAnswers) and rows_at_most is not None and rows_at_most < SHORT_STREAM:
        model.compiled = False
    trained = Task.from_json(manifest["task_json"])
    if task is not None and Task.load(task).digest != manifest["task_digest"]:
        raise ContactBenchError(f"the model was trained for task {manifest['task']!r}, not for {Task.load(task).name!r}")
    converter = converter or LiveConverter()
    target = manifest.get("rate") if rate is None else (rate or None)
    with one_thread():
        if target is None and not tare and not calibrate:
            yield from _answers(model, trained, converter, rows)
        else:
            yield from _resampled_answers(model, trained, converter, rows, target, int(tare or calibrate),
                                          int(calibrate))


def _warm(online, trained: Task) -> None:
    """Answer one made-up sample before the first row arrives: lazy imports and caches (the
    likelihood's solid angles, torch's first call) would otherwise land on it (measured: 0.6 s)."""
    centre = (trained.workspace.low + trained.workspace.high) / 2
    online.update(np.r_[centre, 0.0, 0.0, 0.0])
    online.reset()


def _bad(row: Mapping, t0: float, exc: Exception) -> dict:
    """The answer to a row a log reader would refuse."""
    return {"time": row.get("time"), "trial": row.get("trial", 0), "state": "bad", "p": float("nan"),
            "latency_us": (time.perf_counter() - t0) * 1e6, "error": str(exc)}


def _answered(row: Mapping, trial, x: np.ndarray, answer, box, t0: float) -> dict:
    """The answer to a row: the stream's most probable state (``outside`` for a pose outside the
    workspace ``box``, checked per row as ``Workspace.contains`` does), its probability, the latency."""
    state, p = answer
    if not all(low <= v <= high for v, (low, high) in zip(x[:3].tolist(), box)):
        state = "outside"
    return {"time": row["time"], "trial": trial, "state": str(state), "p": float(np.asarray(p).max()),
            "latency_us": (time.perf_counter() - t0) * 1e6}


class Resampler:
    """One trial's rows at ``rate``, online: each row gives the resampled samples at the grid
    times ``t0 + k / rate`` up to its time (linear interpolation from the row before, as
    :func:`~contactbench.datasets.resample.resample` does a whole trial, and with its rule: a row
    more than :data:`~contactbench.datasets.resample.MAX_GAP` after the one before starts the grid
    anew at its own time, so one glitched time stamp, ``1e300``, cannot hold the stream in a loop)."""

    MAX_GAP = MAX_GAP

    def __init__(self, rate: float):
        self.rate = float(rate)
        self.reset()

    def reset(self) -> None:
        self.t0, self.prev, self.k = None, None, 0

    def __call__(self, t: float, x: np.ndarray) -> list[np.ndarray]:
        if self.t0 is None or t - self.prev[0] > self.MAX_GAP:
            self.t0, self.prev, self.k = t, (t, x), 1
            return [x]
        out = []
        (ta, xa) = self.prev
        while self.t0 + self.k / self.rate <= t + 1e-9:
            g = self.t0 + self.k / self.rate
            w = (g - ta) / (t - ta)
            out.append(xa + w * (x - xa))
            self.k += 1
        self.prev = (t, x)
        return out


def _resampled_answers(model, trained: Task, converter: LiveConverter, rows: Iterable[Mapping], target: float | None,
                       tare_k: int, calibrate: int) -> Iterator[dict]:
    """:func:`_answers` with the rate, the tare and the calibration of :func:`classify_stream`."""
    from contactbench.datasets.resample import RATE_TOLERANCE
    from contactbench.taring import OnlineTare

    if calibrate:   # only then: the calibration's estimators import scikit-learn (start-up)
        from contactbench.analytic.calibration import measured_box, with_sensor_box

    converter = converter.untared()                    # the tare comes after resampling, at the model's rate
    online = stream(model)
    _warm(online, trained)
    box = tuple(zip(trained.workspace.low.tolist(), trained.workspace.high.tolist()))
    resampler = Resampler(target) if target else None
    taring = OnlineTare(tare_k) if tare_k else None

    def tared(s: np.ndarray, tare: OnlineTare | None = taring) -> np.ndarray:
        return np.r_[s[:3], tare(s[3:6])] if tare is not None else s

    first: list[np.ndarray] = []                       # the first trial's first samples (raw), for the box
    first_trial, calibrating = None, bool(calibrate)
    current, last_time, passthrough, answer = object(), None, None, None
    for row in rows:
        t0 = time.perf_counter()
        try:
            trial, x = converter.convert(row)
        except LogError as exc:
            yield _bad(row, t0, exc)
            continue
        t = float(row["time"])
        if trial != current:
            online.reset()
            current, last_time, passthrough, answer = trial, None, None, None
            first_trial = trial if first_trial is None else first_trial
            calibrating = calibrating and trial == first_trial   # only the first trial's first samples
            if resampler is not None:
                resampler.reset()
            if taring is not None:
                taring.reset()
        if resampler is not None and passthrough is None and last_time is not None:
            # the trial's own rate, from its first step: at the model's, its rows go through as they are
            passthrough = abs(1.0 / (t - last_time) - target) <= RATE_TOLERANCE * target
        last_time = t
        samples = [x] if resampler is None or passthrough else resampler(t, x)
        for s in samples:
            if calibrating:
                first.append(s.copy())
                if len(first) == calibrate:         # the box measured: the calibrated model from here on
                    force, torque = measured_box(np.stack(first)[:, 3:6], np.zeros(calibrate), calibrate, trained)
                    online = stream(with_sensor_box(model, force, torque))
                    replay = OnlineTare(tare_k) if tare_k else None
                    for r in first:                  # its history over the samples seen, tared as they were
                        answer = online.update(tared(r, replay))
                    calibrating = False
                    continue
            answer = online.update(tared(s))
        if answer is None:
            answer = online.update(tared(x))
        yield _answered(row, trial, x, answer, box, t0)


def _answers(model, trained: Task, converter: LiveConverter, rows: Iterable[Mapping]) -> Iterator[dict]:
    online = stream(model)
    _warm(online, trained)
    current = object()
    box = tuple(zip(trained.workspace.low.tolist(), trained.workspace.high.tolist()))   # Workspace.contains, per row
    for row in rows:
        t0 = time.perf_counter()
        try:
            trial, x = converter.convert(row)
        except LogError as exc:
            yield _bad(row, t0, exc)
            continue
        if trial != current:
            online.reset()
            current = trial
        yield _answered(row, trial, x, online.update(x), box, t0)


def check_columns(columns, what: str) -> None:
    """Refuse a header (or ``--columns``) without the log schema's columns, before any row."""
    missing = [c for c in LOG_COLUMNS if c not in columns]
    if missing:
        raise LogError(f"{what} has no column {', '.join(repr(c) for c in missing)}; the schema's columns are "
                       f"{', '.join(LOG_COLUMNS)} (and trial, optional); got {', '.join(columns) or 'nothing'}")


MIN_ROW_BYTES = 14    # the shortest row a log can have: seven one-digit values, six commas and a newline


def rows_in_file(stream) -> int | None:
    """At most how many rows a text stream holds when it is a regular file (its size over the
    shortest row's, :data:`MIN_ROW_BYTES`), else None (a pipe, a terminal: rows without end)."""
    try:
        info = os.fstat(stream.fileno())
    except (AttributeError, OSError, ValueError):
        return None
    return info.st_size // MIN_ROW_BYTES if stat.S_ISREG(info.st_mode) else None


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
