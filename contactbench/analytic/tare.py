"""The careful user's analytic classifier: tare the F/T sensor on each episode's free start.

A real force/torque sensor drifts: an offset of a few tenths of a newton per session is usual,
and every F/T user zeroes the sensor before contact. The analytic force test takes the sensed
wrench as it is, with the sensor box of the task's bounds around it, so an offset larger than
the box breaks it on every row, free space included. :class:`TaredClassifier` does what the
user does: it subtracts from every row of an episode the mean wrench of that episode's first
``samples`` rows (which must be free space: every scripted and executed episode starts above the
block), causally (:func:`~contactbench.taring.tare`), so that the batch and the stream agree row
for row, and hands the tared samples to its classifier (an
:class:`~contactbench.analytic.AnalyticClassifier` of the task by default).

A sensor that drifts within an episode outruns a tare made once. With ``online=True`` the offset
is taken again in every stretch of the episode that the configuration test alone puts in free
space — E0 the only state whose configuration domain holds the sensed pose, so that no contact
is possible under the task's bounds, whatever the wrench reads (:func:`free_rows`) — as the mean
of the last ``samples`` rows among those and the episode's first ``samples``
(:func:`~contactbench.taring.free_space_tare`). An episode that never comes back to confirmed free
space gets exactly the plain tare; one that does gets an offset that lags the drift by its last
contact stretch only. Confirmation is conservative by design: near the block the configuration
domains of the contacts cover the pose under the bounds' deviations, so only poses well clear of
it confirm free space.

The tare takes the noise of the first samples into the offset: a tared sample's error is its own
noise less their mean, within twice the sensor box, so the default analytic classifier of tared
samples uses that matched region (:func:`tared_task`) and stays sound, where with the task's own
box a share of tared rows falls outside it (``tests/test_analytic.py`` shows both). The first rows of an
episode are near zero by construction (the first row is its own offset); they are free space,
where the answer is E0 anyway.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from sklearn.base import BaseEstimator, ClassifierMixin, clone
from sklearn.utils.validation import check_is_fitted

from contactbench.analytic.classifier import AnalyticClassifier
from contactbench.analytic.regions import scaled_sensor
from contactbench.schema import check_sensed, episodes_of, most_probable, warn_if_several_episodes
from contactbench.taring import OnlineFreeSpaceTare, OnlineTare, free_space_tare, tare
from contactbench.task import Task

__all__ = ["TaredClassifier", "TareStream", "tared_task", "free_rows", "DEFAULT_TARE_SAMPLES", "TARE_BOX"]

# 60 ms at 50 Hz: the tare must see free space only. In the execution's training set (paper, seed 1,
# 680 scripted episodes) no episode touches within its first 3 samples and 13 do within 5, whose
# offset then holds a contact force for the whole episode.
DEFAULT_TARE_SAMPLES = 3
# A tared sample's error is its own noise (within the sensor box b) less the mean of the first
# samples' noise (each within b, so their mean too): within 2 b. The matched region is twice the box.
TARE_BOX = 2.0


def tared_task(task: Task) -> Task:
    """``task`` with its sensor box widened to a tared sample's error region (:data:`TARE_BOX`
    times the box): the bounds under which the analytic test of tared samples is sound.

    Parameters
    ----------
    task : Task
        The task.

    Returns
    -------
    Task
        The same task but for ``sensor_force`` and ``sensor_torque``.

    Examples
    --------
    >>> tared_task(Task.paper()).bounds.sensor_force / Task.paper().bounds.sensor_force
    2.0
    """
    return scaled_sensor(task, TARE_BOX)


def free_rows(config: NDArray[np.bool_], task: Task) -> NDArray[np.bool_]:
    """The rows whose configuration test admits free space only: under the task's bounds the
    peg cannot touch the block there, whatever the wrench reads.

    Parameters
    ----------
    config : ndarray of bool, shape (N, S)
        The configuration test per row and state (``AnalyticClassifier.config_compatible``),
        the catalogue's order.
    task : Task
        The task (which of its states is free space).

    Returns
    -------
    ndarray of bool, shape (N,)
    """
    free = np.array([not s.contacts for s in task.states])
    return config[:, free].any(axis=1) & ~config[:, ~free].any(axis=1)


def _position_in_episode(episode: NDArray) -> NDArray[np.int64]:
    """Each row's index within its (contiguous) episode."""
    start = np.r_[True, episode[1:] != episode[:-1]]
    index = np.arange(len(episode))
    return index - np.maximum.accumulate(np.where(start, index, 0))


