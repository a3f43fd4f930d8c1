"""A task's analytic test and the answers from it, without the estimator contract
(docs/architecture.md §5): the candidate model of a (task, contact model, block mode) — its DC
and DG, compiled once — and the probabilities a fitted analytic classifier gives from its
candidates and its training prior.

Nothing here imports scikit-learn, so that a saved analytic model answers a short log in well
under a second (``contactbench classify``): :class:`AnalyticAnswers` is a fitted
:class:`~contactbench.analytic.classifier.AnalyticClassifier` read back from its saved state,
and both answer through :class:`Answering`, so that they give the same numbers.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from contactbench.analytic.domains import ConfigurationDomains
from contactbench.analytic.forces import BLOCK_MODES, CONTACT_MODES, ForceDomains
from contactbench.extras import installed
from contactbench.params import Number, OneOf, check_arguments
from contactbench.schema import check_sensed, most_probable
from contactbench.task import Task

__all__ = ["CandidateModel", "candidate_model", "Answering", "AnalyticAnswers", "AnalyticStream", "OUTSIDE",
           "PARAMETERS"]

OUTSIDE = "outside"

#: the analytic classifier's parameters and their rules (its ``_parameter_constraints``)
PARAMETERS = {"contact": OneOf(CONTACT_MODES), "block": OneOf(BLOCK_MODES), "tie_break": OneOf(("prior", "uniform")),
              "random_state": Number(low=0, integer=True), "force": OneOf((True, False))}


@dataclass(frozen=True)
class CandidateModel:
    """What a classifier needs of its task and options, built once per (task, contact, block):
    the domains, the states' contacts and the compiled tables.

    Examples
    --------
    >>> from contactbench.analytic.plotting import example_sample
    >>> task = Task.paper()
    >>> m = candidate_model(task, "conditioned", "per-vertex")
    >>> x = example_sample(task, "E1")[None]                   # (1, 6) [m, m, rad, N, N, N·m]
    >>> [task.state_order[j] for j in np.flatnonzero(m.candidates(x, compiled=False)[0])][:2]
    ['E1', 'E5']
    """

    task: Task
    dc: ConfigurationDomains
    fd: ForceDomains
    states: tuple[frozenset[str], ...]    # each state's basic contacts, catalogue order
    members: NDArray[np.float64]          # (C, S): 1 where the state has the contact
    compiled: dict = field(default_factory=dict, compare=False)   # the kernel's tables, built on first use

    @classmethod
    def build(cls, task: Task, contact: str, block: str) -> "CandidateModel":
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
        if installed("numba") if compiled is None else compiled:
            return self._config_tables().batch(X)
        missed = (~self.dc.contains(X[:, :3])).astype(np.float64)            # (N, C)
        return (missed @ self.members == 0) & self.task.workspace.contains(X[:, :3])[:, None]

    def candidates(self, X: NDArray, compiled: bool | None = None) -> NDArray[np.bool_]:
        """``(N, S)``: the configuration and force tests, ``fd.compatible(X, states, mask=config(X))``;
        compiled in one call per batch where numba is installed (``compiled=False``: numpy only)."""
        if not (installed("numba") if compiled is None else compiled):
            return self.fd.compatible(X, self.states, mask=self.config(X, compiled=False), compiled=False)
        both = self.compiled.get("candidates")
        if both is None:
            # imported on first use, not above: importing numba and loading the compiled code
            # take longer than numpy's test of a short log (contactbench classify's start-up)
            from contactbench.analytic import kernel

            both = self.compiled["candidates"] = kernel.CandidateTables(self._config_tables(),
                                                                        self.fd.kernel_tables(self.states))
        # one row through the one-sample call: a batch of one costs 1 µs more (8.5 against 7.6 µs, measured)
        return both(X[0])[None] if len(X) == 1 else both.batch(X)

    def _config_tables(self) -> "kernel.ConfigTables":
        if "config" not in self.compiled:
            from contactbench.analytic import kernel   # on first use, as in candidates()

            self.compiled["config"] = kernel.ConfigTables(self.dc, self.states, self.task.workspace)
        return self.compiled["config"]


_MODELS: dict[tuple, CandidateModel] = {}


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


def candidate_model(task: Task, contact: str, block: str) -> CandidateModel:
    """The candidate model of a task under a contact model and a block mode, built once per
    process (a Task hashes by its text, bounds and friction).

    Parameters
    ----------
    task : Task
    contact : {"conditioned", "paper"}
    block : {"per-vertex", "rigid"}

    Returns
    -------
    CandidateModel
    """
    key = (task, contact, block)
    if key not in _MODELS:
        _MODELS[key] = CandidateModel.build(task, contact, block)
    return _MODELS[key]


class Answering:
    """The answers of a fitted analytic classifier, from the attributes both forms hold: the
    parameters ``task``, ``contact``, ``block``, ``force``, ``tie_break``, ``random_state`` and
    the learned ``classes_`` and ``prior_``. :meth:`_model` gives the candidate model and
    :meth:`_check_fitted` refuses an unfitted estimator. ``compiled`` is the default of the
    tests' own ``compiled`` (None: the kernel where numba is installed).

    Examples
    --------
    >>> from contactbench.analytic import AnalyticClassifier
    >>> issubclass(AnalyticClassifier, Answering) and issubclass(AnalyticAnswers, Answering)
    True
    """

    compiled: bool | None = None

    def _model(self) -> CandidateModel:
        return candidate_model(Task.load(self.task), self.contact, self.block)

    def _check_fitted(self) -> None:
        pass

    @property
    def states(self) -> tuple[str, ...]:
        """The catalogue's state names: the column order of every ``(N, S)`` answer."""
        return Task.load(self.task).state_order

    def inside(self, X: ArrayLike) -> NDArray[np.bool_]:
        """``(N,)`` bool: which sensed configurations lie in the task's workspace."""
        X = check_sensed(X, 3)
        return Task.load(self.task).workspace.contains(X[:, :3])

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
        compiled = self.compiled if compiled is None else compiled
        m = self._model()
        return m.candidates(X, compiled) if self.force else m.config(X, compiled)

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


