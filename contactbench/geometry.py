"""Planar rigid-body geometry, vectorized over batches.

Conventions (docs/architecture.md §2): SI units, world x right and y up, angles counter-clockwise.
A *gripper pose* ``q = (x_r, y_r, phi_r)`` places the gripper frame; the peg frame sits at
``grasp = (g_x, g_y, g_angle)`` in gripper coordinates. Every function broadcasts over
leading dimensions and never loops in Python over samples.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "Geometry",
    "rotation",
    "rotate",
    "signed_area",
    "outward_normals",
    "convex_mask",
    "peg_frame",
    "gripper_pose",
    "peg_vertices_world",
    "point_segment_distance",
    "segment_distance",
    "arc_support",
    "convex_pieces",
]

Array = NDArray[np.float64]


def rotation(theta: ArrayLike) -> Array:
    """Rotation matrices of angles ``theta``.

    Parameters
    ----------
    theta : array_like of shape (...), [rad]
        Counter-clockwise angles.

    Returns
    -------
    ndarray of shape (..., 2, 2)
        ``[[cos, -sin], [sin, cos]]`` for each angle.
    """
    theta = np.asarray(theta, dtype=float)
    c, s = np.cos(theta), np.sin(theta)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)


def rotate(theta: ArrayLike, v: ArrayLike) -> Array:
    """Vectors rotated counter-clockwise.

    Parameters
    ----------
    theta : array_like of shape (...), [rad]
        Angles; broadcast against ``v``'s leading dimensions.
    v : array_like of shape (..., 2)
        Vectors (any unit).

    Returns
    -------
    ndarray of shape (..., 2)
        ``R(theta) v``, in ``v``'s unit.

    Examples
    --------
    >>> rotate(np.pi / 2, [1.0, 0.0]).round(12).tolist()
    [0.0, 1.0]
    """
    theta = np.asarray(theta, dtype=float)[..., None]
    v = np.asarray(v, dtype=float)
    c, s = np.cos(theta), np.sin(theta)
    return np.concatenate([c * v[..., :1] - s * v[..., 1:], s * v[..., :1] + c * v[..., 1:]], -1)


def signed_area(vertices: ArrayLike) -> float:
    """Signed area of a polygon.

    Parameters
    ----------
    vertices : array_like of shape (n, 2), [m]
        The polygon's vertices in order.

    Returns
    -------
    float, [m²]
        Positive when the vertices run counter-clockwise.

    Examples
    --------
    >>> signed_area([[0, 0], [1, 0], [0, 1]])
    0.5
    """
    v = np.asarray(vertices, dtype=float)
    w = np.roll(v, -1, axis=0)
    return 0.5 * float(np.sum(v[:, 0] * w[:, 1] - w[:, 0] * v[:, 1]))


def outward_normals(vertices: ArrayLike) -> Array:
    """Unit outward normals of the sides ``i -> i+1`` of a counter-clockwise polygon.

    The interior is on the left of each side, so the normal is the side's direction rotated
    clockwise by 90°.

    Parameters
    ----------
    vertices : array_like of shape (..., n, 2), [m]
        Counter-clockwise polygons (in any frame).

    Returns
    -------
    ndarray of shape (..., n, 2)
        Row ``i``: the unit outward normal of the side from vertex ``i`` to ``i+1``, in the
        polygon's frame.
    """
    v = np.asarray(vertices, dtype=float)
    d = np.roll(v, -1, axis=-2) - v
    n = np.stack([d[..., 1], -d[..., 0]], -1)
    return n / np.linalg.norm(n, axis=-1, keepdims=True)


def convex_mask(vertices: ArrayLike) -> NDArray[np.bool_]:
    """Which vertices of a counter-clockwise polygon are convex.

    Parameters
    ----------
    vertices : array_like of shape (n, 2), [m]
        A counter-clockwise polygon.

    Returns
    -------
    ndarray of shape (n,), bool
        True where the interior angle is below 180°.
    """
    v = np.asarray(vertices, dtype=float)
    a = v - np.roll(v, 1, axis=0)
    b = np.roll(v, -1, axis=0) - v
    return (a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]) > 0


def peg_frame(q: ArrayLike, grasp: ArrayLike) -> tuple[Array, Array]:
    """The peg frame in the world at gripper poses.

    Parameters
    ----------
    q : array_like of shape (..., 3), [m, m, rad]
        Gripper poses ``(x_r, y_r, phi_r)`` in the world.
    grasp : array_like of shape (3,), [m, m, rad]
        ``(g_x, g_y, g_angle)``: P_g and the peg's orientation in gripper coordinates.

    Returns
    -------
    origin : ndarray of shape (..., 2), [m]
        P_g in the world.
    theta : ndarray of shape (...), [rad]
        The peg frame's orientation in the world.
    """
    q = np.asarray(q, dtype=float)
    grasp = np.asarray(grasp, dtype=float)
    origin = q[..., :2] + rotate(q[..., 2], grasp[..., :2])
    return origin, q[..., 2] + grasp[..., 2]


def gripper_pose(origin: ArrayLike, theta: ArrayLike, grasp: ArrayLike) -> Array:
    """The gripper poses that put the peg frame at a given place (the inverse of :func:`peg_frame`).

    Parameters
    ----------
    origin : array_like of shape (..., 2), [m]
        P_g in the world.
    theta : array_like of shape (...), [rad]
        The peg frame's orientation in the world.
    grasp : array_like of shape (3,), [m, m, rad]
        The peg frame in gripper coordinates.

    Returns
    -------
    ndarray of shape (..., 3), [m, m, rad]
        Gripper poses ``(x_r, y_r, phi_r)``.
    """
    origin = np.asarray(origin, dtype=float)
    grasp = np.asarray(grasp, dtype=float)
    phi = np.asarray(theta, dtype=float) - grasp[..., 2]
    p = origin - rotate(phi, grasp[..., :2])
    return np.concatenate([p, phi[..., None]], -1)


def peg_vertices_world(q: ArrayLike, peg: ArrayLike, grasp: ArrayLike) -> Array:
    """World coordinates of the peg's vertices at gripper poses.

    Parameters
    ----------
    q : array_like of shape (..., 3), [m, m, rad]
        Gripper poses.
    peg : array_like of shape (m, 2), [m]
        Peg vertices in the peg frame.
    grasp : array_like of shape (3,), [m, m, rad]
        The peg frame in gripper coordinates.

    Returns
    -------
    ndarray of shape (..., m, 2), [m]
        The vertices in the world.
    """
    origin, theta = peg_frame(q, grasp)
    return origin[..., None, :] + rotate(theta[..., None], peg)


def point_segment_distance(p: ArrayLike, a: ArrayLike, b: ArrayLike) -> Array:
    """Euclidean distance from points to segments.

    Parameters
    ----------
    p, a, b : array_like of shape (..., 2), [m]
        Points, and the segments' ends; broadcast together.

    Returns
    -------
    ndarray of shape (...), [m]
        The distance from each point to the nearest point of its segment.

    Examples
    --------
    >>> float(point_segment_distance([0.5, 1.0], [0.0, 0.0], [1.0, 0.0]))
    1.0
    """
    p, a, b = (np.asarray(x, dtype=float) for x in (p, a, b))
    # component by component: a few small arrays, which matters when called per sample
    dx, dy = b[..., 0] - a[..., 0], b[..., 1] - a[..., 1]
    wx, wy = p[..., 0] - a[..., 0], p[..., 1] - a[..., 1]
    s = np.clip((wx * dx + wy * dy) / np.maximum(dx * dx + dy * dy, 1e-300), 0.0, 1.0)
    ex, ey = wx - s * dx, wy - s * dy
    return np.sqrt(ex * ex + ey * ey)


def segment_distance(px: float, py: float, ax: float, ay: float, bx: float, by: float) -> float:
    """:func:`point_segment_distance` of one point and one segment, in plain floats: the same
    operations in the same order, so the same bits, at a fraction of its cost on one pair.

    Parameters
    ----------
    px, py, ax, ay, bx, by : float, [m]
        The point, and the segment's ends.

    Returns
    -------
    float, [m]
        The distance from the point to the nearest point of the segment.

    Examples
    --------
    >>> segment_distance(0.5, 1.0, 0.0, 0.0, 1.0, 0.0)
    1.0
    """
    dx, dy = bx - ax, by - ay
    wx, wy = px - ax, py - ay
    s = min(max((wx * dx + wy * dy) / max(dx * dx + dy * dy, 1e-300), 0.0), 1.0)
    ex, ey = wx - s * dx, wy - s * dy
    return math.sqrt(ex * ex + ey * ey)


def arc_support(vec: ArrayLike, half_angle: ArrayLike, u: ArrayLike) -> Array:
    """Support of an arc of vectors in direction ``u``: ``max (R(d) vec)·u`` over ``|d| <= half_angle``.

    Exact (closed form): the rotation brings ``vec`` as close to ``u`` as the arc allows.

    Parameters
    ----------
    vec : array_like of shape (..., 2)
        The arc's middle vector (e.g. a lever arm [m]).
    half_angle : array_like of shape (...), [rad]
        The arc's half-width, in ``[0, π]``.
    u : array_like of shape (..., 2)
        Directions (need not be unit); all three broadcast.

    Returns
    -------
    ndarray of shape (...)
        The support, in the unit of ``|vec| |u|``.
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
    """A decomposition of a simple counter-clockwise polygon into convex pieces.

    A constrained Delaunay triangulation (shapely) is merged greedily (Hertel–Mehlhorn): two
    pieces sharing a side are joined while their union stays convex, which is within four
    times the fewest pieces and gives one piece for a convex polygon.

    Parameters
    ----------
    vertices : array_like of shape (n, 2), [m]
        A simple, counter-clockwise polygon.
    tol : float
        Relative tolerance of the convexity and shared-side tests.

    Returns
    -------
    list of ndarray of shape (m, 2), [m]
        Counter-clockwise pieces whose vertices are among the polygon's; they tile it.

    Examples
    --------
    >>> len(convex_pieces([[0, 0], [2, 0], [2, 2], [1, 1], [0, 2]]))   # a notched square
    2
    """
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


