"""Configuration domains DC (and DCr) of basic contacts (docs/architecture.md §5, the paper's §3, §5.1).

A basic contact can take place at a sensed gripper configuration ``q = (x, y, phi)`` when the
uncertainty region of its vertex and that of its edge meet in physical space. With the
bounds of docs/architecture.md §4 both regions are a core swept by the angular errors, dilated by the
positional ones, so the test is *the sensed position lies within distance ``R`` of a convex
set* ``Q(phi)``:

* type 1 (peg vertex v on block edge a–b):  ``Q = conv{a, b} ⊕ −R(phi) K(v)``,
* type 2 (block vertex w on peg edge v1–v2): ``Q = {w} ⊕ −R(phi) conv(K(v1) ∪ K(v2))``,

where ``K(v) = {R(ψ)[g + R(g_angle + δ) v] : |ψ| <= robot angle, |δ| <= grasp angle}`` is the
swept position of a peg point relative to P_r (``g`` the grasp position), and
``R = 2·shape + block_position + grasp_position (+ robot_position for DC)``: the block
feature moves within ``shape + block_position``, the peg feature within ``shape``, the peg
in the gripper within ``grasp_position``, the robot within ``robot_position``.

Because ``Q(phi)`` is ``Q(0)`` rotated, nothing is sliced: the test is exact at the sensed
orientation. ``dist(p, Q) <= R`` is checked on ``N_DIRECTIONS`` directions ``u`` as
``u·p <= h_Q(u) + R`` (a sound superset, within ``R (1/cos(π/N) - 1)`` ≈ 5 µm of the rounded
set), with the support function of ``K`` tabulated once on ``N_TABLE`` directions and read
conservatively. The block's placement enters each single contact the same way whether it is
per-vertex or rigid (a rigid displacement is at most ``block_position`` at every point of an
edge), so DC does not depend on the ``block`` option.

The swept-support table is most of building a task's domains (a fifth of classifying a short
log): it is kept on disk beside the state catalogue (:func:`~contactbench.catalogue.cache.cache_dir`,
``CONTACTBENCH_CACHE=off`` switches it off), keyed by everything it is computed from — the peg's
vertices, the grasp, the angular bounds, the table's sizes and :data:`TABLE_VERSION` — and read
back to the bit; a damaged file is computed again and replaced, an unwritable folder only costs time.
"""

from __future__ import annotations

import hashlib

import numpy as np
from numpy.typing import NDArray

from contactbench.catalogue.cache import cache_dir
from contactbench.files import atomic_write
from contactbench.contacts import contact_features
from contactbench.geometry import arc_support, point_segment_distance, rotate
from contactbench.task import Task

__all__ = ["ConfigurationDomains", "N_DIRECTIONS", "N_TABLE", "TABLE_VERSION"]

N_DIRECTIONS = 128
N_TABLE = 4096
N_DELTA = 801
CHUNK = 8192   # samples per pass of contains()
TABLE_VERSION = 1   # of the swept-support table's construction: a change to it must bump this (the disk cache's key)


def _max_support(w: NDArray, half_angle: float, dirs: NDArray, rows: int = 2) -> NDArray:
    """``(T,)``: the largest support over the vectors ``w (D, 2)`` of their arcs of half-width
    ``half_angle`` [rad] in the directions ``dirs (T, 2)``: the same numbers as one ``(D, T)``
    pass (a maximum is exact in any order), ``rows`` vectors at a time so that each temporary
    stays below the allocator's mmap threshold (128 kB) and in cache (1.6 times faster, measured;
    it is most of building a task's domains, which a short log's classification waits on)."""
    h = np.full(len(dirs), -np.inf)
    for k in range(0, len(w), rows):
        np.maximum(h, arc_support(w[k:k + rows, None, :], half_angle, dirs[None]).max(0), out=h)
    return h


