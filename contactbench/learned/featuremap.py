"""The feature map every learned method shares, in numpy alone: what
:class:`~contactbench.learned.features.SensedFeatures` computes (see that module for what the
features mean), importable without scikit-learn so that a served network
(:mod:`~contactbench.learned.answers`) answers without it.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

__all__ = ["sensed_features", "row_features", "FEATURE_NAMES", "DEFAULT_LENGTH", "EPS"]

DEFAULT_LENGTH = 0.12   # m, the paper's peg length
EPS = 1e-3              # N, keeps the log finite at a zero wrench
FEATURE_NAMES = ("x", "y", "cos_phi", "sin_phi", "ufx", "ufy", "utau", "log_w")


def sensed_features(X: NDArray[np.float64], length: float) -> NDArray[np.float64]:
    """The features ``(N, 8 + extra)`` of sensed rows ``X`` ``(N, >= 6)`` [m, m, rad, N, N, N·m, ...]
    with the characteristic length ``length`` [m] (:mod:`~contactbench.learned.features`), unchecked:
    what :meth:`~contactbench.learned.features.SensedFeatures.transform` computes after validating its input, for callers that
    already hold a float array of one sample at a time."""
    w = np.stack([X[:, 3], X[:, 4], X[:, 5] / length], 1)
    size = np.linalg.norm(w, axis=1)
    unit = w / np.maximum(size, EPS)[:, None]
    base = np.column_stack([X[:, 0], X[:, 1], np.cos(X[:, 2]), np.sin(X[:, 2]), unit, np.log(size + EPS)])
    return np.column_stack([base, X[:, 6:]])


def row_features(x: NDArray[np.float64], length: float) -> NDArray[np.float64]:
    """:func:`sensed_features` of one sample, the same numbers to the bit (the same operations
    in the same order: the norm summed left to right as numpy sums three values, cos, sin and
    log through numpy), without the batch's array stacking, which cost a streamed row more than
    its network.

    Parameters
    ----------
    x : ndarray of shape (>= 6,)
        One sensed sample [m, m, rad, N, N, N·m, extra...].
    length : float
        The characteristic length [m].

    Returns
    -------
    ndarray of shape (8 + extra,)
    """
    v = x.tolist()
    w0, w1, w2 = v[3], v[4], v[5] / length
    size = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
    d = max(size, EPS)
    return np.array([v[0], v[1], float(np.cos(v[2])), float(np.sin(v[2])), w0 / d, w1 / d, w2 / d,
                     float(np.log(size + EPS)), *v[6:]])
