"""A fitted, sigmoid-calibrated RBF support-vector classifier as arrays: one sample at a time.

On one row, scikit-learn's ``CalibratedClassifierCV(SVC).predict_proba`` spends most of its 5–8 ms
validating its input once per class (a calibrator each) and adding up the one-vs-one votes in a
Python loop over the pairs of classes. :class:`CalibratedRBF` computes the same numbers with a few
array operations: the RBF kernel against every support vector, each pair's decision value from
libsvm's coefficients, scikit-learn's one-vs-rest votes and confidences, each class's sigmoid and
the normalisation (a test compares them with scikit-learn's to 1e-12).

It reads the fitted model's ``_dual_coef_``, ``_intercept_``, ``_n_support`` and ``_gamma`` (libsvm's
own coefficients, private attributes), checked by that test.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.special import expit
from sklearn.preprocessing import LabelEncoder

__all__ = ["CalibratedRBF"]


class CalibratedRBF:
    """The scaler, the RBF ``SVC`` and the sigmoid calibrators of a fitted
    ``CalibratedClassifierCV(SVC(kernel="rbf"), method="sigmoid", ensemble=False)``.

    Parameters
    ----------
    scaler : sklearn.preprocessing.StandardScaler or None
        Fitted, in front of the classifier (None: none).
    calibrated : sklearn.calibration.CalibratedClassifierCV
        Fitted with ``ensemble=False`` (one SVC on every row) and ``method="sigmoid"``.

    Examples
    --------
    >>> from sklearn.calibration import CalibratedClassifierCV
    >>> from sklearn.svm import SVC
    >>> X = np.random.default_rng(0).normal(size=(90, 2)); y = (X[:, 0] > 0).astype(int) + (X[:, 1] > 0)
    >>> cal = CalibratedClassifierCV(SVC(), method="sigmoid", cv=3, ensemble=False).fit(X, y)
    >>> bool(np.allclose(CalibratedRBF(None, cal).predict_proba(X[0]), cal.predict_proba(X[:1])[0], rtol=0, atol=1e-12))
    True
    """

    def __init__(self, scaler, calibrated):
        (cc,) = calibrated.calibrated_classifiers_
        svc = cc.estimator
        if cc.method != "sigmoid" or svc.kernel != "rbf" or svc._sparse or svc.decision_function_shape != "ovr":
            raise ValueError("CalibratedRBF holds a dense RBF SVC with one-vs-rest decisions and sigmoid calibration")
        self.mean = None if scaler is None or scaler.mean_ is None else np.asarray(scaler.mean_, dtype=np.float64)
        self.scale = None if scaler is None or scaler.scale_ is None else np.asarray(scaler.scale_, dtype=np.float64)
        self.support = np.asarray(svc.support_vectors_, dtype=np.float64)      # (n_SV, d), grouped by class
        self.gamma = float(svc._gamma)
        self.coef = np.asarray(svc._dual_coef_, dtype=np.float64)              # (K - 1, n_SV), libsvm's sign
        self.intercept = np.asarray(svc._intercept_, dtype=np.float64)         # (K (K - 1) / 2,)
        n_support = np.asarray(svc._n_support, dtype=np.intp)
        self.starts = np.concatenate([[0], np.cumsum(n_support)[:-1]]).astype(np.intp)
        self.n_classes = len(svc.classes_)
        i, j = np.triu_indices(self.n_classes, 1)                              # libsvm's order of the pairs
        self.pair_i, self.pair_j = i, j
        # class i's coefficients for the pair (i, j) are in row j - 1, class j's in row i
        self._row_i, self._row_j = j - 1, i
        self.a = np.array([c.a_ for c in cc.calibrators], dtype=np.float64)
        self.b = np.array([c.b_ for c in cc.calibrators], dtype=np.float64)
        # the column each calibrator writes (one calibrator, of the second class, when binary)
        columns = LabelEncoder().fit(cc.classes).transform(svc.classes_)[:len(cc.calibrators)]
        self.columns = columns + (1 if len(cc.classes) == 2 else 0)
        self.n_out = len(cc.classes)

    def decision(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """``SVC.decision_function`` of one sample ``x`` ``(d,)`` (scaled): ``(K,)``, or ``(1,)`` when binary."""
        d = self.support - x
        k = np.exp(-self.gamma * np.einsum("ij,ij->i", d, d))
        blocks = np.add.reduceat(self.coef * k, self.starts, axis=1) if len(k) else np.zeros((self.n_classes - 1,
                                                                                                self.n_classes))
        dec = blocks[self._row_i, self.pair_i] + blocks[self._row_j, self.pair_j] + self.intercept
        if self.n_classes == 2:
            return -dec
        # scikit-learn's one-vs-rest transform of the pairs: votes, and confidences to break their ties
        K = self.n_classes
        votes = np.bincount(self.pair_i, weights=dec >= 0, minlength=K) + np.bincount(self.pair_j, weights=dec < 0,
                                                                                       minlength=K)
        confidence = np.bincount(self.pair_i, weights=dec, minlength=K) - np.bincount(self.pair_j, weights=dec, minlength=K)
        return votes + confidence / (3 * (np.abs(confidence) + 1))

    def predict_proba(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """The calibrated probabilities ``(n_classes,)`` of one unscaled sample ``x`` ``(d,)``."""
        if self.mean is not None:
            x = x - self.mean
        if self.scale is not None:
            x = x / self.scale
        predictions = self.decision(x)
        proba = np.zeros(self.n_out)
        proba[self.columns] = expit(-(self.a * predictions + self.b))
        if self.n_out == 2:
            proba[0] = 1.0 - proba[1]
        else:
            total = proba.sum()
            proba = proba / total if total != 0 else np.full(self.n_out, 1.0 / self.n_out)
        proba[(1.0 < proba) & (proba <= 1.0 + 1e-5)] = 1.0
        return proba
