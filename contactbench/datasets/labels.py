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

from contactbench.geometry import Geometry
from contactbench.geometry import contact_features, peg_vertices_world, point_segment_distance, rotate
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
    normal: NDArray[np.float64]     # (K, 2) direction of the force they exert on the peg, world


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
        # what does not move with the peg, once: type-1 edges (block) and type-2 vertices (block)
        t1 = features.type1
        self._t1, self._t2 = np.flatnonzero(t1), np.flatnonzero(~t1)
        self._t1_vertex = features.vertex[t1]
        self._t1_a, self._t1_b = features.edge_a[t1], features.edge_b[t1]
        self._t1_normal = features.normal[t1]
        self._t2_vertex = features.point[~t1]
        self._t2_a, self._t2_b = features.edge[~t1], features.edge_end[~t1]
        self._peg_normals = features.normal[~t1]   # peg frame
        # contact set -> state name (the catalogue's; passed in by workers that hold it already)
        self._states = states if states is not None else {s.contacts: s.name for s in task.states}

    def _frame(self, q: NDArray) -> _Frame:
        g = self.geometry
        pw = peg_vertices_world(q, g.peg, g.grasp)
        theta = q[2] + g.grasp[2]
        k = len(self.names)
        vert, normal, d = np.empty((k, 2)), np.empty((k, 2)), np.empty(k)
        vert[self._t1] = pw[self._t1_vertex]
        d[self._t1] = point_segment_distance(vert[self._t1], self._t1_a, self._t1_b)
        normal[self._t1] = self._t1_normal
        vert[self._t2] = self._t2_vertex
        d[self._t2] = point_segment_distance(self._t2_vertex, pw[self._t2_a], pw[self._t2_b])
        normal[self._t2] = -rotate(theta, self._peg_normals)
        return _Frame(d <= self.tolerance, vert, normal)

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
        held = np.flatnonzero(f.holds)
        carried = np.zeros(len(self.names))
        unexplained = 0.0
        if len(position) and len(held):
            groups = self._faces(held)
            # each element (a contact, or a face of several) has a segment: its vertices' span
            seg_a = np.array([f.where[g[0]] for g in groups])
            seg_b = np.array([f.where[g[-1]] for g in groups])
            direction = np.array([f.normal[g[0]] for g in groups])
            dist = point_segment_distance(position[:, None, :], seg_a[None], seg_b[None])   # (n, G)
            agree = normal @ direction.T >= NORMAL_AGREEMENT
            cost = np.where(agree, dist, dist + 1.0)   # a disagreeing normal only as a last resort
            best = np.argmin(cost, axis=1)
            far = dist[np.arange(len(position)), best] > max(10 * self.tolerance, 1e-3)
            unexplained = float(normal_force[far].sum())
            for gi, g in enumerate(groups):
                carried[g] = normal_force[(best == gi) & ~far].sum()
        elif len(position):
            unexplained = float(normal_force.sum())
        carrying = carried > self.force_threshold
        names = sorted(self.names[carrying])
        if unexplained > self.force_threshold:
            return ",".join(names + [UNEXPLAINED]), OTHER
        contacts = ",".join(names)
        if np.any(carrying & self.passive):
            return contacts, OTHER
        return contacts, self._states.get(frozenset(names), OTHER)

    def _faces(self, held: NDArray) -> list[list[int]]:
        """Holding contacts grouped into faces: contacts that touch one peg edge and one block
        edge in common (the edges then lie on each other); the others alone."""
        groups: list[list[int]] = []
        for k in map(int, held):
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
    r = position - q[:2]
    f = force.sum(axis=0)
    tau = float(np.sum(r[:, 0] * force[:, 1] - r[:, 1] * force[:, 0]))
    g = rotate(-q[2], f)
    return np.array([g[0], g[1], tau])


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

