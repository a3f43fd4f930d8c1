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

import numpy as np
from numpy.typing import ArrayLike, NDArray
from sklearn.base import BaseEstimator, TransformerMixin
from sklearn.utils.validation import check_is_fitted, validate_data

from contactbench.learned.featuremap import DEFAULT_LENGTH, EPS, FEATURE_NAMES, row_features, sensed_features
from contactbench.params import Number, check_params
from contactbench.schema import check_sensed

__all__ = ["SensedFeatures", "sensed_features", "row_features", "FEATURE_NAMES", "DEFAULT_LENGTH", "EPS"]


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
