"""Classifiers a user might write, for tests/test_user_methods.py: one that keeps the contract, one
written for the framework (it takes the task and the episodes), and ones that break it."""

from __future__ import annotations

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.neighbors import KNeighborsClassifier
from sklearn.utils.validation import check_array


class MajorityOfNeighbours(ClassifierMixin, BaseEstimator):
    """A kNN over the shared features, as a user writes one: the contract kept."""

    def __init__(self, n_neighbors: int = 5):
        self.n_neighbors = n_neighbors

    def fit(self, X, y):
        self.knn_ = KNeighborsClassifier(n_neighbors=self.n_neighbors).fit(check_array(X), y)
        self.classes_ = self.knn_.classes_
        return self

    def predict_proba(self, X):
        return self.knn_.predict_proba(check_array(X))


class EpisodeMemory(ClassifierMixin, BaseEstimator):
    """Written for the framework: takes the task, reads the six sensed columns and each row's
    episode, and answers the state seen most often so far in the episode's nearest neighbours."""

    contactbench_inputs = "sensed"

    def __init__(self, task=None, n_neighbors: int = 3):
        self.task = task
        self.n_neighbors = n_neighbors

    def fit(self, X, y, episode=None):
        self.knn_ = KNeighborsClassifier(n_neighbors=self.n_neighbors).fit(check_array(X), y)
        self.classes_ = self.knn_.classes_
        return self

    def predict_proba(self, X, episode=None):
        p = self.knn_.predict_proba(check_array(X))
        episode = np.zeros(len(p), dtype=int) if episode is None else np.asarray(episode)
        out = np.empty_like(p)
        total = np.zeros(p.shape[1])
        for i in range(len(p)):            # the running mean of the episode's answers: causal
            if i and episode[i] != episode[i - 1]:
                total[:] = 0
            total += p[i]
            out[i] = total / total.sum()
        return out


class Forgetful(ClassifierMixin, BaseEstimator):
    """Breaks the contract: fit returns nothing, the answer changes from fit to fit, NaN is
    answered (no input check), and it peeks at the next row."""

    contactbench_history = True

    def __init__(self, random_state=None):
        self.random_state = random_state

    def fit(self, X, y, episode=None):
        self.classes_ = np.unique(y)
        self.noise_ = np.random.default_rng().random(len(self.classes_))   # not from random_state

    def predict_proba(self, X, episode=None):
        X = np.asarray(X, dtype=float)
        ahead = np.roll(X[:, 3], -1)                                       # the next row: not causal
        p = np.abs(np.outer(ahead, np.ones(len(self.classes_)))) + self.noise_ + 1e-3
        return p / p.sum(axis=1, keepdims=True)


def episode_memory(task=None):
    """A factory (not a class) that builds one: what it builds says it takes the episodes."""
    return EpisodeMemory(task=task)


def declared_memory(task=None):
    """A factory that says so itself: it is not built to find out."""
    raise AssertionError("built only when the method is")


declared_memory.contactbench_history = True
