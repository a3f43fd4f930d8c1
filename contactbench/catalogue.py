"""The contact-state catalogue (G-Nom's nodes) and its adjacency (G-Nom's arcs).

A *state* is a set of basic contacts that can hold together, without interpenetration, with
the gripper inside the workspace, on the nominal geometry or on some geometry the bounds
allow (DESIGN.md §3). The catalogue is computed from the geometry only:

* **Geometries**: the nominal one and ``N_DEVIATED`` deviated ones, fixed by
  ``CATALOGUE_SEED``, with every vertex on the rim of its bound (block vertices
  ``shape + block_position``, peg vertices ``shape``): the widest per-vertex deviations.
* **Sliced C-space**: for each peg orientation θ of a grid (``SLICE_STEP``) plus every
  orientation where a peg edge is parallel to a block edge (where face-on-face states
  live), each basic contact is a segment in the plane of peg translations. Candidate poses
  are points along single segments, intersections of two segments, overlaps of collinear
  segments, and points where three segments meet (found between slices by bisection in θ).
* **Test of a pose**: no interpenetration (the peg shrunk by ``TOL_PENETRATION`` does not
  meet the block), gripper pose inside the workspace, no convex vertex on a convex vertex
  (a transition, not a state), no passive feature touched; its contact set is every
  vertex–edge pair closer than ``TOL_CONTACT``.

Adjacency (G-Nom's arcs), from the same geometry:

* **Make or break together**: ``A ⊂ B`` and, at some pose of ``B``, a motion keeps ``A``'s
  contacts (to first order) while every extra contact of ``B`` opens at once (a small LP
  on the contacts' gap gradients).
* **Vertex on vertex**: where a convex peg vertex meets a convex block vertex (and nothing
  else touches), the two contact rays that bound the free space join their states.

Each state keeps a witness (a geometry and a gripper pose) at which exactly its contacts
hold. The result is cached by the task file's SHA-256 (``$CONTACTBENCH_CACHE`` or
``$XDG_CACHE_HOME/contactbench``; ``CONTACTBENCH_CACHE=off`` disables it).
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Iterable
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from contactbench.errors import TaskError
from contactbench.geometry import gripper_pose, peg_frame, point_segment_distance, rotate

if TYPE_CHECKING:  # pragma: no cover
    from contactbench.task import Task

__all__ = ["Geometry", "Witness", "State", "StateGraph", "Catalogue", "catalogue",
           "compute_catalogue", "contact_poses", "contacts_at", "contact_sets", "deviated_geometries", "state_key"]

ALGORITHM_VERSION = 2  # 2: adjacency gradients place the peg frame with the grasp angle
CATALOGUE_SEED = 20250101
N_DEVIATED = 32
SLICE_STEP = math.radians(0.5)
SINGLE_SAMPLES = 9
TOL_CONTACT = 1e-9      # m: a vertex this close to an edge is on it
TOL_VERTEX = 1e-8       # m: a convex vertex this close to a convex vertex is on it
TOL_PENETRATION = 1e-8  # m: deeper overlap than this is interpenetration
RAY_STEP = 1e-4         # m: how far along a contact ray a vertex-on-vertex pose is probed
WITNESS_CLEARANCE = 1e-3  # m: clearance beyond which a nominal witness is preferred


@dataclass(frozen=True, eq=False)
class Geometry:
    """One instance of the task's geometry.

    ``block (nb, 2)`` world coordinates [m]; ``peg (np, 2)`` peg-frame coordinates [m];
    ``grasp (3,)`` the peg frame in gripper coordinates [m, m, rad].
    """

    block: NDArray[np.float64]
    peg: NDArray[np.float64]
    grasp: NDArray[np.float64]

    def to_dict(self) -> dict:
        return {"block": self.block.tolist(), "peg": self.peg.tolist(), "grasp": self.grasp.tolist()}

    @classmethod
    def from_dict(cls, d: dict) -> "Geometry":
        return cls(np.array(d["block"], float), np.array(d["peg"], float), np.array(d["grasp"], float))

    def peg_world(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        """Peg vertices in world ``(..., np, 2)`` at gripper poses ``q (..., 3)``."""
        from contactbench.geometry import peg_vertices_world

        return peg_vertices_world(q, self.peg, self.grasp)


@dataclass(frozen=True, eq=False)
class Witness:
    """A geometry and a gripper pose ``(x, y, phi)`` [m, m, rad] where a state holds."""

    geometry: Geometry
    pose: NDArray[np.float64]


@dataclass(frozen=True)
class State:
    """A contact state: its name, its basic contacts and a witness (``None`` for none)."""

    name: str
    contacts: frozenset[str]
    witness: Witness | None = field(default=None, compare=False, repr=False)

    @property
    def key(self) -> str:
        """The generated name: sorted contact names joined with ``+`` (``""`` for E0)."""
        return state_key(self.contacts)


def state_key(contacts: Iterable[str]) -> str:
    """Stable name of a contact set: its sorted contact names joined with ``+``."""
    return "+".join(sorted(contacts))


@dataclass(frozen=True)
class StateGraph:
    """G-Nom: undirected adjacency between the catalogue's states."""

    states: tuple[str, ...]
    edges: frozenset[frozenset[str]]

    def adjacent(self, a: str, b: str) -> bool:
        return frozenset((a, b)) in self.edges

    def neighbours(self, name: str) -> tuple[str, ...]:
        """The states adjacent to ``name``, in catalogue order."""
        return tuple(s for s in self.states if s != name and self.adjacent(name, s))

    def matrix(self) -> NDArray[np.bool_]:
        """``(S, S)`` bool adjacency in catalogue order (diagonal False)."""
        index = {s: i for i, s in enumerate(self.states)}
        m = np.zeros((len(self.states),) * 2, dtype=bool)
        for e in self.edges:
            a, b = sorted(e, key=index.__getitem__)
            m[index[a], index[b]] = m[index[b], index[a]] = True
        return m


