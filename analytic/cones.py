"""Membership of wrenches in a polyhedral cone ⊕ a box: the exact fast path of the DG test.

A measured wrench ``w`` is compatible with a force domain when its sensor box meets the
cone, i.e. when ``w`` lies in ``cone(G) ⊕ box``. That set is a polyhedron whose facet
normals are each orthogonal to two edge directions (generators or box axes); a normal ``±a``
bounds it by ``±a·w <= h_box(a)`` exactly when it lies in the cone's polar (``±a·g <= 0``
for every generator). :func:`in_cone_plus_box` forms the three families of normals from
what they share and tests all samples at once.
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

    ``planes_tested=True`` says the caller has already found every point inside the three
    coordinate-plane projections (:func:`in_plane_projection`): those are exactly the
    facets whose normal lies in a coordinate plane — the families ``g_i × e_m`` and ``e_r``
    below — so only ``g_i × g_j`` is left.

    Exact, up to a relative tolerance ``tol`` on each facet (on the side of acceptance). The
    families of facet normals: ``a = g_i × g_j``, whose polar test needs the triple products
    ``(g_i × g_j)·g_k``; ``a = g_i × e_m``, whose polar test ``a·g_k = −(g_i × g_k)_m`` reads the
    same cross products; ``a = ±e_r``, whose polar test is the generators' signs. Each ``a`` is
    tested with both signs from one set of dot products. The generators are scaled to unit
    length first (a cone does not change), and the arithmetic runs on one array per
    component, which numpy streams far faster than trailing axes of length 3.
    """
    N, n, _ = G.shape
    gn = np.sqrt(np.einsum("ngk,ngk->ng", G, G))
    U = G / np.where(gn > 0, gn, 1.0)[..., None]
    gx, gy, gz = (np.ascontiguousarray(U[..., r]) for r in range(3))          # (N, n) each
    wx, wy, wz = (w[:, r:r + 1] for r in range(3))                            # (N, 1) each
    bx, by, bz = (float(v) for v in box)
    wn = 1.0 + np.sqrt(wx * wx + wy * wy + wz * wz)
    # (1) a = g_i × g_j
    i, j = _pairs(n)
    cx = gy[:, i] * gz[:, j] - gz[:, i] * gy[:, j]                             # (N, P)
    cy = gz[:, i] * gx[:, j] - gx[:, i] * gz[:, j]
    cz = gx[:, i] * gy[:, j] - gy[:, i] * gx[:, j]
    cn = np.sqrt(cx * cx + cy * cy + cz * cz)
    aw = cx * wx + cy * wy + cz * wz
    bound = np.abs(cx) * bx + np.abs(cy) * by + np.abs(cz) * bz + tol * cn * wn
    live = cn > 1e-12
    T = np.matmul(np.stack([cx, cy, cz], -1), U.transpose(0, 2, 1))             # (N, P, n)
    slack = (tol * cn)[..., None]
    bad = np.any(live & ((np.all(T <= slack, axis=-1) & (aw > bound))
                         | (np.all(T >= -slack, axis=-1) & (-aw > bound))), axis=1)
    if planes_tested:
        return ~bad
    # (2) a = g_i × e_m: a·g_k = −(g_i × g_k)_m, a·w = (w × g_i)_m, |a| = sqrt(1 − g_im²)
    D = np.zeros((3, N, n, n))
    for m, c in enumerate((cx, cy, cz)):
        D[m][:, i, j] = -c
        D[m][:, j, i] = c
    g = np.stack([gx, gy, gz])                                                  # (3, N, n)
    wg = np.stack([wy * gz - wz * gy, wz * gx - wx * gz, wx * gy - wy * gx])
    ga = np.abs(g)
    am = np.sqrt(np.maximum(1.0 - ga * ga, 0.0))
    b2 = np.stack([ga[2] * by + ga[1] * bz, ga[2] * bx + ga[0] * bz, ga[1] * bx + ga[0] * by]) + tol * am * wn
    slack2 = tol * am[..., None]
    bad |= np.any((am > 1e-12) & ((np.all(D <= slack2, axis=-1) & (wg > b2))
                                  | (np.all(D >= -slack2, axis=-1) & (-wg > b2))), axis=(0, 2))
    # (3) a = ±e_r
    b3 = np.asarray(box, dtype=float)[None, :] + tol * wn
    bad |= np.any((np.all(g <= tol, axis=-1).T & (w > b3)) | (np.all(g >= -tol, axis=-1).T & (-w > b3)), axis=1)
    return ~bad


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
    px, py = w[:, a], w[:, b]
    bx, by = box[a], box[b]
    slack = tol * (1.0 + np.abs(px) + np.abs(py))
    n1, n2 = np.hypot(r1x, r1y), np.hypot(r2x, r2y)
    out1 = r1y * px - r1x * py > np.abs(r1y) * bx + np.abs(r1x) * by + slack * n1   # beyond the clockwise edge
    out2 = r2x * py - r2y * px > np.abs(r2y) * bx + np.abs(r2x) * by + slack * n2   # beyond the other
    # a side of the box bounds the sum where the whole wedge lies on the other side of it
    outx = ((np.maximum(r1x, r2x) <= 0) & (px > bx + slack)) | ((np.minimum(r1x, r2x) >= 0) & (-px > bx + slack))
    outy = ((np.maximum(r1y, r2y) <= 0) & (py > by + slack)) | ((np.minimum(r1y, r2y) >= 0) & (-py > by + slack))
    return ~(wedge & (out1 | out2 | outx | outy))
