"""Online use in a control loop: one sample at a time, with the history held by the stream.

``stream(model)`` gives an object with ``update(x) -> (state, probabilities)`` (``x`` the
six sensed values of the newest sample) and ``reset()`` (a new episode). Models with
history (the GRU, the filters, hybrids over them) have their own streams that give the
same numbers as their batch ``predict_proba`` over the episode; any other model is
stateless and classifies each sample alone.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from contactbench.schema import most_probable

__all__ = ["stream", "StatelessStream"]


class StatelessStream:
    def __init__(self, model):
        self.model = model

    def reset(self) -> None:
        pass

    def update(self, x: ArrayLike) -> tuple[str, NDArray[np.float64]]:
        p = self.model.predict_proba(np.asarray(x, dtype=float).reshape(1, -1))[0]
        return most_probable(self.model.classes_, p), p


def stream(model):
    """The online form of a fitted model (see the module docstring)."""
    if hasattr(model, "stream"):
        return model.stream()
    return StatelessStream(model)
