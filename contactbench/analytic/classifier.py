"""The analytic contact-state classifier (docs/architecture.md §5): DC and DG tests, scikit-learn contract."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from weakref import WeakKeyDictionary

import numpy as np
from numpy.typing import ArrayLike, NDArray
from sklearn.base import BaseEstimator, ClassifierMixin

from contactbench.analytic import kernel
from contactbench.analytic.domains import ConfigurationDomains
from contactbench.analytic.forces import BLOCK_MODES, CONTACT_MODES, ForceDomains
from contactbench.errors import ContactBenchError
from contactbench.params import Number, OneOf, check_params
from contactbench.schema import check_labels, check_sensed, most_probable
from contactbench.task import Task

__all__ = ["AnalyticClassifier", "AnalyticStream", "OUTSIDE"]

OUTSIDE = "outside"


@dataclass(frozen=True)
class _Model:
    """What a classifier needs of its task and options, built once per (task, contact, block)."""

    task: Task
    dc: ConfigurationDomains
    fd: ForceDomains
    states: tuple[frozenset[str], ...]    # each state's basic contacts, catalogue order
    members: NDArray[np.float64]          # (C, S): 1 where the state has the contact
    compiled: dict = field(default_factory=dict, compare=False)   # the kernel's tables, built on first use

    @classmethod
    def build(cls, task: Task, contact: str, block: str) -> "_Model":
        dc = ConfigurationDomains(task)
        states = tuple(s.contacts for s in task.states)
        index = {c.name: i for i, c in enumerate(dc.contacts)}
        members = np.zeros((len(dc.contacts), len(states)))
        for j, contacts in enumerate(states):
            members[[index[c] for c in contacts], j] = 1.0
        return cls(task, dc, ForceDomains(task, contact=contact, block=block), states, members)

    def config(self, X: NDArray, compiled: bool | None = None) -> NDArray[np.bool_]:
        """``(N, S)``: every contact of the state has the configuration in its DC, in the workspace;
        through the compiled test of :mod:`~contactbench.analytic.kernel` where numba is installed
        (``compiled=False``: numpy only, the reference; the same answers)."""
        if kernel.AVAILABLE if compiled is None else compiled:
            return self._config_tables().batch(X)
        missed = (~self.dc.contains(X[:, :3])).astype(np.float64)            # (N, C)
        return (missed @ self.members == 0) & self.task.workspace.contains(X[:, :3])[:, None]

    def candidates(self, X: NDArray, compiled: bool | None = None) -> NDArray[np.bool_]:
        """``(N, S)``: the configuration and force tests, ``fd.compatible(X, states, mask=config(X))``;
        compiled in one call per batch where numba is installed (``compiled=False``: numpy only)."""
        if not (kernel.AVAILABLE if compiled is None else compiled):
            return self.fd.compatible(X, self.states, mask=self.config(X, compiled=False), compiled=False)
        both = self.compiled.get("candidates")
        if both is None:
            both = self.compiled["candidates"] = kernel.CandidateTables(self._config_tables(),
                                                                        self.fd.kernel_tables(self.states))
        # one row through the one-sample call: a batch of one costs 1 µs more (8.5 against 7.6 µs, measured)
        return both(X[0])[None] if len(X) == 1 else both.batch(X)

    def _config_tables(self) -> "kernel.ConfigTables":
        if "config" not in self.compiled:
            self.compiled["config"] = kernel.ConfigTables(self.dc, self.states, self.task.workspace)
        return self.compiled["config"]


_MODELS: dict[tuple, _Model] = {}
# per classifier, the parameter values last checked and their model: a streamed sample asks for
# the model on every call, and checking the parameters each time cost more than its test
_CHECKED: "WeakKeyDictionary[AnalyticClassifier, tuple[tuple, _Model]]" = WeakKeyDictionary()


def _sample_keys(X: NDArray, n: int, seed: int) -> NDArray[np.float64]:
    """``(N, n)`` numbers in [0, 1) fixed by each sample's six values and ``seed``: a random
    order of the states per sample that is the same in any batch (a hash, not a generator)."""
    bits = np.ascontiguousarray(X[:, :6], dtype=np.float64).view(np.uint64)
    h = np.full(len(X), np.uint64(seed) * np.uint64(0x9E3779B97F4A7C15) + np.uint64(1), dtype=np.uint64)
    with np.errstate(over="ignore"):
        for k in range(6):
            h = (h ^ bits[:, k]) * np.uint64(0xBF58476D1CE4E5B9)
            h ^= h >> np.uint64(31)
        cols = (h[:, None] + np.arange(1, n + 1, dtype=np.uint64)[None, :] * np.uint64(0x94D049BB133111EB))
        cols ^= cols >> np.uint64(29)
        cols *= np.uint64(0xBF58476D1CE4E5B9)
        cols ^= cols >> np.uint64(32)
    return (cols >> np.uint64(11)).astype(np.float64) / float(1 << 53)


class AnalyticClassifier(ClassifierMixin, BaseEstimator):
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

    _parameter_constraints = {"contact": OneOf(CONTACT_MODES), "block": OneOf(BLOCK_MODES),
                              "tie_break": OneOf(("prior", "uniform")), "random_state": Number(low=0, integer=True),
                              "force": OneOf((True, False))}

    def __init__(self, task: "Task | str | Path | None" = None, *, contact: str = "conditioned",
                 block: str = "per-vertex", force: bool = True, tie_break: str = "prior", random_state: int = 0):
        self.task = task
        self.contact = contact
        self.block = block
        self.force = force
        self.tie_break = tie_break
        self.random_state = random_state

    # ---------------------------------------------------------------- models
    def _model(self) -> _Model:
        params = (self.task, self.contact, self.block, self.force, self.tie_break, self.random_state)
        checked = _CHECKED.get(self)
        if checked is not None and all(a is b for a, b in zip(checked[0], params)):   # the same values
            return checked[1]
        check_params(self)
        task = Task.load(self.task)
        key = (task, self.contact, self.block)  # a Task hashes by its text, bounds and friction
        if key not in _MODELS:
            _MODELS[key] = _Model.build(task, self.contact, self.block)
        _CHECKED[self] = (params, _MODELS[key])
        return _MODELS[key]

    @property
    def states(self) -> tuple[str, ...]:
        """The catalogue's state names: the column order of every ``(N, S)`` answer."""
        return Task.load(self.task).state_order

    def inside(self, X: ArrayLike) -> NDArray[np.bool_]:
        """``(N,)`` bool: which sensed configurations lie in the task's workspace."""
        X = check_sensed(X, 3)
        return Task.load(self.task).workspace.contains(X[:, :3])

    # ----------------------------------------------------------------- tests
    def config_compatible(self, X: ArrayLike, *, compiled: bool | None = None) -> NDArray[np.bool_]:
        """``(N, S)`` bool: sensed configuration ``X[:, :3]`` [m, m, rad] in each state's DC.

        ``compiled``, here and in :meth:`force_compatible` and :meth:`candidates`: None, the
        compiled tests of :mod:`~contactbench.analytic.kernel` where numba is installed; False,
        numpy only (the reference: the same answers, tested)."""
        return self._model().config(check_sensed(X, 3), compiled=compiled)

    def force_compatible(self, X: ArrayLike, *, compiled: bool | None = None) -> NDArray[np.bool_]:
        """``(N, S)`` bool: sensed wrench ``X[:, 3:6]`` [N, N, N·m] compatible with each state's DG."""
        X = check_sensed(X, 6)
        m = self._model()
        return m.fd.compatible(X, m.states, compiled=compiled) & m.task.workspace.contains(X[:, :3])[:, None]

    def candidates(self, X: ArrayLike, *, compiled: bool | None = None) -> NDArray[np.bool_]:
        """``(N, S)`` bool: the analytic answer, DC and DG both hold (none outside the workspace);
        with ``force=False`` the configuration test alone."""
        return self._candidates(check_sensed(X, 6), compiled)

    def _candidates(self, X: NDArray, compiled: bool | None = None) -> NDArray[np.bool_]:
        m = self._model()
        return m.candidates(X, compiled) if self.force else m.config(X, compiled)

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

    def predict_proba(self, X: ArrayLike) -> NDArray[np.float64]:
        """``(N, S)``: the prior (or, ``tie_break="uniform"``, equal weights) restricted to the
        candidates and renormalised."""
        self._check_fitted()
        X = check_sensed(X, 6)
        return self.proba_from_candidates(self._candidates(X), X)

    def proba_from_candidates(self, cand: NDArray[np.bool_], X: NDArray | None = None) -> NDArray[np.float64]:
        """``predict_proba`` of samples whose candidates ``(N, S)`` are already known (``X``,
        the samples, breaks uniform ties; without it they go to catalogue order)."""
        self._check_fitted()
        if self.tie_break == "uniform":
            weight = cand.astype(float)
            if X is not None:   # a per-sample random order of the states, below any real difference
                weight *= 1.0 + 1e-9 * _sample_keys(X, len(self.classes_), self.random_state)
            weight[~cand.any(1)] = 1.0
            return weight / weight.sum(1, keepdims=True)
        # a tiny floor lets candidates unseen in training share the mass when all priors are zero
        weight = cand * (self.prior_ + 1e-12)
        empty = ~cand.any(1)
        weight[empty] = self.prior_ + 1e-12
        return weight / weight.sum(1, keepdims=True)

    def stream(self) -> "AnalyticStream":
        """The online form: :meth:`predict_proba`'s numbers one sample at a time."""
        self._check_fitted()
        return AnalyticStream(self)

    def predict(self, X: ArrayLike) -> NDArray[np.object_]:
        """The unique candidate, else the most frequent candidate in training (or a random one,
        ``tie_break="uniform"``), ``"outside"`` outside."""
        self._check_fitted()
        X = check_sensed(X, 6)
        proba = self.proba_from_candidates(self._candidates(X), X)
        out = most_probable(self.classes_, proba).astype(object)
        out[~self._model().task.workspace.contains(X[:, :3])] = OUTSIDE
        return out


