"""The analytic contact-state classifier (docs/architecture.md §5): DC and DG tests, scikit-learn
contract. Its test and its answers are :mod:`contactbench.analytic.model`'s (shared with a saved
model read back without scikit-learn); here are the estimator's parameters, fit and checks."""

from __future__ import annotations

from pathlib import Path
from weakref import WeakKeyDictionary

import numpy as np
from numpy.typing import ArrayLike
from sklearn.base import BaseEstimator, ClassifierMixin

from contactbench.analytic.model import OUTSIDE, PARAMETERS, AnalyticStream, Answering, CandidateModel, candidate_model
from contactbench.errors import ContactBenchError
from contactbench.params import check_params
from contactbench.schema import check_labels, check_sensed
from contactbench.task import Task

__all__ = ["AnalyticClassifier", "AnalyticStream", "OUTSIDE"]

# per classifier, the parameter values last checked and their model: a streamed sample asks for
# the model on every call, and checking the parameters each time cost more than its test
_CHECKED: "WeakKeyDictionary[AnalyticClassifier, tuple[tuple, CandidateModel]]" = WeakKeyDictionary()


class AnalyticClassifier(ClassifierMixin, Answering, BaseEstimator):
    """The paper's classifier: a state is a candidate when the sensed configuration is in its
    DC and the sensed wrench is compatible with its DG.

    Parameters
    ----------
    task : Task, path or built-in name, default None (the paper's task)
    contact : {"conditioned", "paper"}, default "conditioned"
        Where a type-2 contact point may be: located by the sensed configuration, or anywhere
        on the peg edge (the paper's, whose DGr is invariant with phi).
    block : {"per-vertex", "rigid"}, default "per-vertex"
        The block's placement error: each vertex independently (the paper's bound), or one
        rigid motion (tighter force domains; the configuration domains are the same).
    force : bool, default True
        Use the force test; False gives the configuration test alone (``analytic-config``).
    tie_break : {"prior", "uniform"}, default "prior"
        Among several candidates: the most frequent in training (the prior), or ``"uniform"``
        — every candidate equally likely (``predict_proba``) and a random choice among them
        (``predict``), drawn from the sample's own values and ``random_state`` so that a
        sample gets the same answer in any batch or stream (``analytic-uniform``: what the
        analysis alone gives, without the training prior).
    random_state : int, default 0
        The uniform tie-break's seed.

    Attributes
    ----------
    classes_ : ndarray of str
        The catalogue's states in catalogue order (E0 first), seen in training or not.
    prior_ : ndarray of shape (n_states,)
        Frequencies of the training labels over ``classes_`` (the tie-break).

    ``predict`` returns the unique candidate, else the candidate with the highest prior
    (ties: catalogue order), else — no candidate — the state with the highest prior, and
    ``"outside"`` for a sample outside the task's workspace. ``predict_proba`` spreads the
    prior over the candidates (over all states when there is none, or outside).

    Examples
    --------
    >>> from contactbench import Task
    >>> from contactbench.analytic.plotting import example_sample
    >>> task = Task.paper()
    >>> X = np.stack([example_sample(task, "E1"), example_sample(task, "E5")])   # [m, m, rad, N, N, N·m]
    >>> clf = AnalyticClassifier(task).fit(X, ["E1", "E5"])
    >>> clf.predict(X).tolist(), clf.candidates(X).sum(axis=1).tolist()   # E1's sample is ambiguous
    (['E1', 'E5'], [7, 2])
    """

    _parameter_constraints = PARAMETERS

    def __init__(self, task: "Task | str | Path | None" = None, *, contact: str = "conditioned",
                 block: str = "per-vertex", force: bool = True, tie_break: str = "prior", random_state: int = 0):
        self.task = task
        self.contact = contact
        self.block = block
        self.force = force
        self.tie_break = tie_break
        self.random_state = random_state

    # ---------------------------------------------------------------- models
    def _model(self) -> CandidateModel:
        params = (self.task, self.contact, self.block, self.force, self.tie_break, self.random_state)
        checked = _CHECKED.get(self)
        if checked is not None and all(a is b for a, b in zip(checked[0], params)):   # the same values
            return checked[1]
        check_params(self)
        model = candidate_model(Task.load(self.task), self.contact, self.block)
        _CHECKED[self] = (params, model)
        return model

    # ------------------------------------------------------- estimator API
    def fit(self, X: ArrayLike, y: ArrayLike | None = None) -> "AnalyticClassifier":
        """Record the prior of the training labels over the catalogue (nothing else is learned)."""
        X = check_sensed(X, 6)
        self._model()
        self.classes_ = np.array(self.states, dtype=object)
        counts = np.zeros(len(self.classes_))
        if y is not None:
            from sklearn.utils.multiclass import check_classification_targets

            check_classification_targets(y)
            y = check_labels(y, self.states)
            if len(y) != len(X):
                raise ContactBenchError(f"X has {len(X)} rows but y has {len(y)}")
            index = {s: i for i, s in enumerate(self.classes_)}
            for label in y:
                counts[index[label]] += 1
        self.prior_ = counts / counts.sum() if counts.sum() else np.full(len(counts), 1 / len(counts))
        self.n_features_in_ = X.shape[1]
        return self

    def _check_fitted(self) -> None:
        if not hasattr(self, "prior_"):
            from sklearn.exceptions import NotFittedError

            raise NotFittedError("This AnalyticClassifier instance is not fitted yet; call 'fit' "
                                 "(with the training labels, for the prior) before 'predict'.")
