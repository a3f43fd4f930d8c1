"""The features of basic contacts as arrays, for the domains, the labels and the kernel.

A type-1 contact is a peg vertex on a block edge, a type-2 contact a block vertex on a peg edge
(docs/architecture.md §2). :func:`contact_features` gives ``K`` contacts' vertices, edges and
normals on one geometry as index and coordinate arrays, each in the frame of its body, and
:class:`ContactFeatures` moves them to the world at gripper poses, vectorized over batches.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from contactbench.geometry import Array, outward_normals, peg_frame, rotate

__all__ = ["ContactFeatures", "contact_features"]


class _Contact(Protocol):
    kind: int
    vertex_index: int
    edge_index: int


@dataclass(frozen=True, eq=False)
class ContactFeatures:
    """The features of ``K`` basic contacts on one geometry, each in the frame of its body.

    A type-1 contact is a peg vertex on a block edge, a type-2 contact a block vertex on a
    peg edge. Block features are in the world frame, peg features in the peg frame; an edge
    runs from its vertex ``edge`` to ``edge_end = (edge + 1) % n`` of its body, whose interior
    is on its left, so ``normal`` (outward) is the edge's direction turned clockwise.

    Attributes
    ----------
    kind : ndarray of shape (K,), int
        1 or 2.
    vertex, edge, edge_end : ndarray of shape (K,), int
        Indices into the vertex's body and into the edge's body.
    point : ndarray of shape (K, 2), [m]
        The contact's vertex (peg frame for type 1, world for type 2).
    edge_a, edge_b : ndarray of shape (K, 2), [m]
        The edge's ends (world for type 1, peg frame for type 2).
    normal : ndarray of shape (K, 2)
        The edge's unit outward normal, in the edge body's frame.

    Examples
    --------
    >>> from contactbench import Task
    >>> task = Task.paper()
    >>> f = contact_features(task.all_contacts, task.block.vertices, task.peg.vertices)
    >>> len(f.kind) == len(task.all_contacts), sorted(set(f.kind.tolist()))
    (True, [1, 2])
    >>> point, a, b, normal = f.in_world(task.state("E1").witness.pose, task.grasp)
    >>> point.shape == (len(task.all_contacts), 2)   # one world point per contact
    True
    """

    kind: NDArray[np.int64]
    vertex: NDArray[np.int64]
    edge: NDArray[np.int64]
    edge_end: NDArray[np.int64]
    point: Array
    edge_a: Array
    edge_b: Array
    normal: Array

    @property
    def type1(self) -> NDArray[np.bool_]:
        """``(K,)`` bool: which contacts are of type 1 (peg vertex on block edge)."""
        return self.kind == 1

    def in_world(self, q: ArrayLike, grasp: ArrayLike) -> tuple[Array, Array, Array, Array]:
        """``(point, edge_a, edge_b, normal)``, each ``(..., K, 2)``, in the world at gripper
        poses ``q (..., 3)`` [m, m, rad] with the peg frame at ``grasp (3,)`` in the gripper."""
        return self.at_peg_frame(*peg_frame(q, grasp))

    def at_peg_frame(self, origin: ArrayLike, theta: ArrayLike) -> tuple[Array, Array, Array, Array]:
        """:meth:`in_world` with the peg frame given directly: its origin P_g ``(..., 2)`` [m]
        and orientation ``(...)`` [rad] in the world."""
        origin, theta = np.asarray(origin, dtype=float)[..., None, :], np.asarray(theta, dtype=float)[..., None]
        one = self.type1[:, None]
        moved = lambda v: origin + rotate(theta, v)  # noqa: E731  (peg frame -> world)
        point = np.where(one, moved(self.point), self.point)
        a = np.where(one, self.edge_a, moved(self.edge_a))
        b = np.where(one, self.edge_b, moved(self.edge_b))
        normal = np.where(one, self.normal, rotate(theta, self.normal))
        return point, a, b, normal


def contact_features(contacts: Sequence[_Contact], block: ArrayLike, peg: ArrayLike) -> ContactFeatures:
    """The features of basic contacts on one geometry, as arrays over the contacts.

    Parameters
    ----------
    contacts : sequence of BasicContact
        A task's :class:`~contactbench.task.BasicContact` (anything with ``kind``,
        ``vertex_index`` and ``edge_index``).
    block : array_like of shape (nb, 2), [m]
        The block's vertices, world frame, counter-clockwise.
    peg : array_like of shape (np, 2), [m]
        The peg's vertices, peg frame, counter-clockwise.

    Returns
    -------
    ContactFeatures
        With ``K = len(contacts)`` rows.

    Examples
    --------
    >>> from contactbench import Task
    >>> task = Task.paper()
    >>> f = contact_features([task.contact("pv_1-he_4")], task.block.vertices, task.peg.vertices)
    >>> f.kind.tolist(), f.point.tolist(), (f.normal.round(6) + 0.0).tolist()   # pv_1 on the hole's right wall
    ([1], [[0.0, 0.04]], [[-1.0, 0.0]])
    """
    block, peg = np.asarray(block, dtype=float), np.asarray(peg, dtype=float)
    kind = np.array([c.kind for c in contacts], dtype=np.int64).reshape(-1)
    vertex = np.array([c.vertex_index for c in contacts], dtype=np.int64).reshape(-1)
    edge = np.array([c.edge_index for c in contacts], dtype=np.int64).reshape(-1)
    one = kind == 1
    end = np.where(one, (edge + 1) % len(block), (edge + 1) % len(peg))
    # indices clipped into each body so that both branches of np.where are valid
    pv, pe, pn = np.minimum(vertex, len(peg) - 1), np.minimum(edge, len(peg) - 1), np.minimum(end, len(peg) - 1)
    bv, be, bn = np.minimum(vertex, len(block) - 1), np.minimum(edge, len(block) - 1), np.minimum(end, len(block) - 1)
    col = one[:, None]
    point = np.where(col, peg[pv], block[bv])
    a = np.where(col, block[be], peg[pe])
    b = np.where(col, block[bn], peg[pn])
    normal = np.where(col, outward_normals(block)[be], outward_normals(peg)[pe])
    return ContactFeatures(kind, vertex, edge, end, point.reshape(-1, 2), a.reshape(-1, 2), b.reshape(-1, 2),
                           normal.reshape(-1, 2))
