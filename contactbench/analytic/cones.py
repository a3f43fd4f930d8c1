"""Membership of wrenches in a polyhedral cone ⊕ a box: the exact fast path of the DG test.

A measured wrench ``w`` is compatible with a force domain when its sensor box meets the
cone, i.e. when ``w`` lies in ``cone(G) ⊕ box``. That set is a polyhedron whose facet
normals are each orthogonal to two edge directions (generators or box axes); a normal ``±a``
bounds it by ``±a·w <= h_box(a)`` exactly when it lies in the cone's polar (``±a·g <= 0``
for every generator). :func:`in_cone_plus_box` tests every candidate normal of all samples
at once; :func:`in_plane_projection` is the same test on a coordinate plane, a cheap
necessary condition that goes first.
"""

from __future__ import annotations

from functools import lru_cache
from itertools import combinations

import numpy as np
from numpy.typing import NDArray

__all__ = ["in_cone_plus_box", "in_plane_projection"]


@lru_cache(maxsize=None)
def _pairs(m: int) -> tuple[NDArray, NDArray]:
    """Index pairs ``i < j`` of ``m`` edge directions."""
    return tuple(np.array(list(combinations(range(m), 2))).reshape(-1, 2).T)


def in_cone_plus_box(w: NDArray, G: NDArray, box: NDArray, tol: float = 1e-12, *,
                     planes_tested: bool = False) -> NDArray[np.bool_]:
    """Whether points ``w (N, 3)`` lie in ``cone(G[i]) ⊕ box`` (``G (N, n, 3)``, box half-widths ``(3,)``).

    Exact, up to a relative tolerance ``tol`` on each facet (on the side of acceptance). The
    candidate facet normals are ``g_i × g_j`` (pairs of generators), ``g_i × e_m`` (a
    generator and a box axis) and ``e_r`` (the box's sides), each with both signs, and all
    are tested at once: one product with the generators for the polar test, one with ``w``.
    The generators are scaled to unit length first (a cone does not change).

    ``planes_tested=True`` says the caller has already found every point inside the three
    coordinate-plane projections (:func:`in_plane_projection`). Those are exactly the facets
    whose normal lies in a coordinate plane — the families ``g_i × e_m`` and ``e_r`` — so
    only ``g_i × g_j`` is left to test.

    Parameters
    ----------
    w : ndarray of shape (N, 3)
        Wrenches ``(fx, fy, tau / length)`` [N], gripper frame.
    G : ndarray of shape (N, n, 3)
        Each sample's cone generators, in ``w``'s units.
    box : ndarray of shape (3,)
        The sensor box's half-widths, in ``w``'s units (zeros: the bare cone).
    tol : float
        Relative tolerance of each facet test.
    planes_tested : bool
        See above.

    Returns
    -------
    ndarray of shape (N,), bool

    Examples
    --------
    >>> G = np.array([[[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]]])      # the positive octant
    >>> w = np.array([[0.5, 0.5, 0.5], [-0.1, 0.5, 0.5]])
    >>> in_cone_plus_box(w, np.repeat(G, 2, axis=0), np.zeros(3)).tolist()
    [True, False]
    >>> in_cone_plus_box(w, np.repeat(G, 2, axis=0), np.full(3, 0.2)).tolist()   # within the box
    [True, True]
    """
    N, n, _ = G.shape
    gn = np.sqrt(np.einsum("ngk,ngk->ng", G, G))
    U = G / np.where(gn > 0, gn, 1.0)[..., None]
    gx, gy, gz = (np.ascontiguousarray(U[..., r]) for r in range(3))          # (N, n) each
    i, j = _pairs(n)
    P = len(i)
    A = np.zeros((N, P if planes_tested else P + 3 * n + 3, 3))
    A[:, :P, 0] = gy[:, i] * gz[:, j] - gz[:, i] * gy[:, j]                    # g_i × g_j
    A[:, :P, 1] = gz[:, i] * gx[:, j] - gx[:, i] * gz[:, j]
    A[:, :P, 2] = gx[:, i] * gy[:, j] - gy[:, i] * gx[:, j]
    if not planes_tested:
        axis = A[:, P:P + 3 * n].reshape(N, 3, n, 3)                           # [m, i]: g_i × e_m
        axis[:, 0, :, 1], axis[:, 0, :, 2] = gz, -gy
        axis[:, 1, :, 0], axis[:, 1, :, 2] = -gz, gx
        axis[:, 2, :, 0], axis[:, 2, :, 1] = gy, -gx
        A[:, P + 3 * n:] = np.eye(3)                                           # e_r
    an = np.sqrt(np.einsum("nqk,nqk->nq", A, A))
    T = np.matmul(A, U.transpose(0, 2, 1))                                     # (N, Q, n): a·g_k
    aw = np.matmul(A, w[:, :, None])[..., 0]
    bound = np.abs(A) @ np.asarray(box, dtype=float) + tol * an * (1.0 + np.sqrt(np.einsum("nk,nk->n", w, w)))[:, None]
    slack = (tol * an)[..., None]
    bad = (an > 1e-12) & ((np.all(T <= slack, axis=-1) & (aw > bound)) | (np.all(T >= -slack, axis=-1) & (-aw > bound)))
    return ~np.any(bad, axis=1)


