"""The feature transform every learned method shares (scikit-learn transformer).

From the six sensed columns ``[x, y, phi, fx, fy, tau]`` it makes eight features:

* the position ``x, y`` [m] and the orientation as ``cos phi, sin phi`` (no wrap-around);
* the wrench as a **unit generalized force** ``(fx, fy, tau / L) / |w|`` with
  ``|w| = sqrt(fx² + fy² + (tau / L)²)`` and ``L`` a characteristic length [m] (default: the
  task's peg length, 0.12 m for the paper's), since only the wrench's direction tells the
  contact (the paper's §4); and its size as ``log(|w| + eps)`` [log N], which separates free
  space (sensor noise only) from contact.

Columns past the sixth (e.g. the analytic candidate bits of a hybrid) pass through unchanged.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray
from sklearn.base import BaseEstimator, TransformerMixin
from sklearn.utils.validation import check_is_fitted, validate_data

from contactbench.params import Number, check_params
from contactbench.schema import check_sensed

__all__ = ["SensedFeatures", "sensed_features", "row_features", "FEATURE_NAMES", "DEFAULT_LENGTH", "EPS"]

DEFAULT_LENGTH = 0.12   # m, the paper's peg length
EPS = 1e-3              # N, keeps the log finite at a zero wrench
FEATURE_NAMES = ("x", "y", "cos_phi", "sin_phi", "ufx", "ufy", "utau", "log_w")


def _warn_if_not_si(X: NDArray) -> None:
    """Warn when the sensed columns look standardized (every column with mean ~0 and standard
    deviation ~1): the features take cos/sin of phi [rad] and the wrench's norm [N], which a
    scaler in front (``make_pipeline(StandardScaler(), ...)``) silently breaks. Positions in
    metres vary by centimetres, so SI data never looks like this."""
    if len(X) < 20:
        return
    mean, std = X[:, :6].mean(axis=0), X[:, :6].std(axis=0)
    if np.all(np.abs(mean) < 0.1) and np.all((std > 0.8) & (std < 1.25)):
        import warnings

        warnings.warn("the sensed columns look standardized (mean 0, standard deviation 1): the features expect SI "
                      "units [m, m, rad, N, N, N·m]; drop the scaler in front (the models scale their own features)",
                      UserWarning, stacklevel=3)


def sensed_features(X: NDArray[np.float64], length: float) -> NDArray[np.float64]:
    """The features ``(N, 8 + extra)`` of sensed rows ``X`` ``(N, >= 6)`` [m, m, rad, N, N, N·m, ...]
    with the characteristic length ``length`` [m] (see the module docstring), unchecked: what
    :meth:`SensedFeatures.transform` computes after validating its input, for callers that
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


class SensedFeatures(TransformerMixin, BaseEstimator):
    """``length`` [m]: the characteristic length that scales the torque (None: 0.12 m)."""

    _parameter_constraints = {"length": (None, Number(low=0, open_low=True))}

    def __init__(self, length: float | None = None):
        self.length = length

    def fit(self, X: ArrayLike, y=None) -> "SensedFeatures":
        X = validate_data(self, check_sensed(X), dtype=np.float64)
        _warn_if_not_si(X)
        if X.shape[1] < 6:
            raise ValueError(f"X has n_features={X.shape[1]}; the features need the 6 sensed columns "
                             "[x, y, phi, fx, fy, tau]")
        check_params(self)
        self.length_ = float(self.length or DEFAULT_LENGTH)
        return self

    def transform(self, X: ArrayLike) -> NDArray[np.float64]:
        check_is_fitted(self)
        X = validate_data(self, check_sensed(X), dtype=np.float64, reset=False)
        return sensed_features(X, self.length_)

    def get_feature_names_out(self, input_features=None):
        extra = [f"extra_{i}" for i in range(self.n_features_in_ - 6)]
        return np.array(list(FEATURE_NAMES) + extra, dtype=object)
