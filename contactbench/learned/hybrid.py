"""Learned probabilities gated by the analytic candidates (the paper's companion idea: learn
where the analysis is ambiguous).

``mode="mask"``: the learned model's probabilities restricted to the analytic candidates
and renormalised. When there are no candidates the learned answer stands; when the learned
model puts no mass on any candidate (a state it never saw), the analytic prior over the
candidates decides — so a hybrid never answers outside a non-empty candidate set.
``mode="bits"``: the candidate bits (one per catalogue state) are appended to the sensed
columns as extra features of the learned model (the shared feature transform passes them
through).
Keywords such as ``episode=`` and ``eval_set=`` go to the learned model. A learned model
already fitted can be given as ``sklearn.frozen.FrozenEstimator(model)``: it is used as is
(``learned_`` is then the model itself), so that several hybrids share one fit.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from sklearn.base import BaseEstimator, ClassifierMixin, clone
from sklearn.frozen import FrozenEstimator
from sklearn.utils.multiclass import check_classification_targets
from sklearn.utils.validation import check_is_fitted

from contactbench.analytic.classifier import AnalyticClassifier
from contactbench.learned.streaming import stream
from contactbench.params import OneOf, check_params
from contactbench.schema import check_sensed, most_probable

__all__ = ["HybridClassifier", "HYBRID_MODES"]

HYBRID_MODES = ("mask", "bits")


class HybridClassifier(ClassifierMixin, BaseEstimator):
    """``learned``: a classifier with ``task`` set (its ``classes_`` the catalogue);
    ``analytic``: default ``AnalyticClassifier(learned.task)``."""

    _parameter_constraints = {"mode": OneOf(HYBRID_MODES)}

    def __init__(self, learned, analytic=None, *, mode: str = "mask"):
        self.learned = learned
        self.analytic = analytic
        self.mode = mode

    def _with_bits(self, X: NDArray) -> NDArray:
        return np.column_stack([X[:, :6], self.analytic_.candidates(X).astype(float)])

    def fit(self, X: ArrayLike, y: ArrayLike, **fit_params) -> "HybridClassifier":
        check_params(self)
        if getattr(self.learned, "task", None) is None:
            raise ValueError("the learned model needs task= so that its classes are the catalogue")
        X = check_sensed(X)
        check_classification_targets(y)
        analytic = self.analytic if self.analytic is not None else AnalyticClassifier(self.learned.task)
        self.analytic_ = clone(analytic).fit(X, y)
        if "eval_set" in fit_params and self.mode == "bits":
            ev = list(fit_params["eval_set"])
            ev[0] = self._with_bits(np.asarray(ev[0], dtype=float))
            fit_params = {**fit_params, "eval_set": tuple(ev)}
        inputs = self._with_bits(X) if self.mode == "bits" else X
        self.learned_ = clone(self.learned).fit(inputs, y, **fit_params)
        if isinstance(self.learned_, FrozenEstimator):
            self.learned_ = self.learned_.estimator
        if tuple(self.learned_.classes_) != tuple(self.analytic_.classes_):
            raise ValueError("the learned and analytic models must share the catalogue (the same task)")
        self.classes_ = self.analytic_.classes_
        return self

    @property
    def task(self):
        """The task of the catalogue (the analytic model's once fitted)."""
        return self.analytic_.task if hasattr(self, "analytic_") else getattr(self.learned, "task", None)

    def candidates(self, X: ArrayLike) -> NDArray[np.bool_]:
        """The analytic candidates ``(N, S)`` (what the gate uses)."""
        return self.analytic_.candidates(X)

    def predict_proba(self, X: ArrayLike, **predict_params) -> NDArray[np.float64]:
        check_is_fitted(self, "learned_")
        X = check_sensed(X)
        cand = self.analytic_.candidates(X)
        if self.mode == "bits":
            return self.learned_.predict_proba(np.column_stack([X[:, :6], cand.astype(float)]), **predict_params)
        return self._gate(self.learned_.predict_proba(X, **predict_params), cand, X)

    def _gate(self, p: NDArray, cand: NDArray, X: NDArray) -> NDArray[np.float64]:
        """The learned probabilities ``p`` restricted to the candidates (see the module docstring)."""
        q = p * cand
        mass = q.sum(axis=1)
        empty = ~cand.any(axis=1)
        blind = ~empty & (mass <= 0)          # candidates, but none the learned model believes in
        if blind.any():
            q[blind] = self.analytic_.predict_proba(X[blind])
            mass[blind] = q[blind].sum(axis=1)
        q[empty] = p[empty]
        mass[empty] = p[empty].sum(axis=1)
        return q / mass[:, None]

    def stream(self) -> "HybridStream":
        """An online hybrid: the learned model's stream gated sample by sample."""
        return HybridStream(self)

    def predict(self, X: ArrayLike, **predict_params) -> NDArray:
        p = self.predict_proba(X, **predict_params)
        return most_probable(self.classes_, p)


class HybridStream:
    """``update(x) -> (state, probabilities)`` per sample; ``reset()`` at a new episode."""

    def __init__(self, model: HybridClassifier):

        self.model = model
        self.inner = stream(model.learned_)

    def reset(self) -> None:
        self.inner.reset()

    def update(self, x: ArrayLike) -> tuple[str, NDArray[np.float64]]:
        x = np.asarray(x, dtype=float).reshape(1, -1)
        cand = self.model.analytic_.candidates(x)
        if self.model.mode == "bits":
            _, p = self.inner.update(np.r_[x[0, :6], cand[0].astype(float)])
        else:
            _, p = self.inner.update(x[0])
            p = self.model._gate(p[None, :], cand, x)[0]
        return most_probable(self.model.classes_, p), p
