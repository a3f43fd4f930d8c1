"""The sensed-data schema every part shares: the six sensed columns, their checks, episodes.

A sample is ``[x, y, phi, fx, fy, tau]`` (docs/architecture.md §2): the sensed gripper pose P_r in the
world [m, m, rad] and the sensed wrench of the environment on the peg in the gripper frame,
torque about P_r [N, N, N·m]. A batch is ``X (n_samples, 6)``; columns past the sixth are
a method's own (e.g. candidate bits). History methods take the episode of each row; an
episode's rows are contiguous and in time order.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from contactbench.errors import ContactBenchError

__all__ = ["SENSED", "SENSED_UNITS", "check_sensed", "check_labels", "episodes_of", "warn_if_several_episodes",
           "EPISODE_JUMP", "most_probable"]

SENSED = ("x", "y", "phi", "fx", "fy", "tau")
SENSED_UNITS = ("m", "m", "rad", "N", "N", "N·m")


def check_sensed(X: ArrayLike, columns: int = len(SENSED), who: str = "X") -> NDArray[np.float64]:
    """``X`` as a float array ``(n_samples, >= columns)``, or a :class:`ContactBenchError`
    (a ``ValueError``) that names ``who`` and the problem.

    Parameters
    ----------
    X : array-like of shape (n_samples, >= columns) or (columns,)
        Sensed samples, columns in :data:`SENSED` order; a single sample is a batch of one.
    columns : int
        How many of the sensed columns are needed (3: the pose alone).
    who : str
        The argument's name in messages.

    Returns
    -------
    ndarray of shape (n_samples, n_columns), float64

    Examples
    --------
    >>> check_sensed([0.0, 0.1, -1.57, 0.0, 0.0, 0.0]).shape
    (1, 6)
    >>> check_sensed([[0.0, 0.1]])
    Traceback (most recent call last):
    ...
    contactbench.errors.ContactBenchError: X has n_features=2; it must have shape (n_samples, 6): the sensed columns ('x', 'y', 'phi', 'fx', 'fy', 'tau')
    """
    if isinstance(X, np.ndarray) and X.dtype == np.float64 and X.ndim in (1, 2):
        # the common case, checked without check_array's cost (single-sample latency)
        X2 = X[None, :] if X.ndim == 1 and X.shape[0] == columns else X
        if X2.ndim == 2 and len(X2) and X2.shape[1] >= columns and np.isfinite(X2).all():
            return X2
    from sklearn.utils import check_array   # scikit-learn's messages; imported late (start-up time)

    try:
        X = check_array(X, dtype=np.float64, ensure_all_finite=True, ensure_2d=False, input_name=who)
        if X.ndim == 1 and X.shape[0] == columns:
            X = X[None, :]
        X = check_array(X, dtype=np.float64, ensure_all_finite=True, input_name=who)
    except ValueError as exc:
        raise ContactBenchError(f"{who}: {exc}") from None
    if X.shape[1] < columns:
        raise ContactBenchError(f"{who} has n_features={X.shape[1]}; it must have shape (n_samples, {columns}): "
                                f"the sensed columns {SENSED[:columns]}")
    return X


def episodes_of(episode: ArrayLike | None, n: int) -> NDArray[np.int64]:
    """The episode of each of ``n`` rows as ``0, 1, ...`` in order of appearance.

    Parameters
    ----------
    episode : array-like of shape (n,) or None
        Any labels, one per row; ``None`` is one episode. Each episode's rows must be
        contiguous (one block per episode, in time order).
    n : int
        The number of rows.

    Returns
    -------
    ndarray of shape (n,), int64

    Examples
    --------
    >>> episodes_of([7, 7, 3, 3, 3], 5).tolist()
    [0, 0, 1, 1, 1]
    """
    if episode is None:
        return np.zeros(n, dtype=np.int64)
    e = np.asarray(episode)
    if e.shape != (n,):
        raise ContactBenchError(f"episode has shape {e.shape}, expected ({n},) (one episode per row)")
    change = np.flatnonzero(e[1:] != e[:-1]) + 1
    starts = np.r_[0, change]
    if len(np.unique(e[starts])) != len(starts):
        raise ContactBenchError("episode: the rows of each episode must be contiguous (sort by episode, then time)")
    return np.repeat(np.arange(len(starts)), np.diff(np.r_[starts, n]))


def check_labels(y: ArrayLike, states: Sequence[str]) -> NDArray[np.object_]:
    """Training labels checked against a catalogue: one rule for every classifier.

    Parameters
    ----------
    y : array_like of shape (N,)
        State names.
    states : sequence of str
        The catalogue (a task's ``state_order``).

    Returns
    -------
    ndarray of shape (N,), object
        ``y``.

    Raises
    ------
    ContactBenchError
        For a label that is not a state: ``other`` rows (and any other name) cannot be learned
        from; ``Dataset.X(split, trainable=True)`` and ``Dataset.y(split, trainable=True)`` give
        the rows that can.

    Examples
    --------
    >>> check_labels(["E0", "other"], ["E0", "E1"])
    Traceback (most recent call last):
    ...
    contactbench.errors.ContactBenchError: labels ['other'] are not states of the task's catalogue: drop those rows before training (a dataset's X(split, trainable=True) and y(split, trainable=True) keep only the rows a classifier can learn from)
    """
    y = np.asarray(y, dtype=object)
    known = set(states)
    unknown = sorted({str(v) for v in y.tolist() if v not in known})
    if unknown:
        raise ContactBenchError(f"labels {unknown[:5]} are not states of the task's catalogue: drop those rows before "
                                "training (a dataset's X(split, trainable=True) and y(split, trainable=True) keep "
                                "only the rows a classifier can learn from)")
    return y


EPISODE_JUMP = 0.01   # m: a sensed position jump between consecutive rows no motion makes (one sample is ~0.5 mm)


def warn_if_several_episodes(X: NDArray, episode: ArrayLike | None, who: str) -> None:
    """Warn when ``episode=None`` (one episode) is given rows that look like several: the
    sensed position jumps by more than ``EPISODE_JUMP`` between consecutive rows.

    Parameters
    ----------
    X : ndarray of shape (N, >=2)
        Sensed samples (their first two columns: the position [m]).
    episode : array_like or None
        What the caller passed; only ``None`` is checked.
    who : str
        The method, for the message.
    """
    if episode is not None or len(X) < 2:
        return
    jumps = np.flatnonzero(np.hypot(*(X[1:, :2] - X[:-1, :2]).T) > EPISODE_JUMP)
    if len(jumps):
        import warnings

        warnings.warn(f"{who}: episode=None treats all {len(X)} rows as one episode, but the sensed position jumps "
                      f"by more than {EPISODE_JUMP * 1e3:.0f} mm between {len(jumps)} pairs of consecutive rows "
                      f"(first after row {jumps[0]}): pass episode= so that history does not run across episodes",
                      UserWarning, stacklevel=3)


def most_probable(classes: ArrayLike, proba: ArrayLike):
    """The class each row of ``proba`` gives the highest probability: every classifier's
    ``predict`` from its ``predict_proba``, and every stream's answer, in one rule (ties: the
    first class in ``classes`` order, as :func:`numpy.argmax`).

    Parameters
    ----------
    classes : array-like of shape (S,)
        The classes of the probabilities' columns (a fitted model's ``classes_``).
    proba : array-like of shape (n, S) or (S,)
        Probabilities of rows, or of one sample.

    Returns
    -------
    ndarray of shape (n,), or the class of the one sample

    Examples
    --------
    >>> most_probable(np.array(["E0", "E1", "E2"]), [[0.2, 0.5, 0.3], [0.4, 0.4, 0.2]]).tolist()
    ['E1', 'E0']
    >>> str(most_probable(np.array(["E0", "E1"]), [0.1, 0.9]))
    'E1'
    """
    return np.asarray(classes)[np.argmax(np.asarray(proba), axis=-1)]
