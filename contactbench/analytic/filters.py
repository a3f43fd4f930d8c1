"""History filters over the catalogue (docs/architecture.md §5 "History"): causal, online, per episode.

A filter wraps a classifier that gives, for each sample, *emissions* over the catalogue,
chosen by ``emission``:

* ``"candidates"`` (the hard emissions of the first release, kept for continuity): an
  :class:`~contactbench.analytic.AnalyticClassifier` gives its candidate sets (1 for a
  candidate, 0 otherwise), a classifier with ``candidates`` (a hybrid) those too, and any
  other classifier its ``predict_proba``;
* ``"likelihood"``: the analytic classifier's candidates weighted by the observation model
  ``p(w | state, q)`` of :mod:`~contactbench.analytic.likelihood` (sensor noise and a force
  prior fitted on the training rows): free space is told from a faint contact, and a
  sub-state from its superset (``analytic+bayes``);
* ``"posterior"``: the classifier's ``predict_proba`` divided by the training label
  frequencies — a scaled likelihood, as in hybrid HMM/ANN speech recognisers — masked by the
  classifier's analytic candidates when it has them (``hybrid-mlp+hmm``) and does not say
  otherwise (``mask_emissions = False``: a hybrid whose gate is soft or tares has weighed its
  probabilities already, ``hybrid-mlp+online-tare+hmm``).

* ``keep``: the previous estimate while it is still a candidate (emission > 0), otherwise
  the classifier's own answer;
* ``graph``: the classifier's answer restricted to the G-Nom neighbours of the previous
  estimate (itself included); when that leaves nothing, unrestricted;
* ``hmm``: a forward filter ``b_t ∝ e_t ⊙ (b_{t-1} T)`` whose transitions ``T`` are counted
  on the training labels (consecutive samples of an episode), smoothed by ``smoothing``
  pseudo-counts on G-Nom's arcs and the diagonal, with ``floor`` on every other pair (a
  transition never seen, even against G-Nom, is possible); the prior of an episode's first
  sample is the training label frequency. When the posterior vanishes (no mass on any
  emission) it is reset to the classifier's own probabilities. O(S²) per step.

Each episode starts afresh; rows of an episode must be contiguous and in time order
(``episode=None``: one episode). :meth:`HistoryFilter.stream` runs the same filter one
sample at a time (``update(x) -> (state, probabilities)``) with the same numbers.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from sklearn.base import BaseEstimator, ClassifierMixin, clone
from sklearn.frozen import FrozenEstimator
from sklearn.utils.validation import check_is_fitted

from contactbench.analytic.classifier import AnalyticClassifier
from contactbench.analytic.likelihood import WrenchLikelihood
from contactbench.params import Number, OneOf, check_params
from contactbench.schema import check_sensed, episodes_of, warn_if_several_episodes, most_probable
from contactbench.task import Task

__all__ = ["HistoryFilter", "FilterStream", "FILTER_MODES", "EMISSIONS", "transition_matrix"]

FILTER_MODES = ("keep", "graph", "hmm")
EMISSIONS = ("candidates", "likelihood", "posterior")
PRIOR_FLOOR = 1e-3   # the smallest training frequency a posterior is divided by (unseen states)


def transition_matrix(labels: NDArray[np.int64], episode: NDArray[np.int64], adjacency: NDArray[np.bool_],
                      smoothing: float, floor: float) -> NDArray[np.float64]:
    """Transition probabilities counted on training episodes, smoothed on G-Nom.

    Parameters
    ----------
    labels : ndarray of shape (N,), int
        State indices of consecutive samples (``-1``: a row to skip).
    episode : ndarray of shape (N,), int
        The episode of each row; no transition is counted across episodes.
    adjacency : ndarray of shape (S, S), bool
        G-Nom.
    smoothing : float
        Pseudo-counts added on G-Nom's arcs and on the diagonal.
    floor : float
        Pseudo-counts added on every other pair.

    Returns
    -------
    ndarray of shape (S, S)
        Row-stochastic: ``[i, j]`` is P(state j at t+1 | state i at t).

    Examples
    --------
    >>> adjacency = np.array([[False, True], [True, False]])
    >>> transition_matrix(np.array([0, 0, 1]), np.zeros(3, int), adjacency, 1.0, 0.0).tolist()
    [[0.5, 0.5], [0.5, 0.5]]
    """
    S = len(adjacency)
    counts = np.zeros((S, S))
    same = (episode[1:] == episode[:-1]) & (labels[1:] >= 0) & (labels[:-1] >= 0)
    np.add.at(counts, (labels[:-1][same], labels[1:][same]), 1.0)
    allowed = adjacency | np.eye(S, dtype=bool)
    counts += np.where(allowed, smoothing, floor)
    return counts / counts.sum(axis=1, keepdims=True)


class HistoryFilter(ClassifierMixin, BaseEstimator):
    """A ``keep`` / ``graph`` / ``hmm`` filter over a classifier's emissions.

    Parameters
    ----------
    classifier : estimator, default None
        The emissions' classifier (None: an ``AnalyticClassifier`` of ``task``).
    mode : {"keep", "graph", "hmm"}
    task : Task, path, name or None
        Used when ``classifier`` is None, and for G-Nom.
    smoothing : float
        Pseudo-counts on G-Nom arcs and the diagonal (hmm).
    floor : float
        Pseudo-counts on every other pair (hmm).
    emission : {"candidates", "likelihood", "posterior"}
        See the module docstring.
    classifier_history : bool
        The classifier takes ``episode=`` in ``fit`` and ``predict_proba`` (a sequence model
        inside a hybrid).
    configuration : bool
        With ``emission="likelihood"``: weigh each candidate by the density of the sensed
        configuration over its configuration domain too (``1 / vol(DC_S)``, see
        :mod:`~contactbench.analytic.likelihood`).
    occam : float in [0, 1]
        With ``emission="likelihood"``: the exponent of the cones' solid angles in the likelihood
        (1: the derivation's; see :class:`~contactbench.analytic.likelihood.WrenchLikelihood`).

    Notes
    -----
    ``fit(X, y, episode)`` and ``predict(X, episode)`` take the episode of each row (rows of
    an episode contiguous, in time order); the estimate at a row uses that row and the rows
    before it in its episode only.

    Examples
    --------
    >>> from contactbench import Task
    >>> from contactbench.analytic.plotting import example_sample
    >>> task = Task.paper()
    >>> X = np.stack([example_sample(task, "E1"), example_sample(task, "E5"), example_sample(task, "E1")])
    >>> hmm = HistoryFilter(mode="hmm", task=task).fit(X, ["E1", "E5", "E1"], episode=[0, 0, 0])
    >>> hmm.predict(X, episode=[0, 0, 1]).tolist()
    ['E1', 'E5', 'E1']
    """

    _parameter_constraints = {"mode": OneOf(FILTER_MODES), "smoothing": Number(low=0), "floor": Number(low=0),
                              "emission": OneOf(EMISSIONS), "classifier_history": OneOf((True, False)),
                              "configuration": OneOf((True, False)), "occam": Number(low=0, high=1)}

    def __init__(self, classifier=None, *, mode: str = "hmm", task=None, smoothing: float = 1.0,
                 floor: float = 1e-3, emission: str = "candidates", classifier_history: bool = False,
                 configuration: bool = False, occam: float = 1.0):
        self.classifier = classifier
        self.mode = mode
        self.task = task
        self.smoothing = smoothing
        self.floor = floor
        self.emission = emission
        self.classifier_history = classifier_history
        self.configuration = configuration
        self.occam = occam

    # --------------------------------------------------------------- fitting
    def fit(self, X: ArrayLike, y: ArrayLike, episode: ArrayLike | None = None, **fit_params) -> "HistoryFilter":
        check_params(self)
        X = check_sensed(X)
        base = self.classifier if self.classifier is not None else AnalyticClassifier(self.task)
        if self.classifier_history:
            fit_params = {**fit_params, "episode": episode}
        self.classifier_ = clone(base).fit(X, y, **fit_params)
        if isinstance(self.classifier_, FrozenEstimator):   # a fitted model given as is: keep the model itself
            self.classifier_ = self.classifier_.estimator
        self.classes_ = np.asarray(self.classifier_.classes_, dtype=object)
        task = Task.load(self.task if self.task is not None else getattr(self.classifier_, "task", None))
        if tuple(self.classes_) != task.state_order:
            raise ValueError("the classifier's classes_ must be the task's catalogue (give both the same task)")
        self.adjacency_ = task.graph.matrix()
        index = {s: i for i, s in enumerate(self.classes_)}
        labels = np.array([index.get(v, -1) for v in np.asarray(y, dtype=object)], dtype=np.int64)
        warn_if_several_episodes(X, episode, "HistoryFilter.fit")
        ep = episodes_of(episode, len(labels))
        self.transitions_ = transition_matrix(labels, ep, self.adjacency_, float(self.smoothing), float(self.floor))
        counts = np.bincount(labels[labels >= 0], minlength=len(self.classes_)).astype(float) + 1e-6
        self.initial_ = counts / counts.sum()
        self.likelihood_ = None
        if self.emission == "likelihood":
            if not isinstance(self.classifier_, AnalyticClassifier):
                raise ValueError("emission='likelihood' needs an AnalyticClassifier (the observation model's cones)")
            self.likelihood_ = WrenchLikelihood(self.classifier_.task, contact=self.classifier_.contact,
                                                block=self.classifier_.block,
                                                configuration=bool(self.configuration),
                                                occam=float(self.occam)).fit(X, y)
        return self

    # ------------------------------------------------------------- emissions
    def _emissions(self, X: NDArray, episode: NDArray | None = None) -> tuple[NDArray, NDArray]:
        """``(E, P)``: emissions ``(N, S)`` (up to a factor per row) and the classifier's own
        probabilities ``(N, S)``."""
        if isinstance(self.classifier_, AnalyticClassifier):   # one candidate test for both
            cand = self.classifier_.candidates(X)
            own = self.classifier_.proba_from_candidates(cand, X)
            if self.emission == "likelihood":
                ll = self.likelihood_.log_likelihood(X, cand)
                top = ll.max(axis=1, keepdims=True)
                return np.exp(ll - np.where(np.isfinite(top), top, 0.0)), own
            return cand.astype(float), own
        kw = {"episode": episode} if self.classifier_history else {}
        own = self.classifier_.predict_proba(X, **kw)
        return self._learned_emissions(X, own), own

    def _learned_emissions(self, X: NDArray, own: NDArray) -> NDArray:
        """The emissions of a classifier other than the analytic one, from its probabilities."""
        # a hybrid whose gate is soft or tares says so (mask_emissions False): its probabilities are gated already
        masks = getattr(self.classifier_, "mask_emissions", hasattr(self.classifier_, "candidates"))
        cand = self.classifier_.candidates(X) if masks else None
        if self.emission == "posterior":
            scaled = own / np.maximum(self.initial_, PRIOR_FLOOR)
            return scaled if cand is None else scaled * cand
        return own if cand is None else cand.astype(float)

    # --------------------------------------------------------------- one step
    def _step(self, state: NDArray | None, prev: int | None, e: NDArray, own: NDArray) -> tuple[NDArray, int]:
        """One filter step: returns the probabilities over the catalogue and the estimate."""
        if self.mode == "hmm":
            predicted = self.initial_ if state is None else state @ self.transitions_
            b = predicted * e
            if b.sum() <= 0:          # the posterior vanished: start again from the classifier
                b = own.copy()
            b = b / b.sum()
            return b, int(np.argmax(b))
        if prev is None:
            p = own
        elif self.mode == "keep":
            if e[prev] > 0:
                p = np.zeros_like(own)
                p[prev] = 1.0
            else:
                p = own
        else:  # graph
            allowed = self.adjacency_[prev].copy()
            allowed[prev] = True
            q = own * allowed * (e > 0)
            p = q / q.sum() if q.sum() > 0 else own
        return p, int(np.argmax(p))

    def predict_proba(self, X: ArrayLike, episode: ArrayLike | None = None) -> NDArray[np.float64]:
        check_is_fitted(self, "classifier_")
        X = check_sensed(X)
        warn_if_several_episodes(X, episode, "HistoryFilter.predict_proba")
        ep = episodes_of(episode, len(X))
        E, own = self._emissions(X, ep)
        out = np.empty_like(own)
        state, prev = None, None
        for i in range(len(X)):
            if i and ep[i] != ep[i - 1]:
                state, prev = None, None
            p, prev = self._step(state, prev, E[i], own[i])
            state = p
            out[i] = p
        return out

    def predict(self, X: ArrayLike, episode: ArrayLike | None = None) -> NDArray:
        p = self.predict_proba(X, episode=episode)
        return most_probable(self.classes_, p)

    def stream(self) -> "FilterStream":
        """An online filter for one episode at a time (see :class:`FilterStream`)."""
        return FilterStream(self)


class FilterStream:
    """``update(x) -> (state, probabilities)`` per sample; ``reset()`` at a new episode.

    The same numbers as :meth:`HistoryFilter.predict_proba` on the episode's rows in order.

    Examples
    --------
    >>> from contactbench import Task
    >>> from contactbench.analytic.plotting import example_sample
    >>> task = Task.paper()
    >>> X = np.stack([example_sample(task, "E5")] * 3)          # a jam, held
    >>> stream = HistoryFilter(task=task).fit(X, ["E5"] * 3, episode=[0, 0, 0]).stream()
    >>> [stream.update(x)[0] for x in X]
    ['E5', 'E5', 'E5']
    """

    def __init__(self, model: HistoryFilter):
        self.model = model
        # a classifier other than the analytic one runs its own stream underneath: the history
        # classifiers need it, and for the others it is their one-sample path (a batch call of
        # one row through torch or scikit-learn costs more than the model), with the same numbers
        learned = not isinstance(model.classifier_, AnalyticClassifier) and hasattr(model.classifier_, "stream")
        self._inner = model.classifier_.stream() if learned or model.classifier_history else None
        self.reset()

    def reset(self) -> None:
        self._state, self._prev = None, None
        if self._inner is not None:
            self._inner.reset()

    def update(self, x: ArrayLike) -> tuple[str, NDArray[np.float64]]:
        x = np.asarray(x, dtype=float).reshape(1, -1)
        if self._inner is not None:
            own = np.asarray(self._inner.update(x[0])[1], dtype=float)[None]
            E = self.model._learned_emissions(x, own)
        else:
            E, own = self.model._emissions(x)
        p, self._prev = self.model._step(self._state, self._prev, E[0], own[0])
        self._state = p
        return self.model.classes_[self._prev], p
