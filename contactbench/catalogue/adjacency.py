"""G-Nom's arcs, from the geometry (the catalogue's second step).

* **Make or break together**: ``A ⊂ B`` and, at some pose of ``B``, a motion keeps ``A``'s
  contacts (to first order) while every extra contact of ``B`` opens at once (a small LP
  on the contacts' gap gradients).
* **Vertex on vertex**: where a convex peg vertex meets a convex block vertex (and nothing
  else touches), the two contact rays that bound the free space join their states.
"""

from __future__ import annotations

import numpy as np
import shapely
from numpy.typing import NDArray

from contactbench.catalogue.search import SLICE_STEP, Probe, parallel_orientations
from contactbench.catalogue.states import State, TaskModel
from contactbench.geometry import Geometry, peg_frame, rotate


__all__ = ["make_or_break_pairs", "vertex_on_vertex_pairs", "RAY_STEP"]

RAY_STEP = 1e-4         # m: how far along a contact ray a vertex-on-vertex pose is probed


def _gap_gradients(probe: Probe, q: NDArray, which: NDArray) -> NDArray:
    """Gradients ``(k, 3)`` of the gaps of contacts ``which`` w.r.t. the peg pose (x, y, L·θ).

    The gap is the signed distance of the vertex from the edge's line, positive outside the
    edge's body; θ is scaled by a characteristic length (the peg's size) for conditioning.
    """
    g = probe.g
    origin, theta = peg_frame(q, g.grasp)
    L = float(np.ptp(g.peg, axis=0).max())

    def gaps(o, th):
        point, a, _, normal = probe.features.at_peg_frame(o, th)
        return np.sum(normal[which] * (point[which] - a[which]), -1)

    h = 1e-7
    cols = []
    for k in range(3):
        dq = np.zeros(3)
        dq[k] = h
        do, dth = dq[:2], dq[2] / L
        cols.append((gaps(origin + do, theta + dth) - gaps(origin - do, theta - dth)) / (2 * h))
    return np.stack(cols, 1)


def make_or_break_pairs(task: TaskModel, geometries: list[Geometry], states: list[State],
                        poses: dict[frozenset[str], dict[int, NDArray]]) -> set[frozenset[str]]:
    """Pairs ``{A, B}`` of states with ``A ⊂ B`` whose extra contacts can open together.

    Parameters
    ----------
    task : Task
        The task.
    geometries : list of Geometry
        The searched geometries.
    states : list of State
        The candidate states.
    poses : dict
        ``poses[B]`` maps geometry indices (into ``geometries``) to a gripper pose ``(3,)``
        [m, m, rad] where exactly ``B``'s contacts hold, tried in the mapping's order (the
        clearest first).

    Returns
    -------
    set of frozenset of str
        The adjacent pairs, by state key.
    """
    probes = [Probe(task, g) for g in geometries]
    cidx = {c.name: i for i, c in enumerate(task.all_contacts)}
    edges: set[frozenset[str]] = set()
    for sb in states[1:]:
        for sa in states:
            if not sa.contacts < sb.contacts:
                continue
            keep = np.array([cidx[c] for c in sorted(sa.contacts)], dtype=int)
            brk = np.array([cidx[c] for c in sorted(sb.contacts - sa.contacts)], dtype=int)
            for gi, q in poses[sb.contacts].items():
                pr = probes[gi]
                if _can_break(_gap_gradients(pr, q, keep) if len(keep) else np.zeros((0, 3)),
                              _gap_gradients(pr, q, brk)):
                    edges.add(frozenset((sa.name, sb.name)))
                    break
    return edges


def _can_break(grad_keep: NDArray, grad_break: NDArray) -> bool:
    """Whether a motion keeps gaps ``grad_keep`` at zero and opens all of ``grad_break``."""
    from scipy.optimize import linprog   # only when a catalogue is computed (start-up time)

    nvar = 4  # dq (3) and the margin t
    c = np.zeros(nvar)
    c[-1] = -1.0
    A_ub = np.hstack([-grad_break, np.ones((len(grad_break), 1))])
    A_eq = np.hstack([grad_keep, np.zeros((len(grad_keep), 1))]) if len(grad_keep) else None
    res = linprog(c, A_ub=A_ub, b_ub=np.zeros(len(grad_break)), A_eq=A_eq,
                  b_eq=np.zeros(len(grad_keep)) if len(grad_keep) else None,
                  bounds=[(-1, 1)] * 3 + [(None, 1)], method="highs")
    return bool(res.status == 0 and -res.fun > 1e-6)


def vertex_on_vertex_pairs(task: TaskModel, geometries: list[Geometry], index: dict[frozenset, int],
                            names: list[str]) -> set[frozenset[str]]:
    """Pairs of states joined through a convex-vertex-on-convex-vertex configuration.

    Parameters
    ----------
    task : Task
        The task.
    geometries : list of Geometry
        The searched geometries.
    index : dict
        Contact set → the state's index.
    names : list of str
        The states' keys, by index.

    Returns
    -------
    set of frozenset of str
        The adjacent pairs, by state key."""
    contacts = task.all_contacts
    cname = np.array([c.name for c in contacts])
    out: set[frozenset[str]] = set()
    pv = [i for i in np.flatnonzero(task.peg.convex) if task.peg.vertex_names[i] not in task.peg.passive]
    bv = [i for i in np.flatnonzero(task.block.convex) if task.block.vertex_names[i] not in task.block.passive]
    for g in geometries:
        probe = Probe(task, g)
        lo, hi = task.workspace.low[2] + g.grasp[2], task.workspace.high[2] + g.grasp[2]
        grid = np.linspace(lo, hi, int(round((hi - lo) / SLICE_STEP)) + 1)
        thetas = np.concatenate([grid, parallel_orientations(g, lo, hi)])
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


def _collides_at_vertex(probe: Probe, t: NDArray, theta: NDArray) -> NDArray:
    polys = shapely.polygons(t[:, None, :] + rotate(theta[:, None], probe.shrunk))
    return shapely.intersects(probe.block_poly, polys)

