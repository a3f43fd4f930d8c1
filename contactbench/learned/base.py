"""What every learned classifier shares: the classes over the catalogue, probabilities
spread over them, and the checks of its inputs.

With ``task`` given (a :class:`~contactbench.Task`, a task file or a built-in name),
``classes_`` is the task's catalogue in catalogue order, states unseen in training included
(their probability is zero), and a label outside the catalogue is refused. With
``task=None`` the classes are the sorted labels seen in training (scikit-learn's usual
behaviour; what its generic estimator checks exercise).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from sklearn.utils.multiclass import check_classification_targets

from contactbench.schema import check_labels, check_sensed, most_probable
from contactbench.task import Task

__all__ = ["CatalogueClassesMixin"]


class CatalogueClassesMixin:
    """Mixin for classifiers with a ``task`` parameter (see the module docstring)."""

    def _sensed(self, X: ArrayLike) -> ArrayLike:
        """``X`` checked as sensed samples (NaN, inf, shape: one message naming ``X``, the
        analytic classifier's) when the model reads the sensed columns; as given otherwise."""
        return check_sensed(X) if getattr(self, "features", None) == "sensed" else X

    def _set_classes(self, y: ArrayLike) -> NDArray[np.int64]:
        """Set ``classes_`` and return the label of each row as a column index of it."""
        check_classification_targets(y)
        y = np.asarray(y)
        if self.task is None:
            self.classes_, codes = np.unique(y, return_inverse=True)
            return codes.ravel()
        states = Task.load(self.task).state_order
        self.classes_ = np.array(states, dtype=object)
        index = {s: i for i, s in enumerate(states)}
        check_labels(y, states)
        return np.array([index[v] for v in y], dtype=np.int64)

    def _full_proba(self, proba: NDArray, seen: NDArray[np.int64]) -> NDArray[np.float64]:
        """Probabilities ``(n, len(seen))`` over the seen class indices, spread over ``classes_``."""
        out = np.zeros((len(proba), len(self.classes_)))
        out[:, seen] = proba
        return out

    def predict(self, X: ArrayLike, **kwargs) -> NDArray:
        proba = self.predict_proba(X, **kwargs)
        return most_probable(self.classes_, proba)
