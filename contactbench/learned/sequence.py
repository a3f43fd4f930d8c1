"""A causal sequence model: a GRU over the last ``window`` samples of the same episode, or
over the whole history of the episode (``window=None``).

With a window, row ``i`` is classified from the rows ``i - window + 1 .. i`` of its own
episode (never a later one); at an episode's start the window is filled by repeating its
first row. With ``window=None`` the GRU runs over the episode from its first row, and row
``i`` is read from its state after row ``i`` (trained on whole episodes). Rows of an episode
must be contiguous and in time order; ``episode=None`` means one episode.
:meth:`SequenceClassifier.stream` gives the same numbers one sample at a time.
"""

from __future__ import annotations

from collections import deque
from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike, NDArray
from sklearn.utils.validation import check_is_fitted, validate_data

from contactbench.learned.mlp import _Neural, _row_inputs
from contactbench.learned.training import IGNORE, seeded, train
from contactbench.params import Number, check_params
from contactbench.schema import episodes_of, warn_if_several_episodes, most_probable
from contactbench.extras import require

__all__ = ["SequenceClassifier", "SequenceStream", "gru_net", "windows", "padded_episodes"]


def windows(F: NDArray, episode: NDArray[np.int64], window: int) -> NDArray:
    """``(n, window, d)``: for each row, the last ``window`` rows of its episode, oldest first."""
    n = len(F)
    starts = np.r_[0, np.flatnonzero(episode[1:] != episode[:-1]) + 1]
    first = np.repeat(starts, np.diff(np.r_[starts, n]))               # first row of each row's episode
    idx = np.arange(n)[:, None] - np.arange(window - 1, -1, -1)[None, :]
    idx = np.maximum(idx, first[:, None])
    return F[idx]


def padded_episodes(F: NDArray, episode: NDArray[np.int64]) -> tuple[NDArray, NDArray[np.int64], NDArray[np.int64]]:
    """``(E, T, d)`` the rows of each of the ``E`` (contiguous) episodes, zero-padded at the
    end to the longest ``T``; with each episode's first row index and length ``(E,)``."""
    n = len(F)
    starts = np.r_[0, np.flatnonzero(episode[1:] != episode[:-1]) + 1] if n else np.zeros(0, np.int64)
    lengths = np.diff(np.r_[starts, n])
    out = np.zeros((len(starts), int(lengths.max()) if n else 0, F.shape[1]), dtype=F.dtype)
    for k, (a, m) in enumerate(zip(starts, lengths)):
        out[k, :m] = F[a:a + m]
    return out, starts, lengths


