"""A log at its own rate, brought to the model's: a tare of K samples and a history filter count
samples, so they mean the same time only at the rate the model was trained at.

:func:`resample` takes each trial's sensed rows at uniform times ``t0 + k / rate`` (``t0`` the
trial's first time stamp, up to its last; a row more than :data:`MAX_GAP` after the one before
starts the grid anew at its own time, as a trial's first row does: interpolating across a pause
would invent its samples, and one glitched time stamp, ``1e300``, no grid could hold), each column
interpolated linearly between the two logged samples around it, and gives, for every logged row, the index of the last resampled sample
at or before its time: the answer a row gets is the one the model had given by then (causal, as a
stream at the model's rate would have answered).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["resample", "held_rows", "log_rate", "RATE_TOLERANCE", "MAX_GAP"]

RATE_TOLERANCE = 0.01   # a log within 1 % of the model's rate is used as it is
MAX_GAP = 10.0          # [s] a longer step between two rows of a trial starts its grid anew


def resample(time: NDArray, sensed: NDArray, trial: NDArray, rate: float
             ) -> tuple[NDArray[np.float64], NDArray, NDArray[np.int64]]:
    """The trials' rows at ``rate`` (see the module docstring).

    Parameters
    ----------
    time : ndarray of shape (N,)
        The logged time stamps [s], increasing within a trial; a trial's rows contiguous.
    sensed : ndarray of shape (N, 6)
        The sensed columns of each logged row.
    trial : ndarray of shape (N,)
        Each row's trial.
    rate : float
        The rate to resample to [Hz].

    Returns
    -------
    sensed : ndarray of shape (M, 6)
        The resampled rows, trial by trial.
    trial : ndarray of shape (M,)
        Their trials.
    index : ndarray of int, shape (N,)
        For each logged row, its resampled row (the last at or before its time).

    Examples
    --------
    >>> t = np.array([0.0, 0.01, 0.02, 0.03, 0.04])
    >>> X = np.c_[t * 100, np.zeros((5, 5))]          # x grows 1 per 10 ms
    >>> R, trials, index = resample(t, X, np.zeros(5), 50.0)
    >>> R[:, 0].tolist(), index.tolist()
    ([0.0, 2.0, 4.0], [0, 0, 1, 1, 2])
    """
    parts, trials, index = [], [], np.empty(len(trial), dtype=np.int64)
    offset = 0
    for a, b, t, grid in _grids(time, trial, rate):
        k = len(grid)
        parts.append(np.column_stack([np.interp(grid, t, sensed[a:b, j]) for j in range(sensed.shape[1])]))
        trials.append(np.full(k, trial[a], dtype=trial.dtype))
        index[a:b] = offset + np.minimum(np.floor(t * rate + 1e-9).astype(np.int64), k - 1)
        offset += k
    return np.vstack(parts), np.concatenate(trials), index


def log_rate(time: NDArray, trial: NDArray) -> float | None:
    """A log's own rate [Hz]: one over the median step between consecutive samples of a trial
    (None for a log with no such pair).

    Examples
    --------
    >>> log_rate(np.array([0.0, 0.02, 0.04, 0.0, 0.02]), np.array([0, 0, 0, 1, 1]))
    50.0
    """
    steps = np.diff(time)[trial[1:] == trial[:-1]]
    return float(1.0 / np.median(steps)) if len(steps) else None


def held_rows(time: NDArray, trial: NDArray, rate: float) -> NDArray[np.int64]:
    """For each row :func:`resample` gives, the logged row at or before its time: what holds
    there (a label, a phase), in the order of the resampled rows.

    Examples
    --------
    >>> t = np.array([0.0, 0.03, 0.05])
    >>> held_rows(t, np.zeros(3), 50.0).tolist()      # resampled at 0, 20 and 40 ms
    [0, 0, 1]
    """
    return np.concatenate([a + np.searchsorted(t, grid + 1e-9, side="right") - 1
                           for a, _, t, grid in _grids(time, trial, rate)])


def _grids(time: NDArray, trial: NDArray, rate: float):
    """Per stretch of a trial (its rows contiguous; a step over :data:`MAX_GAP` starts a new one):
    its first and end row, its times from its start and the uniform times ``k / rate`` up to its
    last."""
    if rate <= 0:
        raise ValueError(f"rate must be > 0 Hz, got {rate}")
    starts = np.flatnonzero(np.r_[True, (trial[1:] != trial[:-1]) | (np.diff(time) > MAX_GAP)])
    for a, b in zip(starts, np.r_[starts[1:], len(trial)]):
        t = time[a:b] - time[a]
        yield a, b, t, np.arange(int(np.floor(t[-1] * rate + 1e-9)) + 1) / rate
