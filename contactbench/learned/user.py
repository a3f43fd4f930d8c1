"""A user's own classifier in the comparison: named by its import path, ``package.module:Name``,
or by the name a package publishes it under in the entry-point group ``contactbench.methods``.

:class:`UserClassifier` puts any scikit-learn classifier beside the built-in methods. It gives
the classifier the inputs it asks for and answers over the task's catalogue:

* **inputs** (the classifier's attribute ``contactbench_inputs``, else ``"sensed"`` for a
  classifier whose constructor takes ``task`` — one written for this framework — and
  ``"features"`` for any other): ``"features"`` are the shared features of every learned method
  (:func:`~contactbench.learned.features.sensed_features`: ``x, y, cos phi, sin phi``, the unit
  generalized force and its log magnitude); ``"sensed"`` the six sensed columns as they are;
  ``"candidates"`` the shared features with the analytic candidate bits appended (one per
  catalogue state, :class:`~contactbench.analytic.AnalyticClassifier` of the task);
* **history** (the attribute ``contactbench_history = True``, or an ``episode`` parameter of
  its ``fit``): ``fit`` and ``predict_proba`` get ``episode=`` (rows of an episode contiguous,
  in time order), as the built-in history methods do;
* **classes**: the classifier learns the states it sees; its ``classes_`` are mapped onto the
  catalogue by name (a state it never saw gets probability 0), so ``predict_proba`` is
  ``(n, S)`` in the catalogue's order like every other method's. A label outside the
  catalogue is refused.

A hybrid over it (``hybrid:package.module:Name``) is a
:class:`~contactbench.learned.hybrid.HybridClassifier`: the analytic mask over its probabilities.
"""

from __future__ import annotations

import importlib
import inspect
from importlib.metadata import entry_points

import numpy as np
from numpy.typing import ArrayLike, NDArray
from sklearn.base import BaseEstimator, ClassifierMixin, clone
from sklearn.utils.validation import check_is_fitted

from contactbench.analytic.classifier import AnalyticClassifier
from contactbench.errors import ContactBenchError
from contactbench.learned.features import DEFAULT_LENGTH, sensed_features
from contactbench.params import OneOf, check_params
from contactbench.schema import check_sensed, most_probable
from contactbench.task import Task

__all__ = ["UserClassifier", "resolve_spec", "published_methods", "is_spec", "trusted_for", "ENTRY_POINT_GROUP", "INPUTS",
           "HYBRID_PREFIX"]

ENTRY_POINT_GROUP = "contactbench.methods"
INPUTS = ("features", "sensed", "candidates")
HYBRID_PREFIX = "hybrid:"


def published_methods() -> dict[str, object]:
    """The methods installed packages publish (entry-point group ``contactbench.methods``):
    name → entry point (loaded on use)."""
    return {ep.name: ep for ep in entry_points(group=ENTRY_POINT_GROUP)}


def is_spec(name: str) -> bool:
    """Whether ``name`` names a user's classifier: an import path (``package.module:Name``), a
    published name, or either behind ``hybrid:``."""
    name = name.removeprefix(HYBRID_PREFIX)
    return ":" in name or name in published_methods()


