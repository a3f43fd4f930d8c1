"""A multilayer perceptron on the shared features (torch, CPU, seeded, early stopping)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.preprocessing import StandardScaler
from sklearn.utils.validation import check_is_fitted, validate_data

from contactbench.learned.answers import NetworkStream, RowInputs
from contactbench.learned.base import CatalogueClassesMixin
from contactbench.learned.features import SensedFeatures
from contactbench.learned.training import balanced_weights, holdout, seeded, train
from contactbench.params import InstanceOf, Number, OneOf, check_params
from contactbench.extras import require

__all__ = ["MLPClassifier", "MLPStream"]


def _mlp(n_in: int, hidden: tuple[int, ...], n_out: int):
    torch = require("torch")

    layers, width = [], n_in
    for h in hidden:
        layers += [torch.nn.Linear(width, h), torch.nn.ReLU()]
        width = h
    layers.append(torch.nn.Linear(width, n_out))
    return torch.nn.Sequential(*layers)


class _Neural(CatalogueClassesMixin, ClassifierMixin, BaseEstimator):
    """Shared parts of the torch classifiers: features, standardization, probabilities."""

    _parameter_constraints = {"features": (None, OneOf(("sensed",))), "epochs": Number(low=1, integer=True),
                              "batch_size": Number(low=1, integer=True), "lr": Number(low=0, open_low=True),
                              "weight_decay": Number(low=0), "patience": Number(low=1, integer=True),
                              "validation_fraction": Number(low=0, high=1),
                              "class_weight": (None, InstanceOf(dict), OneOf(("balanced",)))}

    def _transform(self, X: NDArray, fit: bool = False) -> NDArray:
        if fit:
            self.features_ = SensedFeatures().fit(X) if self.features == "sensed" else None
        F = self.features_.transform(X) if self.features_ is not None else np.asarray(X, float)
        if fit:
            self.scaler_ = StandardScaler().fit(F)   # a constant column keeps scale 1
        return self.scaler_.transform(F)

    def _val_codes(self, y_val) -> NDArray:
        index = {c: i for i, c in enumerate(self.classes_)}
        return np.array([index.get(v, -1) for v in y_val], dtype=np.int64)

    def _fit_network(self, build, inputs: NDArray, codes: NDArray, eval_set: tuple | None, eval_inputs) -> "_Neural":
        """Build the network (seeded: the initial weights too) and train it with early stopping
        on ``eval_set`` (``eval_inputs(X_val, eval_set)`` makes its inputs; rows whose label is
        not a class are dropped) or, without one, on a stratified holdout of the training rows."""
        if eval_set is not None:
            Xv = validate_data(self, eval_set[0], dtype=np.float64, reset=False)
            cv = self._val_codes(eval_set[1])
            keep = cv >= 0
            train_in, train_codes, val_in, val_codes = inputs, codes, eval_inputs(Xv, eval_set)[keep], cv[keep]
        else:
            tr, va = holdout(codes, self.validation_fraction, self.random_state)
            train_in, train_codes, val_in, val_codes = inputs[tr], codes[tr], inputs[va], codes[va]
        self.seen_ = np.isin(np.arange(len(self.classes_)), codes)
        seeded(self.random_state)
        self.module_ = build()
        self.history_ = train(self.module_, train_in, train_codes, val_in, val_codes, n_classes=len(self.classes_),
                              epochs=self.epochs, batch_size=self.batch_size, lr=self.lr,
                              weight_decay=self.weight_decay, patience=self.patience, seed=self.random_state,
                              class_weight=self._class_weights(train_codes))
        self.n_iter_ = self.history_["epochs_run"]
        return self

    def _class_weights(self, codes: NDArray) -> NDArray | None:
        """Per-class loss weights of ``class_weight``: None, ``"balanced"`` (the inverse of the
        training share, scikit-learn's rule) or a dict label → weight (others 1)."""
        if self.class_weight is None:
            return None
        if isinstance(self.class_weight, str):
            return balanced_weights(codes, len(self.classes_))
        return np.array([float(self.class_weight.get(c, 1.0)) for c in self.classes_])

    def _proba_from_logits(self, logits) -> NDArray[np.float64]:
        torch = require("torch")

        logits = logits.masked_fill(~torch.as_tensor(self.seen_), float("-inf"))  # unseen states: 0
        return torch.softmax(logits.double(), dim=1).numpy()   # float64: rows sum to 1 to 1e-15


class MLPClassifier(_Neural):
    """Fully connected network ``hidden`` (ReLU) over the shared, standardized features.

    ``fit(X, y, eval_set=(X_val, y_val))`` stops early on that set's loss; without it, on a
    stratified ``validation_fraction`` of the training rows. ``class_weight="balanced"``
    weighs each state's loss by the inverse of its training share (rare states such as the
    jams count as much as free space).
    """

    def __init__(self, task=None, *, features: str | None = "sensed", hidden: tuple[int, ...] = (128, 128),
                 epochs: int = 60, batch_size: int = 256, lr: float = 1e-3, weight_decay: float = 1e-4,
                 patience: int = 8, validation_fraction: float = 0.15, class_weight: str | None = None,
                 random_state: int = 0):
        self.task = task
        self.features = features
        self.hidden = hidden
        self.epochs = epochs
        self.batch_size = batch_size
        self.lr = lr
        self.weight_decay = weight_decay
        self.patience = patience
        self.validation_fraction = validation_fraction
        self.class_weight = class_weight
        self.random_state = random_state

    def fit(self, X: ArrayLike, y: ArrayLike, eval_set: tuple | None = None) -> "MLPClassifier":
        check_params(self)
        X, y = validate_data(self, self._sensed(X), y, dtype=np.float64)
        codes = self._set_classes(y)
        F = self._transform(X, fit=True)
        return self._fit_network(lambda: _mlp(F.shape[1], tuple(self.hidden), len(self.classes_)), F, codes,
                                 eval_set, lambda Xv, _: self._transform(Xv))

    def predict_proba(self, X: ArrayLike) -> NDArray[np.float64]:
        torch = require("torch")

        check_is_fitted(self, "module_")
        X = validate_data(self, self._sensed(X), dtype=np.float64, reset=False)
        with torch.no_grad():
            logits = self.module_(torch.as_tensor(self._transform(X), dtype=torch.float32))
        return self._proba_from_logits(logits)

    def stream(self) -> "MLPStream":
        """The online form: each sample alone, through the network's weights in numpy (a torch
        call per sample costs more than the network)."""
        check_is_fitted(self, "module_")
        return MLPStream(self)


def _row_inputs(model: _Neural) -> RowInputs:
    """One sample's network inputs of a fitted :class:`_Neural` (:class:`~contactbench.learned.answers.RowInputs`:
    its features and scaler as :meth:`_Neural._transform` computes them for a batch, and the masked
    softmax of :meth:`_Neural._proba_from_logits`; a torch call per sample costs more than a small
    network)."""
    return RowInputs(model.features_.length_ if model.features_ is not None else None, model.scaler_.mean_,
                     model.scaler_.scale_, model.seen_, model.n_features_in_)


class MLPStream(NetworkStream):
    """``update(x) -> (state, probabilities)`` per sample of a fitted :class:`MLPClassifier`:
    the features, the scaler and the layers (float32, as the network runs) in numpy, then the
    masked softmax in float64 as :meth:`MLPClassifier.predict_proba` does; the same
    probabilities to float32's precision (a test). A sample that is not finite goes through
    ``predict_proba``, which refuses it."""

    def __init__(self, model: MLPClassifier):
        torch = require("torch")

        layers = [(m.weight.detach().numpy().T.copy(), m.bias.detach().numpy().copy())
                  for m in model.module_ if isinstance(m, torch.nn.Linear)]
        super().__init__(model, layers, _row_inputs(model), model.predict_proba)