@dataclass(frozen=True)
class Catalogue:
    states: tuple[State, ...]
    graph: StateGraph


# ------------------------------------------------------------------ geometries
def deviated_geometries(task: "Task", n: int = N_DEVIATED, seed: int = CATALOGUE_SEED) -> list[Geometry]:
    """``n`` geometries with every vertex on the rim of its per-vertex bound (seeded)."""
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


# ------------------------------------------------------------ pose evaluation
class _Probe:
    """Contacts, collisions and workspace tests of peg poses on one geometry."""

    def __init__(self, task: "Task", geometry: Geometry):
        import shapely

        self.task, self.g = task, geometry
        bv, pv = geometry.block, geometry.peg
        nb, npg = len(bv), len(pv)
        self.ba, self.bb = bv, np.roll(bv, -1, axis=0)        # block sides i -> i+1
        self.pa, self.pb = pv, np.roll(pv, -1, axis=0)        # peg sides (peg frame)
        self.block_poly = shapely.Polygon(bv)
        shapely.prepare(self.block_poly)
        shrunk = shapely.Polygon(pv).buffer(-TOL_PENETRATION, join_style="mitre")
        self.shrunk = np.asarray(shrunk.exterior.coords)[:-1]
        contacts = task.all_contacts
        self.kind = np.array([c.kind for c in contacts])
        self.vi = np.array([c.vertex_index for c in contacts])
        self.ei = np.array([c.edge_index for c in contacts])
        self.passive = np.array([c.passive for c in contacts])
        self.names = [c.name for c in contacts]
        self.pconvex = np.flatnonzero(task.peg.convex)
        self.bconvex = np.flatnonzero(task.block.convex)
        self.nb, self.n_peg = nb, npg

    def evaluate(self, t: NDArray, theta: NDArray) -> dict[str, NDArray]:
        """Test peg poses (origin ``t (N, 2)``, orientation ``theta (N,)``).

        Returns ``holds (N, K)`` (which of ``task.all_contacts`` hold), ``ok (N,)`` (free of
        interpenetration, inside the workspace, no vertex on a vertex, nothing passive
        touched), ``clearance (N,)`` (the smallest distance of a pair that does not hold) and
        ``q (N, 3)`` the gripper poses. Rows that fail the cheap tests skip the distances.
        """
        import shapely

        n = len(t)
        q = gripper_pose(t, theta, self.g.grasp)
        holds = np.zeros((n, len(self.kind)), dtype=bool)
        clearance = np.zeros(n)
        ok = self.task.workspace.contains(q)
        polys = shapely.polygons(t[ok, None, :] + rotate(theta[ok, None], self.shrunk))
        ok[ok] = ~shapely.intersects(self.block_poly, polys)
        t, theta = t[ok], theta[ok]
        pw = t[:, None, :] + rotate(theta[:, None], self.g.peg)          # (M, np, 2)
        pbw = np.roll(pw, -1, axis=1)
        dist = np.empty((len(t), len(self.kind)))
        k1 = self.kind == 1
        dist[:, k1] = point_segment_distance(pw[:, self.vi[k1]], self.ba[self.ei[k1]], self.bb[self.ei[k1]])
        k2 = ~k1
        dist[:, k2] = point_segment_distance(self.g.block[self.vi[k2]], pw[:, self.ei[k2]], pbw[:, self.ei[k2]])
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
        kind, vi, ei = self.kind[which], self.vi[which], self.ei[which]
        one = (kind == 1)[..., None]
        pv = np.where(one, self.g.peg[np.minimum(vi, self.n_peg - 1)], 0.0)
        ua = np.where(one, 0.0, self.pa[np.minimum(ei, self.n_peg - 1)])
        ub = np.where(one, 0.0, self.pb[np.minimum(ei, self.n_peg - 1)])
        fixed_a = np.where(one, self.ba[np.minimum(ei, self.nb - 1)], self.g.block[np.minimum(vi, self.nb - 1)])
        fixed_b = np.where(one, self.bb[np.minimum(ei, self.nb - 1)], fixed_a)
        return fixed_a - rotate(theta, pv + ua), fixed_b - rotate(theta, pv + ub)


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


