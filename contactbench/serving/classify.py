"""Classify robot logs with a trained model folder (docs/architecture.md §9).

:func:`classify_log` reads a robot log (:mod:`~contactbench.datasets.robotlog`) and answers every
row: the state, the most probable states with their probabilities, the analytic candidate set,
and — for a history method — the estimate of the filter run over each trial. The model folder
comes from :func:`contactbench.serving.train.train`.

**No silent answer.** Where no state is consistent with a row (inside the workspace, the analytic
candidate set is empty: of the method's own test — a tared method's of its tared samples — for a
method that answers with a candidate), ``consistent`` is False and such a method's ``state`` is
:data:`NONE`, not a catalogue state — its fallback, the training prior's top state, is kept only
when asked (``fallback=True``, ``--fallback``), and ``top1..3`` always hold it. A learned or hybrid
method answers such rows from what it learned, and ``consistent`` says which they are.

**What the log may have wrong** (:mod:`~contactbench.datasets.logchecks`: units, frames, gaps,
jitter, another rate, pose jumps) is said as warnings, each naming the likely cause and the option
that fixes it, or with ``strict=True`` (``--strict``) refused.
"""

from __future__ import annotations

from pathlib import Path

import warnings

import numpy as np

from contactbench.analytic.model import AnalyticAnswers, candidate_model
from contactbench.datasets.logchecks import log_warnings
from contactbench.datasets.resample import RATE_TOLERANCE, log_rate, resample
from contactbench.datasets.robotlog import LogError, read_log
from contactbench.extras import require
from contactbench.learned.answers import NetworkAnswers, SVMAnswers
from contactbench.serving.models import SHORT_LOG, load_served, load_trained
from contactbench.taring import tare
from contactbench.task import Task

__all__ = ["classify_log", "output_columns", "plot_trial", "TOP", "NONE", "LogWarning"]

TOP = 3   # the most probable states written per row
NONE = "none"   # the state of a row no state is consistent with (not a catalogue state)
PLAIN = ("conditioned", "per-vertex")   # the contact model and block mode of the plain classifier's candidates


class LogWarning(UserWarning):
    """Something a log may have wrong (a unit, a frame, the clock): its likely cause and fix."""


def output_columns(history: bool, prefix: str = "") -> list[str]:
    """The columns :func:`classify_log` adds to a log, in order (each with ``prefix``)."""
    names = ["state", *(f"{c}{k + 1}" for k in range(TOP) for c in ("top", "p")), "candidates", "consistent"]
    return [prefix + n for n in names + (["filtered"] if history else [])]


