"""Learned probabilities gated by the analytic candidates (the paper's companion idea: learn
where the analysis is ambiguous).

``mode="mask"``: the learned model's probabilities restricted to the analytic candidates
and renormalised. When there are no candidates the learned answer stands; when the learned
model puts no mass on any candidate (a state it never saw), the analytic prior over the
candidates decides — so a hybrid never answers outside a non-empty candidate set.
``mode="soft"``: a soft gate for a sensor the analytic bounds may not hold (an offset, a
drift): the learned probabilities outside the candidates are kept, down-weighted by
``epsilon`` (0 is the mask, 1 the learned model alone), so that an unsound candidate set bends
the answer instead of overruling it; ``epsilon="auto"`` chooses it from :data:`SOFT_EPSILONS` by
the worse of two accuracies on the validation rows (``eval_set``, else the training rows): as they
are, and with their wrench offset by :data:`SOFT_OFFSET_BOXES` sensor boxes on every axis (the
offset a deployed sensor may carry, under which the analytic set is unsound), so that the weight
is not chosen for clean data alone.
``mode="bits"``: the candidate bits (one per catalogue state) are appended to the sensed
columns as extra features of the learned model (the shared feature transform passes them
through).

The gate ``analytic`` is an :class:`~contactbench.analytic.AnalyticClassifier` by default; a
:class:`~contactbench.analytic.tare.TaredClassifier` (``analytic+tare``, ``analytic+online-tare``)
gates with the candidates of the tared samples, for a sensor with an offset or a drift: it needs
each row's ``episode=``, and the stream tares online as the tared classifier's own does.
Keywords such as ``episode=`` and ``eval_set=`` go to the learned model (``episode=`` where its
``fit``/``predict_proba`` take it) and ``episode=`` to a gate that tares. A learned model
already fitted can be given as ``sklearn.frozen.FrozenEstimator(model)``: it is used as is
(``learned_`` is then the model itself), so that several hybrids share one fit.
"""

from __future__ import annotations

import inspect

import numpy as np
from numpy.typing import ArrayLike, NDArray
from sklearn.base import BaseEstimator, ClassifierMixin, clone
from sklearn.frozen import FrozenEstimator
from sklearn.utils.multiclass import check_classification_targets
from sklearn.utils.validation import check_is_fitted

from contactbench.analytic.classifier import AnalyticClassifier
from contactbench.analytic.tare import TaredClassifier, TareStream
from contactbench.learned.streaming import stream
from contactbench.params import Number, OneOf, check_params
from contactbench.schema import check_sensed, most_probable
from contactbench.task import Task

__all__ = ["HybridClassifier", "HYBRID_MODES", "SOFT_EPSILONS", "takes_episode"]

HYBRID_MODES = ("mask", "bits", "soft")
# the soft gate's weights outside the candidates that epsilon="auto" chooses among (0 is the mask)
SOFT_EPSILONS = (0.0, 1e-3, 1e-2, 0.03, 0.1, 0.3, 1.0)
SOFT_OFFSET_BOXES = 2.0   # the sensor offset, in boxes, the soft gate's weight must also hold under


def takes_episode(function) -> bool:
    """Whether a fitted model's method takes each row's ``episode=`` (named, or among its ``**kwargs``)."""
    parameters = inspect.signature(function).parameters
    return "episode" in parameters or any(p.kind is p.VAR_KEYWORD for p in parameters.values())


