"""scikit-learn classifiers on the shared features: the SVM and gradient-boosted trees.

Both are pipelines ``SensedFeatures → (StandardScaler →) model`` behind the estimator
contract of :mod:`contactbench.learned.base` (``classes_`` over the catalogue).
``features=None`` skips the feature transform (raw columns; for generic checks).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.dummy import DummyClassifier
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.utils.validation import check_is_fitted, validate_data

from contactbench.learned.answers import row_answer
from contactbench.learned.base import CatalogueClassesMixin
from contactbench.learned.features import SensedFeatures
from contactbench.learned.forest import Forest
from contactbench.learned.svc import CalibratedRBF
from contactbench.params import InstanceOf, Number, OneOf, check_params

__all__ = ["SVMClassifier", "HGBClassifier", "TabularStream", "stratified_subsample", "svm_state", "SVM_MAX_TRAIN",
           "NYSTROEM_ABOVE"]

SVM_MAX_TRAIN = 5000      # rows: above this the exact SVC is trained on a stratified subsample
NYSTROEM_ABOVE = 200_000  # rows: above this, large="auto" switches to Nystroem + a linear model
MIN_CLASS_ROWS = 3        # training rows a class needs to take part (stratified folds inside the models)


def stratified_subsample(codes: NDArray[np.int64], n: int, seed: int, minimum: int = 1) -> NDArray[np.int64]:
    """Row indices of a subsample of size about ``n`` that keeps every class's share (and at
    least ``minimum`` rows of each class that has them).

    Not ``train_test_split(stratify=...)``: that allots a rare class its rounded share, which
    can be zero rows, and the calibration folds of the SVM need ``minimum`` rows of each class.
    """
    rng = np.random.default_rng(seed)
    out = []
    for c in np.unique(codes):
        rows = np.flatnonzero(codes == c)
        k = max(minimum, int(round(n * len(rows) / len(codes))))
        out.append(rng.choice(rows, min(k, len(rows)), replace=False))
    return np.sort(np.concatenate(out))


class _Tabular(CatalogueClassesMixin, ClassifierMixin, BaseEstimator):
    def _features(self):
        return [SensedFeatures()] if self.features == "sensed" else []

    def _fit_model(self, X: NDArray, codes: NDArray) -> None:
        if len(np.unique(codes)) == 1:
            self.model_ = DummyClassifier(strategy="prior").fit(X, codes)   # probability 1 for it
            return
        self.model_ = self._build(len(X))
        self.model_.fit(X, codes)

    def fit(self, X: ArrayLike, y: ArrayLike) -> "_Tabular":
        check_params(self)
        X, y = validate_data(self, self._sensed(X), y, dtype=np.float64)
        codes = self._set_classes(y)
        rows = self._rows(codes)
        self._fit_model(X[rows], codes[rows])
        return self

    def _rows(self, codes: NDArray) -> NDArray:
        return self._usable(codes)

    def _model_class_weight(self):
        """``class_weight`` for the inner model, whose labels are column indices of ``classes_``:
        None, ``"balanced"`` (the inverse of each state's training share) or label → weight."""
        if not isinstance(self.class_weight, dict):
            return self.class_weight
        index = {c: i for i, c in enumerate(self.classes_)}
        return {index[c]: float(w) for c, w in self.class_weight.items() if c in index}

    def _usable(self, codes: NDArray) -> NDArray:
        """Rows of the classes with at least ``MIN_CLASS_ROWS`` training rows: the stratified
        splits inside the models (calibration folds, early stopping) need them. The others stay
        in ``classes_`` with probability 0; their names are ``rare_classes_``."""
        counts = np.bincount(codes, minlength=len(self.classes_))
        rare = (counts > 0) & (counts < MIN_CLASS_ROWS)
        self.rare_classes_ = self.classes_[rare]
        return np.flatnonzero(~rare[codes]) if (~rare[codes]).any() else np.arange(len(codes))

    def predict_proba(self, X: ArrayLike) -> NDArray[np.float64]:
        check_is_fitted(self, "model_")
        X = validate_data(self, self._sensed(X), dtype=np.float64, reset=False)
        return self._full_proba(self.model_.predict_proba(X), np.asarray(self.model_.classes_, dtype=np.int64))

    def stream(self) -> "TabularStream":
        """The online form: each sample alone, as :meth:`predict_proba` gives it, without
        scikit-learn's per-call set-up (:class:`TabularStream`)."""
        check_is_fitted(self, "model_")
        return TabularStream(self)


class TabularStream:
    """``update(x) -> (state, probabilities)`` per sample of a fitted :class:`SVMClassifier` or
    :class:`HGBClassifier` (no history: ``reset()`` does nothing). On the features of
    :func:`~contactbench.learned.features.sensed_features`, a boosted model's trees are walked by
    :class:`~contactbench.learned.forest.Forest` and the calibrated exact SVM computed by
    :class:`~contactbench.learned.svc.CalibratedRBF` (the same numbers as ``predict_proba``); any
    other model (the Nystroem SVM, a single-class one), and a sample that is not finite (refused
    with the batch path's message), go through ``predict_proba``."""

    def __init__(self, model: _Tabular):
        from sklearn.calibration import CalibratedClassifierCV
        from sklearn.ensemble import HistGradientBoostingClassifier

        self.model = model
        steps = [s for _, s in model.model_.steps] if hasattr(model.model_, "steps") else [model.model_]
        features = [s for s in steps if isinstance(s, SensedFeatures)]
        scalers = [s for s in steps if isinstance(s, StandardScaler)]
        rest = [s for s in steps if not isinstance(s, (SensedFeatures, StandardScaler))]
        self._fast = self._length = self._seen = None
        if steps[:len(features)] == features and len(features) <= 1 and len(rest) == 1 and steps[-1] is rest[0]:
            if isinstance(rest[0], HistGradientBoostingClassifier) and not scalers:
                self._fast = Forest(rest[0])
            elif (isinstance(rest[0], CalibratedClassifierCV) and len(scalers) <= 1
                  and len(rest[0].calibrated_classifiers_) == 1):
                try:
                    self._fast = CalibratedRBF(scalers[0] if scalers else None, rest[0])
                except ValueError:      # another kernel or calibration: predict_proba per sample
                    self._fast = None
        if self._fast is not None:
            self._length = features[0].length_ if features else None
            self._seen = np.asarray(model.model_.classes_, dtype=np.int64)

    def reset(self) -> None:
        pass

    def update(self, x: ArrayLike) -> tuple[str, NDArray[np.float64]]:
        return row_answer(self.model, x, self._fast, self._length, self._seen)


def svm_state(model: "SVMClassifier") -> dict[str, NDArray] | None:
    """A fitted exact :class:`SVMClassifier` as plain arrays (what
    :class:`~contactbench.learned.answers.SVMAnswers` reads): its classes, feature length, the
    SVM's classes among them and its :class:`~contactbench.learned.svc.CalibratedRBF`; None for a
    model with no such form (the Nystroem SVM, a single-class one)."""
    online = TabularStream(model)
    if not isinstance(online._fast, CalibratedRBF):
        return None
    return {"kind": np.array("SVMClassifier"), "classes": np.array([str(c) for c in model.classes_]),
            "typed": np.array(model.task is not None), "seen": online._seen,
            "length": np.array(np.nan if online._length is None else float(online._length)),
            "n_features_in": np.array(int(model.n_features_in_)),
            **{f"rbf.{k}": v for k, v in online._fast.state().items()}}


class SVMClassifier(_Tabular):
    """RBF support-vector classifier with probabilities (Platt scaling on 3-fold decision values).

    Exact ``SVC`` grows faster than quadratically with the training rows, so above
    ``max_train`` rows ``large`` decides: ``"subsample"`` (a stratified subsample of
    ``max_train`` rows), ``"nystroem"`` (``Nystroem(n_components)`` + logistic regression on
    every row), or ``"auto"`` (subsample up to ``NYSTROEM_ABOVE`` rows, Nystroem beyond).
    The choice made is ``strategy_`` and the rows used ``n_train_``. ``class_weight``
    (None, ``"balanced"`` or a dict state → weight) weighs the states' errors in the SVM's
    fit; the Platt calibration that gives the probabilities is fitted on the unweighted labels.
    """

    _parameter_constraints = {"features": (None, OneOf(("sensed",))), "C": Number(low=0, open_low=True),
                              "gamma": (OneOf(("scale", "auto")), Number(low=0, open_low=True)),
                              "max_train": Number(low=MIN_CLASS_ROWS, integer=True),
                              "large": OneOf(("auto", "subsample", "nystroem")),
                              "n_components": Number(low=1, integer=True),
                              "class_weight": (None, InstanceOf(dict), OneOf(("balanced",)))}

    def __init__(self, task=None, *, features: str | None = "sensed", C: float = 10.0, gamma: str | float = "scale",
                 max_train: int = SVM_MAX_TRAIN, large: str = "auto", n_components: int = 500,
                 class_weight: str | dict | None = None, random_state: int = 0):
        self.task = task
        self.features = features
        self.C = C
        self.gamma = gamma
        self.max_train = max_train
        self.large = large
        self.n_components = n_components
        self.class_weight = class_weight
        self.random_state = random_state

    def _strategy(self, n: int) -> str:
        if n <= self.max_train:
            return "exact"
        if self.large == "auto":
            return "subsample" if n <= NYSTROEM_ABOVE else "nystroem"
        return self.large

    def _rows(self, codes: NDArray) -> NDArray:
        usable = self._usable(codes)
        self.strategy_ = self._strategy(len(usable))
        if self.strategy_ == "subsample":
            usable = usable[stratified_subsample(codes[usable], self.max_train, self.random_state, MIN_CLASS_ROWS)]
        self.n_train_ = len(usable)
        return usable

    def _build(self, n: int):
        from sklearn.svm import SVC

        if self.strategy_ == "nystroem":
            from sklearn.kernel_approximation import Nystroem
            from sklearn.linear_model import LogisticRegression

            return make_pipeline(*self._features(), StandardScaler(),
                                 Nystroem(gamma=None if self.gamma == "scale" else self.gamma,
                                          n_components=min(self.n_components, n), random_state=self.random_state),
                                 LogisticRegression(C=self.C, max_iter=1000, class_weight=self._model_class_weight()))
        from sklearn.calibration import CalibratedClassifierCV

        # Platt scaling fitted on cross-validated decision values, one SVC refitted on all rows
        # (scikit-learn 1.9 deprecates SVC(probability=True) for this)
        return make_pipeline(*self._features(), StandardScaler(),
                             CalibratedClassifierCV(SVC(C=self.C, gamma=self.gamma, class_weight=self._model_class_weight(),
                                                               random_state=self.random_state),
                                                    method="sigmoid", cv=MIN_CLASS_ROWS, ensemble=False))


class HGBClassifier(_Tabular):
    """``HistGradientBoostingClassifier`` on the shared features: a strong tabular baseline.

    ``class_weight`` as the SVM's. ``l2_regularization`` defaults to 1: without it the multiclass boosting diverged on our
    datasets (training accuracy 0.37 on 200 episodes, against 1.00 with it).
    """

    _parameter_constraints = {"features": (None, OneOf(("sensed",))), "max_iter": Number(low=1, integer=True),
                              "learning_rate": Number(low=0, open_low=True),
                              "max_leaf_nodes": Number(low=2, integer=True), "l2_regularization": Number(low=0),
                              "class_weight": (None, InstanceOf(dict), OneOf(("balanced",)))}

    def __init__(self, task=None, *, features: str | None = "sensed", max_iter: int = 200,
                 learning_rate: float = 0.1, max_leaf_nodes: int = 31, l2_regularization: float = 1.0,
                 early_stopping: str | bool = "auto", class_weight: str | dict | None = None, random_state: int = 0):
        self.task = task
        self.features = features
        self.max_iter = max_iter
        self.learning_rate = learning_rate
        self.max_leaf_nodes = max_leaf_nodes
        self.l2_regularization = l2_regularization
        self.early_stopping = early_stopping
        self.class_weight = class_weight
        self.random_state = random_state

    @property
    def n_iter_(self) -> int:
        """Boosting iterations run (1 for a single-class training set)."""
        check_is_fitted(self, "model_")
        return int(getattr(self.model_[-1], "n_iter_", 1)) if hasattr(self.model_, "steps") else 1

    def _build(self, n: int):
        from sklearn.ensemble import HistGradientBoostingClassifier

        return make_pipeline(*self._features(), HistGradientBoostingClassifier(
            max_iter=self.max_iter, learning_rate=self.learning_rate, max_leaf_nodes=self.max_leaf_nodes,
            l2_regularization=self.l2_regularization, early_stopping=self.early_stopping,
            class_weight=self._model_class_weight(), random_state=self.random_state))