class AnalyticStream:
    """``update(x) -> (state, probabilities)`` per sample, ``x`` the six sensed values: the
    classifier's :meth:`~AnalyticClassifier.predict_proba` of that one sample (it has no history;
    ``reset()`` does nothing), with the prior's weights computed once.

    Examples
    --------
    >>> from contactbench import Task
    >>> from contactbench.analytic.plotting import example_sample
    >>> task = Task.paper()
    >>> x = example_sample(task, "E1")                    # ambiguous: E1 and E5 are candidates
    >>> clf = AnalyticClassifier(task).fit(np.stack([x, x, x]), ["E1", "E1", "E5"])
    >>> state, p = clf.stream().update(x)
    >>> str(state), bool(np.array_equal(p, clf.predict_proba(x[None])[0]))
    ('E1', True)
    """

    def __init__(self, model: AnalyticClassifier):
        self.model = model
        self._weight = model.prior_ + 1e-12          # proba_from_candidates' weights

    def reset(self) -> None:
        pass

    def update(self, x: ArrayLike) -> tuple[str, NDArray[np.float64]]:
        m = self.model
        x = check_sensed(np.asarray(x, dtype=float).reshape(1, -1), 6)
        cand = m._candidates(x)
        if m.tie_break == "uniform":
            p = m.proba_from_candidates(cand, x)[0]
        else:
            weight = cand[0] * self._weight if cand.any() else self._weight
            p = weight / weight.sum()
        return m.classes_[np.argmax(p)], p