def _parallel_orientations(g: Geometry, lo: float, hi: float) -> NDArray:
    """Peg orientations in ``[lo, hi]`` where some peg side is parallel to some block side."""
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
class _Found:
    """Accepted candidate poses on one geometry."""

    geometry: int
    holds: NDArray
    q: NDArray
    clearance: NDArray


def _search(task: "Task", gi: int, g: Geometry) -> _Found:
    probe = _Probe(task, g)
    active = np.flatnonzero(~probe.passive)
    lo, hi = task.workspace.low[2] + g.grasp[2], task.workspace.high[2] + g.grasp[2]
    grid = np.linspace(lo, hi, int(round((hi - lo) / SLICE_STEP)) + 1)
    special = _parallel_orientations(g, lo, hi)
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
    return _Found(gi, res["holds"][ok], res["q"][ok], res["clearance"][ok])


def contact_poses(task: "Task", geometry: Geometry) -> tuple[NDArray[np.bool_], NDArray[np.float64]]:
    """Poses where the search places the peg in contact on one geometry.

    Returns ``holds (N, K)`` (which of ``task.all_contacts`` hold, never a passive one) and the
    gripper poses ``q (N, 3)`` [m, m, rad]: exact contacts, no interpenetration, in the workspace.
    """
    found = _search(task, 0, geometry)
    return found.holds, found.q


def contacts_at(task: "Task", geometry: Geometry, q: NDArray) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
    """Which of ``task.all_contacts`` hold at gripper poses ``q (N, 3)`` on a geometry, and
    whether each pose is admissible (no interpenetration, in the workspace, no convex vertex
    on a convex vertex, nothing passive touched)."""
    q = np.asarray(q, dtype=float)
    origin, theta = peg_frame(q, geometry.grasp)
    res = _Probe(task, geometry).evaluate(origin, theta)
    return res["holds"], res["ok"]


def contact_sets(task: "Task", geometry: Geometry) -> set[frozenset[str]]:
    """Every contact set that the search realizes on one geometry (E0 excluded)."""
    holds, _ = contact_poses(task, geometry)
    names = np.array([c.name for c in task.all_contacts])
    return {frozenset(names[row]) for row in np.unique(holds, axis=0)}


