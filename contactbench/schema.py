"""The sensed-data schema every part shares: the six sensed columns, their checks, episodes.

A sample is ``[x, y, phi, fx, fy, tau]`` (DESIGN.md §2): the sensed gripper pose P_r in the
world [m, m, rad] and the sensed wrench of the environment on the peg in the gripper frame,
torque about P_r [N, N, N·m]. A batch is ``X (n_samples, 6)``; columns past the sixth are
a method's own (e.g. candidate bits). History methods take the episode of each row; an
episode's rows are contiguous and in time order.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from contactbench.errors import ContactBenchError

__all__ = ["SENSED", "SENSED_UNITS", "check_sensed", "episodes_of"]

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