@lru_cache(maxsize=None)
def _gru_class():
    torch = require("torch")   # here, so that importing the model (or the CLI) does not load torch

    class GRUNet(torch.nn.Module):
        """A one-layer GRU, then a linear layer to the logits: read at the window's last step
        (``forward``) or at every step of an episode (``steps``)."""

        def __init__(self, n_in: int, hidden: int, n_out: int):
            super().__init__()
            self.gru = torch.nn.GRU(n_in, hidden, batch_first=True)
            self.head = torch.nn.Linear(hidden, n_out)

        def forward(self, x):
            out, _ = self.gru(x)
            return self.head(out[:, -1])

        def steps(self, x, h=None):
            """``(batch, T, n_out)`` logits at every step, and the GRU's last state."""
            out, h = self.gru(x, h)
            return self.head(out), h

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
    """GRU (``hidden`` units) over windows of ``window`` standardized feature rows, or over
    the whole causal history of the episode (``window=None``: mini-batches of
    ``episodes_per_batch`` whole episodes, trained in chunks of ``chunk`` steps with the
    state carried across them, see :func:`~contactbench.learned.training.train`).

    ``fit(X, y, episode=..., eval_set=(X_val, y_val, episode_val))``; ``predict(X, episode=...)``.
    Without ``eval_set``, early stopping holds out ``validation_fraction`` of the training
    rows (windowed) or of the training episodes (``window=None``).
    """

    _parameter_constraints = {**_Neural._parameter_constraints, "window": (None, Number(low=1, integer=True)),
                              "hidden": Number(low=1, integer=True),
                              "episodes_per_batch": Number(low=1, integer=True), "chunk": Number(low=1, integer=True)}

    def __init__(self, task=None, *, features: str | None = "sensed", window: int | None = 8, hidden: int = 64,
                 epochs: int = 40, batch_size: int = 256, lr: float = 2e-3, weight_decay: float = 1e-4,
                 patience: int = 6, validation_fraction: float = 0.15, class_weight: str | None = None,
                 episodes_per_batch: int = 32, chunk: int = 25, random_state: int = 0):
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
        self.class_weight = class_weight
        self.episodes_per_batch = episodes_per_batch
        self.chunk = chunk
        self.random_state = random_state

    def fit(self, X: ArrayLike, y: ArrayLike, episode: ArrayLike | None = None,
            eval_set: tuple | None = None) -> "SequenceClassifier":
        check_params(self)
        X, y = validate_data(self, self._sensed(X), y, dtype=np.float64)
        codes = self._set_classes(y)
        if self.features == "sensed":
            warn_if_several_episodes(X, episode, "SequenceClassifier.fit")
        episode = episodes_of(episode, len(X))
        if self.window is None:
            return self._fit_episodes(self._transform(X, fit=True), codes, episode, eval_set)
        W = windows(self._transform(X, fit=True), episode, int(self.window))

        def eval_windows(Xv: NDArray, ev: tuple) -> NDArray:
            return windows(self._transform(Xv), episodes_of(ev[2] if len(ev) > 2 else None, len(Xv)), int(self.window))

        return self._fit_network(lambda: gru_net(W.shape[2], int(self.hidden), len(self.classes_)), W, codes,
                                 eval_set, eval_windows)

    def _fit_episodes(self, F: NDArray, codes: NDArray, episode: NDArray, eval_set: tuple | None):
        """Train on whole episodes: inputs ``(E, T, d)``, labels ``(E, T)`` padded with ``IGNORE``."""
        P, starts, lengths = padded_episodes(F, episode)
        labels = np.full(P.shape[:2], IGNORE, dtype=np.int64)
        for k, (a, m) in enumerate(zip(starts, lengths)):
            labels[k, :m] = codes[a:a + m]
        if eval_set is None:
            rng = np.random.default_rng(self.random_state)
            order = rng.permutation(len(P))
            k = int(round(self.validation_fraction * len(P))) if len(P) > 1 else 0
            val, tr = np.sort(order[:k]), np.sort(order[k:])
            train_in, train_codes, val_in, val_codes = P[tr], labels[tr], P[val], labels[val]
        else:
            Xv = validate_data(self, eval_set[0], dtype=np.float64, reset=False)
            cv = self._val_codes(eval_set[1])
            Pv, sv, lv = padded_episodes(self._transform(Xv), episodes_of(eval_set[2] if len(eval_set) > 2 else None,
                                                                          len(Xv)))
            val_codes = np.full(Pv.shape[:2], IGNORE, dtype=np.int64)
            for k, (a, m) in enumerate(zip(sv, lv)):
                val_codes[k, :m] = np.where(cv[a:a + m] >= 0, cv[a:a + m], IGNORE)
            train_in, train_codes, val_in = P, labels, Pv
        self.seen_ = np.isin(np.arange(len(self.classes_)), codes)
        seeded(self.random_state)
        net = gru_net(P.shape[2], int(self.hidden), len(self.classes_))
        self.module_ = net
        self.history_ = train(net, train_in, train_codes, val_in, val_codes, n_classes=len(self.classes_),
                              epochs=self.epochs, batch_size=int(self.episodes_per_batch), lr=self.lr,
                              weight_decay=self.weight_decay, patience=self.patience, seed=self.random_state,
                              class_weight=self._class_weights(train_codes), chunk=int(self.chunk))
        self.n_iter_ = self.history_["epochs_run"]
        return self

    def _proba_episodes(self, F: NDArray, episode: NDArray) -> NDArray[np.float64]:
        torch = require("torch")

        P, starts, lengths = padded_episodes(F, episode)
        out = np.empty((len(F), len(self.classes_)))
        with torch.no_grad():
            logits, _ = self.module_.steps(torch.as_tensor(P, dtype=torch.float32))
        for k, (a, m) in enumerate(zip(starts, lengths)):
            out[a:a + m] = self._proba_from_logits(logits[k, :m])
        return out

    def _proba_windows(self, W: NDArray) -> NDArray[np.float64]:
        torch = require("torch")

        with torch.no_grad():
            return self._proba_from_logits(self.module_(torch.as_tensor(W, dtype=torch.float32)))

    def predict_proba(self, X: ArrayLike, episode: ArrayLike | None = None) -> NDArray[np.float64]:
        check_is_fitted(self, "module_")
        X = validate_data(self, self._sensed(X), dtype=np.float64, reset=False)
        if self.features == "sensed":
            warn_if_several_episodes(X, episode, "SequenceClassifier.predict_proba")
        if self.window is None:
            return self._proba_episodes(self._transform(X), episodes_of(episode, len(X)))
        return self._proba_windows(windows(self._transform(X), episodes_of(episode, len(X)), int(self.window)))

    def stream(self) -> "SequenceStream":
        """An online classifier holding the current episode's last samples (see :class:`SequenceStream`)."""
        check_is_fitted(self, "module_")
        return SequenceStream(self)


