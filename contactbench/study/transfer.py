"""A method trained on one task and used on a new one (the study's transfer test, issue 12 §6 f).

Every method is fitted on the training task's rows, and what is analytic is rebuilt on the new
task's geometry: the analytic classifiers, the filters and the particle filter are built for the
new task and fitted on the training rows (their prior, transitions and force prior are label and
wrench statistics; rows whose state the new task lacks are left out of that fit); a learned model
is trained as usual and answers over the new catalogue by state name
(:class:`~contactbench.learned.transfer.OnTask`); a hybrid keeps that learned model and gets the
new task's analytic gate. A hybrid that reads the candidate bits as features cannot move (its
inputs are the old catalogue's bits): :func:`transferable` says which methods can.
"""

from __future__ import annotations

import time
import warnings

import numpy as np

from contactbench.evaluation.scoring import ScoredRows, fit_kwargs, fit_method, shared_learner
from contactbench.evaluation.methods import Method, Settings
from contactbench.errors import ContactBenchError
from contactbench.learned.transfer import OnTask
from contactbench.task import Task

__all__ = ["fit_transfer", "transferable"]


def transferable(method: Method) -> bool:
    """Whether a method can be trained on one task and used on another (not the bits hybrids)."""
    return method.kind != "hybrid" or method.learner is not None


def _known(rows: ScoredRows, task: Task) -> ScoredRows:
    keep = np.isin(rows.y, task.state_order)
    return ScoredRows(rows.X[keep], rows.y[keep], rows.episode[keep], int(keep.sum()), 0, 0,
                      None if rows.step is None else rows.step[keep])


def fit_transfer(method: Method, source: Task, target: Task, settings: Settings, train: ScoredRows,
                 val: ScoredRows | None, shared: dict | None = None) -> tuple[object, float]:
    """Fit ``method`` on the ``source`` task's rows for use on ``target`` (see the module
    docstring); returns the model (its ``classes_`` the target's catalogue) and the seconds.
    ``shared`` holds the learners fitted on the source rows, as in :func:`fit_method`."""
    if not transferable(method):
        raise ContactBenchError(f"method {method.name!r} reads the training task's candidate bits: it cannot be "
                                "used on another task")
    shared = {} if shared is None else shared
    if method.kind == "learned":
        model, seconds = fit_method(method, source, settings, train, val, shared)
        return OnTask(model, target).fit(), seconds
    fitted, learner_seconds = shared_learner(method, source, settings, train, val, shared)
    learner = OnTask(fitted, target).fit() if fitted is not None else None
    rows = _known(train, target)
    t0 = time.perf_counter()
    model = method.build(target, settings, learner=learner)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", category=UserWarning)
        model.fit(rows.X, rows.y, **fit_kwargs(method, rows, None if val is None else _known(val, target)))
    return model, time.perf_counter() - t0 + learner_seconds