def classify_log(model_dir: str | Path, log, *, sensor_pose=(0.0, 0.0, 0.0), bias: int = 0, angles: str = "rad",
                 skip_bad: bool = False, peg_mass: float = 0.0, peg_com=(0.0, 0.0), task=None, prefix: str = "",
                 trusted: tuple[str, ...] = (), strict: bool = False, fallback: bool = False,
                 rate: float | None = None, calibrate: int = 0):
    """Answer every row of a robot log with a trained model (see the module docstring).

    ``task`` (a task, file or name), when given, is the cell's: a model trained for another
    task (another digest) is refused before the log is read. The reading options are
    :func:`~contactbench.datasets.robotlog.read_log`'s.

    Returns the log's frame (its columns kept) with ``state``, ``top1..3``, ``p1..3``,
    ``candidates`` and, for a history method, ``filtered`` (the filter over each trial; then
    ``state`` is the filtered estimate too), each name preceded by ``prefix``, plus the number
    of rows dropped as bad. An added column never replaces one of the log's: a log that already
    has one (a log exported from a dataset carries the true ``state``) is refused, naming the
    clash and ``prefix``, before the model runs. ``trusted``: the modules a user's classifier's
    model file may hold types of. ``strict``: refuse a log with a warning (see the module
    docstring); ``fallback``: an analytic method's inconsistent rows keep the prior's state.
    ``rate`` [Hz]: the rate the rows are classified at (:mod:`~contactbench.datasets.resample`,
    before the tare and the history; each logged row gets the answer of the last resampled
    sample at or before it); default the model's training rate, 0 the log's own. ``calibrate=K``:
    the sensor region measured on each trial's first ``K`` (free) samples
    (:func:`~contactbench.analytic.calibration.measured_box`), the wrench tared on them (unless
    ``bias`` says otherwise) and the analytic parts of the model and the ``candidates`` column
    tested against it; what was measured is in the frame's ``attrs["calibration"]`` (kept in a
    Parquet output's metadata).
    """
    # a plain analytic model is answered without scikit-learn (start-up), unless calibrated
    model, manifest = (load_trained if calibrate else load_served)(model_dir, trusted)
    if task is not None:
        cell = Task.load(task)
        if cell.digest != manifest["task_digest"]:
            raise LogError(f"the model was trained for task {manifest['task']!r} (digest {manifest['task_digest'][:12]}), "
                           f"not for this cell's task {cell.name!r} (digest {cell.digest[:12]}): train one on a "
                           "dataset of this task")
    task = Task.from_json(manifest["task_json"])
    read = read_log(log, sensor_pose=sensor_pose, angles=angles, skip_bad=skip_bad, peg_mass=peg_mass,
                    peg_com=peg_com)        # the tare after resampling: its K samples are the model's
    added = output_columns(manifest["history"], prefix)
    clash = [c for c in added if c in read.frame.columns]
    if clash:
        raise LogError(f"the log already has the column(s) {', '.join(repr(c) for c in clash)} that classify "
                       "writes; nothing replaces a column of the log: give the added columns a prefix "
                       "(prefix='pred_' / --prefix pred_)")
    target = manifest.get("rate") if rate is None else (rate or None)
    time = read.frame["time"].to_numpy(float)
    own = log_rate(time, read.trial)
    resampled = target is not None and own is not None and abs(own - target) > RATE_TOLERANCE * target
    said = log_warnings(read, task, None if resampled or rate == 0 else manifest.get("rate"))
    if said and strict:
        raise LogError("the log looks wrong (--strict): " + "; ".join(said))
    for line in said:
        warnings.warn(line, LogWarning, stacklevel=2)
    X, trial, index = read.sensed, read.trial, np.arange(len(read.sensed))
    if resampled:
        X, trial, index = resample(time, X, trial, target)
    gate = task                  # the task the plain candidates are tested against
    calibration = None
    if calibrate:
        model, gate, calibration = _calibrated(model, task, X, trial, int(calibrate), target or own or 1.0)
        bias = bias or int(calibrate)
    if bias:   # causal, as the live converter zeroes one row at a time
        X = np.c_[X[:, :3], tare(X[:, 3:6], trial, int(bias))]
    frame = read.frame.copy()
    compiled = False if len(X) < SHORT_LOG else None
    if isinstance(model, AnalyticAnswers):
        model.compiled = compiled
    kw = {"episode": trial} if manifest["history"] else {}
    proba = model.predict_proba(X, **kw)
    classes = np.asarray(model.classes_, dtype=object)
    order = np.argsort(-proba, axis=1, kind="stable")[:, :TOP]
    state = classes[order[:, 0]]
    inside = task.workspace.contains(X[:, :3])
    mine, same = _own_candidates(model, manifest["method"], X, trial, gate)
    # the plain candidates: the method's own where it tests the rows as the plain classifier does
    cand = mine if same else candidate_model(gate, *PLAIN).candidates(X, compiled)
    if mine is not None:   # its answer is one of its own candidates, or its fallback
        consistent = mine.any(axis=1) | ~inside
        if not fallback:
            state[~consistent] = NONE
    else:
        consistent = cand.any(axis=1) | ~inside
    state[~inside] = "outside"
    values = [state]
    for k in range(TOP):
        values += [classes[order[:, k]], proba[np.arange(len(proba)), order[:, k]]]
    names = np.asarray(task.state_order, dtype=object)
    values += [["|".join(names[c]) for c in cand], consistent]
    if manifest["history"]:
        values.append(state)
    for column, v in zip(added, values):
        frame[column] = np.asarray(v)[index]
    if resampled:
        frame.attrs["resampled"] = {"from_hz": own, "to_hz": target, "rows": int(len(X))}
    if calibration is not None:
        frame.attrs["calibration"] = calibration
    return frame, read.dropped


