"""A fitted classifier of one task used on another: its probabilities over the other catalogue.

States are matched by name (contact formations are named by their features, so two tasks whose
bodies name their vertices and edges alike share the names of their states). A state of the
training catalogue that the new task lacks loses its probability, and the rest is renormalised;
a state the training task lacks gets none. When the model puts all its mass on states the new
task lacks, the row's probabilities are uniform over the new catalogue (the model has no
answer there).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.utils.validation import check_is_fitted

from contactbench.learned.hybrid import takes_episode
from contactbench.schema import most_probable
from contactbench.task import Task

__all__ = ["OnTask"]


class OnTask(ClassifierMixin, BaseEstimator):
    """``estimator`` (fitted, its ``classes_`` state names) answering over ``task``'s catalogue.

    ``fit`` does nothing (the model is used as trained); ``predict_proba(X, **kw)`` passes
    ``episode=`` and the like on. ``lost_`` names the training states the new task lacks.

    Parameters
    ----------
    estimator : classifier
        Fitted, with ``classes_`` the state names of its training task.
    task : Task, str or Path
        The task it is used on.

    Examples
    --------
    >>> from sklearn.dummy import DummyClassifier
    >>> import numpy as np
    >>> m = DummyClassifier(strategy="prior").fit(np.zeros((4, 6)), ["E0", "E0", "E1", "gone"])
    >>> on = OnTask(m, "paper").fit(None, None)
    >>> p = on.predict_proba(np.zeros((1, 6)))
    >>> round(float(p[0, list(on.classes_).index("E0")]), 3), list(on.lost_)
    (0.667, ['gone'])
    >>> bool((on.predict_proba(np.zeros((1, 6)), episode=[0]) == p).all())   # episodes it cannot take: not passed
    True
    """

    def __init__(self, estimator, task):
        self.estimator = estimator
        self.task = task

    def fit(self, X=None, y=None, **fit_params) -> "OnTask":
        check_is_fitted(self.estimator)
        names = Task.load(self.task).state_order
        self.classes_ = np.array(names, dtype=object)
        index = {s: i for i, s in enumerate(names)}
        source = [str(c) for c in self.estimator.classes_]
        self.columns_ = np.array([index.get(c, -1) for c in source], dtype=np.int64)
        self.lost_ = np.array([c for c, j in zip(source, self.columns_) if j < 0], dtype=object)
        return self

    def __sklearn_is_fitted__(self) -> bool:
        return hasattr(self, "columns_")

    def predict_proba(self, X: ArrayLike, **predict_params) -> NDArray[np.float64]:
        if not hasattr(self, "columns_"):
            self.fit()
        # the episodes go on only to an estimator that takes them: a wrapper takes every keyword, so
        # that a hybrid gives it the episodes its gate was given (a tared gate routes them)
        if "episode" in predict_params and not takes_episode(self.estimator.predict_proba):
            predict_params = {k: v for k, v in predict_params.items() if k != "episode"}
        p = np.asarray(self.estimator.predict_proba(X, **predict_params), dtype=np.float64)
        out = np.zeros((len(p), len(self.classes_)))
        kept = self.columns_ >= 0
        out[:, self.columns_[kept]] = p[:, kept]
        mass = out.sum(axis=1)
        none = mass <= 0
        out[none] = 1.0 / len(self.classes_)
        mass[none] = 1.0
        return out / mass[:, None]

    def predict(self, X: ArrayLike, **predict_params) -> NDArray:
        return most_probable(self.classes_, self.predict_proba(X, **predict_params))