class AnalyticAnswers(Answering):
    """A fitted analytic classifier as its saved state gives it: the same answers as the
    :class:`~contactbench.analytic.classifier.AnalyticClassifier` it was saved from, without
    scikit-learn (what :func:`~contactbench.serving.classify.classify_log` serves an analytic
    model with). ``state`` is the saved folder's manifest (``kind``, ``params``, ``task``,
    ``classes``, ``prior``, ``n_features_in``; :mod:`contactbench.learned.persistence`).
    ``compiled=False``: numpy's tests rather than the kernel's, for a short log (loading the
    kernel's compiled code takes longer than numpy's test of a few thousand rows; the same answers).

    Examples
    --------
    >>> import json, tempfile
    >>> from pathlib import Path
    >>> from contactbench.analytic import AnalyticClassifier
    >>> from contactbench.analytic.plotting import example_sample
    >>> from contactbench.learned.persistence import save_model
    >>> task = Task.paper()
    >>> X = np.stack([example_sample(task, "E1"), example_sample(task, "E5")])
    >>> clf = AnalyticClassifier(task).fit(X, ["E1", "E5"])
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     saved = save_model(clf, Path(tmp) / "model")
    ...     served = AnalyticAnswers(json.loads((saved / "manifest.json").read_text()))
    >>> bool(np.array_equal(served.predict_proba(X), clf.predict_proba(X)))
    True
    """

    def __init__(self, state: dict, *, compiled: bool | None = None):
        if state.get("kind") != "AnalyticClassifier":
            raise ValueError(f"not an analytic classifier's saved state: kind {state.get('kind')!r}")
        params = state["params"]
        check_arguments("AnalyticClassifier", PARAMETERS, **params)
        self.task = Task.from_json(state["task"])
        self.contact, self.block, self.force = params["contact"], params["block"], params["force"]
        self.tie_break, self.random_state = params["tie_break"], params["random_state"]
        self.classes_ = np.array(state["classes"], dtype=object)
        self.prior_ = np.asarray(state["prior"], dtype=float)
        self.n_features_in_ = int(state["n_features_in"])
        self.compiled = compiled


class AnalyticStream:
    """``update(x) -> (state, probabilities)`` per sample, ``x`` the six sensed values: the
    classifier's :meth:`~Answering.predict_proba` of that one sample (it has no history;
    ``reset()`` does nothing), with the prior's weights computed once.

    Examples
    --------
    >>> from contactbench import Task
    >>> from contactbench.analytic import AnalyticClassifier
    >>> from contactbench.analytic.plotting import example_sample
    >>> task = Task.paper()
    >>> x = example_sample(task, "E1")                    # ambiguous: E1 and E5 are candidates
    >>> clf = AnalyticClassifier(task).fit(np.stack([x, x, x]), ["E1", "E1", "E5"])
    >>> state, p = clf.stream().update(x)
    >>> str(state), bool(np.array_equal(p, clf.predict_proba(x[None])[0]))
    ('E1', True)
    """

    def __init__(self, model: Answering):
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