def _own_candidates(model, name: str, X, trial, gate: Task):
    """``(candidates, same)``: the candidate sets ``(n, S)`` the method answers with (None for a
    method that does not answer with a candidate), and whether they are the plain classifier's
    of ``gate`` (its rows untared, its test the same: task, contact model, block, force)."""
    if isinstance(model, (NetworkAnswers, SVMAnswers)):
        return None, False                     # a learner answers with no candidate set
    if not isinstance(model, AnalyticAnswers):
        # imported here: a plain analytic model's start-up does not pay for scikit-learn
        from contactbench.analytic.tare import TaredClassifier
        from contactbench.evaluation.methods import METHODS, method

        answered = method(name) if name in METHODS else None
        if answered is None or not answered.candidates:
            return None, False
        mine = answered.candidate_sets(model, X, trial if answered.history else None)
        model = model if isinstance(model, TaredClassifier) else answered.analytic_model(model)
        if isinstance(model, TaredClassifier):   # its own test is of its tared rows
            return mine, False
    else:
        mine = model.candidates(X)
    same = (Task.load(model.task).digest == gate.digest
            and (model.contact, model.block, model.force) == (*PLAIN, True))
    return mine, same


def _calibrated(model, task: Task, X, trial, samples: int, rate: float):
    """``(model, task, record)``: the model and the task with the sensor box measured on each
    trial's first ``samples`` (:func:`~contactbench.analytic.calibration.measured_box`), and what
    was measured."""
    # imported here: a plain analytic model's start-up does not pay for scikit-learn
    from contactbench.analytic.calibration import drift_rates, measured_box, with_box, with_sensor_box

    force, torque = measured_box(X[:, 3:6], trial, samples, task)
    record = {"samples": samples, "sensor_force": force, "sensor_torque": torque,
              "task_sensor_force": task.bounds.sensor_force, "task_sensor_torque": task.bounds.sensor_torque,
              "drift_per_s": drift_rates(X[:, 3:6], trial, samples, rate).tolist()}
    return with_sensor_box(model, force, torque), with_box(task, force, torque), record


def plot_trial(frame, out: str | Path, trial=None, column: str = "state") -> Path:
    """A timeline of one trial of a classified log: the estimated state (``column``) over time
    above the wrench (as logged, sensor frame); the first trial by default. Returns the PNG's
    path."""
    matplotlib = require("matplotlib")

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from contactbench.plotting import save_figure

    trials = frame["trial"].to_numpy() if "trial" in frame.columns else np.zeros(len(frame), dtype=np.int64)
    trial = trials[0] if trial is None else trial
    f = frame[trials == trial]
    order = list(dict.fromkeys(f[column]))
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    a1.scatter(f["time"], [order.index(s) for s in f[column]], s=6)
    a1.set_yticks(range(len(order)), order, fontsize=7)
    a1.set_title(f"trial {trial}: estimated state", fontsize=10)
    a1.grid(alpha=0.3)
    for c in ("fx", "fy"):
        a2.plot(f["time"], f[c], lw=1, label=f"{c} [N]")
    a2.set_ylabel("force as logged [N]")
    a2.set_xlabel("time [s]")
    a2.legend(fontsize=8, loc="upper left")
    a2.grid(alpha=0.3)
    return save_figure(fig, out, tight=True)
