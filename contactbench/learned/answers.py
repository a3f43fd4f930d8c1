"""Fitted learners answered from plain arrays: an MLP without torch or scikit-learn, the exact SVM
without scikit-learn, so that ``contactbench classify`` and ``stream`` of a short log wait on their
work, not on importing the libraries the model was trained with (docs/architecture.md §9).

A model saves its arrays beside its own file (``model.npz`` beside ``model.pt`` or
``model.skops``: plain arrays, read with ``allow_pickle=False``; :func:`load_answers` reads them
back by their ``kind``):

* :class:`NetworkAnswers`, of :func:`network_state` (an :class:`~contactbench.learned.mlp.MLPClassifier`):
  the same features (:mod:`~contactbench.learned.featuremap`), the same standardization, the layers
  in float32 as the network runs, the softmax in float64 with the states never seen in training
  at 0 — the same probabilities to float32's precision (a test holds them within 1e-5 of the torch
  model's). :class:`RowInputs` and :func:`forward` are the one-sample path the fitted model's own
  stream (:class:`~contactbench.learned.mlp.MLPStream`) runs too.
* :class:`SVMAnswers`, of :func:`~contactbench.learned.tabular.svm_state` (an exact
  :class:`~contactbench.learned.tabular.SVMClassifier`): the features, the scaler, the RBF kernel
  and the sigmoid calibrators as :class:`~contactbench.learned.svc.CalibratedRBF` computes them
  (scikit-learn's numbers to 1e-12).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from contactbench.learned.featuremap import row_features, sensed_features
from contactbench.learned.svc import CalibratedRBF
from contactbench.schema import most_probable

__all__ = ["NetworkAnswers", "NetworkStream", "SVMAnswers", "RowInputs", "forward", "network_state", "load_answers", "row_answer"]

KIND = "MLPClassifier"
SVM_KIND = "SVMClassifier"


def forward(layers: list[tuple[NDArray, NDArray]], z: NDArray[np.float32]) -> NDArray[np.float32]:
    """The logits of inputs ``z`` (``(d,)`` or ``(n, d)``, float32) through ``layers`` (``(W, b)``
    with ``W`` of shape ``(in, out)``), ReLU between them, none after the last."""
    for k, (W, b) in enumerate(layers):
        z = z @ W + b
        if k < len(layers) - 1:
            z = np.maximum(z, np.float32(0.0))
    return z


def _masked_softmax(logits: NDArray, unseen: NDArray[np.bool_]) -> NDArray[np.float64]:
    """Rows of probabilities of ``logits`` ``(n, S)`` in float64, the ``unseen`` states 0."""
    z = np.asarray(logits, dtype=np.float64).copy()
    z[..., unseen] = -np.inf
    e = np.exp(z - z.max(axis=-1, keepdims=True))
    return e / e.sum(axis=-1, keepdims=True)


class RowInputs:
    """One sample's network inputs: the features (``length`` [m], None: the raw columns) and the
    scaler (``mean``, ``scale``) of a fitted network, as its batch transform computes them, and its
    masked softmax. For a sample that is not finite, or of another width than ``n_features_in``,
    it gives ``None``: the caller sends that sample to the model's batch ``predict_proba``, which
    says what is wrong with it."""

    def __init__(self, length: float | None, mean: NDArray, scale: NDArray, seen: NDArray, n_features_in: int):
        self._length, self._mean, self._scale = length, mean, scale
        self._unseen = ~np.asarray(seen, dtype=bool)
        self._width = int(n_features_in)

    def __call__(self, x: ArrayLike) -> NDArray[np.float32] | None:
        """The standardized features ``(d,)`` of the sample ``x`` (6 sensed values), float32 as the
        network runs; ``None`` for a sample the batch path must judge."""
        x = np.asarray(x, dtype=np.float64).reshape(1, -1)
        if not np.isfinite(x).all() or x.shape[1] != self._width:
            return None
        f = row_features(x[0], self._length) if self._length is not None else x[0]
        return ((f - self._mean) / self._scale).astype(np.float32)

    def proba(self, logits: NDArray) -> NDArray[np.float64]:
        """``(S,)`` probabilities of one row of logits, unseen states 0, in float64."""
        return _masked_softmax(logits, self._unseen)


def network_state(model) -> dict[str, NDArray]:
    """A fitted :class:`~contactbench.learned.mlp.MLPClassifier` as plain arrays (what
    :class:`NetworkAnswers` reads): its layers, scaler, feature length, classes and seen states."""
    torch_layers = [m for m in model.module_ if hasattr(m, "weight")]
    state = {"kind": np.array(KIND), "classes": np.array([str(c) for c in model.classes_]),
             "typed": np.array(model.task is not None), "seen": np.asarray(model.seen_, dtype=bool),
             "mean": np.asarray(model.scaler_.mean_, dtype=np.float64),
             "scale": np.asarray(model.scaler_.scale_, dtype=np.float64),
             "length": np.array(np.nan if model.features_ is None else float(model.features_.length_)),
             "n_features_in": np.array(int(model.n_features_in_)), "layers": np.array(len(torch_layers))}
    for k, m in enumerate(torch_layers):
        state[f"W{k}"] = m.weight.detach().numpy().T.copy()
        state[f"b{k}"] = m.bias.detach().numpy().copy()
    return state


class NetworkAnswers:
    """A saved MLP's answers (see the module docstring): ``classes_``, ``predict_proba``,
    ``predict`` and ``stream``, as the fitted model gives them.

    Parameters
    ----------
    state : mapping of str to ndarray
        :func:`network_state`'s arrays (an ``np.load`` of the saved file).
    """

    def __init__(self, state):
        if str(state["kind"]) != KIND:
            raise ValueError(f"not a saved network's answers: kind {state['kind']!r}")
        self.classes_, self.n_features_in_, self._length = _common(state)
        self.seen_ = np.asarray(state["seen"], dtype=bool)
        self._mean, self._scale = np.asarray(state["mean"]), np.asarray(state["scale"])
        self._layers = [(np.asarray(state[f"W{k}"]), np.asarray(state[f"b{k}"])) for k in range(int(state["layers"]))]
        self._inputs = RowInputs(self._length, self._mean, self._scale, self.seen_, self.n_features_in_)

    def predict_proba(self, X: ArrayLike) -> NDArray[np.float64]:
        """``(n, S)`` probabilities of the sensed rows ``X`` ``(n, 6)`` [m, m, rad, N, N, N·m]."""
        F = _features(X, self.n_features_in_, self._length)
        z = ((F - self._mean) / self._scale).astype(np.float32)
        return _masked_softmax(forward(self._layers, z), ~self.seen_)

    def predict(self, X: ArrayLike) -> NDArray:
        """The most probable state of each row."""
        return most_probable(self.classes_, self.predict_proba(X))

    def stream(self) -> "NetworkStream":
        """The online form: one sample at a time."""
        return NetworkStream(self)


def _common(state) -> tuple[NDArray, int, float | None]:
    """A saved model's classes (object strings for a task's catalogue, as the estimator's), its
    input width and its feature length [m] (None: the raw columns)."""
    classes = np.array([str(c) for c in state["classes"]], dtype=object if bool(state["typed"]) else None)
    length = float(state["length"])
    return classes, int(state["n_features_in"]), None if np.isnan(length) else length


def _features(X: ArrayLike, width: int, length: float | None) -> NDArray[np.float64]:
    """The features of sensed rows ``X`` ``(n, width)``, refused (as the estimators refuse them)
    when they are not finite rows of that width."""
    X = np.asarray(X, dtype=np.float64)
    if X.ndim != 2 or X.shape[1] != width or not np.isfinite(X).all():
        raise ValueError(f"X must be finite rows of {width} sensed values, got shape {X.shape}"
                         + ("" if X.ndim != 2 or X.shape[1] != width else " with NaN or inf"))
    return sensed_features(X, length) if length is not None else X


class SVMAnswers:
    """A saved exact SVM's answers (see the module docstring): ``classes_``, ``predict_proba``,
    ``predict`` and ``stream``, as the fitted model gives them.

    Parameters
    ----------
    state : mapping of str to ndarray
        :func:`~contactbench.learned.tabular.svm_state`'s arrays.
    """

    def __init__(self, state):
        if str(state["kind"]) != SVM_KIND:
            raise ValueError(f"not a saved SVM's answers: kind {state['kind']!r}")
        self.classes_, self.n_features_in_, self._length = _common(state)
        self._seen = np.asarray(state["seen"], dtype=np.int64)       # the SVM's classes among classes_
        self._rbf = CalibratedRBF.from_state({k.removeprefix("rbf."): state[k] for k in state if k.startswith("rbf.")})

    def predict_proba(self, X: ArrayLike) -> NDArray[np.float64]:
        """``(n, S)`` probabilities of the sensed rows ``X`` ``(n, 6)`` [m, m, rad, N, N, N·m]."""
        F = _features(X, self.n_features_in_, self._length)
        out = np.zeros((len(F), len(self.classes_)))
        out[:, self._seen] = self._rbf.predict_proba_rows(F)
        return out

    def predict(self, X: ArrayLike) -> NDArray:
        """The most probable state of each row."""
        return most_probable(self.classes_, self.predict_proba(X))

    def stream(self) -> "SVMStream":
        """The online form: one sample at a time."""
        return SVMStream(self)


class SVMStream:
    """``update(x) -> (state, probabilities)`` per sample of an SVM's answers (stateless), as
    :class:`~contactbench.learned.tabular.TabularStream` gives them; a sample that is not finite
    goes through ``predict_proba``, which refuses it."""

    def __init__(self, answers: SVMAnswers):
        self.model = answers

    def reset(self) -> None:
        pass

    def update(self, x: ArrayLike) -> tuple[str, NDArray[np.float64]]:
        m = self.model
        return row_answer(m, x, m._rbf, m._length, m._seen)


def row_answer(model, x: ArrayLike, fast, length: int | None, seen: NDArray[np.int64]) -> tuple[str, NDArray[np.float64]]:
    """One sample's state and probabilities over ``model.classes_``: ``fast.predict_proba`` of its
    features (:func:`~contactbench.learned.featuremap.sensed_features` with ``length``, or the
    sample itself when None) scattered over the classes ``seen`` in training; ``model.predict_proba``
    where there is no ``fast`` path, or for a sample that is not finite or of another width (which
    it refuses with the batch path's message). The row path of every stateless stream
    (:class:`SVMStream`, :class:`~contactbench.learned.tabular.TabularStream`).

    Parameters
    ----------
    model
        Has ``classes_``, ``n_features_in_`` and ``predict_proba``.
    x : array-like of shape (n_features,)
        One sample.
    fast
        Has ``predict_proba(features) -> (len(seen),)``, or None.
    length : int or None
        The features' length scale [m].
    seen : ndarray of int
        The columns of ``model.classes_`` that ``fast`` answers.

    Returns
    -------
    (str, ndarray)
    """
    x = np.asarray(x, dtype=np.float64).reshape(1, -1)
    if fast is None or not np.isfinite(x).all() or x.shape[1] != model.n_features_in_:
        p = model.predict_proba(x)[0]
    else:
        f = sensed_features(x, length)[0] if length is not None else x[0]
        p = np.zeros(len(model.classes_))
        p[seen] = fast.predict_proba(f)
    return most_probable(model.classes_, p), p


def load_answers(path: str | Path) -> "NetworkAnswers | SVMAnswers":
    """The answers saved in ``path`` (``np.savez`` of a model's state: plain arrays only, nothing is
    unpickled), by the kind they hold."""
    with np.load(path, allow_pickle=False) as saved:
        state = {k: saved[k] for k in saved.files}
    kinds = {KIND: NetworkAnswers, SVM_KIND: SVMAnswers}
    kind = str(state.get("kind", ""))
    if kind not in kinds:
        raise ValueError(f"{path}: not a saved model's answers (kind {kind!r})")
    return kinds[kind](state)


class NetworkStream:
    """``update(x) -> (state, probabilities)`` per sample of a network's answers (stateless: each
    sample alone); a sample that is not finite goes through ``predict_proba``, which refuses it."""

    def __init__(self, answers: NetworkAnswers, layers: list | None = None, inputs: RowInputs | None = None,
                 batch=None):
        self.model = answers
        self._layers = answers._layers if layers is None else layers
        self._inputs = answers._inputs if inputs is None else inputs
        self._batch = batch or answers.predict_proba

    def reset(self) -> None:
        pass

    def update(self, x: ArrayLike) -> tuple[str, NDArray[np.float64]]:
        z = self._inputs(x)
        if z is None:
            p = self._batch(np.asarray(x, dtype=np.float64).reshape(1, -1))[0]
        else:
            p = self._inputs.proba(forward(self._layers, z))
        return most_probable(self.model.classes_, p), p
