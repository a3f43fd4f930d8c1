"""The simulated F/T sensor of one episode: filtering, offset, drift and noise.

What the sensor reads is built in the order a strain-gauge sensor builds it:

1. the physical wrench on the peg (the contact wrench, plus the peg's weight under gravity; or the
   wrist reading, :mod:`~contactbench.datasets.conditions`);
2. low-pass filtered, when ``bandwidth`` is set, by a first-order filter at that cutoff [Hz] run
   at the simulation's step (1 kHz), the way a sensor filters at its internal rate before it is
   sampled: ``y += α (x − y)`` with ``α = 1 − exp(−2π f_c dt)`` (a 5 Hz filter lags a step by
   about 32 ms, ``1 / (2π f_c)``);
3. plus the episode's constant offset (``bias``) and a drift growing linearly from the episode's
   start (``drift``: a rate per second, uniform in ``± drift ×`` the sensor box per axis, drawn
   once per episode);
4. plus the sample's noise (uniform in the box, or Gaussian), drawn per sample: the noise a
   datasheet states is the noise after the sensor's filter.

A careful user tares the offset away (``analytic+tare``, ``classify --bias K``); a tare cannot
remove a drift, which grows after it, nor the lag of a filter. Taken again wherever free space is
confirmed (``analytic+online-tare``), it removes the drift up to the last free stretch.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from contactbench.datasets.conditions import Conditions

__all__ = ["Sensor", "filter_gain"]


def filter_gain(bandwidth: float, time_step: float) -> float:
    """``α`` of the first-order low-pass filter at cutoff ``bandwidth`` [Hz] run every ``time_step`` [s]."""
    return 1.0 - math.exp(-2.0 * math.pi * bandwidth * time_step)


class Sensor:
    """One episode's sensor (see the module docstring).

    Parameters
    ----------
    conditions : Conditions
        The noise model and the filter's ``bandwidth``.
    box : ndarray (3,)
        The sensor box's half-widths [N, N, N·m].
    bias, drift : ndarray (3,)
        The episode's offset [N, N, N·m] and drift rate [N/s, N/s, N·m/s].
    time_step : float
        The simulation's step [s], at which :meth:`track` is called when :attr:`filtered`.
    """

    def __init__(self, conditions: Conditions, box: NDArray, bias: NDArray, drift: NDArray, time_step: float):
        self.conditions, self.box = conditions, np.asarray(box, dtype=float)
        self.bias, self.drift = np.asarray(bias, dtype=float), np.asarray(drift, dtype=float)
        self.filtered = conditions.bandwidth is not None
        self._gain = filter_gain(conditions.bandwidth, time_step) if self.filtered else 1.0
        self._state: NDArray | None = None

    def track(self, wrench: NDArray) -> None:
        """Feed the filter one step's physical wrench ``(3,)`` (only when :attr:`filtered`)."""
        w = np.asarray(wrench, dtype=float)
        self._state = w.copy() if self._state is None else self._state + self._gain * (w - self._state)

    def read(self, wrench: NDArray, time: float, rng: np.random.Generator) -> NDArray[np.float64]:
        """The reading ``(3,)`` at ``time`` [s from the episode's start] of the physical wrench
        ``wrench (3,)`` of this step; draws the sample's noise from ``rng``. Filtered, the reading
        is the filter's output (started at the first wrench it sees)."""
        if self.filtered:
            if self._state is None:
                self.track(wrench)
            w = self._state
        else:
            w = np.asarray(wrench, dtype=float)
        return w + self.conditions.noise_draw(rng, self.box) + self.bias + self.drift * time
