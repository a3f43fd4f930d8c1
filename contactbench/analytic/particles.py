"""A particle filter over (contact formation, geometric deviations), after Meeussen et al. and
Gadeyne et al.: the state estimate and a calibration of the episode's geometry at once.

Each particle carries a catalogue state and the deviations of the uncertainty model that stay
fixed through an episode (docs/architecture.md §4): the block's placement (a rigid motion: translation
``(bx, by)`` [m] and rotation ``bα`` [rad] about its centroid), the grasp's offset (``(gx, gy)``
[m], ``gα`` [rad]) and the robot's sensing error (``(rx, ry)`` [m], ``rφ`` [rad]). Per sample:

1. **Move**: the state follows the transition matrix counted on the training episodes and
   smoothed on G-Nom (:func:`~contactbench.analytic.filters.transition_matrix`); the
   deviations are roughened by a small random walk (``roughening`` × their bounds), the
   usual remedy for a static parameter's particle impoverishment.
2. **Weigh**: by the wrench likelihood of the particle's state
   (:class:`~contactbench.analytic.likelihood.WrenchLikelihood`, on the analytic candidates)
   and by how well the particle's geometry explains the sensed configuration: with the actual
   pose ``q = q_sensed − robot error``, each contact of the state has a residual — the
   distance from its vertex to its edge on the particle's polygons — and the factor is
   ``exp(−Σ residual² / (2 σ²))`` with ``σ`` the shape bound (the per-vertex error no particle
   carries). The factor is a consistency score in (0, 1], not a density over configurations:
   a density would favour states with more contacts for the dimension of their manifold alone
   (a two-contact state's configurations form a curve, free space a volume).
3. **Resample** (systematic) when the effective sample size falls below half the particles.

**Why the particles do not starve** (Koval et al.: particles on contact manifolds starve when
the state's pose must satisfy contact constraints exactly): the pose is not a particle — it is
sensed — and the contact constraint enters as the soft residual above with the scale of the
unmodelled shape error, so a particle near the manifold keeps weight; the roughening keeps
the deviations from collapsing onto one value; and the state moves along G-Nom with a floor on
every transition, so a state every particle has left can come back.

The estimate is the state with the most weight; the deviations' estimate is the weighted mean
(:attr:`ParticleStream.deviations`): block placement, grasp offset and robot error, a
calibration by-product. Contact observes only how the peg sits relative to the block, so the
three are not identifiable one by one (a block moved right and a robot error to the left
explain the same contacts); what the contacts do observe is
:meth:`ParticleStream.relative_placement`, the offset of the actual peg frame from where the
sensed pose and the nominal geometry put it, relative to the block.

Examples
--------
>>> from contactbench import Task
>>> from contactbench.analytic.plotting import example_sample
>>> task = Task.paper()
>>> X = np.stack([example_sample(task, "E1")] * 3 + [example_sample(task, "E5")] * 3)
>>> pf = ParticleFilter(task, n_particles=200).fit(X, ["E1"] * 3 + ["E5"] * 3, episode=[0] * 6)
>>> pf.predict(X, episode=[0] * 6)[[0, -1]].tolist()
['E1', 'E5']
"""

from __future__ import annotations


import numpy as np
from numpy.typing import ArrayLike, NDArray
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.utils.validation import check_is_fitted

from contactbench.analytic import kernel
from contactbench.analytic.classifier import AnalyticClassifier
from contactbench.analytic.filters import transition_matrix
from contactbench.analytic.likelihood import WrenchLikelihood
from contactbench.contacts import contact_features
from contactbench.geometry import rotate
from contactbench.params import Number, check_params
from contactbench.schema import check_labels, check_sensed, episodes_of, warn_if_several_episodes, most_probable
from contactbench.task import Task

__all__ = ["ParticleFilter", "ParticleStream", "DEVIATION_NAMES"]

DEVIATION_NAMES = ("block_x", "block_y", "block_angle", "grasp_x", "grasp_y", "grasp_angle",
                   "robot_x", "robot_y", "robot_angle")


