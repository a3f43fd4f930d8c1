"""A fitted, sigmoid-calibrated RBF support-vector classifier as arrays: one sample at a time, or
a batch.

On one row, scikit-learn's ``CalibratedClassifierCV(SVC).predict_proba`` spends most of its 5–8 ms
validating its input once per class (a calibrator each) and adding up the one-vs-one votes in a
Python loop over the pairs of classes. :class:`CalibratedRBF` computes the same numbers with a few
array operations: the RBF kernel against every support vector, each pair's decision value from
libsvm's coefficients, scikit-learn's one-vs-rest votes and confidences, each class's sigmoid and
the normalisation (a test compares them with scikit-learn's to 1e-12).

It reads the fitted model's ``_dual_coef_``, ``_intercept_``, ``_n_support`` and ``_gamma`` (libsvm's
own coefficients, private attributes), checked by that test. Its arrays (:meth:`CalibratedRBF.state`)
are all it needs: read back with :meth:`CalibratedRBF.from_state`, it answers without scikit-learn
or scipy (a served SVM, :mod:`~contactbench.learned.answers`), which this module does not import.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["CalibratedRBF"]

CHUNK = 128       # rows per block of a batch's kernel (a block holds rows x support vectors x features: 40 MB at 5,000)
_ARRAYS = ("mean", "scale", "support", "gamma", "coef", "intercept", "starts", "n_classes", "a", "b", "columns", "n_out")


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
    >>> again = CalibratedRBF.from_state(CalibratedRBF(None, cal).state())      # its arrays alone
    >>> bool(np.allclose(again.predict_proba_rows(X), cal.predict_proba(X), rtol=0, atol=1e-12))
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
        self._pairs()
        self.a = np.array([c.a_ for c in cc.calibrators], dtype=np.float64)
        self.b = np.array([c.b_ for c in cc.calibrators], dtype=np.float64)
        # the column each calibrator writes (one calibrator, of the second class, when binary):
        # the class's place among the calibrated classes, sorted (scikit-learn's LabelEncoder)
        columns = np.searchsorted(np.unique(cc.classes), svc.classes_)[:len(cc.calibrators)]
        self.columns = columns + (1 if len(cc.classes) == 2 else 0)
        self.n_out = len(cc.classes)

    def _pairs(self) -> None:
        """The pairs of classes in libsvm's order, and where each side's coefficients are."""
        i, j = np.triu_indices(self.n_classes, 1)
        self.pair_i, self.pair_j = i, j
        # class i's coefficients for the pair (i, j) are in row j - 1, class j's in row i
        self._row_i, self._row_j = j - 1, i

    def state(self) -> dict[str, np.ndarray]:
        """Its arrays (plain: ``np.savez`` writes them, ``allow_pickle=False`` reads them); a
        missing scaler part is an empty array."""
        return {k: np.asarray(np.empty(0) if getattr(self, k) is None else getattr(self, k)) for k in _ARRAYS}

    @classmethod
    def from_state(cls, state) -> "CalibratedRBF":
        """The classifier :meth:`state` gave."""
        self = cls.__new__(cls)
        for k in _ARRAYS:
            v = np.asarray(state[k])
            setattr(self, k, v if v.ndim else v.item())
        self.mean = None if self.mean.size == 0 else self.mean
        self.scale = None if self.scale.size == 0 else self.scale
        self.n_classes, self.n_out = int(self.n_classes), int(self.n_out)
        self.starts = self.starts.astype(np.intp)
        self._pairs()
        return self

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
        return self._calibrated(self.decision(x)[None, :])[0]

    def predict_proba_rows(self, X: NDArray[np.float64]) -> NDArray[np.float64]:
        """:meth:`predict_proba` of every unscaled row of ``X`` ``(n, d)``: ``(n, n_classes)``, the
        kernel in blocks of :data:`CHUNK` rows."""
        if self.mean is not None:
            X = X - self.mean
        if self.scale is not None:
            X = X / self.scale
        out = np.empty((len(X), self.n_out))
        K, P = self.n_classes, len(self.pair_i)
        on_i, on_j = np.zeros((P, K)), np.zeros((P, K))
        on_i[np.arange(P), self.pair_i] = on_j[np.arange(P), self.pair_j] = 1.0
        for a in range(0, len(X), CHUNK):
            x = X[a:a + CHUNK]
            d = self.support[None, :, :] - x[:, None, :]
            k = np.exp(-self.gamma * np.einsum("nij,nij->ni", d, d))                     # (n, n_SV)
            blocks = np.add.reduceat(self.coef[None] * k[:, None, :], self.starts, axis=2)  # (n, K - 1, K)
            dec = blocks[:, self._row_i, self.pair_i] + blocks[:, self._row_j, self.pair_j] + self.intercept
            if K == 2:
                dec = -dec
            else:     # the one-vs-rest transform, as decision() does one row
                votes = (dec >= 0) @ on_i + (dec < 0) @ on_j
                confidence = dec @ on_i - dec @ on_j
                dec = votes + confidence / (3 * (np.abs(confidence) + 1))
            out[a:a + CHUNK] = self._calibrated(dec)
        return out

    def _calibrated(self, predictions: NDArray[np.float64]) -> NDArray[np.float64]:
        """The sigmoid calibrators over decision rows ``(n, K)`` (``(n, 1)`` when binary), normalised."""
        proba = np.zeros((len(predictions), self.n_out))
        # scipy's expit, 1 / (1 + exp(-t)), in numpy: scipy's import would be most of a served SVM's start-up
        proba[:, self.columns] = 1.0 / (1.0 + np.exp(self.a * predictions + self.b))
        if self.n_out == 2:
            proba[:, 0] = 1.0 - proba[:, 1]
        else:
            total = proba.sum(axis=1, keepdims=True)
            proba = np.divide(proba, total, out=np.full_like(proba, 1.0 / self.n_out), where=total != 0)
        proba[(1.0 < proba) & (proba <= 1.0 + 1e-5)] = 1.0
        return proba