# ------------------------------------------------------------------ adjacency
def _gap_gradients(probe: _Probe, q: NDArray, which: NDArray) -> NDArray:
    """Gradients ``(k, 3)`` of the gaps of contacts ``which`` w.r.t. the peg pose (x, y, L·θ).

    The gap is the signed distance of the vertex from the edge's line, positive outside the
    edge's body; θ is scaled by a characteristic length (the peg's size) for conditioning.
    """
    g = probe.g
    origin, theta = peg_frame(q, g.grasp)
    L = float(np.ptp(g.peg, axis=0).max())

    def gaps(o, th):
        pw = o + rotate(th, g.peg)
        out = []
        for c in which:
            kind, vi, ei = probe.kind[c], probe.vi[c], probe.ei[c]
            if kind == 1:
                a, b = probe.ba[ei], probe.bb[ei]
                v = pw[vi]
            else:
                a, b = pw[ei], pw[(ei + 1) % len(pw)]
                v = g.block[vi]
            d = b - a
            nrm = np.array([d[1], -d[0]]) / np.linalg.norm(d)
            out.append(nrm @ (v - a))
        return np.array(out)

    h = 1e-7
    cols = []
    for k in range(3):
        dq = np.zeros(3)
        dq[k] = h
        do, dth = dq[:2], dq[2] / L
        cols.append((gaps(origin + do, theta + dth) - gaps(origin - do, theta - dth)) / (2 * h))
    return np.stack(cols, 1)


def _can_break(grad_keep: NDArray, grad_break: NDArray) -> bool:
    """Whether a motion keeps gaps ``grad_keep`` at zero and opens all of ``grad_break``."""
    from scipy.optimize import linprog

    nvar = 4  # dq (3) and the margin t
    c = np.zeros(nvar)
    c[-1] = -1.0
    A_ub = np.hstack([-grad_break, np.ones((len(grad_break), 1))])
    A_eq = np.hstack([grad_keep, np.zeros((len(grad_keep), 1))]) if len(grad_keep) else None
    res = linprog(c, A_ub=A_ub, b_ub=np.zeros(len(grad_break)), A_eq=A_eq,
                  b_eq=np.zeros(len(grad_keep)) if len(grad_keep) else None,
                  bounds=[(-1, 1)] * 3 + [(None, 1)], method="highs")
    return bool(res.status == 0 and -res.fun > 1e-6)


def _vertex_on_vertex_pairs(task: "Task", geometries: list[Geometry], index: dict[frozenset, int],
                            names: list[str]) -> set[frozenset[str]]:
    """Pairs of states joined through a convex-vertex-on-convex-vertex configuration."""
    contacts = task.all_contacts
    cname = np.array([c.name for c in contacts])
    out: set[frozenset[str]] = set()
    pv = [i for i in np.flatnonzero(task.peg.convex) if task.peg.vertex_names[i] not in task.peg.passive]
    bv = [i for i in np.flatnonzero(task.block.convex) if task.block.vertex_names[i] not in task.block.passive]
    for g in geometries:
        probe = _Probe(task, g)
        lo, hi = task.workspace.low[2] + g.grasp[2], task.workspace.high[2] + g.grasp[2]
        grid = np.linspace(lo, hi, int(round((hi - lo) / SLICE_STEP)) + 1)
        thetas = np.concatenate([grid, _parallel_orientations(g, lo, hi)])
        for p in pv:
            for h in bv:
                t = g.block[h] - rotate(thetas, g.peg[p])          # (T, 2): peg vertex p on h
                # directions in which the peg can move keeping one of the four contacts
                dirs = [g.block[(h - 1) % probe.nb] - g.block[h], g.block[(h + 1) % probe.nb] - g.block[h]]
                dirs = [np.broadcast_to(d, t.shape) for d in dirs]
                for other in ((p - 1) % probe.n_peg, (p + 1) % probe.n_peg):
                    dirs.append(-rotate(thetas, g.peg[other] - g.peg[p]))
                rays = np.stack([t + RAY_STEP * d / np.linalg.norm(d, axis=-1, keepdims=True)
                                 for d in dirs], 1)              # (T, 4, 2)
                base = probe.evaluate(t, thetas)
                at = probe.evaluate(rays.reshape(-1, 2), np.repeat(thetas, 4))
                # at the base pose only the vertex-on-vertex contacts may hold
                vvc = [c for c in range(len(contacts)) if
                       (contacts[c].kind == 1 and contacts[c].vertex_index == p and
                        contacts[c].edge_index in ((h - 1) % probe.nb, h)) or
                       (contacts[c].kind == 2 and contacts[c].vertex_index == h and
                        contacts[c].edge_index in ((p - 1) % probe.n_peg, p))]
                others = base["holds"].copy()
                others[:, vvc] = False
                q = base["q"]
                good_base = (~others.any(1) & task.workspace.contains(q)
                             & ~_collides_at_vertex(probe, t, thetas))
                holds = at["holds"].reshape(len(thetas), 4, -1)
                okr = (at["ok"] & at["holds"].any(1)).reshape(len(thetas), 4)
                for k in np.flatnonzero(good_base):
                    sets = {frozenset(cname[holds[k, r]]) for r in range(4) if okr[k, r]}
                    if len(sets) == 2:
                        a, b = (index.get(s) for s in sets)
                        if a is not None and b is not None:
                            out.add(frozenset((names[a], names[b])))
    return out