def in_plane_projection(w: NDArray, G: NDArray, box: NDArray, axes: tuple[int, int],
                        tol: float = 1e-9) -> NDArray[np.bool_]:
    """A necessary condition for :func:`in_cone_plus_box`: the projection of ``w`` on the
    coordinate plane ``axes`` lies in the projection of ``cone(G) ⊕ box`` (the cone of the
    projected generators ⊕ the box's two half-widths), tested exactly in 2-D.

    In the plane the cone is a wedge between two extreme generators, or, when no open
    half-plane holds them all, the whole plane (accepted); the wedge ⊕ box is bounded by its
    two shifted edges and the box's sides. Sound (a projection of a member is a member of the
    projection), with a relative tolerance ``tol`` on the side of acceptance; ``O(n)`` per
    sample against the full test's ``O(n³)``, so it goes first where most pairs are rejected.

    Parameters
    ----------
    w : ndarray of shape (N, 3)
        Wrenches, as in :func:`in_cone_plus_box`.
    G : ndarray of shape (N, n, 3)
        Each sample's cone generators.
    box : ndarray of shape (3,)
        The box's half-widths.
    axes : (int, int)
        The coordinate plane, e.g. ``(0, 1)`` (the force plane).
    tol : float
        Relative tolerance, on the side of acceptance.

    Returns
    -------
    ndarray of shape (N,), bool
        False only where the full test would be False.
    """
    a, b = axes
    hx, hy = G[..., a], G[..., b]                                               # (N, n)
    live = hx * hx + hy * hy > 1e-24
    # angles from the generators' sum: inside the wedge when they fit in an open half-plane;
    # when they do not, the angles spread over π or more from any reference (no wedge)
    rel = (np.arctan2(hy, hx) - np.arctan2(hy.sum(1), hx.sum(1))[:, None] + np.pi) % (2 * np.pi) - np.pi
    rel = np.where(live, rel, 0.0)
    rows = np.arange(len(rel))
    lo, hi = rel.argmin(1), rel.argmax(1)
    wedge = rel[rows, hi] - rel[rows, lo] < np.pi - 1e-9
    r1x, r1y = hx[rows, lo], hy[rows, lo]                                       # clockwise edge
    r2x, r2y = hx[rows, hi], hy[rows, hi]                                       # counter-clockwise
    return ~(wedge & ~_in_wedge_plus_box(w[:, a], w[:, b], (r1x, r1y), (r2x, r2y), box[a], box[b], tol))


def _in_wedge_plus_box(px: NDArray, py: NDArray, r1: tuple[NDArray, NDArray], r2: tuple[NDArray, NDArray],
                      bx: float, by: float, tol: float = 1e-9) -> NDArray[np.bool_]:
    """Whether plane points ``(px, py)`` lie in the wedge from ray ``r1`` counter-clockwise to
    ray ``r2`` (narrower than π; any lengths) ⊕ the box ``[±bx] × [±by]``, with a relative
    tolerance ``tol`` on the side of acceptance. All arguments broadcast.

    The sum is bounded by the wedge's two edges, each shifted out by the box's support, and by
    the box's sides where the whole wedge lies on the other side of them.
    """
    (r1x, r1y), (r2x, r2y) = r1, r2
    slack = tol * (1.0 + np.abs(px) + np.abs(py))
    n1, n2 = np.hypot(r1x, r1y), np.hypot(r2x, r2y)
    out1 = r1y * px - r1x * py > np.abs(r1y) * bx + np.abs(r1x) * by + slack * n1   # beyond the clockwise edge
    out2 = r2x * py - r2y * px > np.abs(r2y) * bx + np.abs(r2x) * by + slack * n2   # beyond the other
    outx = ((np.maximum(r1x, r2x) <= 0) & (px > bx + slack)) | ((np.minimum(r1x, r2x) >= 0) & (-px > bx + slack))
    outy = ((np.maximum(r1y, r2y) <= 0) & (py > by + slack)) | ((np.minimum(r1y, r2y) >= 0) & (-py > by + slack))
    return ~(out1 | out2 | outx | outy)
