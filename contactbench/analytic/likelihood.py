"""The observation model: the density ``p(w | state, q)`` of the sensed wrench under each state.

The analytic classifier answers *which* states are compatible with a sample; a filter that
weighs them against each other over time needs *how well* each explains it. This module gives
that density from the sensor's noise model and a prior on contact forces, using the same
cones and the same compatibility test as the classifier.

Derivation
----------
Work with the scaled wrench ``w = (fx, fy, tau / L)`` [N] of the force domains (gripper frame,
torque about P_r, ``L`` the task's length), so that the three axes are comparable. The sensed
wrench is ``w = v + n``: ``v`` the true contact wrench, ``n`` the sensor's error.

* **Noise** ``n``: uniform in the sensor box ``B = [-b, b]`` with ``b = (sensor_force,
  sensor_force, sensor_torque / L)`` — the model the analytic test assumes — or Gaussian with
  ``2σ = b`` on each axis (``noise="gaussian"``). Its density is ``p_n``.
* **Free space** E0: ``v = 0`` (docs/architecture.md §4, labels.py: no contact carries force), so
  ``p(w | E0) = p_n(w)``; for the uniform box, ``1 / vol(B)`` inside the box.
* **A contact state** S: ``v`` lies in the state's cone ``K_S(q)`` (the cone of its DG
  generators, :class:`~contactbench.analytic.forces.ForceDomains`). Its prior: the magnitude
  ``r = |v|`` has the density ``p_r`` of a log-normal fitted on the training rows in contact
  (:meth:`WrenchLikelihood.fit`; a documented default without them), and the direction is
  uniform over the cone's directions, a solid angle ``Ω_S``. In polar coordinates
  (``dv = r² dr dΩ``) the density of ``v`` on the cone is ``p_r(r) / (r² Ω_S)``.
  The sensed wrench's density is the convolution ``∫ p_v(v | S) p_n(w − v) dv``. The box is
  small beside the forces that matter (0.1 N against newtons), so the prior's density is taken
  at ``v ≈ w`` over the support of the convolution, which is exactly the analytic DG test
  ``w ∈ K_S ⊕ B``::

      p(w | S) ≈ 1[w ∈ K_S ⊕ B] · p_r(r̃) / (r̃² Ω_S),   r̃² = |w|² + ρ²        (1)

  with ``ρ² = E|n|²``: near the cone's apex, where the noise is as large as the wrench, the
  convolution spreads the prior over the box, and ``r̃`` stands for that (at ``w = 0``, (1)
  is the prior's density at the noise's typical size instead of the prior's zero at ``r = 0``).

What follows from (1):

* **A near-zero wrench favours E0**: ``p(0 | E0) = 1 / vol(B)`` (1,500 N⁻³ at the paper's box)
  while a contact state's density there is ``p_r(ρ) / (ρ² Ω_S)``, small because contact forces
  are newtons, not tenths of a newton.
* **A sub-state is preferred over its superset** when both cones contain the wrench: the
  superset's cone holds the sub-state's, so ``Ω_super > Ω_sub`` and the ratio of densities is
  ``Ω_super / Ω_sub`` (an Occam factor: the extra contact must earn its place).
* **A wrench only the superset explains** gives the sub-state density 0.

``Ω_S`` is the solid angle of the state's bare cone at its witness (a per-state constant; the
cones move little with the sensed configuration where the state is a candidate), measured as
``4π`` times the share of ``resolution`` evenly spread directions (a Fibonacci sphere) inside
the cone, floored at half a direction's share.

The configuration
-----------------
By default the configuration enters as the hard DC test only (the candidates), which makes
every compatible state equally likely to have produced ``q``. That favours the states with
large configuration domains: a two-contact state such as the jam E5 lives on a thinner set
(two constraints held up to the uncertainty) than either of its one-contact sub-states, and
the wrench's Occam factor above favours the sub-states as well. With ``configuration=True``
the sensed configuration gets its own density, uniform over the state's domain::

    p(q | S) = 1[q ∈ DC_S] / vol(DC_S)                                            (2)

so that ``p(q, w | S) = p(q | S) · p(w | S, q)``: where the configuration is compatible with
the thin superset, its small volume pays for its wider cone. ``vol(DC_S)`` is measured as the
share of ``volume_samples`` configurations drawn uniformly (seeded) in the task's workspace that
the analytic configuration test accepts for S (floored at one sample), E0's included.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from contactbench.analytic.cones import in_cone_plus_box
from contactbench.analytic.forces import BLOCK_MODES, CONTACT_MODES, ForceDomains
from contactbench.params import Number, OneOf, check_arguments
from contactbench.schema import check_sensed
from contactbench.task import Task

__all__ = ["WrenchLikelihood", "configuration_volumes", "NOISE_MODELS", "DEFAULT_FORCE_MEDIAN", "DEFAULT_FORCE_LOG_SPREAD",
           "fibonacci_sphere", "solid_angle"]

NOISE_MODELS = ("uniform", "gaussian")
DEFAULT_FORCE_MEDIAN = 2.0      # N: the magnitude prior's median without training rows in contact
DEFAULT_FORCE_LOG_SPREAD = 1.0  # its standard deviation of log r
MIN_FIT_ROWS = 10               # contact rows needed to fit the magnitude prior
CHUNK = 4096                    # directions per cone test (bounded temporaries)
_SOLID_ANGLES: dict[tuple, NDArray[np.float64]] = {}   # (task, contact, block, resolution) -> Ω
_VOLUMES: dict[tuple, NDArray[np.float64]] = {}        # (task, contact, block, samples) -> vol(DC_S) share
VOLUME_SAMPLES = 200_000                              # configurations drawn to measure vol(DC_S)


def fibonacci_sphere(m: int) -> NDArray[np.float64]:
    """``m`` unit vectors ``(m, 3)`` spread evenly over the sphere (equal areas).

    Parameters
    ----------
    m : int
        How many.

    Returns
    -------
    ndarray of shape (m, 3)

    Examples
    --------
    >>> d = fibonacci_sphere(1000)
    >>> d.shape, bool(np.allclose(np.linalg.norm(d, axis=1), 1.0)), bool(abs(d.mean(axis=0)).max() < 1e-2)
    ((1000, 3), True, True)
    """
    k = np.arange(m) + 0.5
    z = 1.0 - 2.0 * k / m
    theta = math.pi * (1.0 + math.sqrt(5.0)) * k
    s = np.sqrt(1.0 - z * z)
    return np.stack([s * np.cos(theta), s * np.sin(theta), z], -1)


def solid_angle(G: NDArray, directions: NDArray) -> float:
    """The solid angle of the cone generated by ``G``, measured on a set of directions.

    Parameters
    ----------
    G : ndarray of shape (n, 3)
        The cone's generators (any lengths).
    directions : ndarray of shape (m, 3)
        Unit directions spread evenly over the sphere (:func:`fibonacci_sphere`).

    Returns
    -------
    float, [sr]
        ``4π`` times the share of the directions inside the cone, floored at half a
        direction's share (a cone thinner than the resolution is not given zero).

    Examples
    --------
    >>> octant = np.eye(3)
    >>> round(solid_angle(octant, fibonacci_sphere(20000)) / (np.pi / 2), 2)   # an eighth of 4π
    1.0
    """
    G = np.asarray(G, dtype=float)
    # only the directions of a spherical cap around the cone can be inside it: the cap of the
    # generators' largest angle from their mean direction holds the whole (convex) cone
    u = G / np.linalg.norm(G, axis=1, keepdims=True)
    axis = u.sum(axis=0)
    cand = directions
    if np.linalg.norm(axis) > 1e-9:
        axis /= np.linalg.norm(axis)
        cos_max = float((u @ axis).min())
        if cos_max > 1e-9:
            cand = directions[directions @ axis >= cos_max - 1e-9]
    inside = 0
    for k in range(0, len(cand), CHUNK):
        d = cand[k:k + CHUNK]
        inside += int(in_cone_plus_box(d, np.broadcast_to(G, (len(d), *G.shape)), np.zeros(3)).sum())
    return 4 * math.pi * max(inside, 0.5) / len(directions)


def configuration_volumes(task: Task, contact: str = "conditioned", block: str = "per-vertex",
                          samples: int = VOLUME_SAMPLES, seed: int = 0) -> NDArray[np.float64]:
    """``vol(DC_S)`` of every state as a share of the task's workspace: the share of ``samples``
    configurations drawn uniformly (seeded) in the workspace box that the analytic
    configuration test accepts, floored at one sample.

    Parameters
    ----------
    task : Task
        Its catalogue and workspace.
    contact, block : str
        The configuration test's options, as in :class:`~contactbench.analytic.AnalyticClassifier`.
    samples : int
        Configurations drawn.
    seed : int
        Their seed.

    Returns
    -------
    ndarray of shape (n_states,)
        Shares in (0, 1], in catalogue order.
    """
    from contactbench.analytic.classifier import AnalyticClassifier   # the classifier imports nothing of this module

    clf = AnalyticClassifier(task, contact=contact, block=block)
    rng = np.random.default_rng(seed)
    low, high = task.workspace.low, task.workspace.high
    hits = np.zeros(len(task.states))
    for start in range(0, samples, 50_000):
        q = low + (high - low) * rng.random((min(50_000, samples - start), 3))
        hits += clf.config_compatible(np.c_[q, np.zeros((len(q), 3))]).sum(axis=0)
    return np.maximum(hits, 1.0) / samples


class WrenchLikelihood:
    """``log p(w | state, q)`` for every catalogue state (see the module docstring).

    Parameters
    ----------
    task : Task
        The task: its catalogue, its force domains and its sensor box.
    contact, block : str
        The force domains' options, as in :class:`~contactbench.analytic.AnalyticClassifier`.
    noise : {"uniform", "gaussian"}
        The sensor error: uniform in the box, or Gaussian with ``2σ`` the box.
    resolution : int
        Directions on the sphere used to measure each cone's solid angle.
    configuration : bool
        Add the configuration's density (2) of the module docstring.
    occam : float
        The exponent ``α`` of the solid angle in (1), ``Ω_S^-α``: 1 is the derivation's uniform
        direction prior; below 1 the extra contact of a superset pays less for its wider cone
        (the directions of real contact wrenches are not uniform over the cone: they gather
        where the motion pushes). 0 drops the Occam factor.

    Attributes
    ----------
    solid_angle_ : ndarray of shape (n_states,), [sr]
        ``Ω_S`` of each state (NaN for E0).
    log_median_, log_spread_ : float
        The magnitude prior: ``log r ~ N(log_median_, log_spread_²)``, r in N.
    volume_ : ndarray of shape (n_states,) or None
        ``vol(DC_S)`` as a share of the workspace (with ``configuration=True``).

    Examples
    --------
    >>> from contactbench import Task
    >>> from contactbench.analytic import AnalyticClassifier
    >>> task = Task.paper()
    >>> clf = AnalyticClassifier(task)
    >>> X = np.r_[task.state("E1").witness.pose, 0.0, 0.0, 0.0][None]     # E1's pose, no force
    >>> ll = WrenchLikelihood(task).fit().log_likelihood(X, clf.candidates(X))
    >>> bool(ll[0, 0] > ll[0, task.state_order.index("E1")])               # E0 explains it better
    True
    """

    def __init__(self, task: Task, *, contact: str = "conditioned", block: str = "per-vertex",
                 noise: str = "uniform", resolution: int = 20000, configuration: bool = False, occam: float = 1.0):
        check_arguments("WrenchLikelihood", {"contact": OneOf(CONTACT_MODES), "block": OneOf(BLOCK_MODES),
                                             "noise": OneOf(NOISE_MODELS), "resolution": Number(low=100, integer=True),
                                             "occam": Number(low=0, high=1)},
                        contact=contact, block=block, noise=noise, resolution=resolution, occam=occam)
        self.task = Task.load(task)
        self.contact, self.block, self.noise, self.resolution = contact, block, noise, resolution
        self.configuration = bool(configuration)
        self.occam = float(occam)
        self.fd = ForceDomains(self.task, contact=contact, block=block)
        b = self.fd.box                                   # (3,) half-widths, scaled units [N]
        if noise == "uniform":
            self._log_e0_peak = -float(np.sum(np.log(2 * b)))
            self.rho2 = float(np.sum(b ** 2) / 3.0)
        else:
            self.sigma = b / 2.0
            self._log_e0_peak = -float(np.sum(np.log(np.sqrt(2 * np.pi) * self.sigma)))
            self.rho2 = float(np.sum(self.sigma ** 2))
        key = (self.task, contact, block, int(resolution))
        if key not in _SOLID_ANGLES:
            _SOLID_ANGLES[key] = self._solid_angles()
        self.solid_angle_ = _SOLID_ANGLES[key]
        self.volume_ = None
        if self.configuration:
            vkey = (self.task, contact, block, VOLUME_SAMPLES)
            if vkey not in _VOLUMES:
                _VOLUMES[vkey] = configuration_volumes(self.task, contact, block, VOLUME_SAMPLES)
            self.volume_ = _VOLUMES[vkey]
        self.log_median_, self.log_spread_ = math.log(DEFAULT_FORCE_MEDIAN), DEFAULT_FORCE_LOG_SPREAD

    def _solid_angles(self) -> NDArray[np.float64]:
        dirs = fibonacci_sphere(int(self.resolution))
        out = np.full(len(self.task.states), np.nan)
        for j, s in enumerate(self.task.states):
            if not s.contacts or s.witness is None:
                continue
            X = np.r_[s.witness.pose, 0.0, 0.0, 0.0][None]
            G = self.fd.state_generators(self.fd.generators(X, set(s.contacts)), s.contacts)[0]
            out[j] = solid_angle(G, dirs)
        return out

    def fit(self, X: ArrayLike | None = None, y: ArrayLike | None = None) -> "WrenchLikelihood":
        """Fit the magnitude prior on training rows in contact (labels other than E0 and
        other/outside); fewer than ``MIN_FIT_ROWS`` of them keep the default prior.

        Parameters
        ----------
        X : array_like of shape (N, 6), optional
            Sensed samples ``[x, y, phi, fx, fy, tau]``.
        y : array_like of shape (N,), optional
            Their states.

        Returns
        -------
        WrenchLikelihood
            ``self``.
        """
        if X is None or y is None:
            return self
        X = check_sensed(X)
        y = np.asarray(y, dtype=object)
        contact = np.isin(y, self.task.state_order[1:])
        r = np.linalg.norm(self.scaled(X[contact]), axis=1)
        r = r[r > 0]
        if len(r) >= MIN_FIT_ROWS:
            logs = np.log(r)
            self.log_median_, self.log_spread_ = float(logs.mean()), float(max(logs.std(), 1e-3))
        return self

    def scaled(self, X: NDArray) -> NDArray[np.float64]:
        """The scaled wrenches ``(N, 3)`` [N] of samples ``X (N, 6)``: ``(fx, fy, tau / L)``."""
        return X[:, 3:6] / np.array([1.0, 1.0, self.fd.length])

    def log_magnitude_prior(self, r: ArrayLike) -> NDArray[np.float64]:
        """``log p_r(r)`` of the log-normal magnitude prior, ``r`` [N]."""
        r = np.maximum(np.asarray(r, dtype=float), 1e-300)
        z = (np.log(r) - self.log_median_) / self.log_spread_
        return -0.5 * z * z - np.log(r * self.log_spread_ * math.sqrt(2 * math.pi))

    def log_likelihood(self, X: ArrayLike, candidates: NDArray[np.bool_]) -> NDArray[np.float64]:
        """``log p(w | S, q)`` of each sample under each state: (1) of the module docstring.

        Parameters
        ----------
        X : array_like of shape (N, 6)
            Sensed samples ``[x, y, phi, fx, fy, tau]`` [m, m, rad, N, N, N·m].
        candidates : ndarray of shape (N, S), bool
            The analytic candidates of the same task and options (DC and DG): the support.

        Returns
        -------
        ndarray of shape (N, S)
            Natural log-densities [log N⁻³ of the scaled wrench]; ``-inf`` off the support.
        """
        X = check_sensed(X)
        w = self.scaled(X)
        r2 = np.einsum("nk,nk->n", w, w) + self.rho2
        contact = (self.log_magnitude_prior(np.sqrt(r2)) - np.log(r2))[:, None] \
            - self.occam * np.log(self.solid_angle_)[None, :]
        if self.noise == "uniform":
            e0 = np.full(len(X), self._log_e0_peak)
        else:
            e0 = self._log_e0_peak - 0.5 * np.sum((w / self.sigma) ** 2, axis=1)
        contact[:, 0] = e0
        if self.volume_ is not None:
            contact = contact - np.log(self.volume_)[None, :]
        return np.where(np.asarray(candidates, dtype=bool), contact, -np.inf)
