"""Planar rigid-body geometry, vectorized over batches.

Conventions (DESIGN.md §2): SI units, world x right and y up, angles counter-clockwise.
A *gripper pose* ``q = (x_r, y_r, phi_r)`` places the gripper frame; the peg frame sits at
``grasp = (g_x, g_y, g_angle)`` in gripper coordinates. Every function broadcasts over
leading dimensions and never loops in Python over samples.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "rotation",
    "rotate",
    "signed_area",
    "outward_normals",
    "convex_mask",
    "peg_frame",
    "gripper_pose",
    "peg_vertices_world",
    "point_segment_distance",
    "arc_support",
    "convex_pieces",
]

Array = NDArray[np.float64]


def rotation(theta: ArrayLike) -> Array:
    """Rotation matrices of angles ``theta`` [rad], shape ``(..., 2, 2)``."""
    theta = np.asarray(theta, dtype=float)
    c, s = np.cos(theta), np.sin(theta)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)


def rotate(theta: ArrayLike, v: ArrayLike) -> Array:
    """Vectors ``v`` (``(..., 2)``) rotated by ``theta`` [rad] (broadcast)."""
    theta = np.asarray(theta, dtype=float)[..., None]
    v = np.asarray(v, dtype=float)
    c, s = np.cos(theta), np.sin(theta)
    return np.concatenate([c * v[..., :1] - s * v[..., 1:], s * v[..., :1] + c * v[..., 1:]], -1)


def signed_area(vertices: ArrayLike) -> float:
    """Signed area of a polygon ``(n, 2)`` [m²]: positive when counter-clockwise."""
    v = np.asarray(vertices, dtype=float)
    w = np.roll(v, -1, axis=0)
    return 0.5 * float(np.sum(v[:, 0] * w[:, 1] - w[:, 0] * v[:, 1]))


def outward_normals(vertices: ArrayLike) -> Array:
    """Unit outward normals of the sides ``i -> i+1`` of a counter-clockwise polygon.

    ``vertices`` has shape ``(..., n, 2)``; the result too (side ``i`` runs from vertex ``i``
    to vertex ``i+1``). The interior is on the left of each side, so the normal is the
    direction rotated clockwise by 90°.
    """
    v = np.asarray(vertices, dtype=float)
    d = np.roll(v, -1, axis=-2) - v
    n = np.stack([d[..., 1], -d[..., 0]], -1)
    return n / np.linalg.norm(n, axis=-1, keepdims=True)


def convex_mask(vertices: ArrayLike) -> NDArray[np.bool_]:
    """Which vertices of a counter-clockwise polygon ``(n, 2)`` are convex (interior angle < 180°)."""
    v = np.asarray(vertices, dtype=float)
    a = v - np.roll(v, 1, axis=0)
    b = np.roll(v, -1, axis=0) - v
    return (a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]) > 0


def peg_frame(q: ArrayLike, grasp: ArrayLike) -> tuple[Array, Array]:
    """Peg frame ``(P_g (..., 2), theta (...))`` in world of gripper poses ``q (..., 3)``.

    ``grasp = (g_x, g_y, g_angle)``: P_g and the peg's orientation in gripper coordinates.
    """
    q = np.asarray(q, dtype=float)
    grasp = np.asarray(grasp, dtype=float)
    origin = q[..., :2] + rotate(q[..., 2], grasp[..., :2])
    return origin, q[..., 2] + grasp[..., 2]


def gripper_pose(origin: ArrayLike, theta: ArrayLike, grasp: ArrayLike) -> Array:
    """Gripper poses ``(..., 3)`` that put the peg frame at ``origin (..., 2)``, ``theta (...)``."""
    origin = np.asarray(origin, dtype=float)
    grasp = np.asarray(grasp, dtype=float)
    phi = np.asarray(theta, dtype=float) - grasp[..., 2]
    p = origin - rotate(phi, grasp[..., :2])
    return np.concatenate([p, phi[..., None]], -1)


def peg_vertices_world(q: ArrayLike, peg: ArrayLike, grasp: ArrayLike) -> Array:
    """World coordinates ``(..., m, 2)`` of peg vertices ``peg (m, 2)`` (peg frame) at poses ``q (..., 3)``."""
    origin, theta = peg_frame(q, grasp)
    return origin[..., None, :] + rotate(theta[..., None], peg)


def point_segment_distance(p: ArrayLike, a: ArrayLike, b: ArrayLike) -> Array:
    """Euclidean distance [m] from points ``p`` to segments ``a``–``b`` (all ``(..., 2)``, broadcast)."""
    p, a, b = (np.asarray(x, dtype=float) for x in (p, a, b))
    # component by component: a few small arrays, which matters when called per sample
    dx, dy = b[..., 0] - a[..., 0], b[..., 1] - a[..., 1]
    wx, wy = p[..., 0] - a[..., 0], p[..., 1] - a[..., 1]
    s = np.clip((wx * dx + wy * dy) / np.maximum(dx * dx + dy * dy, 1e-300), 0.0, 1.0)
    ex, ey = wx - s * dx, wy - s * dy
    return np.sqrt(ex * ex + ey * ey)


def arc_support(vec: ArrayLike, half_angle: ArrayLike, u: ArrayLike) -> Array:
    """Support of an arc of vectors in direction ``u``: ``max (R(d) vec)·u`` over ``|d| <= half_angle``.

    ``vec`` and ``u`` are ``(..., 2)``, ``half_angle`` [rad] in ``[0, π]``; all broadcast.
    Exact (closed form): the rotation brings ``vec`` as close to ``u`` as the arc allows.
    """
    vec, u = np.asarray(vec, dtype=float), np.asarray(u, dtype=float)
    half = np.asarray(half_angle, dtype=float)
    # with gap the angle between vec and u: |vec||u| when gap <= half, else
    # |vec||u| cos(gap - half) = (vec·u) cos(half) + |vec × u| sin(half) (no inverse trigonometry)
    dot = vec[..., 0] * u[..., 0] + vec[..., 1] * u[..., 1]
    cross = np.abs(vec[..., 0] * u[..., 1] - vec[..., 1] * u[..., 0])
    full = np.sqrt((vec[..., 0] ** 2 + vec[..., 1] ** 2) * (u[..., 0] ** 2 + u[..., 1] ** 2))
    c, s = np.cos(half), np.sin(half)
    return np.where(dot >= full * c, full, dot * c + cross * s)


def convex_pieces(vertices: ArrayLike, tol: float = 1e-12) -> list[Array]:
    """A decomposition of a simple counter-clockwise polygon ``(n, 2)`` into convex pieces.

    Each piece is ``(m, 2)``, counter-clockwise, its vertices among the polygon's; the pieces
    tile the polygon. A constrained Delaunay triangulation (shapely) is merged greedily
    (Hertel–Mehlhorn): two pieces sharing a side are joined while their union stays convex,
    which is within four times the fewest pieces and gives one piece for a convex polygon.
    """
    import shapely

    poly = shapely.Polygon(np.asarray(vertices, dtype=float))
    pieces = list(shapely.get_parts(shapely.constrained_delaunay_triangles(poly)))
    merged = True
    while merged:
        merged = False
        for i in range(len(pieces)):
            for j in range(i + 1, len(pieces)):
                if shapely.intersection(pieces[i], pieces[j]).length <= tol:
                    continue  # they share no side
                union = shapely.union(pieces[i], pieces[j]).normalize()
                if union.geom_type == "Polygon" and union.convex_hull.area - union.area <= tol * max(union.area, 1.0):
                    pieces[i] = shapely.simplify(union, 0.0)
                    del pieces[j]
                    merged = True
                    break
            if merged:
                break
    out = []
    for piece in pieces:
        ring = np.asarray(shapely.orient_polygons(piece).exterior.coords)[:-1]
        out.append(ring)
    return out
