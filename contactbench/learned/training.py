"""The torch training loop the neural classifiers share: seeded, CPU, mini-batches, Adam,
early stopping on a validation set.

Rows are samples (``inputs (n, ...)``, ``codes (n,)``: the MLP, the windowed GRU) or whole
episodes (``inputs (n_episodes, T, d)`` padded at the end, ``codes (n_episodes, T)`` with
``IGNORE`` on the padding: the GRU over the whole history). The loss is the mean cross-entropy
over the labelled entries, each class weighted by ``class_weight`` when given.

The validation set is the caller's (``eval_set=(X_val, y_val)``, the dataset's ``val``
split in the comparison) or, without one, a stratified ``validation_fraction`` of the
training rows (at least one class member stays in training). Training stops after
``patience`` epochs without a better validation loss and keeps the best weights.
"""

from __future__ import annotations

import copy
import time

import numpy as np
from numpy.typing import NDArray
from contactbench.extras import require

__all__ = ["train", "seeded", "holdout", "balanced_weights", "IGNORE"]

IGNORE = -100   # the label of padding (torch's default ignore_index)


def seeded(seed: int) -> None:
    """Seed torch's generator (the networks' initial weights). Nothing in contactbench draws
    from numpy's global generator — every draw has its own ``np.random.default_rng`` — so the
    caller's global numpy state is left alone."""
    torch = require("torch")

    torch.manual_seed(int(seed))


def holdout(codes: NDArray[np.int64], fraction: float, seed: int) -> tuple[NDArray, NDArray]:
    """Stratified split of row indices into (train, validation): ``fraction`` of each class
    (rounded) to validation, a class of one row kept in training.

    Not ``train_test_split(stratify=...)``: it refuses a class with a single row, and small
    training sets (the data-efficiency subsets) have them.
    """
    rng = np.random.default_rng(seed)
    train, val = [], []
    for c in np.unique(codes):
        rows = rng.permutation(np.flatnonzero(codes == c))
        k = int(round(fraction * len(rows))) if len(rows) > 1 else 0
        val.append(rows[:k])
        train.append(rows[k:])
    return np.sort(np.concatenate(train)), np.sort(np.concatenate(val))


def balanced_weights(codes: NDArray[np.int64], n_classes: int) -> NDArray[np.float64]:
    """``(n_classes,)`` class weights ``n / (k * count)`` over the ``k`` classes present (the
    rule of scikit-learn's ``class_weight="balanced"``); absent classes weigh 0. ``IGNORE``
    entries do not count."""
    codes = np.asarray(codes).ravel()
    counts = np.bincount(codes[codes >= 0], minlength=n_classes).astype(float)
    present = counts > 0
    out = np.zeros(n_classes)
    out[present] = counts.sum() / (present.sum() * counts[present])
    return out


def train(module, inputs: NDArray, codes: NDArray, val_inputs: NDArray | None, val_codes: NDArray | None, *,
          n_classes: int, epochs: int, batch_size: int, lr: float, weight_decay: float, patience: int,
          seed: int, class_weight: NDArray | None = None, chunk: int | None = None) -> dict:
    """Fit ``module`` (inputs → logits over ``n_classes``) in place; returns its history:
    ``epochs_run``, ``best_epoch``, ``train_loss``, ``val_loss`` (per epoch), ``seconds``,
    ``converged`` (stopped by ``patience`` before ``epochs``).

    With ``chunk``, the rows are whole episodes and ``module.steps(x, h) -> (logits, h)`` a
    recurrent network: each mini-batch of ``batch_size`` episodes is run from its start in
    chunks of ``chunk`` steps, the state carried from chunk to chunk and one update per chunk
    (truncated back-propagation through time: the state at step t holds the whole history,
    the gradient reaches back ``chunk`` steps). The validation loss runs whole episodes.
    """
    torch = require("torch")

    seeded(seed)
    gen = torch.Generator().manual_seed(int(seed))
    x = torch.as_tensor(inputs, dtype=torch.float32)
    y = torch.as_tensor(codes, dtype=torch.long)
    has_val = val_inputs is not None and len(val_inputs) > 0
    if has_val:
        xv = torch.as_tensor(val_inputs, dtype=torch.float32)
        yv = torch.as_tensor(val_codes, dtype=torch.long)
    opt = torch.optim.Adam(module.parameters(), lr=lr, weight_decay=weight_decay)
    weight = None if class_weight is None else torch.as_tensor(class_weight, dtype=torch.float32)
    cross_entropy = torch.nn.CrossEntropyLoss(weight=weight, ignore_index=IGNORE)

    def loss_fn(logits, target):
        return cross_entropy(logits.reshape(-1, n_classes), target.reshape(-1))

    def predict(inputs):
        return module.steps(inputs)[0] if chunk else module(inputs)

    def updates(idx):
        """Mini-batch updates on the rows ``idx``; yields each one's loss and its weight."""
        if not chunk:
            opt.zero_grad()
            loss = loss_fn(module(x[idx]), y[idx])
            loss.backward()
            opt.step()
            yield float(loss.detach()), len(idx)
            return
        xb, yb, h = x[idx], y[idx], None
        for t in range(0, int((yb != IGNORE).any(dim=0).nonzero().max()) + 1, chunk):
            opt.zero_grad()
            logits, h = module.steps(xb[:, t:t + chunk], h)
            target = yb[:, t:t + chunk]
            loss = loss_fn(logits, target)
            loss.backward()
            opt.step()
            h = h.detach()
            yield float(loss.detach()), int((target != IGNORE).sum())

    best, best_state, best_epoch, since, converged = np.inf, copy.deepcopy(module.state_dict()), 0, 0, False
    history = {"train_loss": [], "val_loss": []}
    t0 = time.perf_counter()
    for epoch in range(epochs):
        module.train()
        order = torch.randperm(len(x), generator=gen)
        total, count = 0.0, 0
        for start in range(0, len(x), batch_size):
            for loss, n in updates(order[start:start + batch_size]):
                total, count = total + loss * n, count + n
        history["train_loss"].append(total / max(count, 1))
        module.eval()
        with torch.no_grad():
            val = float(loss_fn(predict(xv), yv)) if has_val else history["train_loss"][-1]
        history["val_loss"].append(val)
        if val < best - 1e-6:
            best, best_state, best_epoch, since = val, copy.deepcopy(module.state_dict()), epoch, 0
        else:
            since += 1
            if since >= patience:
                converged = True
                break
    module.load_state_dict(best_state)
    module.eval()
    history.update(epochs_run=len(history["train_loss"]), best_epoch=best_epoch,
                   seconds=time.perf_counter() - t0, converged=converged)
    return history
