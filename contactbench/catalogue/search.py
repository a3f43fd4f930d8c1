"""The search for contact poses on one geometry (the catalogue's first step).

For each peg orientation θ of a grid (``SLICE_STEP``) plus every orientation where a peg edge
is parallel to a block edge (where face-on-face states live), each basic contact is a
segment in the plane of peg translations. Candidate poses are points along single segments,
intersections of two segments, overlaps of collinear segments, and points where three
segments meet (found between slices by bisection in θ). A pose is tested by :class:`Probe`:
no interpenetration (the peg shrunk by ``TOL_PENETRATION`` does not meet the block),
gripper pose inside the workspace, no convex vertex on a convex vertex (a transition, not a
state), no passive feature touched; its contact set is every vertex–edge pair closer than
``TOL_CONTACT``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
import numpy as np
import shapely
from numpy.typing import NDArray

from contactbench.contacts import contact_features
from contactbench.geometry import Geometry, gripper_pose, peg_frame, point_segment_distance, rotate
from contactbench.catalogue.states import TaskModel


__all__ = ["Probe", "Found", "search", "deviated_geometries", "parallel_orientations", "contact_poses",
           "contacts_at", "contact_sets", "CATALOGUE_SEED", "N_DEVIATED", "SLICE_STEP", "TOL_CONTACT",
           "TOL_VERTEX", "TOL_PENETRATION"]

CATALOGUE_SEED = 20250101
N_DEVIATED = 32
SLICE_STEP = math.radians(0.5)
SINGLE_SAMPLES = 9
TOL_CONTACT = 1e-9      # m: a vertex this close to an edge is on it
TOL_VERTEX = 1e-8       # m: a convex vertex this close to a convex vertex is on it
TOL_PENETRATION = 1e-8  # m: deeper overlap than this is interpenetration


def deviated_geometries(task: TaskModel, n: int = N_DEVIATED, seed: int = CATALOGUE_SEED) -> list[Geometry]:
    """Geometries with every vertex on the rim of its per-vertex bound (the worst cases).

    Parameters
    ----------
    task : Task
        The task (its nominal polygons and bounds).
    n : int
        How many.
    seed : int
        The seed of the directions drawn.

    Returns
    -------
    list of Geometry
        Block vertices moved by ``shape + block_position``, peg vertices by ``shape`` [m].
    """
    rng = np.random.default_rng(seed)
    b = task.bounds
    out = []
    for _ in range(n):
        ab = rng.uniform(0, 2 * np.pi, len(task.block.vertices))
        ap = rng.uniform(0, 2 * np.pi, len(task.peg.vertices))
        rim = lambda a: np.stack([np.cos(a), np.sin(a)], -1)  # noqa: E731
        out.append(Geometry(task.block.vertices + (b.shape + b.block_position) * rim(ab),
                            task.peg.vertices + b.shape * rim(ap), task.grasp.copy()))
    return out


class Probe:
    """Contacts, collisions and workspace tests of peg poses on one geometry.

    Parameters
    ----------
    task : Task
        The task (its contacts and workspace).
    geometry : Geometry
        The polygons tested.

    Examples
    --------
    >>> from contactbench import Task
    >>> task = Task.paper()
    >>> w = task.state("E1").witness
    >>> holds, ok = contacts_at(task, w.geometry, w.pose[None])
    >>> sorted(np.array([c.name for c in task.all_contacts])[holds[0]]) == sorted(task.state("E1").contacts), ok.tolist()
    (True, [True])
    """

    def __init__(self, task: TaskModel, geometry: Geometry):
        self.task, self.g = task, geometry
        bv, pv = geometry.block, geometry.peg
        self.block_poly = shapely.Polygon(bv)
        shapely.prepare(self.block_poly)
        shrunk = shapely.Polygon(pv).buffer(-TOL_PENETRATION, join_style="mitre")
        self.shrunk = np.asarray(shrunk.exterior.coords)[:-1]
        contacts = task.all_contacts
        self.features = contact_features(contacts, bv, pv)
        self.passive = np.array([c.passive for c in contacts])
        self.names = [c.name for c in contacts]
        self.pconvex = np.flatnonzero(task.peg.convex)
        self.bconvex = np.flatnonzero(task.block.convex)
        self.nb, self.n_peg = len(bv), len(pv)

    def evaluate(self, t: NDArray, theta: NDArray) -> dict[str, NDArray]:
        """Test peg poses (origin ``t (N, 2)``, orientation ``theta (N,)``).

        Returns ``holds (N, K)`` (which of ``task.all_contacts`` hold), ``ok (N,)`` (free of
        interpenetration, inside the workspace, no vertex on a vertex, nothing passive
        touched), ``clearance (N,)`` (the smallest distance of a pair that does not hold) and
        ``q (N, 3)`` the gripper poses. Rows that fail the cheap tests skip the distances.
        """
        n = len(t)
        q = gripper_pose(t, theta, self.g.grasp)
        holds = np.zeros((n, len(self.names)), dtype=bool)
        clearance = np.zeros(n)
        ok = self.task.workspace.contains(q)
        polys = shapely.polygons(t[ok, None, :] + rotate(theta[ok, None], self.shrunk))
        ok[ok] = ~shapely.intersects(self.block_poly, polys)
        t, theta = t[ok], theta[ok]
        pw = t[:, None, :] + rotate(theta[:, None], self.g.peg)          # (M, np, 2)
        f = self.features
        one, two = f.type1, ~f.type1
        dist = np.empty((len(t), len(self.names)))
        dist[:, one] = point_segment_distance(pw[:, f.vertex[one]], f.edge_a[one], f.edge_b[one])
        dist[:, two] = point_segment_distance(f.point[two], pw[:, f.edge[two]], pw[:, f.edge_end[two]])
        vv = np.linalg.norm(pw[:, self.pconvex, None, :] - self.g.block[None, None, self.bconvex, :], axis=-1)
        vv = vv.reshape(len(t), len(self.pconvex) * len(self.bconvex)).min(1)
        h = dist < TOL_CONTACT
        holds[ok] = h
        clearance[ok] = np.minimum(np.where(h, np.inf, dist).min(1), vv)
        ok[ok] = (vv >= TOL_VERTEX) & ~np.any(h & self.passive, axis=1)
        return {"holds": holds, "ok": ok, "clearance": clearance, "q": q}

    def segments(self, theta: NDArray, which: NDArray) -> tuple[NDArray, NDArray]:
        """End points ``(..., 2)`` of the peg translations where contacts ``which`` hold.

        ``theta`` (peg orientations) and ``which`` (indices into ``task.all_contacts``)
        broadcast together; a type-1 contact (peg vertex v on block side a–b) holds on the
        segment ``a - R v`` – ``b - R v``, a type-2 one (block vertex w on peg side u1–u2) on
        ``w - R u1`` – ``w - R u2``.
        """
        theta, which = np.broadcast_arrays(np.asarray(theta, float), np.asarray(which))
        f = self.features
        one = f.type1[which][..., None]
        point, a, b = f.point[which], f.edge_a[which], f.edge_b[which]
        fixed_a, fixed_b = np.where(one, a, point), np.where(one, b, point)     # what stays in the world
        move_a, move_b = np.where(one, point, a), np.where(one, point, b)       # what turns with the peg
        return fixed_a - rotate(theta, move_a), fixed_b - rotate(theta, move_b)


def _cross(a: NDArray, b: NDArray) -> NDArray:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _intersect(a0, a1, b0, b1):
    """Line intersection of segments a and b: point, params sa, sb, and the cross product."""
    da, db = a1 - a0, b1 - b0
    den = _cross(da, db)
    safe = np.where(np.abs(den) > 1e-30, den, 1.0)
    r = b0 - a0
    sa = _cross(r, db) / safe
    sb = _cross(r, da) / safe
    return a0 + sa[..., None] * da, sa, sb, den


def parallel_orientations(g: Geometry, lo: float, hi: float) -> NDArray:
    """Peg orientations where some peg side is parallel to some block side.

    Parameters
    ----------
    g : Geometry
        The polygons.
    lo, hi : float, [rad]
        The range of peg-frame orientations (world).

    Returns
    -------
    ndarray of shape (m,), [rad]
        The orientations, sorted and unique.
    """
    ang = lambda v: np.arctan2(v[:, 1], v[:, 0])  # noqa: E731
    ab = ang(np.roll(g.block, -1, 0) - g.block)
    ap = ang(np.roll(g.peg, -1, 0) - g.peg)
    base = (ab[:, None] - ap[None, :]).ravel()
    out = []
    for k in range(-4, 5):
        th = base + k * np.pi
        out.append(th[(th >= lo) & (th <= hi)])
    return np.unique(np.concatenate(out))


# ---------------------------------------------------------------- the search
@dataclass
class Found:
    """Accepted candidate poses on one geometry.

    Attributes
    ----------
    geometry : int
        The geometry's index among the catalogue's.
    holds : ndarray of shape (N, K), bool
        Which of ``task.all_contacts`` hold at each pose.
    q : ndarray of shape (N, 3), [m, m, rad]
        Gripper poses.
    clearance : ndarray of shape (N,), [m]
        How far each pose is from touching anything else.

    Examples
    --------
    >>> from contactbench import Task
    >>> task = Task.paper()
    >>> found = search(task, 0, task.nominal_geometry())
    >>> found.holds.shape[1] == len(task.all_contacts), found.q.shape[1]
    (True, 3)
    """

    geometry: int
    holds: NDArray
    q: NDArray
    clearance: NDArray


def search(task: TaskModel, gi: int, g: Geometry) -> Found:
    """The accepted contact poses of one geometry.

    Parameters
    ----------
    task : Task
        The task.
    gi : int
        The geometry's index among the catalogue's (recorded in the result).
    g : Geometry
        The polygons searched.

    Returns
    -------
    Found
    """
    probe = Probe(task, g)
    active = np.flatnonzero(~probe.passive)
    lo, hi = task.workspace.low[2] + g.grasp[2], task.workspace.high[2] + g.grasp[2]
    grid = np.linspace(lo, hi, int(round((hi - lo) / SLICE_STEP)) + 1)
    special = parallel_orientations(g, lo, hi)
    C = len(active)
    iu, ju = np.triu_indices(C, 1)
    ts, ths = [], []

    def add(points: NDArray, theta: NDArray) -> None:
        keep = np.all(np.isfinite(points), -1)
        ts.append(points[keep])
        ths.append(np.broadcast_to(theta, points.shape[:-1])[keep])

    for thetas in (grid, special):
        p0, p1 = probe.segments(thetas[:, None], active[None, :])
        th = thetas[:, None]
        s = (np.arange(SINGLE_SAMPLES) + 0.5) / SINGLE_SAMPLES
        pts = p0[:, :, None] + s[:, None] * (p1 - p0)[:, :, None]
        add(pts.reshape(len(thetas), -1, 2), th)
        x, sa, sb, den = _intersect(p0[:, iu], p1[:, iu], p0[:, ju], p1[:, ju])
        ok = (np.abs(den) > 1e-12) & (sa >= 0) & (sa <= 1) & (sb >= 0) & (sb <= 1)
        add(np.where(ok[..., None], x, np.nan), th)
        # collinear overlapping segments (face on face): the middle of the overlap
        da = p1[:, iu] - p0[:, iu]
        la = np.linalg.norm(da, axis=-1)
        u = da / la[..., None]
        off = np.abs(_cross(u, p0[:, ju] - p0[:, iu]))
        col = (np.abs(den) <= 1e-12 * np.maximum(la, 1e-30) ** 2 + 1e-18) & (off < TOL_CONTACT * 0.1)
        b0 = np.sum((p0[:, ju] - p0[:, iu]) * u, -1)
        b1 = np.sum((p1[:, ju] - p0[:, iu]) * u, -1)
        olo = np.maximum(0, np.minimum(b0, b1))
        ohi = np.minimum(la, np.maximum(b0, b1))
        col &= ohi - olo > 1e-9
        mid = p0[:, iu] + ((olo + ohi) / 2)[..., None] * u
        add(np.where(col[..., None], mid, np.nan), th)

    # three segments meeting: sign changes between grid slices, refined by bisection
    p0, p1 = probe.segments(grid[:, None], active[None, :])
    x, sa, sb, den = _intersect(p0[:, iu], p1[:, iu], p0[:, ju], p1[:, ju])
    margin = 0.02
    valid = (np.abs(den) > 1e-12) & (sa > -margin) & (sa < 1 + margin) & (sb > -margin) & (sb < 1 + margin)
    both = valid[:-1] & valid[1:]                                      # (T-1, P)
    dl = p1 - p0                                                       # (T, C, 2)
    f = _cross(dl[:, None, :, :], x[:, :, None, :] - p0[:, None, :, :])  # (T, P, C)
    change = both[..., None] & (np.sign(f[:-1]) * np.sign(f[1:]) < 0)
    k, pidx, l = np.nonzero(change)
    l_ok = (l != iu[pidx]) & (l != ju[pidx])
    k, pidx, l = k[l_ok], pidx[l_ok], l[l_ok]
    if len(k):
        a, b = grid[k].copy(), grid[k + 1].copy()
        fa = f[k, pidx, l]
        i3 = active[np.stack([iu[pidx], ju[pidx], l], 1)]

        def third(theta):
            q0, q1 = probe.segments(theta[:, None], i3)
            xx, s1, s2, _ = _intersect(q0[:, 0], q1[:, 0], q0[:, 1], q1[:, 1])
            d = q1[:, 2] - q0[:, 2]
            return xx, _cross(d, xx - q0[:, 2]), s1, s2, q0[:, 2], d

        for _ in range(60):
            m = (a + b) / 2
            _, fm, *_ = third(m)
            left = np.sign(fm) == np.sign(fa)
            a = np.where(left, m, a)
            fa = np.where(left, fm, fa)
            b = np.where(left, b, m)
        m = (a + b) / 2
        xx, _, s1, s2, q0l, dl3 = third(m)
        s3 = np.sum((xx - q0l) * dl3, -1) / np.sum(dl3 * dl3, -1)
        on = (s1 >= 0) & (s1 <= 1) & (s2 >= 0) & (s2 <= 1) & (s3 >= 0) & (s3 <= 1)
        add(np.where(on[:, None], xx, np.nan), m)

    t = np.concatenate(ts)
    theta = np.concatenate(ths)
    res = probe.evaluate(t, theta)
    ok = res["ok"] & res["holds"].any(1)
    return Found(gi, res["holds"][ok], res["q"][ok], res["clearance"][ok])


def contact_poses(task: TaskModel, geometry: Geometry) -> tuple[NDArray[np.bool_], NDArray[np.float64]]:
    """Poses where the search places the peg in contact on one geometry.

    Parameters
    ----------
    task : Task
        The task.
    geometry : Geometry
        The polygons searched.

    Returns
    -------
    holds : ndarray of shape (N, K), bool
        Which of ``task.all_contacts`` hold (never a passive one).
    q : ndarray of shape (N, 3), [m, m, rad]
        Gripper poses: exact contacts, no interpenetration, in the workspace.
    """
    found = search(task, 0, geometry)
    return found.holds, found.q


def contacts_at(task: TaskModel, geometry: Geometry, q: NDArray) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
    """Which basic contacts hold at gripper poses on a geometry, and whether each pose is admissible.

    Parameters
    ----------
    task : Task
        The task.
    geometry : Geometry
        The polygons.
    q : ndarray of shape (N, 3), [m, m, rad]
        Gripper poses (world).

    Returns
    -------
    holds : ndarray of shape (N, K), bool
        Which of ``task.all_contacts`` hold.
    ok : ndarray of shape (N,), bool
        No interpenetration, in the workspace, no convex vertex on a convex vertex, nothing
        passive touched.
    """
    q = np.asarray(q, dtype=float)
    origin, theta = peg_frame(q, geometry.grasp)
    res = Probe(task, geometry).evaluate(origin, theta)
    return res["holds"], res["ok"]


def contact_sets(task: TaskModel, geometry: Geometry) -> set[frozenset[str]]:
    """Every contact set that the search realizes on one geometry.

    Parameters
    ----------
    task : Task
        The task.
    geometry : Geometry
        The polygons searched.

    Returns
    -------
    set of frozenset of str
        Basic-contact names of each set (free space excluded).
    """
    holds, _ = contact_poses(task, geometry)
    names = np.array([c.name for c in task.all_contacts])
    return {frozenset(names[row]) for row in np.unique(holds, axis=0)}