def _support_table(peg: NDArray, g: NDArray, g_angle: float, delta: NDArray, step: float, alpha_c: float,
                   dirs: NDArray) -> NDArray:
    """``(V, T)``: each peg vertex's swept support ``h_K(v)`` on the table's directions, with its
    sampling bound (see :class:`ConfigurationDomains`), read from the disk cache when it holds it."""
    inputs = [np.asarray(a, dtype=np.float64) for a in (peg, g, [g_angle, step, alpha_c], delta)]
    key = hashlib.sha256(b"".join(a.tobytes() for a in inputs)
                         + f"{N_TABLE}:{N_DELTA}:{TABLE_VERSION}".encode()).hexdigest()[:24]
    folder = cache_dir()
    path = folder / f"domains-{key}.npy" if folder is not None else None
    if path is not None and path.is_file():
        try:
            table = np.load(path, allow_pickle=False)
            if table.shape == (len(peg), N_TABLE) and table.dtype == np.float64:
                return table
        except (OSError, ValueError):
            pass                      # damaged: computed again and replaced
    table = np.empty((len(peg), N_TABLE))
    for i, v in enumerate(peg):
        w = g + rotate(g_angle + delta, v)                                # (D, 2)
        h = _max_support(w, alpha_c, dirs)
        r = np.linalg.norm(w, axis=-1).max()
        table[i] = h + np.linalg.norm(v) * step / 2 + r * (1 - np.cos(np.pi / N_TABLE)) + 1e-12
    if path is not None:
        def write(tmp: str) -> None:
            with open(tmp, "wb") as f:
                np.save(f, table, allow_pickle=False)

        try:
            atomic_write(path, write)
        except OSError:
            pass                      # an unwritable cache only costs time
    return table