class TaredClassifier(ClassifierMixin, BaseEstimator):
    """A classifier of sensed samples whose wrench is tared on each episode's start.

    Parameters
    ----------
    classifier : estimator, default None (an ``AnalyticClassifier`` of :func:`tared_task`)
        What classifies the tared samples (cloned on fit). The default's sensor box is the
        tared samples' error region, twice the task's: the tare trades a bias of any size for at
        most one more box of error, and the analytic test stays sound.
    task : Task, optional
        The task, when ``classifier`` is None.
    samples : int
        The first rows of an episode whose mean wrench is its offset (``online``: the last
        free-space rows).
    online : bool
        False: the offset of the episode's first rows, once. True: the offset taken again in
        each free-space stretch (:func:`free_rows`), for a sensor that drifts.

    Examples
    --------
    >>> from contactbench.analytic.plotting import example_sample
    >>> task = Task.paper()
    >>> free, jam = example_sample(task, "E0"), example_sample(task, "E5")
    >>> X = np.stack([free] * 5 + [jam] * 3)
    >>> X[:, 3:6] += [0.5, -0.4, 0.004]                 # a sensor offset of four boxes
    >>> e = np.zeros(len(X), dtype=int)
    >>> model = TaredClassifier(task=task).fit(X, ["E0"] * 5 + ["E5"] * 3, episode=e)
    >>> model.predict(X, episode=e).tolist()
    ['E0', 'E0', 'E0', 'E0', 'E0', 'E5', 'E5', 'E5']
    """

    def __init__(self, classifier=None, task=None, samples: int = DEFAULT_TARE_SAMPLES, online: bool = False):
        self.classifier = classifier
        self.task = task
        self.samples = samples
        self.online = online

    def _inner(self):
        return clone(self.classifier) if self.classifier is not None else AnalyticClassifier(tared_task(Task.load(self.task)))

    def _free_test(self) -> AnalyticClassifier:
        """The configuration test that says which rows are free space (the task's own domains)."""
        inner = getattr(self, "classifier_", None)
        if isinstance(inner, AnalyticClassifier):
            return inner
        if self.task is None:
            raise ValueError("an online tare needs the task (task=) or an AnalyticClassifier to classify with")
        return AnalyticClassifier(Task.load(self.task))

    def free(self, X: ArrayLike) -> NDArray[np.bool_]:
        """``(N,)`` bool: the rows the online tare takes its offset from (:func:`free_rows`)."""
        test = self._free_test()
        return free_rows(test.config_compatible(X), Task.load(test.task))

    def tared(self, X: ArrayLike, episode: ArrayLike | None = None) -> NDArray[np.float64]:
        """``X`` with each episode's wrench tared (the pose columns unchanged)."""
        X = check_sensed(X).copy()
        warn_if_several_episodes(X, episode, f"{type(self).__name__}")
        episodes = episodes_of(episode, len(X))
        if self.online:
            first = _position_in_episode(episodes) < self.samples      # the plain tare's rows, then free space
            X[:, 3:6] = free_space_tare(X[:, 3:6], episodes, first | self.free(X), self.samples)
        else:
            X[:, 3:6] = tare(X[:, 3:6], episodes, self.samples)
        return X

    def fit(self, X: ArrayLike, y: ArrayLike, episode: ArrayLike | None = None) -> "TaredClassifier":
        """Fit the classifier on the tared samples (the analytic one learns its tie-break
        prior from ``y``)."""
        self.classifier_ = self._inner().fit(self.tared(X, episode), y)
        self.classes_ = self.classifier_.classes_
        self.n_features_in_ = self.classifier_.n_features_in_
        return self

    def predict_proba(self, X: ArrayLike, episode: ArrayLike | None = None) -> NDArray[np.float64]:
        """Probabilities ``(n, S)`` of the tared samples; rows of an episode contiguous, in
        time order (``episode``; None: one episode)."""
        check_is_fitted(self, "classifier_")
        return self.classifier_.predict_proba(self.tared(X, episode))

    def predict(self, X: ArrayLike, episode: ArrayLike | None = None) -> NDArray:
        proba = self.predict_proba(X, episode)
        return most_probable(self.classes_, proba)

    def candidates(self, X: ArrayLike, episode: ArrayLike | None = None) -> NDArray[np.bool_]:
        """The analytic candidates ``(n, S)`` of the tared samples."""
        check_is_fitted(self, "classifier_")
        return self.classifier_.candidates(self.tared(X, episode))

    def stream(self) -> "TareStream":
        """An online form for one episode at a time (see :class:`TareStream`)."""
        return TareStream(self)


class TareStream:
    """``update(x) -> (state, probabilities)`` per sample; ``reset()`` at a new episode: the
    numbers of :meth:`TaredClassifier.predict_proba` on the episode's rows in order.

    Examples
    --------
    >>> from contactbench.analytic.plotting import example_sample
    >>> task = Task.paper()
    >>> X = np.stack([example_sample(task, "E0")] * 5 + [example_sample(task, "E5")] * 2)
    >>> model = TaredClassifier(task=task).fit(X, ["E0"] * 5 + ["E5"] * 2)
    >>> stream = model.stream()
    >>> [str(stream.update(x)[0]) for x in X]
    ['E0', 'E0', 'E0', 'E0', 'E0', 'E5', 'E5']
    """

    def __init__(self, model: TaredClassifier):
        check_is_fitted(model, "classifier_")
        self.model = model
        self.reset()

    def reset(self) -> None:
        self.tare = OnlineFreeSpaceTare(self.model.samples) if self.model.online else OnlineTare(self.model.samples)
        self.seen = 0

    def tared(self, x: ArrayLike) -> NDArray[np.float64]:
        """The next sample of the episode with its wrench tared (the tare brought up to date)."""
        x = np.asarray(x, dtype=float).reshape(-1).copy()
        if self.model.online:
            free = self.seen < self.model.samples or bool(self.model.free(x[None, :])[0])
            x[3:6] = self.tare(x[3:6], free)
            self.seen += 1
        else:
            x[3:6] = self.tare(x[3:6])
        return x

    def update(self, x: ArrayLike) -> tuple[object, NDArray[np.float64]]:
        x = self.tared(x)
        p = self.model.classifier_.predict_proba(x[None, :])[0]
        return most_probable(self.model.classes_, p), p