class SequenceStream:
    """``update(x) -> (state, probabilities)`` per sample of one episode; ``reset()`` at a new one.

    The GRU's equations (``torch.nn.GRU``'s, gates in the order reset, update, new) in numpy,
    float32 as the network runs: each sample's input projection is computed once, when it
    arrives; with a window, the cell then runs over the window's last ``window`` projections
    from a zero state (as the batch does for every row), and over the whole episode it carries
    its state from sample to sample. The same probabilities as :meth:`SequenceClassifier.predict_proba`
    on the episode's rows in order, to float32's precision (a test); a sample that is not finite
    goes through ``predict_proba``, which refuses it.
    """

    def __init__(self, model: SequenceClassifier):
        self.model = model
        self._inputs = _row_inputs(model)
        gru, head = model.module_.gru, model.module_.head
        self._hidden = int(gru.hidden_size)

        def weights(t):
            return t.detach().numpy().copy()

        self._Wi, self._bi = weights(gru.weight_ih_l0).T.copy(), weights(gru.bias_ih_l0)   # (d, 3H), (3H,)
        self._Wh, self._bh = weights(gru.weight_hh_l0).T.copy(), weights(gru.bias_hh_l0)   # (H, 3H), (3H,)
        self._Wo, self._bo = weights(head.weight).T.copy(), weights(head.bias)             # (H, S), (S,)
        self.reset()

    def reset(self) -> None:
        self._projections: deque = deque(maxlen=int(self.model.window or 1))
        self._h = np.zeros(self._hidden, dtype=np.float32)    # the state over the episode (window=None)

    def _cell(self, gi: NDArray[np.float32], h: NDArray[np.float32]) -> NDArray[np.float32]:
        """One GRU step from state ``h`` given the input's projection ``gi`` (``W_i x + b_i``)."""
        H = self._hidden
        gh = h @ self._Wh + self._bh
        # the reset and update gates' sigmoids in one pass (element by element: the same numbers
        # as one pass each, with fewer calls — a window's cell runs once per row per step)
        rz = 1.0 / (1.0 + np.exp(-(gi[:2 * H] + gh[:2 * H])))
        r, z = rz[:H], rz[H:]
        n = np.tanh(gi[2 * H:] + r * gh[2 * H:])
        return (1.0 - z) * n + z * h

    def update(self, x: ArrayLike) -> tuple[str, NDArray[np.float64]]:
        f = self._inputs(x)
        if f is None:
            p = self.model.predict_proba(np.asarray(x, dtype=np.float64).reshape(1, -1))[0]
            return most_probable(self.model.classes_, p), p
        gi = f @ self._Wi + self._bi
        if self.model.window is None:
            self._h = h = self._cell(gi, self._h)
        else:
            if not self._projections:     # an episode's start: the window filled with its first row
                self._projections.extend([gi] * int(self.model.window))
            else:
                self._projections.append(gi)
            h = np.zeros(self._hidden, dtype=np.float32)
            for g in self._projections:
                h = self._cell(g, h)
        p = self._inputs.proba(h @ self._Wo + self._bo)
        return most_probable(self.model.classes_, p), p