# ------------------------------------------------------------------ geometry instances
@dataclass(frozen=True, eq=False)
class Geometry:
    """One instance of a task's geometry: nominal, or deviated within the bounds.

    Parameters
    ----------
    block : ndarray of shape (nb, 2), [m]
        The block's vertices in the world frame, counter-clockwise.
    peg : ndarray of shape (np, 2), [m]
        The peg's vertices in the peg frame, counter-clockwise.
    grasp : ndarray of shape (3,), [m, m, rad]
        The peg frame (P_g and its angle) in gripper coordinates.

    Examples
    --------
    >>> g = Geometry(np.array([[0., 0.], [1., 0.], [0., 1.]]), np.array([[0., -.1], [0., .1], [-.2, 0.]]),
    ...              np.array([.5, 0., 0.]))
    >>> g.peg_world(np.array([0., 0., 0.])).round(3).tolist()
    [[0.5, -0.1], [0.5, 0.1], [0.3, 0.0]]
    """

    block: NDArray[np.float64]
    peg: NDArray[np.float64]
    grasp: NDArray[np.float64]

    def to_dict(self) -> dict:
        """The geometry as plain lists (JSON), the inverse of :meth:`from_dict`."""
        return {"block": self.block.tolist(), "peg": self.peg.tolist(), "grasp": self.grasp.tolist()}

    @classmethod
    def from_dict(cls, d: dict) -> "Geometry":
        """A geometry from :meth:`to_dict`'s form (extra keys ignored)."""
        return cls(np.array(d["block"], float), np.array(d["peg"], float), np.array(d["grasp"], float))

    def peg_world(self, q: ArrayLike) -> Array:
        """Peg vertices in the world, ``(..., np, 2)`` [m], at gripper poses ``q (..., 3)``."""
        return peg_vertices_world(q, self.peg, self.grasp)