def resolve_spec(spec: str) -> object:
    """The class (or factory) a method spec names: ``package.module:Name`` imported, or a name
    published under the entry-point group loaded; one clear error otherwise.

    Parameters
    ----------
    spec : str
        ``package.module:Name``, ``package.module:Outer.Name`` or a published name (no
        ``hybrid:`` prefix).

    Returns
    -------
    object
        What the spec names: a class whose instances are scikit-learn classifiers, or a callable
        that returns one.

    Examples
    --------
    >>> resolve_spec("sklearn.neighbors:KNeighborsClassifier").__name__
    'KNeighborsClassifier'
    """
    published = published_methods()
    if ":" not in spec:
        if spec not in published:
            raise ContactBenchError(f"method {spec!r}: not a built-in method, a published one "
                                    f"({', '.join(sorted(published)) or 'none installed'}) or an import path "
                                    "package.module:Name")
        try:
            return published[spec].load()
        except Exception as exc:
            raise ContactBenchError(f"method {spec!r}: its entry point {published[spec].value!r} does not load: "
                                    f"{type(exc).__name__}: {exc}") from None
    module_name, _, attr = spec.partition(":")
    if not module_name or not attr:
        raise ContactBenchError(f"method {spec!r}: an import path is package.module:Name")
    try:
        target = importlib.import_module(module_name)
    except ImportError as exc:
        raise ContactBenchError(f"method {spec!r}: cannot import {module_name!r}: {exc}") from None
    for part in attr.split("."):
        if not hasattr(target, part):
            raise ContactBenchError(f"method {spec!r}: {module_name!r} has no {attr!r}")
        target = getattr(target, part)
    if not callable(target):
        raise ContactBenchError(f"method {spec!r}: {attr!r} is not a class or a function")
    return target


def _parameters(target) -> dict:
    try:
        return dict(inspect.signature(target).parameters)
    except (TypeError, ValueError):
        return {}


def build_user_estimator(target, task: Task, params: dict, seed: int):
    """An instance of ``target`` with ``params``, given ``task=`` and ``random_state=`` (the
    training seed) where its constructor takes them and ``params`` does not set them."""
    accepted = _parameters(target)
    kw = dict(params)
    if "task" in accepted and "task" not in kw:
        kw["task"] = task
    if "random_state" in accepted and "random_state" not in kw:
        kw["random_state"] = seed
    try:
        return target(**kw)
    except TypeError as exc:
        raise ContactBenchError(f"{getattr(target, '__name__', target)!r} cannot be built with {sorted(kw)}: "
                                f"{exc}") from None


def declared_inputs(estimator) -> str:
    """What the estimator asks for (see the module docstring)."""
    inputs = getattr(estimator, "contactbench_inputs", None)
    if inputs is None:
        inputs = "sensed" if "task" in _parameters(type(estimator)) else "features"
    if inputs not in INPUTS:
        raise ContactBenchError(f"{type(estimator).__name__}.contactbench_inputs = {inputs!r}: one of {INPUTS}")
    return inputs


def declares_history(estimator) -> bool:
    """Whether the estimator (or its class) uses each row's episode (see the module docstring)."""
    return bool(getattr(estimator, "contactbench_history", False)) or "episode" in _parameters(estimator.fit)


