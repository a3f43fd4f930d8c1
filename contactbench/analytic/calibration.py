"""The sensor region measured from free-space samples, and the analytic models rebuilt with it.

The task's sensor box (``bounds.sensor_force``, ``bounds.sensor_torque``) is what the force test
allows the sensed wrench to be off by. A real sensor may be noisier than the task says (its
free-motion noise and drift, a controller's vibration): then the test is unsound, and contact is
called free space or the set comes out empty. :func:`measured_box` reads the box off samples that
are known to be free space — each trial's first ``K``, where the wrench is the sensor's error
alone, tared on their own mean — as the largest deviation from that mean per axis (force: both
axes) over the trials whose deviation is within :data:`OUTLIER` times the median trial's (a trial
whose first samples already touch does not set it), widened by
``1 + 1/sqrt(K)`` for the mean's own error, and never below the tared samples'
region of the task (:data:`~contactbench.analytic.tare.TARE_BOX` boxes). :func:`with_sensor_box`
gives a fitted analytic model (plain, filtered or tared) whose analytic parts test against that box,
its learned prior and transitions kept.
"""

from __future__ import annotations

import copy
import dataclasses

import numpy as np
from numpy.typing import ArrayLike, NDArray

from contactbench.analytic.classifier import AnalyticClassifier
from contactbench.analytic.filters import HistoryFilter
from contactbench.analytic.tare import TARE_BOX, TaredClassifier
from contactbench.task import Task

__all__ = ["measured_box", "with_box", "with_sensor_box", "drift_rates", "OUTLIER"]

OUTLIER = 3.0   # a trial whose free samples deviate this many times the median trial's touched already


def _first(wrench: NDArray, trial: NDArray, samples: int) -> list[NDArray]:
    starts = np.flatnonzero(np.r_[True, trial[1:] != trial[:-1]])
    ends = np.r_[starts[1:], len(trial)]
    return [wrench[a:min(a + samples, b)] for a, b in zip(starts, ends)]


def measured_box(wrench: ArrayLike, trial: ArrayLike, samples: int, task: Task) -> tuple[float, float]:
    """The sensor box ``(force [N], torque [N·m])`` measured on each trial's first ``samples``
    rows (see the module docstring).

    Parameters
    ----------
    wrench : array-like of shape (N, 3)
        The sensed wrench ``[fx, fy, tau]`` of every row, untared; a trial's rows contiguous.
    trial : array-like of shape (N,)
        Each row's trial.
    samples : int
        How many first rows of a trial are free space (>= 2).
    task : Task
        The task: the smallest box is its tared region.

    Returns
    -------
    tuple of float

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> w = rng.uniform(-1, 1, (40, 3)) * [0.5, 0.5, 0.01]        # a sensor five boxes noisy
    >>> force, torque = measured_box(w, np.zeros(40), 40, Task.paper())
    >>> bool(0.5 < force < 1.2), bool(0.01 < torque < 0.025)
    (True, True)
    """
    if samples < 2:
        raise ValueError(f"calibrating needs at least 2 free samples per trial, got {samples}")
    w = np.asarray(wrench, dtype=float).reshape(-1, 3)
    parts = _first(w, np.asarray(trial), int(samples))
    per_trial = np.array([np.abs(p - p.mean(axis=0)).max(axis=0) for p in parts if len(p) >= 2])
    # one sensor over every trial: the largest deviation among the trials that look like noise,
    # so that a trial whose first samples touch already (a contact force of several times the
    # others' deviation) does not set the box for all
    typical = np.median(per_trial, axis=0)
    noise = per_trial[(per_trial <= OUTLIER * np.maximum(typical, 1e-12)).all(axis=1)]
    deviation = noise.max(axis=0)
    widen = 1.0 + 1.0 / np.sqrt(samples)
    b = task.bounds
    return (max(float(deviation[:2].max() * widen), TARE_BOX * b.sensor_force),
            max(float(deviation[2] * widen), TARE_BOX * b.sensor_torque))


def drift_rates(wrench: ArrayLike, trial: ArrayLike, samples: int, rate: float) -> NDArray[np.float64]:
    """Each axis's largest drift over the trials' first ``samples`` rows [N/s, N/s, N·m/s]: the
    slope of a least-squares line through them (a report, not used by the test).

    Parameters
    ----------
    wrench : array-like of shape (N, 3)
        The sensed wrench of every row.
    trial : array-like of shape (N,)
        Each row's trial.
    samples : int
        How many first rows of a trial are free space.
    rate : float
        The rows' rate [Hz].

    Returns
    -------
    ndarray of shape (3,)
    """
    w = np.asarray(wrench, dtype=float).reshape(-1, 3)
    slopes = [np.polyfit(np.arange(len(p)) / rate, p, 1)[0] for p in _first(w, np.asarray(trial), int(samples))
              if len(p) >= 3]
    return np.max(np.abs(slopes), axis=0) if slopes else np.zeros(3)


def with_box(task: Task, force: float, torque: float) -> Task:
    """The task with the sensor box ``(force [N], torque [N·m])``, every other bound and rule kept.

    Parameters
    ----------
    task : Task
    force, torque : float
        The box [N], [N·m].

    Returns
    -------
    Task
    """
    return dataclasses.replace(task, bounds=dataclasses.replace(task.bounds, sensor_force=float(force),
                                                                sensor_torque=float(torque)))


def with_sensor_box(model, force: float, torque: float):
    """A copy of a fitted analytic model whose force tests use the sensor box ``(force, torque)``
    (a plain classifier, a history filter over one, a tared one; their learned prior and
    transitions kept). Another model is returned as it is.

    Parameters
    ----------
    model : estimator
        A fitted model.
    force, torque : float
        The box [N], [N·m].

    Returns
    -------
    estimator
    """
    if isinstance(model, AnalyticClassifier):
        out = AnalyticClassifier(with_box(Task.load(model.task), force, torque),
                                 **{k: v for k, v in model.get_params().items() if k != "task"})
        out.classes_, out.prior_, out.n_features_in_ = model.classes_, model.prior_, model.n_features_in_
        return out
    if isinstance(model, (HistoryFilter, TaredClassifier)) and isinstance(model.classifier_, AnalyticClassifier):
        out = copy.copy(model)
        out.classifier_ = with_sensor_box(model.classifier_, force, torque)
        return out
    return model