def _disk(rng: np.random.Generator, radius: float, n: int) -> NDArray:
    r = radius * np.sqrt(rng.uniform(0.0, 1.0, n))
    a = rng.uniform(0.0, 2 * np.pi, n)
    return np.stack([r * np.cos(a), r * np.sin(a)], -1)


class ParticleFilter(ClassifierMixin, BaseEstimator):
    """Contact formation and geometry tracked by particles (see the module docstring).

    Parameters
    ----------
    task : Task, path or name
    n_particles : int
    roughening : float
        The deviations' random walk per sample, as a share of each bound.
    smoothing, floor : float
        The transitions' pseudo-counts (as in :class:`~contactbench.analytic.filters.HistoryFilter`).
    random_state : int
        The particles' seed (each episode starts from it, so that a sample's estimate does not
        depend on the episodes before it).

    Examples
    --------
    >>> from contactbench import Task
    >>> ParticleFilter(Task.paper(), n_particles=100).n_particles
    100
    """

    _parameter_constraints = {"n_particles": Number(low=10, integer=True), "roughening": Number(low=0),
                              "smoothing": Number(low=0), "floor": Number(low=0),
                              "random_state": Number(low=0, integer=True)}

    def __init__(self, task=None, *, n_particles: int = 1000, roughening: float = 0.01, smoothing: float = 1.0,
                 floor: float = 1e-3, random_state: int = 0):
        self.task = task
        self.n_particles = n_particles
        self.roughening = roughening
        self.smoothing = smoothing
        self.floor = floor
        self.random_state = random_state

    def fit(self, X: ArrayLike, y: ArrayLike, episode: ArrayLike | None = None) -> "ParticleFilter":
        """Fit the transitions, the initial distribution and the force prior on training rows."""
        check_params(self)
        X = check_sensed(X)
        task = Task.load(self.task)
        y = check_labels(y, task.state_order)
        warn_if_several_episodes(X, episode, "ParticleFilter.fit")
        self.analytic_ = AnalyticClassifier(task).fit(X, y)
        self.classes_ = np.asarray(task.state_order, dtype=object)
        index = {s: i for i, s in enumerate(self.classes_)}
        labels = np.array([index[v] for v in y], dtype=np.int64)
        self.transitions_ = transition_matrix(labels, episodes_of(episode, len(labels)), task.graph.matrix(),
                                              float(self.smoothing), float(self.floor))
        counts = np.bincount(labels, minlength=len(self.classes_)).astype(float) + 1e-6
        self.initial_ = counts / counts.sum()
        self.likelihood_ = WrenchLikelihood(task).fit(X, y)
        self._geometry(task)
        return self

    def _geometry(self, task: Task) -> None:
        """What a weighing step needs of the task, as arrays (fixed per fit)."""
        contacts = task.all_contacts
        f = contact_features(contacts, task.block.vertices, task.peg.vertices)
        self.features_ = f
        names = {c.name: k for k, c in enumerate(contacts)}
        # each state's contacts as indices into task.all_contacts, padded with -1
        width = max(1, max(len(s.contacts) for s in task.states))
        self.state_contacts_ = np.full((len(self.classes_), width), -1, dtype=np.int64)
        for j, s in enumerate(task.states):
            self.state_contacts_[j, :len(s.contacts)] = sorted(names[c] for c in s.contacts)
        b = task.bounds
        centroid = task.block.vertices.mean(axis=0)
        reach = float(np.max(np.linalg.norm(task.block.vertices - centroid, axis=1)))
        self.centroid_ = centroid
        self.scale_ = np.array([b.block_position, b.block_position, b.block_position / (2 * reach),
                                b.grasp_position, b.grasp_position, b.grasp_angle,
                                b.robot_position, b.robot_position, b.robot_angle])
        self.sigma_ = max(b.shape, 1e-4)
        self.grasp_ = task.grasp.copy()

    def prior_particles(self, rng: np.random.Generator) -> NDArray[np.float64]:
        """``(n, 9)`` deviations drawn uniformly in the bounds (see :data:`DEVIATION_NAMES`)."""
        n = int(self.n_particles)
        s = self.scale_
        d = np.empty((n, 9))
        d[:, 0:2] = _disk(rng, s[0], n)
        d[:, 2] = rng.uniform(-1, 1, n) * s[2]
        d[:, 3:5] = _disk(rng, s[3], n)
        d[:, 5] = rng.uniform(-1, 1, n) * s[5]
        d[:, 6:8] = _disk(rng, s[6], n)
        d[:, 8] = rng.uniform(-1, 1, n) * s[8]
        return d

    def residual2(self, x: NDArray, dev: NDArray, states: NDArray, *, compiled: bool | None = None) -> NDArray[np.float64]:
        """``(n,)``: the sum over the contacts of each particle's state of the squared distance
        [m²] from the contact's vertex to its edge on the particle's geometry, at the actual pose
        the particle implies for sample ``x (6,)`` (0 for free space).

        ``compiled``: None, through :func:`~contactbench.analytic.kernel.residual2` where numba
        is installed; False, numpy only (the reference, below)."""
        if kernel.AVAILABLE if compiled is None else compiled:
            return kernel.residual2(x, dev, states, self.state_contacts_, self.features_, self.centroid_, self.grasp_)
        # x and y apart, each angle's cosine and sine taken once: the same operations, in the same
        # order, as geometry.rotate and geometry.point_segment_distance (the same bits), without
        # their per-call stacking, which was most of a 1,000-particle step
        f = self.features_
        idx = self.state_contacts_[states]                                 # (n, C), -1: none
        used = idx >= 0
        k = np.where(used, idx, 0)
        q = x[:3][None, :] - dev[:, 6:9]                                   # actual poses (n, 3)
        gx, gy = self.grasp_[0] + dev[:, 3], self.grasp_[1] + dev[:, 4]
        c, s = np.cos(q[:, 2]), np.sin(q[:, 2])
        ox, oy = q[:, 0] + (c * gx - s * gy), q[:, 1] + (s * gx + c * gy)     # peg frame in the world (n,)
        theta = q[:, 2] + self.grasp_[2] + dev[:, 5]
        ct, st = np.cos(theta)[:, None], np.sin(theta)[:, None]
        cb, sb = np.cos(dev[:, 2])[:, None], np.sin(dev[:, 2])[:, None]    # the block's rigid motion
        (cx, cy), (dx, dy) = self.centroid_, (dev[:, 0:1], dev[:, 1:2])

        def peg(v):
            vx, vy = v[..., 0], v[..., 1]
            return ox[:, None] + (ct * vx - st * vy), oy[:, None] + (st * vx + ct * vy)

        def moved(v):
            ux, uy = v[..., 0] - cx, v[..., 1] - cy
            return cx + (cb * ux - sb * uy) + dx, cy + (sb * ux + cb * uy) + dy

        def either(v, first, second):
            (ax, ay), (bx, by) = first(v), second(v)
            return np.where(one, ax, bx), np.where(one, ay, by)

        one = f.type1[k]
        (px, py), (ax, ay), (bx, by) = (either(f.point[k], peg, moved), either(f.edge_a[k], moved, peg),
                                        either(f.edge_b[k], moved, peg))   # (n, C) each, world
        ex, ey = bx - ax, by - ay
        wx, wy = px - ax, py - ay
        t = np.clip((wx * ex + wy * ey) / np.maximum(ex * ex + ey * ey, 1e-300), 0.0, 1.0)
        rx, ry = wx - t * ex, wy - t * ey
        return np.sum(np.where(used, np.sqrt(rx * rx + ry * ry) ** 2, 0.0), axis=1)

    def predict_proba(self, X: ArrayLike, episode: ArrayLike | None = None) -> NDArray[np.float64]:
        """``(N, S)``: each sample's weighted share of particles in each state (causal, per episode)."""
        check_is_fitted(self, "transitions_")
        X = check_sensed(X)
        warn_if_several_episodes(X, episode, "ParticleFilter.predict_proba")
        ep = episodes_of(episode, len(X))
        out = np.empty((len(X), len(self.classes_)))
        stream = self.stream()
        for i in range(len(X)):
            if i and ep[i] != ep[i - 1]:
                stream.reset()
            out[i] = stream.update(X[i])[1]
        return out

    def predict(self, X: ArrayLike, episode: ArrayLike | None = None) -> NDArray:
        p = self.predict_proba(X, episode=episode)
        return most_probable(self.classes_, p)

    def stream(self) -> "ParticleStream":
        """The online filter of one episode at a time."""
        check_is_fitted(self, "transitions_")
        return ParticleStream(self)