class UserClassifier(ClassifierMixin, BaseEstimator):
    """Any scikit-learn classifier over the sensed samples of a task, answering over its catalogue.

    Parameters
    ----------
    estimator : classifier
        A scikit-learn classifier (``fit``, ``predict_proba``, ``classes_``); cloned on fit.
    task : Task
        The task whose catalogue the answers are over.
    inputs : {"features", "sensed", "candidates"}, optional
        What the estimator is given (default: what it declares, see the module docstring).
    history : bool, optional
        Whether it gets ``episode=`` (default: what it declares).

    Examples
    --------
    >>> from sklearn.neighbors import KNeighborsClassifier
    >>> from contactbench.analytic.plotting import example_sample
    >>> task = Task.paper()
    >>> X = np.stack([example_sample(task, "E0")] * 4 + [example_sample(task, "E5")] * 4)
    >>> y = ["E0"] * 4 + ["E5"] * 4
    >>> model = UserClassifier(KNeighborsClassifier(n_neighbors=3), task).fit(X, y)
    >>> model.predict_proba(X).shape == (8, len(task.state_order)), list(model.predict(X[[0, -1]]))
    (True, ['E0', 'E5'])
    """

    _parameter_constraints = {"inputs": (None, OneOf(INPUTS)), "history": (None, OneOf((True, False)))}

    def __init__(self, estimator, task=None, inputs: str | None = None, history: bool | None = None):
        self.estimator = estimator
        self.task = task
        self.inputs = inputs
        self.history = history

    def _inputs(self, X: NDArray) -> NDArray[np.float64]:
        if self.inputs_ == "sensed":
            return X[:, :6]
        F = sensed_features(X[:, :6], DEFAULT_LENGTH)
        if self.inputs_ == "candidates":
            return np.column_stack([F, self.analytic_.candidates(X).astype(float)])
        return F

    def _kw(self, episode) -> dict:
        return {"episode": episode} if self.history_ else {}

    def fit(self, X: ArrayLike, y: ArrayLike, episode: ArrayLike | None = None) -> "UserClassifier":
        check_params(self)
        if self.task is None:
            raise ValueError("UserClassifier needs task= (the catalogue its answers are over)")
        task = Task.load(self.task)
        X = check_sensed(X)
        y = np.asarray(y, dtype=object)
        outside = sorted(set(y) - set(task.state_order))
        if outside:
            raise ValueError(f"labels outside the catalogue: {outside[:5]}")
        self.inputs_ = self.inputs if self.inputs is not None else declared_inputs(self.estimator)
        self.history_ = self.history if self.history is not None else declares_history(self.estimator)
        if self.inputs_ == "candidates":
            self.analytic_ = AnalyticClassifier(task).fit(X, y)
        self.estimator_ = clone(self.estimator)
        self.estimator_.fit(self._inputs(X), y.astype(str), **self._kw(episode))   # its return value not relied on
        self.classes_ = np.asarray(task.state_order, dtype=object)
        seen = [str(c) for c in self.estimator_.classes_]
        self.columns_ = np.array([task.state_order.index(c) for c in seen], dtype=np.int64)
        self.n_features_in_ = X.shape[1]
        return self

    def predict_proba(self, X: ArrayLike, episode: ArrayLike | None = None) -> NDArray[np.float64]:
        """Probabilities ``(n, S)`` over the catalogue (0 for the states the estimator never saw)."""
        check_is_fitted(self, "estimator_")
        X = check_sensed(X)
        p = np.asarray(self.estimator_.predict_proba(self._inputs(X), **self._kw(episode)), dtype=float)
        out = np.zeros((len(X), len(self.classes_)))
        out[:, self.columns_] = p
        total = out.sum(axis=1, keepdims=True)
        return np.divide(out, total, out=np.full_like(out, 1.0 / out.shape[1]), where=total > 0)

    def predict(self, X: ArrayLike, episode: ArrayLike | None = None) -> NDArray:
        return most_probable(self.classes_, self.predict_proba(X, episode))

    def stream(self):
        """The online form: one sample at a time (a history classifier's answer over the
        episode's rows so far, the batch numbers of a causal one)."""
        return UserStream(self)


class UserStream:
    """``update(x) -> (state, probabilities)`` per sample; ``reset()`` at a new episode."""

    def __init__(self, model: UserClassifier):
        check_is_fitted(model, "estimator_")
        self.model = model
        self.reset()

    def reset(self) -> None:
        self.rows: list[NDArray] = []

    def update(self, x: ArrayLike) -> tuple[object, NDArray[np.float64]]:
        x = np.asarray(x, dtype=float).reshape(-1)
        if self.model.history_:
            self.rows.append(x)
            X = np.stack(self.rows)
            p = self.model.predict_proba(X, episode=np.zeros(len(X), dtype=np.int64))[-1]
        else:
            p = self.model.predict_proba(x[None, :])[0]
        return most_probable(self.model.classes_, p), p


def trusted_for(name: str) -> tuple[str, ...]:
    """The modules whose types the model file of method ``name`` may hold: for a user's
    classifier, the module of the class its spec names (the user gave the spec: that is the
    user's word, never the file's); for a built-in method, none beyond the defaults.

    Parameters
    ----------
    name : str
        A method name or spec.

    Returns
    -------
    tuple of str
    """
    if not is_spec(name):
        return ()
    target = resolve_spec(name.removeprefix(HYBRID_PREFIX))
    return (getattr(target, "__module__", "") or "",)
