"""A fitted gradient-boosted model's trees as flat arrays: one sample's probabilities at a time.

scikit-learn's ``HistGradientBoostingClassifier.predict_proba`` is made for batches: on one row it
validates the input and runs each tree (iterations × classes of them, 9,000 for 200 iterations over
45 states) in a call of its own with an OpenMP region, about 35 ms a row — a 1 kHz sensor gives
1 ms. :class:`Forest` holds every tree's nodes in one set of arrays and walks them all at once, a
level at a time, then adds each class's leaf values in scikit-learn's order (its baseline, then
the iterations one after another), so the raw predictions, and the probabilities its loss makes of
them, are the same numbers (a test compares them bit for bit).

It reads the fitted model's ``_predictors``, ``_baseline_prediction`` and ``_loss``: private
attributes, checked by that test against every scikit-learn the constraints allow.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["Forest"]


class Forest:
    """The trees of a fitted ``HistGradientBoostingClassifier`` ``hgb`` (numerical features only).

    Parameters
    ----------
    hgb : sklearn.ensemble.HistGradientBoostingClassifier
        Fitted, without categorical features.

    Examples
    --------
    >>> from sklearn.ensemble import HistGradientBoostingClassifier
    >>> X = np.random.default_rng(0).normal(size=(60, 3)); y = (X[:, 0] > 0).astype(int) + (X[:, 1] > 0)
    >>> hgb = HistGradientBoostingClassifier(max_iter=5).fit(X, y)
    >>> bool(np.array_equal(Forest(hgb).predict_proba(X[0]), hgb.predict_proba(X[:1])[0]))
    True
    """

    def __init__(self, hgb):
        if getattr(hgb, "is_categorical_", None) is not None and np.any(hgb.is_categorical_):
            raise ValueError("Forest walks numerical splits only; this model has categorical features")
        trees = [tree.nodes for iteration in hgb._predictors for tree in iteration]     # iteration-major
        self.n_classes = int(hgb.n_trees_per_iteration_)
        self.n_iterations = len(hgb._predictors)
        sizes = np.array([len(t) for t in trees])
        self.roots = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.intp)       # (T,)
        nodes = np.concatenate(trees)
        offset = np.repeat(self.roots, sizes)
        leaf = nodes["is_leaf"].astype(bool)
        here = np.arange(len(nodes))
        # a leaf points to itself both ways, so the walk needs no test of where it is; column 0 the
        # left child, 1 the right
        self.children = np.stack([np.where(leaf, here, nodes["left"].astype(np.intp) + offset),
                                  np.where(leaf, here, nodes["right"].astype(np.intp) + offset)], 1)
        self.feature = np.where(leaf, 0, nodes["feature_idx"]).astype(np.intp)
        self.threshold = nodes["num_threshold"].astype(np.float64)
        self.missing_left = nodes["missing_go_to_left"].astype(bool)
        self.value = nodes["value"].astype(np.float64)
        self.leaf = leaf
        self.baseline = np.asarray(hgb._baseline_prediction, dtype=np.float64).reshape(1, -1)   # (1, K)
        self._loss = hgb._loss

    def raw(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """The raw predictions ``(K,)`` of one sample ``x`` ``(n_features,)`` (K classes; 1 when binary)."""
        node = self.roots.copy()
        missing = bool(np.isnan(x).any())
        walking = np.flatnonzero(~self.leaf[node])      # the trees not at a leaf yet: fewer at each level
        while len(walking):
            at = node[walking]
            v = x[self.feature[at]]
            right = v > self.threshold[at]
            if missing:      # NaN compares false: it goes where the split sent the training's missing values
                right = np.where(np.isnan(v), ~self.missing_left[at], right)
            node[walking] = after = self.children[at, right.view(np.int8)]
            walking = walking[~self.leaf[after]]
        values = self.value[node].reshape(self.n_iterations, self.n_classes)
        # a running sum from the baseline, iteration by iteration: scikit-learn's order of additions
        return np.cumsum(np.concatenate([self.baseline, values]), axis=0)[-1]

    def predict_proba(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """The probabilities ``(n_classes_,)`` of one sample, over the model's ``classes_``."""
        return self._loss.predict_proba(self.raw(x)[None, :])[0]
