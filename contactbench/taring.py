"""Zeroing a wrench sensor (the tare): each episode's wrench less its mean over the first samples,
at once (:func:`tare`) or one sample at a time (:class:`OnlineTare`, the same numbers), and the
tare taken again over every free-space stretch, for a sensor that drifts (:func:`free_space_tare`,
:class:`OnlineFreeSpaceTare`). What an F/T user does before contact; robot logs, streams and the
tared classifiers (:mod:`contactbench.analytic.tare`) share these.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from contactbench.errors import ContactBenchError

__all__ = ["tare", "OnlineTare", "free_space_tare", "OnlineFreeSpaceTare"]


def _tare_samples(samples: int) -> int:
    if int(samples) < 1:
        raise ContactBenchError(f"a tare needs at least 1 sample, got {samples}")
    return int(samples)


def tare(wrench: ArrayLike, episode: ArrayLike, samples: int) -> NDArray[np.float64]:
    """The wrench zeroed on each episode's start, as an F/T user tares a sensor before contact:
    each row less the mean of its episode's first ``samples`` rows — causally: a row among the
    first ``samples`` uses the mean of the rows up to itself, so that one sample at a time
    (a stream, a live log) gives the same numbers as the whole episode at once.

    Parameters
    ----------
    wrench : array-like of shape (N, 3)
        ``[fx, fy, tau]`` per row [N, N, N·m]; the rows of an episode in time order.
    episode : array-like of shape (N,)
        Each row's episode (or trial).
    samples : int
        How many first rows of an episode make its offset (they should be free space).

    Returns
    -------
    ndarray of shape (N, 3)

    Examples
    --------
    >>> tare([[1.0, 0, 0], [3.0, 0, 0], [5.0, 0, 0], [9.0, 0, 0]], [0, 0, 0, 0], 2)[:, 0].tolist()
    [0.0, 1.0, 3.0, 7.0]
    """
    w = np.asarray(wrench, dtype=float).reshape(-1, 3)
    episode = np.asarray(episode)
    out = w.copy()
    k = _tare_samples(samples)
    for e in np.unique(episode):
        rows = np.flatnonzero(episode == e)
        first = w[rows[:k]]
        running = np.cumsum(first, axis=0) / np.arange(1, len(first) + 1)[:, None]
        offset = np.vstack([running, np.repeat(running[-1:], max(len(rows) - k, 0), axis=0)])
        out[rows] -= offset
    return out


class OnlineTare:
    """:func:`tare` one sample at a time, for one episode (``reset()`` at the next): each wrench
    less the mean of the episode's first ``samples`` wrenches seen so far — the numbers
    :func:`tare` gives the whole episode.

    Examples
    --------
    >>> t = OnlineTare(2)
    >>> [float(t(np.array([v, 0.0, 0.0]))[0]) for v in (1.0, 3.0, 5.0, 9.0)]
    [0.0, 1.0, 3.0, 7.0]
    """

    def __init__(self, samples: int):
        self.samples = _tare_samples(samples)
        self.reset()

    def reset(self) -> None:
        self.first: list[NDArray[np.float64]] = []

    def __call__(self, wrench: ArrayLike) -> NDArray[np.float64]:
        w = np.asarray(wrench, dtype=float).reshape(3)
        if len(self.first) < self.samples:
            self.first.append(w.copy())
        return w - np.mean(self.first, axis=0)


def free_space_tare(wrench: ArrayLike, episode: ArrayLike, free: ArrayLike, samples: int) -> NDArray[np.float64]:
    """The wrench tared again in every free-space stretch of its episode, so that the offset
    follows a sensor that drifts between contacts: each row less the mean wrench of its
    episode's last ``samples`` rows marked ``free`` up to and including itself (a row before the
    episode's first free row: no offset). Causal, like :func:`tare`: one sample at a time
    (:class:`OnlineFreeSpaceTare`) gives the same numbers.

    Parameters
    ----------
    wrench : array-like of shape (N, 3)
        ``[fx, fy, tau]`` per row [N, N, N·m]; the rows of an episode in time order.
    episode : array-like of shape (N,)
        Each row's episode (or trial).
    free : array-like of bool, shape (N,)
        The rows known to be in free space (no contact: the sensed wrench is the offset and noise).
    samples : int
        How many of the last free rows make the offset.

    Returns
    -------
    ndarray of shape (N, 3)

    Examples
    --------
    >>> w = [[1.0, 0, 0], [3.0, 0, 0], [9.0, 0, 0], [5.0, 0, 0], [7.0, 0, 0]]
    >>> free_space_tare(w, [0] * 5, [True, True, False, True, True], 2)[:, 0].tolist()
    [0.0, 1.0, 7.0, 1.0, 1.0]
    """
    w = np.asarray(wrench, dtype=float).reshape(-1, 3)
    episode = np.asarray(episode)
    free = np.asarray(free, dtype=bool).reshape(-1)
    if len(free) != len(w) or len(episode) != len(w):
        raise ContactBenchError(f"free_space_tare: {len(w)} wrenches, {len(episode)} episodes, {len(free)} free flags")
    k = _tare_samples(samples)
    out = w.copy()
    for e in np.unique(episode):
        rows = np.flatnonzero(episode == e)
        f = free[rows]
        if not f.any():
            continue
        fw = w[rows][f]
        c = np.vstack([np.zeros((1, 3)), np.cumsum(fw, axis=0)])
        j = np.arange(1, len(fw) + 1)
        lo = np.maximum(j - k, 0)
        means = (c[j] - c[lo]) / (j - lo)[:, None]          # the mean of the last k free rows to each
        last = np.cumsum(f) - 1                              # each row's latest free row (-1: none yet)
        out[rows[last >= 0]] -= means[last[last >= 0]]
    return out


class OnlineFreeSpaceTare(OnlineTare):
    """:func:`free_space_tare` one sample at a time, for one episode (``reset()`` at the next).

    Examples
    --------
    >>> t = OnlineFreeSpaceTare(2)
    >>> [float(t(np.array([v, 0.0, 0.0]), f)[0]) for v, f in ((1.0, True), (3.0, True), (9.0, False), (5.0, True))]
    [0.0, 1.0, 7.0, 1.0]
    """

    def reset(self) -> None:
        self.recent: list[NDArray[np.float64]] = []
        self.offset = np.zeros(3)

    def __call__(self, wrench: ArrayLike, free: bool) -> NDArray[np.float64]:
        w = np.asarray(wrench, dtype=float).reshape(3)
        if free:
            self.recent = (self.recent + [w.copy()])[-self.samples:]
            self.offset = np.mean(self.recent, axis=0)
        return w - self.offset