def _collides_at_vertex(probe: _Probe, t: NDArray, theta: NDArray) -> NDArray:
    import shapely

    polys = shapely.polygons(t[:, None, :] + rotate(theta[:, None], probe.shrunk))
    return shapely.intersects(probe.block_poly, polys)


# ------------------------------------------------------------------ assembly
def compute_catalogue(task: "Task") -> Catalogue:
    """Compute the catalogue and G-Nom from the geometry (no cache)."""
    geometries = [task.nominal_geometry()] + deviated_geometries(task)
    found = [_search(task, gi, g) for gi, g in enumerate(geometries)]
    cname = np.array([c.name for c in task.all_contacts])
    # best candidate per contact set and per geometry
    best: dict[frozenset[str], dict[int, tuple[float, NDArray]]] = {}
    for fd in found:
        if not len(fd.q):
            continue
        keys, inv = np.unique(fd.holds, axis=0, return_inverse=True)
        inv = inv.ravel()
        for k, row in enumerate(keys):
            members = np.flatnonzero(inv == k)
            j = members[np.argmax(fd.clearance[members])]
            best.setdefault(frozenset(cname[row]), {})[fd.geometry] = (float(fd.clearance[j]), fd.q[j])

    def witness_of(per_geom: dict[int, tuple[float, NDArray]]) -> Witness:
        gi = max(per_geom, key=lambda g: (min(per_geom[g][0], WITNESS_CLEARANCE), g == 0, -g))
        return Witness(geometries[gi], per_geom[gi][1])

    named = {cs: n for n, cs in task.state_names.items()}
    for n, cs in task.state_names.items():
        if cs not in best:
            raise TaskError(task.source, f"states.{n}", f"{sorted(cs)} is not realizable on any "
                                                        "geometry the bounds allow")
    if task.goal and task.goal not in best:
        raise TaskError(task.source, "insertion.goal", "the goal contacts are not realizable")
    order = [cs for cs in task.state_names.values()]
    order += sorted((cs for cs in best if cs not in named), key=lambda cs: (len(cs), state_key(cs)))
    states = [State("E0", frozenset(), _free_witness(task))]
    states += [State(named.get(cs, state_key(cs)), cs, witness_of(best[cs])) for cs in order]
    names = [s.name for s in states]
    index = {s.contacts: i for i, s in enumerate(states)}

    # make or break together
    edges: set[frozenset[str]] = set()
    probes = [_Probe(task, g) for g in geometries]
    cidx = {c.name: i for i, c in enumerate(task.all_contacts)}
    for sb in states[1:]:
        poses = best[sb.contacts]
        for sa in states:
            if not sa.contacts < sb.contacts:
                continue
            keep = np.array([cidx[c] for c in sorted(sa.contacts)], dtype=int)
            brk = np.array([cidx[c] for c in sorted(sb.contacts - sa.contacts)], dtype=int)
            for gi in sorted(poses, key=lambda g: -poses[g][0]):
                pr = probes[gi]
                q = poses[gi][1]
                if _can_break(_gap_gradients(pr, q, keep) if len(keep) else np.zeros((0, 3)),
                              _gap_gradients(pr, q, brk)):
                    edges.add(frozenset((sa.name, sb.name)))
                    break
    edges |= _vertex_on_vertex_pairs(task, geometries, index, names)
    return Catalogue(tuple(states), StateGraph(tuple(names), frozenset(edges)))