class HybridClassifier(ClassifierMixin, BaseEstimator):
    """``learned``: a classifier with ``task`` set (its ``classes_`` the catalogue);
    ``analytic``: the gate, default ``AnalyticClassifier(learned.task)``; ``mode`` and
    ``epsilon``: see the module docstring."""

    _parameter_constraints = {"mode": OneOf(HYBRID_MODES),
                              "epsilon": (Number(low=0, high=1), OneOf(("auto",)))}

    def __init__(self, learned, analytic=None, *, mode: str = "mask", epsilon: float | str = "auto"):
        self.learned = learned
        self.analytic = analytic
        self.mode = mode
        self.epsilon = epsilon

    @property
    def mask_emissions(self) -> bool:
        """Whether a history filter over this hybrid may mask its emissions with :meth:`candidates`
        (the plain mask's): a soft or taring gate has already weighed them."""
        return self.mode == "mask" and not isinstance(self.analytic_, TaredClassifier)

    def _gate_inputs(self, X: NDArray, episode=None) -> tuple[NDArray, AnalyticClassifier]:
        """The samples the gate tests, and the analytic classifier that tests them (a taring
        gate's tared samples and its inner classifier)."""
        tared = isinstance(self.analytic_, TaredClassifier)
        return (self.analytic_.tared(X, episode) if tared else X), self._gate_classifier()

    def _gate_classifier(self) -> AnalyticClassifier:
        """The analytic classifier that tests the gate's samples (a taring gate's inner one)."""
        return self.analytic_.classifier_ if isinstance(self.analytic_, TaredClassifier) else self.analytic_

    def _with_bits(self, X: NDArray, episode=None) -> NDArray:
        Xg, gate = self._gate_inputs(X, episode)
        return np.column_stack([X[:, :6], gate.candidates(Xg).astype(float)])

    def _learned_kw(self, function, episode) -> dict:
        return {"episode": episode} if episode is not None and takes_episode(function) else {}

    def fit(self, X: ArrayLike, y: ArrayLike, **fit_params) -> "HybridClassifier":
        check_params(self)
        if getattr(self.learned, "task", None) is None:
            raise ValueError("the learned model needs task= so that its classes are the catalogue")
        X = check_sensed(X)
        check_classification_targets(y)
        episode = fit_params.pop("episode", None)
        analytic = self.analytic if self.analytic is not None else AnalyticClassifier(self.learned.task)
        analytic = clone(analytic)
        self.analytic_ = analytic.fit(X, y, **self._learned_kw(analytic.fit, episode))
        if "eval_set" in fit_params and self.mode == "bits":
            ev = list(fit_params["eval_set"])
            ev[0] = self._with_bits(np.asarray(ev[0], dtype=float), ev[2] if len(ev) > 2 else None)
            fit_params = {**fit_params, "eval_set": tuple(ev)}
        inputs = self._with_bits(X, episode) if self.mode == "bits" else X
        learned, eval_set = clone(self.learned), fit_params.get("eval_set")
        if "eval_set" in fit_params and not takes_episode(learned.fit):   # a learner without history: (X, y)
            fit_params = {**fit_params, "eval_set": tuple(fit_params["eval_set"])[:2]}
        self.learned_ = learned.fit(inputs, y, **fit_params, **self._learned_kw(learned.fit, episode))
        if isinstance(self.learned_, FrozenEstimator):
            self.learned_ = self.learned_.estimator
        if tuple(self.learned_.classes_) != tuple(self.analytic_.classes_):
            raise ValueError("the learned and analytic models must share the catalogue (the same task)")
        self.classes_ = self.analytic_.classes_
        if self.mode == "soft":
            self.epsilon_ = self._choose_epsilon(X, y, episode, eval_set)
        return self

    def _choose_epsilon(self, X, y, episode, eval_set) -> float:
        """``epsilon``, or for ``"auto"`` the weight of :data:`SOFT_EPSILONS` with the best
        accuracy on the validation rows (``eval_set``: ``(X, y)`` or ``(X, y, episode)``), else
        the training rows; the smallest among equals."""
        if self.epsilon != "auto":
            return float(self.epsilon)
        if eval_set is not None:
            X, y = np.asarray(eval_set[0], dtype=float), eval_set[1]
            episode = eval_set[2] if len(eval_set) > 2 else None
        y = np.asarray(y, dtype=object)
        b = Task.load(self.task).bounds          # the task as the analytic model holds it: a name, a file or a Task
        offset = SOFT_OFFSET_BOXES * np.array([b.sensor_force, b.sensor_force, b.sensor_torque])
        worst = np.full(len(SOFT_EPSILONS), np.inf)
        for rows in (X, np.c_[X[:, :3], X[:, 3:6] + offset, X[:, 6:]]):
            p = self.learned_.predict_proba(rows, **self._learned_kw(self.learned_.predict_proba, episode))
            Xg, gate = self._gate_inputs(rows, episode)
            cand = gate.candidates(Xg)
            worst = np.minimum(worst, [float(np.mean(most_probable(self.classes_, self._gate(p, cand, Xg, eps)) == y))
                                       for eps in SOFT_EPSILONS])
        return SOFT_EPSILONS[int(np.argmax(worst))]

    @property
    def task(self):
        """The task of the catalogue (the analytic model's once fitted)."""
        return self.analytic_.task if hasattr(self, "analytic_") else getattr(self.learned, "task", None)

    def candidates(self, X: ArrayLike, episode: ArrayLike | None = None) -> NDArray[np.bool_]:
        """The analytic candidates ``(N, S)`` the gate uses (a taring gate's of the tared samples)."""
        Xg, gate = self._gate_inputs(check_sensed(X), episode)
        return gate.candidates(Xg)

    def predict_proba(self, X: ArrayLike, **predict_params) -> NDArray[np.float64]:
        check_is_fitted(self, "learned_")
        X = check_sensed(X)
        episode = predict_params.pop("episode", None)
        Xg, gate = self._gate_inputs(X, episode)
        cand = gate.candidates(Xg)
        kw = {**predict_params, **self._learned_kw(self.learned_.predict_proba, episode)}
        if self.mode == "bits":
            return self.learned_.predict_proba(np.column_stack([X[:, :6], cand.astype(float)]), **kw)
        return self._gate(self.learned_.predict_proba(X, **kw), cand, Xg)

    def _gate(self, p: NDArray, cand: NDArray, Xg: NDArray, epsilon: float | None = None) -> NDArray[np.float64]:
        """The learned probabilities ``p`` gated by the candidates ``cand`` of the gate's samples
        ``Xg`` (see the module docstring)."""
        eps = (self.epsilon_ if epsilon is None else epsilon) if self.mode == "soft" else 0.0
        q = p * np.where(cand, 1.0, eps)
        mass = q.sum(axis=1)
        empty = ~cand.any(axis=1)
        blind = ~empty & (mass <= 0)          # candidates, but none the learned model believes in
        if blind.any():
            q[blind] = self._gate_classifier().predict_proba(Xg[blind])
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
        self.tare = TareStream(model.analytic_) if isinstance(model.analytic_, TaredClassifier) else None
        self.gate = model._gate_classifier()

    def reset(self) -> None:
        self.inner.reset()
        if self.tare is not None:
            self.tare.reset()

    def update(self, x: ArrayLike) -> tuple[str, NDArray[np.float64]]:
        x = np.asarray(x, dtype=float).reshape(1, -1)
        xg = x if self.tare is None else self.tare.tared(x[0])[None, :]
        cand = self.gate.candidates(xg)
        if self.model.mode == "bits":
            _, p = self.inner.update(np.r_[x[0, :6], cand[0].astype(float)])
        else:
            _, p = self.inner.update(x[0])
            p = self.model._gate(p[None, :], cand, xg)[0]
        return most_probable(self.model.classes_, p), p
