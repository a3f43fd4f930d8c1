"""The torch training loop the neural classifiers share: seeded, CPU, mini-batches, Adam,
early stopping on a validation set.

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

__all__ = ["train", "seeded", "holdout"]


def seeded(seed: int) -> None:
    """Seed torch's generator (the networks' initial weights). Nothing in contactbench draws
    from numpy's global generator — every draw has its own ``np.random.default_rng`` — so the
    caller's global numpy state is left alone."""
    import torch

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


def train(module, inputs: NDArray, codes: NDArray, val_inputs: NDArray | None, val_codes: NDArray | None, *,
          n_classes: int, epochs: int, batch_size: int, lr: float, weight_decay: float, patience: int,
          seed: int) -> dict:
    """Fit ``module`` (inputs → logits over ``n_classes``) in place; returns its history:
    ``epochs_run``, ``best_epoch``, ``train_loss``, ``val_loss`` (per epoch), ``seconds``."""
    import torch

    seeded(seed)
    gen = torch.Generator().manual_seed(int(seed))
    x = torch.as_tensor(inputs, dtype=torch.float32)
    y = torch.as_tensor(codes, dtype=torch.long)
    has_val = val_inputs is not None and len(val_inputs) > 0
    if has_val:
        xv = torch.as_tensor(val_inputs, dtype=torch.float32)
        yv = torch.as_tensor(val_codes, dtype=torch.long)
    opt = torch.optim.Adam(module.parameters(), lr=lr, weight_decay=weight_decay)
    loss_fn = torch.nn.CrossEntropyLoss()
    best, best_state, best_epoch, since = np.inf, copy.deepcopy(module.state_dict()), 0, 0
    history = {"train_loss": [], "val_loss": []}
    t0 = time.perf_counter()
    for epoch in range(epochs):
        module.train()
        order = torch.randperm(len(x), generator=gen)
        total = 0.0
        for start in range(0, len(x), batch_size):
            idx = order[start:start + batch_size]
            opt.zero_grad()
            loss = loss_fn(module(x[idx]), y[idx])
            loss.backward()
            opt.step()
            total += float(loss.detach()) * len(idx)
        history["train_loss"].append(total / max(len(x), 1))
        module.eval()
        with torch.no_grad():
            val = float(loss_fn(module(xv), yv)) if has_val else history["train_loss"][-1]
        history["val_loss"].append(val)
        if val < best - 1e-6:
            best, best_state, best_epoch, since = val, copy.deepcopy(module.state_dict()), epoch, 0
        else:
            since += 1
            if since >= patience:
                break
    module.load_state_dict(best_state)
    module.eval()
    history.update(epochs_run=len(history["train_loss"]), best_epoch=best_epoch,
                   seconds=time.perf_counter() - t0)
    return history