class ConfigurationDomains:
    """DC (``robot=True``) or DCr (``robot=False``) of every basic contact of a task.

    Parameters
    ----------
    task : Task
    robot : bool
        Include the robot's positioning error (source c): DC when True, DCr when False.

    Examples
    --------
    >>> from contactbench import Task
    >>> task = Task.paper()
    >>> dc = ConfigurationDomains(task)
    >>> q = task.state("E1").witness.pose[None]           # (1, 3) [m, m, rad], world
    >>> (pv_he,) = task.state("E1").contacts
    >>> bool(dc.contains(q)[0, [c.name for c in dc.contacts].index(pv_he)])
    True
    """

    def __init__(self, task: Task, *, robot: bool = True):
        b = task.bounds
        self.task = task
        self.contacts = task.contacts
        self.radius = 2 * b.shape + b.block_position + b.grasp_position + (b.robot_position if robot else 0.0)
        alpha_c = b.robot_angle if robot else 0.0
        t = np.arange(N_TABLE) * (2 * np.pi / N_TABLE)
        table_dirs = np.stack([np.cos(t), np.sin(t)], -1)                     # (T, 2)
        g, g_angle = task.grasp[:2], task.grasp[2]
        delta = np.linspace(-b.grasp_angle, b.grasp_angle, N_DELTA)
        step = delta[1] - delta[0] if N_DELTA > 1 else 0.0
        peg = task.peg.vertices
        # h_K(v)(u) on the table: exact over ψ (closed form), sampled over δ with its error bound;
        # reading between table entries adds at most r (1 - cos(Δ/2)) (the support is a max of
        # sinusoids of amplitude <= r).
        self._table = _support_table(peg, g, g_angle, delta, step, alpha_c, table_dirs)
        self._stride = N_TABLE // N_DIRECTIONS
        j = np.arange(N_DIRECTIONS) * self._stride
        self.directions = table_dirs[j]                                        # (M, 2)
        # per contact: the fixed part of the bound, and which table(s) to read
        f = contact_features(self.contacts, task.block.vertices, peg)
        one = f.type1
        # the block's part of each contact's support: its edge (type 1) or its vertex (type 2)
        u = self.directions
        # one matrix-vector product per contact, at construction (a matrix product rounds differently)
        self._fixed = np.array([np.maximum(u @ a, u @ b) if o else u @ p
                                for o, a, b, p in zip(one, f.edge_a, f.edge_b, f.point)])          # (C, M)
        self._kind = f.kind
        # the peg vertices whose swept support is read: the vertex (type 1) or the edge's ends (type 2)
        self._tables = np.stack([np.where(one, f.vertex, f.edge), np.where(one, f.vertex, f.edge_end)], 1)   # (C, 2)
        # A quick pre-test on the nominal contact segment in position space, at the sensed
        # phi: type 1  a - R(phi) c(v) .. b - R(phi) c(v);  type 2  w - R(phi) c(v1) .. w - R(phi) c(v2),
        # with c(v) = g + R(g_angle) v the nominal point of K(v). Q contains that segment and lies
        # within rho of it, so distance <= R accepts, distance > R + rho rejects, and only the
        # band between needs the directional test.
        nominal = g + rotate(g_angle, peg)                                     # (V, 2)
        samples = g + rotate(g_angle + delta[:, None], peg[None])              # (D, V, 2)
        spin = np.linspace(-alpha_c, alpha_c, 65)
        swept = rotate(spin[:, None, None], samples[None])                     # (S, D, V, 2)
        rho_v = np.linalg.norm(swept - nominal, axis=-1).max(axis=(0, 1))
        rho_v += np.linalg.norm(peg, axis=-1) * step + np.linalg.norm(nominal, axis=-1) * (spin[1] - spin[0] if len(spin) > 1 else 0)
        i, j = self._tables[:, 0], self._tables[:, 1]
        self._seg_fixed = np.where(one[:, None, None], np.stack([f.edge_a, f.edge_b], 1),
                                   np.stack([f.point, f.point], 1))            # (C, 2, 2) world part of the ends
        self._seg_peg = np.stack([nominal[i], nominal[j]], 1)                  # (C, 2, 2) rotating part of the ends
        self._rho = np.maximum(rho_v[i], rho_v[j])                             # (C,)

    def nominal_distance(self, q: NDArray) -> NDArray:
        """``(N, C)`` distance [m] from the sensed position to each contact's nominal C-segment."""
        q = np.asarray(q, dtype=float)
        p, phi = q[:, :2], q[:, 2]
        ends = self._seg_fixed[None] - rotate(phi[:, None, None], self._seg_peg[None])  # (N, C, 2, 2)
        return point_segment_distance(p[:, None, :], ends[:, :, 0], ends[:, :, 1])

    def contains(self, q: NDArray) -> NDArray[np.bool_]:
        """``(N, C)`` bool: which contacts' domains contain each sensed configuration.

        ``q`` is ``(N, 3)`` [m, m, rad]; columns follow ``task.contacts``.
        """
        q = np.asarray(q, dtype=float)
        if len(q) > CHUNK:  # bounded temporaries: faster than one pass over a large batch
            return np.concatenate([self.contains(q[k:k + CHUNK]) for k in range(0, len(q), CHUNK)])
        d = self.nominal_distance(q)
        out = d <= self.radius
        band = ~out & (d <= self.radius + self._rho)
        rows, ks = np.nonzero(band)
        if len(rows):
            out[rows, ks] = self._directional(q[rows], ks)
        return out

    def _directional(self, q: NDArray, ks: NDArray) -> NDArray[np.bool_]:
        """The exact test ``u·p <= h_Q(u) + R`` on every direction of each pair (configuration
        ``q[m]``, contact ``ks[m]``): ``(M,)`` bool."""
        p, phi = q[:, :2], q[:, 2]
        up = p @ self.directions.T                                             # (M, D)
        # h_K(v)(-R(-phi) u_j) read from the table, conservatively between entries
        f = (np.arange(N_DIRECTIONS) * self._stride + N_TABLE // 2)[None, :] - phi[:, None] * (N_TABLE / (2 * np.pi))
        i0 = np.floor(f).astype(np.int64) % N_TABLE
        i1 = (i0 + 1) % N_TABLE
        h = np.full_like(up, -np.inf)
        for side in range(2):   # a type-2 contact reads both ends of the peg edge
            v = self._tables[ks, side][:, None]
            h = np.maximum(h, np.maximum(self._table[v, i0], self._table[v, i1]))
        return (self._fixed[ks] + h + self.radius - up).min(1) >= 0
