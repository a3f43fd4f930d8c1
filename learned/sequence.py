"""A causal sequence model: a GRU over the last ``window`` samples of the same episode.

Row ``i`` is classified from the rows ``i - window + 1 .. i`` of its own episode (never a
later one); at an episode's start the window is filled by repeating its first row. Rows of
an episode must be contiguous and in time order; ``episode=None`` means one episode.
:meth:`SequenceClassifier.stream` gives the same numbers one sample at a time.
"""

from __future__ import annotations

from collections import deque
from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike, NDArray
from sklearn.utils.validation import check_is_fitted, validate_data

from contactbench.learned.mlp import _Neural
from contactbench.params import Number, check_params
from contactbench.schema import episodes_of, warn_if_several_episodes

__all__ = ["SequenceClassifier", "SequenceStream", "gru_net", "windows"]


def windows(F: NDArray, episode: NDArray[np.int64], window: int) -> NDArray:
    """``(n, window, d)``: for each row, the last ``window`` rows of its episode, oldest first."""
    n = len(F)
    starts = np.r_[0, np.flatnonzero(episode[1:] != episode[:-1]) + 1]
    first = np.repeat(starts, np.diff(np.r_[starts, n]))               # first row of each row's episode
    idx = np.arange(n)[:, None] - np.arange(window - 1, -1, -1)[None, :]
    idx = np.maximum(idx, first[:, None])
    return F[idx]


@lru_cache(maxsize=None)
def _gru_class():
    import torch   # here, so that importing the model (or the CLI) does not load torch

    class GRUNet(torch.nn.Module):
        """A one-layer GRU read at the window's last step, then a linear layer to the logits."""

        def __init__(self, n_in: int, hidden: int, n_out: int):
            super().__init__()
            self.gru = torch.nn.GRU(n_in, hidden, batch_first=True)
            self.head = torch.nn.Linear(hidden, n_out)

        def forward(self, x):
            out, _ = self.gru(x)
            return self.head(out[:, -1])

    GRUNet.__module__, GRUNet.__qualname__ = __name__, "GRUNet"   # picklable as this module's GRUNet
    return GRUNet


def __getattr__(name: str):
    if name == "GRUNet":   # the network class, made (with torch imported) on first use
        return _gru_class()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def gru_net(n_in: int, hidden: int, n_out: int):
    """The GRU network (a ``torch.nn.Module``): ``(batch, window, n_in)`` inputs, ``n_out`` logits."""
    return _gru_class()(n_in, hidden, n_out)


class SequenceClassifier(_Neural):
    """GRU (``hidden`` units) over windows of ``window`` standardized feature rows.

    ``fit(X, y, episode=..., eval_set=(X_val, y_val, episode_val))``; ``predict(X, episode=...)``.
    """

    _parameter_constraints = {**_Neural._parameter_constraints, "window": Number(low=1, integer=True),
                              "hidden": Number(low=1, integer=True)}

    def __init__(self, task=None, *, features: str | None = "sensed", window: int = 8, hidden: int = 64,
                 epochs: int = 40, batch_size: int = 256, lr: float = 2e-3, weight_decay: float = 1e-4,
                 patience: int = 6, validation_fraction: float = 0.15, random_state: int = 0):
        self.task = task
        self.features = features
        self.window = window
        self.hidden = hidden
        self.epochs = epochs
        self.batch_size = batch_size
        self.lr = lr
        self.weight_decay = weight_decay
        self.patience = patience
        self.validation_fraction = validation_fraction
        self.random_state = random_state

    def fit(self, X: ArrayLike, y: ArrayLike, episode: ArrayLike | None = None,
            eval_set: tuple | None = None) -> "SequenceClassifier":
        check_params(self)
        X, y = validate_data(self, self._sensed(X), y, dtype=np.float64)
        codes = self._set_classes(y)
        if self.features == "sensed":
            warn_if_several_episodes(X, episode, "SequenceClassifier.fit")
        W = windows(self._transform(X, fit=True), episodes_of(episode, len(X)), int(self.window))

        def eval_windows(Xv: NDArray, ev: tuple) -> NDArray:
            return windows(self._transform(Xv), episodes_of(ev[2] if len(ev) > 2 else None, len(Xv)), int(self.window))

        return self._fit_network(lambda: gru_net(W.shape[2], int(self.hidden), len(self.classes_)), W, codes,
                                 eval_set, eval_windows)

    def _proba_windows(self, W: NDArray) -> NDArray[np.float64]:
        import torch

        with torch.no_grad():
            return self._proba_from_logits(self.module_(torch.as_tensor(W, dtype=torch.float32)))

    def predict_proba(self, X: ArrayLike, episode: ArrayLike | None = None) -> NDArray[np.float64]:
        check_is_fitted(self, "module_")
        X = validate_data(self, self._sensed(X), dtype=np.float64, reset=False)
        if self.features == "sensed":
            warn_if_several_episodes(X, episode, "SequenceClassifier.predict_proba")
        return self._proba_windows(windows(self._transform(X), episodes_of(episode, len(X)), int(self.window)))

    def stream(self) -> "SequenceStream":
        """An online classifier holding the current episode's last samples (see :class:`SequenceStream`)."""
        check_is_fitted(self, "module_")
        return SequenceStream(self)


class SequenceStream:
    """``update(x) -> (state, probabilities)`` per sample of one episode; ``reset()`` at a new one."""

    def __init__(self, model: SequenceClassifier):
        self.model = model
        self.reset()

    def reset(self) -> None:
        self._rows: deque = deque(maxlen=int(self.model.window))

    def update(self, x: ArrayLike) -> tuple[str, NDArray[np.float64]]:
        x = np.asarray(x, dtype=np.float64).reshape(1, -1)
        f = self.model._transform(x)[0]
        if not self._rows:
            self._rows.extend([f] * int(self.model.window))
        else:
            self._rows.append(f)
        p = self.model._proba_windows(np.asarray(self._rows)[None])[0]
        return self.model.classes_[int(np.argmax(p))], p