def _free_witness(task: "Task") -> Witness:
    """A nominal pose in the workspace with the peg far from the block (E0's witness)."""
    g = task.nominal_geometry()
    probe = _Probe(task, g)
    lo, hi = task.workspace.low, task.workspace.high
    for fy in (0.9, 0.75, 0.5, 0.25):
        for fx in (0.5, 0.25, 0.75, 0.1, 0.9):
            q = np.array([lo[0] + fx * (hi[0] - lo[0]), lo[1] + fy * (hi[1] - lo[1]), (lo[2] + hi[2]) / 2])
            origin, theta = peg_frame(q, g.grasp)
            res = probe.evaluate(origin[None], np.array([theta]))
            if res["ok"][0] and not res["holds"].any():
                return Witness(g, q)
    raise TaskError(task.source, "workspace", "holds no pose where the peg is free of the block")


# ---------------------------------------------------------------------- cache
def _cache_dir() -> Path | None:
    env = os.environ.get("CONTACTBENCH_CACHE")
    if env is not None and env.lower() in ("", "0", "off", "no", "false"):
        return None
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "contactbench"


def _to_json(cat: Catalogue) -> dict:
    return {
        "version": ALGORITHM_VERSION,
        "states": [{"name": s.name, "contacts": sorted(s.contacts),
                    "witness": {"geometry": s.witness.geometry.to_dict(), "pose": s.witness.pose.tolist()}}
                   for s in cat.states],
        "edges": sorted(sorted(e) for e in cat.graph.edges),
    }


def _from_json(d: dict) -> Catalogue:
    states = tuple(State(s["name"], frozenset(s["contacts"]),
                         Witness(Geometry.from_dict(s["witness"]["geometry"]), np.array(s["witness"]["pose"])))
                   for s in d["states"])
    graph = StateGraph(tuple(s.name for s in states), frozenset(frozenset(e) for e in d["edges"]))
    return Catalogue(states, graph)


@lru_cache(maxsize=16)
def _cached(sha: str, text: str, source: str) -> Catalogue:
    from contactbench.task import Task

    path = _cache_path(sha)
    if path is not None and path.exists():
        try:
            return _from_json(json.loads(path.read_text("utf-8")))
        except (ValueError, KeyError, TypeError):
            pass  # a damaged cache file is recomputed and replaced
    cat = compute_catalogue(Task.from_text(text, source=source))
    if path is not None:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
            with os.fdopen(fd, "w", encoding="utf-8") as fh:
                json.dump(_to_json(cat), fh)
            os.replace(tmp, path)
        except OSError:
            pass  # an unwritable cache only costs time
    return cat


def _cache_path(sha: str) -> Path | None:
    folder = _cache_dir()
    return folder / f"catalogue-{sha[:16]}-v{ALGORITHM_VERSION}.json" if folder else None


def is_cached(task: "Task") -> bool:
    """Whether the task's catalogue is on disk, so that loading it computes nothing."""
    path = _cache_path(task.sha256)
    return path is not None and path.exists()


def catalogue(task: "Task") -> Catalogue:
    """The task's catalogue and G-Nom, cached in memory and on disk by the file's SHA-256."""
    return _cached(task.sha256, task.text, task.source)