class ParticleStream:
    """``update(x) -> (state, probabilities)`` per sample; ``reset()`` at a new episode.

    :attr:`deviations` is the current weighted mean of the particles' deviations ``(9,)``
    (:data:`DEVIATION_NAMES`).

    Examples
    --------
    >>> from contactbench import Task
    >>> from contactbench.analytic.plotting import example_sample
    >>> task = Task.paper()
    >>> x = example_sample(task, "E1")
    >>> s = ParticleFilter(task, n_particles=100).fit(x[None], ["E1"]).stream()
    >>> s.update(x)[0], s.deviations.shape
    ('E1', (9,))
    """

    def __init__(self, model: ParticleFilter):
        self.model = model
        self._cum = np.cumsum(model.transitions_, axis=1)
        self.reset()

    def reset(self) -> None:
        m = self.model
        self.rng = np.random.default_rng(int(m.random_state))
        self.dev = m.prior_particles(self.rng)
        self.state = self.rng.choice(len(m.classes_), size=int(m.n_particles), p=m.initial_)
        self.weight = np.full(int(m.n_particles), 1.0 / int(m.n_particles))
        self.started = False

    @property
    def deviations(self) -> NDArray[np.float64]:
        return self.weight @ self.dev

    def relative_placement(self, phi: float) -> NDArray[np.float64]:
        """The weighted mean ``(2,)`` [m, world] of what contact observes at sensed orientation
        ``phi`` [rad]: the peg frame's offset relative to the block, ``R(phi − rφ) g − r − b``
        (``g`` the grasp offset, ``r`` the robot error, ``b`` the block's shift)."""
        d = self.dev
        return self.weight @ (rotate(phi - d[:, 8], d[:, 3:5]) - d[:, 6:8] - d[:, 0:2])

    def update(self, x: ArrayLike) -> tuple[str, NDArray[np.float64]]:
        m = self.model
        x = check_sensed(np.asarray(x, dtype=float).reshape(1, -1))
        n = int(m.n_particles)
        if self.started:   # move: the states along the transitions, the deviations by roughening
            u = self.rng.random(n)
            if kernel.AVAILABLE:
                self.state = kernel.moved_states(self._cum, self.state, u)
            else:
                self.state = np.minimum((self._cum[self.state] < u[:, None]).sum(axis=1), len(m.classes_) - 1)
            self.dev = self.dev + self.rng.normal(size=self.dev.shape) * (m.scale_ * m.roughening)
        self.started = True
        cand = m.analytic_.candidates(x)
        ll = m.likelihood_.log_likelihood(x, cand)[0]                       # (S,)
        logw = np.log(self.weight + 1e-300) + ll[self.state] \
            - m.residual2(x[0], self.dev, self.state) / (2 * m.sigma_ ** 2)
        if not np.isfinite(logw).any():   # no particle explains the sample: restart from the candidates
            self.state = self.rng.choice(len(m.classes_), size=n, p=m.analytic_.proba_from_candidates(cand, x)[0])
            logw = -m.residual2(x[0], self.dev, self.state) / (2 * m.sigma_ ** 2)
        logw -= logw.max()
        w = np.exp(logw)
        self.weight = w / w.sum()
        proba = np.bincount(self.state, weights=self.weight, minlength=len(m.classes_))
        if 1.0 / np.sum(self.weight ** 2) < n / 2:   # systematic resampling
            edges = np.cumsum(self.weight)
            edges[-1] = 1.0
            pick = np.searchsorted(edges, (self.rng.random() + np.arange(n)) / n)
            self.state, self.dev = self.state[pick], self.dev[pick]
            self.weight = np.full(n, 1.0 / n)
        return most_probable(m.classes_, proba), proba
