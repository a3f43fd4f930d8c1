"""Labels from geometry (docs/architecture.md §6): which basic contacts hold and carry force.

At a sample, a basic contact *holds* when its vertex lies within ``TOLERANCE`` of its edge on
the episode's actual (deviated) polygons at the actual pose. PyBullet's contact points are
used only for the forces: each point goes to the nearest holding contact whose force
direction agrees with the point's normal, and a contact *carries force* when its points'
normal forces sum above ``FORCE_THRESHOLD``. A face on a face is its two vertex–edge
contacts, sharing the face's points (PyBullet gives a flat peg one point mid-edge). The set
of force-carrying contacts names the catalogue state; a set the catalogue lacks, a passive
feature touched, or a force that no holding contact explains is ``other``.

**Free space (E0) has one definition**: no contact carries force — the true contact wrench is
zero. ``FORCE_THRESHOLD`` is therefore PyBullet's numerical zero (1 µN), not a sensing
threshold: the sensor model (docs/architecture.md §4) says a sensed wrench is the true one plus an error
inside the sensor box, so a row is free space for the analytic E0 test (the sensed wrench in
the box) exactly when its true wrench is zero, and the likelihood
(:mod:`contactbench.analytic.likelihood`) gives E0 the noise's density. A real contact carrying
less force than the sensor can tell from noise (its true wrench inside the sensor box: a
*faint* contact, :func:`faint`) keeps the label of its contacts — the physical truth, and
compatible with that state's DG — while the sensed wrench may also be compatible with E0; the
comparison counts such rows apart. (Until generator version 2 the threshold was 0.05 N, and
rows with up to 0.036 N and 0.0011 N·m of real contact wrench were labelled E0, which the
analytic E0 test rejected when the torque exceeded the box.)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from contactbench.contacts import contact_features
from contactbench.geometry import Geometry, point_segment_distance, rotate, segment_distance
from contactbench.task import Task

__all__ = ["TOLERANCE", "FORCE_THRESHOLD", "OTHER", "UNEXPLAINED", "Labeller", "contact_wrench", "faint"]

TOLERANCE = 1.5e-4        # m: a vertex this close to an edge is on it (measured resting gap: 0.11 mm)
FORCE_THRESHOLD = 1e-6    # N: PyBullet's numerical zero; any real normal force makes a contact
NORMAL_AGREEMENT = 0.5    # cos 60°: a point's normal and a contact's force direction must agree this well
OTHER = "other"
UNEXPLAINED = "?"         # the contacts text of a force no holding contact explains


@dataclass(frozen=True)
class _Frame:
    holds: NDArray[np.bool_]        # (K,) which of task.all_contacts hold
    where: NDArray[np.float64]      # (K, 2) their vertices, world
    turn: tuple[float, float]       # cos and sin of the peg frame's angle, world


class Labeller:
    """Labels samples of one episode: its task and actual geometry are fixed."""

    def __init__(self, task: Task, geometry: Geometry, tolerance: float | None = None,
                 force_threshold: float = FORCE_THRESHOLD, states: dict[frozenset[str], str] | None = None):
        self.task, self.geometry = task, geometry
        self.tolerance = float(TOLERANCE if tolerance is None else tolerance)
        self.force_threshold = float(force_threshold)
        contacts = task.all_contacts
        features = contact_features(contacts, geometry.block, geometry.peg)   # the episode's actual polygons
        self.names = np.array([c.name for c in contacts])
        self.passive = np.array([c.passive for c in contacts])
        nb, npg = len(task.block.vertices), len(task.peg.vertices)
        # the edges each contact touches, as (peg edge set, block edge set) bit masks
        peg_edges = np.zeros((len(contacts), npg), bool)
        block_edges = np.zeros((len(contacts), nb), bool)
        for k, c in enumerate(contacts):
            if c.kind == 1:
                peg_edges[k, [c.vertex_index, (c.vertex_index - 1) % npg]] = True
                block_edges[k, c.edge_index] = True
            else:
                block_edges[k, [c.vertex_index, (c.vertex_index - 1) % nb]] = True
                peg_edges[k, c.edge_index] = True
        self._touch = [(set(np.flatnonzero(pe).tolist()), set(np.flatnonzero(be).tolist()))
                       for pe, be in zip(peg_edges, block_edges)]
        # A frame's points are the peg's vertices (world, moving) then the block's fixed points:
        # each contact's vertex, and its edge's ends, are rows of that table (type 1: a peg
        # vertex on a block edge; type 2: a block vertex on a peg edge), so that one distance
        # computation over the contacts tests them all. Elementwise, it gives the bits of one
        # computation per type.
        t1 = features.type1
        n1, m = int(t1.sum()), len(geometry.peg)
        n2 = len(contacts) - n1
        fixed = np.concatenate([features.edge_a[t1], features.edge_b[t1], features.point[~t1]])
        self._points = np.concatenate([np.zeros((m, 2)), fixed])   # rows 0..m-1 rewritten per frame
        self._vertex, self._a, self._b = (np.empty(len(contacts), np.int64) for _ in range(3))
        self._vertex[t1], self._a[t1], self._b[t1] = features.vertex[t1], m + np.arange(n1), m + n1 + np.arange(n1)
        self._vertex[~t1], self._a[~t1], self._b[~t1] = m + 2 * n1 + np.arange(n2), features.edge[~t1], features.edge_end[~t1]
        # the direction of the force each contact exerts on the peg: a block edge's normal
        # (type 1, fixed) or a peg edge's turned with the peg and negated (type 2, per frame)
        self._normal = [(bool(k), float(x), float(y)) for k, (x, y) in zip(t1, features.normal)]
        self._peg = np.asarray(geometry.peg, dtype=float)
        self._grasp = [float(v) for v in geometry.grasp]
        self._name_list = [str(n) for n in self.names]
        self._passive_set = frozenset(int(k) for k in np.flatnonzero(self.passive))
        self._groups: dict[tuple[int, ...], tuple] = {}     # held contacts -> their faces (_faces)
        # contact set -> state name (the catalogue's; passed in by workers that hold it already)
        self._states = states if states is not None else {s.contacts: s.name for s in task.states}

    def _frame(self, q: NDArray) -> _Frame:
        # peg_vertices_world and rotate, operation for operation (the same bits), with the
        # cosines and sines taken once
        gx, gy, ga = self._grasp
        c0, s0 = np.cos(q[2]), np.sin(q[2])
        theta = q[2] + ga
        c, s = np.cos(theta), np.sin(theta)
        px, py = self._peg[:, 0], self._peg[:, 1]
        w = self._points
        w[:len(px), 0] = (q[0] + (c0 * gx - s0 * gy)) + (c * px - s * py)
        w[:len(px), 1] = (q[1] + (s0 * gx + c0 * gy)) + (s * px + c * py)
        vert = w[self._vertex]
        d = point_segment_distance(vert, w[self._a], w[self._b])
        return _Frame(d <= self.tolerance, vert, (float(c), float(s)))

    def _directions(self, contacts: list[int], turn: tuple[float, float]) -> NDArray[np.float64]:
        """``(len(contacts), 2)``: the direction of the force each contact exerts on the peg,
        world (rotate's operations, negated, for a peg edge's normal)."""
        c, s = turn
        return np.array([(x, y) if fixed else (-(c * x - s * y), -(s * x + c * y))
                         for fixed, x, y in (self._normal[k] for k in contacts)])

    def holding(self, q: NDArray) -> tuple[str, ...]:
        """The basic contacts (passive ones included) that hold geometrically at pose ``q (3,)``."""
        return tuple(self.names[self._frame(np.asarray(q, float)).holds])

    def label(self, q: NDArray, position: NDArray, normal: NDArray, normal_force: NDArray) -> tuple[str, str]:
        """``(contacts, state)`` of the sample at actual gripper pose ``q (3,)``.

        ``position (n, 2)``, ``normal (n, 2)`` (from the block toward the peg) and
        ``normal_force (n,)`` [N] are PyBullet's contact points. ``contacts`` is the sorted,
        comma-joined names of the force-carrying contacts (``"?"`` added for a force no
        holding contact explains); ``state`` is the catalogue state or ``"other"``.
        """
        if len(normal_force) == 0 or normal_force.sum() <= self.force_threshold:
            return "", self._states.get(frozenset(), "E0")   # no contact carries force: free space
        f = self._frame(np.asarray(q, float))
        held = tuple(np.flatnonzero(f.holds).tolist())
        if not len(position):
            carrying, unexplained = [], 0.0
        elif not held:
            carrying, unexplained = [], float(normal_force.sum())
        else:
            carrying, unexplained = self._carried(held, f, position, normal, normal_force)
        names = sorted(self._name_list[k] for k in carrying)
        if unexplained > self.force_threshold:
            return ",".join(names + [UNEXPLAINED]), OTHER
        contacts = ",".join(names)
        if self._passive_set.intersection(carrying):
            return contacts, OTHER
        return contacts, self._states.get(frozenset(names), OTHER)

    def _carried(self, held: tuple[int, ...], f: _Frame, position: NDArray, normal: NDArray,
                 normal_force: NDArray) -> tuple[list[int], float]:
        """The holding contacts that carry force, and the normal force [N] no holding contact
        explains: each point goes to the nearest element (a contact, or a face of several:
        the span of its vertices) whose force direction agrees with the point's normal, or,
        failing that, to the nearest; a point farther than ``max(10 tolerance, 1 mm)`` from
        it is unexplained. One sample has a few points and elements: plain floats."""
        if held not in self._groups:
            groups = self._faces(held)
            self._groups[held] = (groups, [g[0] for g in groups], [g[-1] for g in groups])
        groups, first, last = self._groups[held]
        seg_a, seg_b = f.where[first].tolist(), f.where[last].tolist()
        agree = (normal @ self._directions(first, f.turn).T >= NORMAL_AGREEMENT).tolist()   # numpy's product
        limit = max(10 * self.tolerance, 1e-3)
        carried, unexplained = [0.0] * len(groups), 0.0
        # the sums in the points' order: numpy's for fewer than 8 points (the samples of 12 paper
        # episodes had at most 6, measured); beyond, a sum could differ from numpy's pairwise one
        # in its last bit, which only a total within that bit of the force threshold would notice
        for (px, py), ok, fn in zip(position.tolist(), agree, normal_force.tolist()):
            dist = [segment_distance(px, py, ax, ay, bx, by) for (ax, ay), (bx, by) in zip(seg_a, seg_b)]
            cost = [d if a else d + 1.0 for d, a in zip(dist, ok)]   # a disagreeing normal only as a last resort
            best = cost.index(min(cost))
            if dist[best] > limit:
                unexplained += fn
            else:
                carried[best] += fn
        return [k for g, c in zip(groups, carried) if c > self.force_threshold for k in g], unexplained

    def _faces(self, held: tuple[int, ...]) -> list[list[int]]:
        """Holding contacts grouped into faces: contacts that touch one peg edge and one block
        edge in common (the edges then lie on each other); the others alone."""
        groups: list[list[int]] = []
        for k in held:
            joined = [g for g in groups if any(self._touch[k][0] & self._touch[j][0]
                                               and self._touch[k][1] & self._touch[j][1] for j in g)]
            merged = [k] + [j for g in joined for j in g]
            groups = [g for g in groups if g not in joined] + [sorted(merged)]
        return groups


def contact_wrench(q: NDArray, position: NDArray, force: NDArray) -> NDArray[np.float64]:
    """The wrench ``(fx, fy, tau)`` the block exerts on the peg, in the gripper frame at pose
    ``q (3,)``, torque about P_r [N, N, N·m], from contact forces ``force (n, 2)`` [N, world]
    applied at ``position (n, 2)`` [m, world]."""
    q = np.asarray(q, float)
    if len(position) == 0:
        return np.zeros(3)
    if len(position) >= 8:     # numpy sums 8 terms or more pairwise
        r = position - q[:2]
        f = force.sum(axis=0)
        tau = float(np.sum(r[:, 0] * force[:, 1] - r[:, 1] * force[:, 0]))
        g = rotate(-q[2], f)
        return np.array([g[0], g[1], tau])
    # a sample has a few points: in floats, with numpy's operations and its order of summation
    qx, qy = float(q[0]), float(q[1])
    fx = fy = tau = 0.0
    for (px, py), (gx, gy) in zip(position.tolist(), force.tolist()):
        fx += gx
        fy += gy
        tau += (px - qx) * gy - (py - qy) * gx
    c, s = float(np.cos(-q[2])), float(np.sin(-q[2]))
    return np.array([c * fx - s * fy, s * fx + c * fy, tau])


def faint(true_wrench: NDArray, task: Task) -> NDArray[np.bool_]:
    """Which rows are a *faint* contact: force carried (not E0), but a true contact wrench
    inside the sensor box, so that the force sensor cannot tell it from free space.

    Parameters
    ----------
    true_wrench : ndarray of shape (N, 3)
        The true contact wrench ``(fx, fy, tau)`` [N, N, N·m], gripper frame (the dataset's
        ``true_fx, true_fy, true_tau``).
    task : Task
        Its ``bounds.sensor_force`` and ``bounds.sensor_torque`` are the box.

    Returns
    -------
    ndarray of shape (N,), bool
        True where the wrench is non-zero and inside the box (rows of E0 have a zero wrench).
    """
    w = np.abs(np.asarray(true_wrench, dtype=float))
    box = np.array([task.bounds.sensor_force, task.bounds.sensor_force, task.bounds.sensor_torque])
    return (w.max(axis=1) > 0) & np.all(w <= box, axis=1)

