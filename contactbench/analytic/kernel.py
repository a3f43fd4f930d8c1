"""The analytic tests compiled: what a stream pays per row, and a batch per sample.

:meth:`~contactbench.analytic.forces.ForceDomains.compatible` is numpy over batches; on one sample
its cost is numpy's per-call overhead (about 0.4 ms), and over a batch it moves every
sample·state pair through memory several times. :class:`ForceTables` is the same test written as
loops and compiled with numba (:class:`ConfigTables` the configuration test likewise,
:class:`CandidateTables` both in one call), called on one sample or on a whole batch
(``batch``): the generators of each needed contact (the widened friction cone's edges with the
torques of the contact-point region's support, :mod:`~contactbench.analytic.forces`), then each
masked state's cone ⊕ sensor box in H-form over the same candidate facets
(:func:`~contactbench.analytic.cones.in_cone_plus_box`: ``g_i × g_j``, ``g_i × e_m``, ``e_r``)
with the same tolerances, a state being compatible without a test of its own when one of its
sub-states is (as the numpy batches do). The numpy path stays the reference: a test checks that
the two give the same candidates on the soundness data, one sample at a time and in batches.

:func:`residual2` is the particle filter's weighing residual, compiled with the numpy
reference's operations in the same order, and :func:`moved_states` its move of the states.

numba is an optional extra (``[fast]``, in ``[all]``); without it :data:`AVAILABLE` is False and
the numpy path runs. Compiled code is cached beside this module, so only the first run compiles.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from contactbench.analytic.forces import by_size
from contactbench.extras import installed

__all__ = ["AVAILABLE", "ForceTables", "ConfigTables", "CandidateTables", "residual2", "moved_states"]

AVAILABLE = installed("numba")
TOL = 1e-12           # in_cone_plus_box's relative tolerance
FREE_TOL = 1e-12      # the free-space test's absolute slack

if AVAILABLE:
    from numba import njit
else:   # the decorator does nothing; _compatible_one is then never called (AVAILABLE is False)
    def njit(*args, **kwargs):
        return args[0] if args and callable(args[0]) else (lambda f: f)


class ForceTables:
    """A :class:`~contactbench.analytic.forces.ForceDomains`' numbers as flat arrays, and its
    states' contacts as padded index rows (``-1`` past each state's own), for
    :func:`_compatible_one`; called on one sample, it is that test.

    Parameters
    ----------
    fd : ForceDomains
    states : sequence of frozenset of str
        The states' basic contacts (the empty set: free space).

    Examples
    --------
    >>> from contactbench import Task
    >>> from contactbench.analytic import ForceDomains
    >>> from contactbench.analytic.plotting import example_sample
    >>> task = Task.paper()
    >>> states = [task.state(s).contacts for s in ("E0", "E1", "E5")]
    >>> fd = ForceDomains(task)
    >>> x = example_sample(task, "E1")                    # (6,): gripper frame, torque about P_r
    >>> ForceTables(fd, states)(x, np.ones(3, bool)).tolist() if AVAILABLE else [False, True, True]
    [False, True, True]
    """

    def __init__(self, fd, states):
        t = fd._table
        self.kind1 = t["kind1"].astype(np.bool_)
        self.normal, self.half, self.radius = t["normal"], t["half"], t["radius"]
        self.point, self.end1, self.end2, self.vertex = t["point"], t["end1"], t["end2"], t["vertex"]
        self.cond_radius = t["cond_radius"]
        self.g = np.asarray(fd._g, dtype=np.float64)
        self.spin = float(fd.task.bounds.grasp_angle)
        self.alpha_c = float(fd.alpha_c)
        self.length = float(fd.length)
        self.box = np.asarray(fd.box, dtype=np.float64)
        self.conditioned = fd.contact == "conditioned"
        index = fd._index
        rows = [[index[c] for c in sorted(s)] for s in states]     # the reference's order: by name
        width = max((len(r) for r in rows), default=0)
        self.members = np.full((len(rows), max(width, 1)), -1, dtype=np.int64)
        for j, r in enumerate(rows):
            self.members[j, :len(r)] = r
        by_size_, subs = by_size(tuple(frozenset(c) for c in states))
        self.order = np.array([j for j, c in enumerate(states) if not c] + by_size_, dtype=np.int64)
        self.subs = np.full((len(rows), max(max(map(len, subs), default=0), 1)), -1, dtype=np.int64)
        for j, sub in enumerate(subs):
            self.subs[j, :len(sub)] = sub
        self._args = (self.members, self.order, self.subs, self.kind1, self.normal, self.half, self.radius, self.point,
                      self.end1, self.end2, self.vertex, self.cond_radius, self.g, self.spin, self.alpha_c,
                      self.length, self.box, self.conditioned)

    def __call__(self, x: NDArray[np.float64], mask: NDArray[np.bool_]) -> NDArray[np.bool_]:
        """The states' compatibility ``(S,)`` with one sample ``x (6,)``, of the states in ``mask`` only."""
        return _compatible_one(np.ascontiguousarray(x, dtype=np.float64), np.ascontiguousarray(mask), *self._args)

    def batch(self, X: NDArray[np.float64], mask: NDArray[np.bool_]) -> NDArray[np.bool_]:
        """``(N, S)``: :meth:`__call__` of each sample of ``X (N, 6)`` with its row of ``mask (N, S)``."""
        X = np.ascontiguousarray(X, dtype=np.float64)
        out = np.zeros((len(X), len(self.members)), dtype=bool)
        if len(X):
            _compatible_many(X, np.ascontiguousarray(mask, dtype=np.bool_), out, *self._args)
        return out


@njit(cache=True)
def _arcs(vx, vy, c, s, ux, uy):
    """:func:`~contactbench.geometry.arc_support` of one vector in directions ``-u`` and ``u``, for
    an arc of half-angle ``h`` given as ``c, s = cos h, sin h`` (constant per task). The two share
    every term but the dot product's sign (negation is exact: the same bits as two calls)."""
    dot = vx * ux + vy * uy
    cross = abs(vx * uy - vy * ux)
    full = math.sqrt((vx ** 2 + vy ** 2) * (ux ** 2 + uy ** 2))
    return (full if -dot >= full * c else -dot * c + cross * s), (full if dot >= full * c else dot * c + cross * s)


@njit(cache=True)
def _supports(k, ux, uy, mx, my, kind1, radius, point, end1, end2, cond_radius, g, cs, ss, ca, sa, conditioned):
    """The supports ``h_D(-u), h_D(u)`` of contact ``k``'s contact-point region
    (ForceDomains._support); ``(mx, my)``: the block vertex in the gripper frame (conditioned
    type 2), ``cs, ss`` and ``ca, sa``: cos and sin of the grasp's spin and of the robot's angle."""
    nu = math.sqrt(ux * ux + uy * uy)
    ug = ux * g[0] + uy * g[1]
    if kind1[k]:
        neg, pos = _arcs(point[k, 0], point[k, 1], cs, ss, ux, uy)
        return -ug + neg + radius[k] * nu, ug + pos + radius[k] * nu
    neg1, pos1 = _arcs(end1[k, 0], end1[k, 1], cs, ss, ux, uy)
    neg2, pos2 = _arcs(end2[k, 0], end2[k, 1], cs, ss, ux, uy)
    hn, hp = -ug + max(neg1, neg2) + radius[k] * nu, ug + max(pos1, pos2) + radius[k] * nu
    if conditioned:
        negc, posc = _arcs(mx, my, ca, sa, ux, uy)
        hn, hp = min(hn, negc + cond_radius[k] * nu), min(hp, posc + cond_radius[k] * nu)
    return hn, hp


@njit(cache=True)
def _generators(k, q, out, kind1, normal, half, radius, point, end1, end2, vertex, cond_radius, g, cs, ss, ca, sa,
                cq, sq, length, conditioned):
    """Write contact ``k``'s generators into ``out``; return how many (4, or 8 for a cone wider
    than a half-plane), in ForceDomains.generators' order. ``cq, sq``: cos and sin of ``-q[2]``."""
    centre = normal[k] - (q[2] if kind1[k] else 0.0)
    mx, my = 0.0, 0.0
    if conditioned and not kind1[k]:
        dx, dy = vertex[k, 0] - q[0], vertex[k, 1] - q[1]
        mx, my = cq * dx - sq * dy, sq * dx + cq * dy
    n = 0
    if half[k] < math.pi / 2:
        angles = (centre - half[k], centre + half[k], 0.0, 0.0)
        count = 2
    else:
        angles = (centre, centre + math.pi / 2, centre + math.pi, centre + 3 * math.pi / 2)
        count = 4
    for d in range(count):
        ex, ey = math.cos(angles[d]), math.sin(angles[d])
        neg, hi = _supports(k, ey, -ex, mx, my, kind1, radius, point, end1, end2, cond_radius, g, cs, ss, ca, sa,
                            conditioned)
        for t in (-neg, hi):
            out[n, 0] = ex
            out[n, 1] = ey
            out[n, 2] = t / length
            n += 1
    return n


@njit(cache=True)
def _facet_holds(a0, a1, a2, w, wn, U, n, box):
    """One candidate facet normal ``a`` of cone(U[:n]) ⊕ box: False when ``w`` is beyond it
    (``±a`` in the cone's polar and ``±a·w`` above the box's support), as in_cone_plus_box.
    (Measured: testing the side ``w`` is on first, to skip the polar test, was slower.)"""
    an = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
    if an <= 1e-12:
        return True
    slack = TOL * an
    below, above = True, True
    for k in range(n):
        t = a0 * U[k, 0] + a1 * U[k, 1] + a2 * U[k, 2]
        if t > slack:
            below = False
        if t < -slack:
            above = False
        if not (below or above):
            return True
    aw = a0 * w[0] + a1 * w[1] + a2 * w[2]
    bound = abs(a0) * box[0] + abs(a1) * box[1] + abs(a2) * box[2] + TOL * an * (1.0 + wn)
    return not ((below and aw > bound) or (above and -aw > bound))


@njit(cache=True)
def _in_cone_plus_box(w, U, n, box):
    """in_cone_plus_box of one point ``w (3,)`` and ``n`` unit generators ``U[:n]``: every
    candidate facet holds. They are tried cheapest and likeliest to fail first (the answer is
    the same in any order): ``g_i × e_τ`` (the force direction), ``g_i × e_x``, ``g_i × e_y``,
    the box's sides ``e_r``, then the pairs ``g_i × g_j``.

    The generators come in pairs ``2r, 2r + 1`` with one force direction (:func:`_generators`),
    so a pair's two ``g × e_τ`` normals and its own ``g_2r × g_2r+1`` are one normal at three
    scales (a facet's test does not depend on its normal's scale): it is tested once."""
    wn = math.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
    for i in range(0, n, 2):                      # g_i × e_τ, one per pair
        if not _facet_holds(U[i, 1], -U[i, 0], 0.0, w, wn, U, n, box):
            return False
    for i in range(n):                            # g_i × e_x, g_i × e_y
        if not _facet_holds(0.0, U[i, 2], -U[i, 1], w, wn, U, n, box):
            return False
        if not _facet_holds(-U[i, 2], 0.0, U[i, 0], w, wn, U, n, box):
            return False
    for r in range(3):                            # e_r
        if not _facet_holds(1.0 if r == 0 else 0.0, 1.0 if r == 1 else 0.0, 1.0 if r == 2 else 0.0, w, wn, U, n,
                            box):
            return False
    for i in range(n):                            # g_i × g_j, but for a pair's own
        for j in range(i + 1 + (1 - i % 2), n):
            if not _facet_holds(U[i, 1] * U[j, 2] - U[i, 2] * U[j, 1], U[i, 2] * U[j, 0] - U[i, 0] * U[j, 2],
                                U[i, 0] * U[j, 1] - U[i, 1] * U[j, 0], w, wn, U, n, box):
                return False
    return True


@njit(cache=True)
def _trig(spin, alpha_c):
    """cos and sin of the grasp's spin and of the robot's angle: constants of a batch."""
    return math.cos(spin), math.sin(spin), math.cos(alpha_c), math.sin(alpha_c)


@njit(cache=True)
def _compatible_into(x, mask, out, gens, count, G, trig, members, order, subs, kind1, normal, half, radius, point,
                     end1, end2, vertex, cond_radius, g, length, box, conditioned):
    """Write into ``out (S,)`` whether one sample ``x (6,)`` is compatible with each state of
    ``members (S, width)`` (padded with -1; a state without contacts is free space) where ``mask``
    holds (the others False); ``gens (C, 8, 3)``, ``count (C,)`` and ``G`` are work space, ``trig``
    the cos and sin of the grasp's spin and of the robot's angle (:func:`_trig`).

    States are tested in ``order`` (free space, then by ascending number of contacts); a state
    one of whose ``subs`` (its sub-states, padded with -1) is compatible is compatible with no
    test of its own, its cone containing theirs (as ForceDomains.compatible's batches do). Each
    contact's generators are computed once per sample, scaled to unit length."""
    w0, w1, w2 = x[3], x[4], x[5] / length
    w = (w0, w1, w2)
    cs, ss, ca, sa = trig
    cq, sq = math.cos(-x[2]), math.sin(-x[2])
    count[:] = 0                               # 0: not computed yet
    for o in range(members.shape[0]):
        j = order[o]
        out[j] = False
        if not mask[j]:
            continue
        if members[j, 0] < 0:                   # free space: the box holds the zero wrench
            out[j] = abs(w0) <= box[0] + FREE_TOL and abs(w1) <= box[1] + FREE_TOL and abs(w2) <= box[2] + FREE_TOL
            continue
        known = False
        for m in range(subs.shape[1]):
            if subs[j, m] < 0:
                break
            if out[subs[j, m]]:
                known = True
                break
        if known:
            out[j] = True
            continue
        n = 0
        for c in range(members.shape[1]):
            k = members[j, c]
            if k < 0:
                break
            if count[k] == 0:
                count[k] = _generators(k, x, gens[k], kind1, normal, half, radius, point, end1, end2, vertex,
                                       cond_radius, g, cs, ss, ca, sa, cq, sq, length, conditioned)
                for r in range(count[k]):
                    norm = math.sqrt(gens[k, r, 0] ** 2 + gens[k, r, 1] ** 2 + gens[k, r, 2] ** 2)
                    scale = norm if norm > 0 else 1.0
                    gens[k, r, 0] /= scale
                    gens[k, r, 1] /= scale
                    gens[k, r, 2] /= scale
            for r in range(count[k]):
                G[n, 0], G[n, 1], G[n, 2] = gens[k, r, 0], gens[k, r, 1], gens[k, r, 2]
                n += 1
        out[j] = _in_cone_plus_box(w, G, n, box)


@njit(cache=True)
def _compatible_one(x, mask, members, order, subs, kind1, normal, half, radius, point, end1, end2, vertex,
                    cond_radius, g, spin, alpha_c, length, box, conditioned):
    """``(S,)`` bool: :func:`_compatible_into` of one sample ``x (6,)``."""
    out = np.empty(members.shape[0], dtype=np.bool_)
    _compatible_into(x, mask, out, np.empty((len(normal), 8, 3)), np.empty(len(normal), dtype=np.int64),
                     np.empty((members.shape[1] * 8, 3)), _trig(spin, alpha_c), members, order, subs, kind1, normal,
                     half, radius, point, end1, end2, vertex, cond_radius, g, length, box, conditioned)
    return out


@njit(cache=True)
def _compatible_many(X, mask, out, members, order, subs, kind1, normal, half, radius, point, end1, end2, vertex,
                     cond_radius, g, spin, alpha_c, length, box, conditioned):
    """:func:`_compatible_into` of each row of ``X (N, 6)`` with ``mask (N, S)``, into ``out (N, S)``."""
    gens, count = np.empty((len(normal), 8, 3)), np.empty(len(normal), dtype=np.int64)
    G = np.empty((members.shape[1] * 8, 3))
    trig = _trig(spin, alpha_c)
    for i in range(X.shape[0]):
        _compatible_into(X[i], mask[i], out[i], gens, count, G, trig, members, order, subs, kind1, normal, half,
                         radius, point, end1, end2, vertex, cond_radius, g, length, box, conditioned)


class ConfigTables:
    """A :class:`~contactbench.analytic.domains.ConfigurationDomains`' numbers as flat arrays,
    with the states' contacts as padded index rows and the workspace box, for :func:`_config_one`;
    called on one sample, it is the configuration test of every state.

    Parameters
    ----------
    dc : ConfigurationDomains
    states : sequence of frozenset of str
        The states' basic contacts (the empty set: free space).
    workspace : contactbench.task.Workspace
        Outside it no state is a candidate.

    Examples
    --------
    >>> from contactbench import Task
    >>> from contactbench.analytic import ConfigurationDomains
    >>> task = Task.paper()
    >>> states = [task.state(s).contacts for s in ("E0", "E1")]
    >>> q = np.r_[task.state("E1").witness.pose, 0.0, 0.0, 0.0]
    >>> ConfigTables(ConfigurationDomains(task), states, task.workspace)(q).tolist() if AVAILABLE else [True, True]
    [True, True]
    """

    def __init__(self, dc, states, workspace):
        from contactbench.analytic.domains import N_DIRECTIONS, N_TABLE

        self.seg_fixed, self.seg_peg = dc._seg_fixed, dc._seg_peg
        self.radius, self.rho = float(dc.radius), dc._rho
        self.directions, self.fixed, self.table = dc.directions, dc._fixed, dc._table
        self.tables = dc._tables.astype(np.int64)
        self.stride, self.n_directions, self.n_table = int(dc._stride), int(N_DIRECTIONS), int(N_TABLE)
        self.low, self.high = np.asarray(workspace.low, dtype=np.float64), np.asarray(workspace.high, dtype=np.float64)
        index = {c.name: k for k, c in enumerate(dc.contacts)}
        rows = [[index[c] for c in sorted(s)] for s in states]
        self.members = np.full((len(rows), max(max((len(r) for r in rows), default=0), 1)), -1, dtype=np.int64)
        for j, r in enumerate(rows):
            self.members[j, :len(r)] = r

        self._args = (self.members, self.seg_fixed, self.seg_peg, self.radius, self.rho, self.directions, self.fixed,
                      self.table, self.tables, self.stride, self.n_directions, self.n_table, self.low, self.high)

    def __call__(self, x: NDArray[np.float64]) -> NDArray[np.bool_]:
        """The states' configuration test ``(S,)`` of one sample ``x (>= 3,)``."""
        return _config_one(np.ascontiguousarray(x[:3], dtype=np.float64), *self._args)

    def batch(self, X: NDArray[np.float64]) -> NDArray[np.bool_]:
        """``(N, S)``: :meth:`__call__` of each sample of ``X (N, >= 3)``."""
        X = np.ascontiguousarray(X, dtype=np.float64)
        out = np.zeros((len(X), len(self.members)), dtype=bool)
        if len(X):
            _config_many(X, out, *self._args)
        return out


@njit(cache=True)
def _config_into(q, out, state, members, seg_fixed, seg_peg, radius, rho, directions, fixed, table, tables, stride,
                 n_directions, n_table, low, high):
    """Write into ``out (S,)`` whether each state's DC holds the sensed configuration ``q (3,)``
    (every one of its contacts' domains; ConfigurationDomains.contains and the classifier's
    state test), inside the workspace box ``[low, high]``; ``state (C,)`` is work space."""
    S = members.shape[0]
    out[:] = False
    for r in range(3):
        if not (q[r] >= low[r] and q[r] <= high[r]):
            return
    px, py, phi = q[0], q[1], q[2]
    c, s = math.cos(phi), math.sin(phi)
    state[:] = 0                                # 0: not tested yet, 1: in its DC, 2: not
    for j in range(S):
        ok = True
        for m in range(members.shape[1]):
            k = members[j, m]
            if k < 0:
                break
            if state[k] == 0:
                # the distance to the nominal C-segment, then the directional test in the band
                ax = seg_fixed[k, 0, 0] - (c * seg_peg[k, 0, 0] - s * seg_peg[k, 0, 1])
                ay = seg_fixed[k, 0, 1] - (s * seg_peg[k, 0, 0] + c * seg_peg[k, 0, 1])
                bx = seg_fixed[k, 1, 0] - (c * seg_peg[k, 1, 0] - s * seg_peg[k, 1, 1])
                by = seg_fixed[k, 1, 1] - (s * seg_peg[k, 1, 0] + c * seg_peg[k, 1, 1])
                dx, dy = bx - ax, by - ay
                wx, wy = px - ax, py - ay
                t = (wx * dx + wy * dy) / max(dx * dx + dy * dy, 1e-300)
                t = min(max(t, 0.0), 1.0)
                ex, ey = wx - t * dx, wy - t * dy
                d = math.sqrt(ex * ex + ey * ey)
                if d <= radius:
                    state[k] = 1
                elif d <= radius + rho[k]:
                    inside = True
                    for i in range(n_directions):
                        up = px * directions[i, 0] + py * directions[i, 1]
                        f = (i * stride + n_table // 2) - phi * (n_table / (2 * math.pi))
                        i0 = int(math.floor(f)) % n_table
                        i1 = (i0 + 1) % n_table
                        h = -math.inf
                        for side in range(2):
                            v = tables[k, side]
                            h = max(h, max(table[v, i0], table[v, i1]))
                        if fixed[k, i] + h + radius - up < 0:
                            inside = False
                            break
                    state[k] = 1 if inside else 2
                else:
                    state[k] = 2
            if state[k] == 2:
                ok = False
                break
        out[j] = ok


@njit(cache=True)
def _config_one(q, members, seg_fixed, seg_peg, radius, rho, directions, fixed, table, tables, stride, n_directions,
                n_table, low, high):
    """``(S,)`` bool: :func:`_config_into` of one sensed configuration ``q (3,)``."""
    out = np.empty(members.shape[0], dtype=np.bool_)
    _config_into(q, out, np.empty(seg_fixed.shape[0], dtype=np.int8), members, seg_fixed, seg_peg, radius, rho,
                 directions, fixed, table, tables, stride, n_directions, n_table, low, high)
    return out


@njit(cache=True)
def _candidates_one(x, config_members, seg_fixed, seg_peg, radius, rho, directions, fixed, table, tables, stride,
                    n_directions, n_table, low, high, members, order, subs, kind1, normal, half, cradius, point, end1,
                    end2, vertex, cond_radius, g, spin, alpha_c, length, box, conditioned):
    """``(S,)`` bool: :func:`_config_one` then :func:`_compatible_one` of the states it passes, in one call."""
    mask = _config_one(x[:3], config_members, seg_fixed, seg_peg, radius, rho, directions, fixed, table, tables, stride,
                       n_directions, n_table, low, high)
    return _compatible_one(x, mask, members, order, subs, kind1, normal, half, cradius, point, end1, end2, vertex,
                           cond_radius, g, spin, alpha_c, length, box, conditioned)


@njit(cache=True)
def _candidates_many(X, out, config_members, seg_fixed, seg_peg, radius, rho, directions, fixed, table, tables, stride,
                     n_directions, n_table, low, high, members, order, subs, kind1, normal, half, cradius, point, end1,
                     end2, vertex, cond_radius, g, spin, alpha_c, length, box, conditioned):
    """:func:`_candidates_one` of each row of ``X (N, 6)``, into ``out (N, S)``."""
    mask, state = np.empty(members.shape[0], dtype=np.bool_), np.empty(seg_fixed.shape[0], dtype=np.int8)
    gens, count = np.empty((len(normal), 8, 3)), np.empty(len(normal), dtype=np.int64)
    G = np.empty((members.shape[1] * 8, 3))
    trig = _trig(spin, alpha_c)
    for i in range(X.shape[0]):
        _config_into(X[i, :3], mask, state, config_members, seg_fixed, seg_peg, radius, rho, directions, fixed, table,
                     tables, stride, n_directions, n_table, low, high)
        _compatible_into(X[i], mask, out[i], gens, count, G, trig, members, order, subs, kind1, normal, half, cradius,
                         point, end1, end2, vertex, cond_radius, g, length, box, conditioned)


@njit(cache=True)
def _config_many(X, out, members, seg_fixed, seg_peg, radius, rho, directions, fixed, table, tables, stride,
                 n_directions, n_table, low, high):
    """:func:`_config_into` of each row of ``X (N, >= 3)``, into ``out (N, S)``."""
    state = np.empty(seg_fixed.shape[0], dtype=np.int8)
    for i in range(X.shape[0]):
        _config_into(X[i, :3], out[i], state, members, seg_fixed, seg_peg, radius, rho, directions, fixed, table,
                     tables, stride, n_directions, n_table, low, high)


class CandidateTables:
    """Both tests' tables (:class:`ConfigTables`, :class:`ForceTables`) behind one compiled call:
    called on one sample ``x (6,)``, the analytic candidates ``(S,)``.

    Parameters
    ----------
    config : ConfigTables
    force : ForceTables
        Of the same states, in the same order.

    Examples
    --------
    >>> from contactbench import Task
    >>> from contactbench.analytic import ConfigurationDomains, ForceDomains
    >>> from contactbench.analytic.plotting import example_sample
    >>> task = Task.paper()
    >>> states = [task.state(s).contacts for s in ("E0", "E1", "E5")]
    >>> both = CandidateTables(ConfigTables(ConfigurationDomains(task), states, task.workspace),
    ...                        ForceTables(ForceDomains(task), states))
    >>> both(example_sample(task, "E1")).tolist() if AVAILABLE else [False, True, True]   # E1's sample is ambiguous
    [False, True, True]
    """

    def __init__(self, config: ConfigTables, force: ForceTables):
        self._args = config._args + force._args

    def __call__(self, x: NDArray[np.float64]) -> NDArray[np.bool_]:
        return _candidates_one(np.ascontiguousarray(x, dtype=np.float64), *self._args)

    def batch(self, X: NDArray[np.float64]) -> NDArray[np.bool_]:
        """``(N, S)``: :meth:`__call__` of each sample of ``X (N, 6)``."""
        X = np.ascontiguousarray(X, dtype=np.float64)
        out = np.zeros((len(X), len(self._args[0])), dtype=bool)
        if len(X):
            _candidates_many(X, out, *self._args)
        return out


@njit(cache=True)
def _on_peg(vx, vy, ox, oy, ct, st):
    """A point of the peg frame in the world: the frame at ``(ox, oy)``, turned by ``ct, st``."""
    return ox + (ct * vx - st * vy), oy + (st * vx + ct * vy)


@njit(cache=True)
def _on_block(vx, vy, cx, cy, cb, sb, dx, dy):
    """A point of the block after its rigid motion: turned by ``cb, sb`` about the centroid
    ``(cx, cy)``, then shifted by ``(dx, dy)``."""
    ux, uy = vx - cx, vy - cy
    return cx + (cb * ux - sb * uy) + dx, cy + (sb * ux + cb * uy) + dy


@njit(cache=True)
def _residual2(x, dev, states, state_contacts, type1, point, edge_a, edge_b, centroid, grasp):
    """ParticleFilter.residual2 of ``n`` particles: the same operations in the same order
    (the same bits where numpy's cos and sin are the C library's, as the suite checks)."""
    n = dev.shape[0]
    out = np.empty(n)
    cx, cy = centroid[0], centroid[1]
    for i in range(n):
        q0, q1, q2 = x[0] - dev[i, 6], x[1] - dev[i, 7], x[2] - dev[i, 8]
        gx, gy = grasp[0] + dev[i, 3], grasp[1] + dev[i, 4]
        c, s = math.cos(q2), math.sin(q2)
        ox, oy = q0 + (c * gx - s * gy), q1 + (s * gx + c * gy)
        theta = q2 + grasp[2] + dev[i, 5]
        ct, st = math.cos(theta), math.sin(theta)
        cb, sb = math.cos(dev[i, 2]), math.sin(dev[i, 2])
        dx, dy = dev[i, 0], dev[i, 1]
        total = 0.0
        for j in range(state_contacts.shape[1]):
            k = state_contacts[states[i], j]
            if k < 0:
                continue
            if type1[k]:          # a peg vertex on a block edge
                px, py = _on_peg(point[k, 0], point[k, 1], ox, oy, ct, st)
                ax, ay = _on_block(edge_a[k, 0], edge_a[k, 1], cx, cy, cb, sb, dx, dy)
                bx, by = _on_block(edge_b[k, 0], edge_b[k, 1], cx, cy, cb, sb, dx, dy)
            else:                 # a block vertex on a peg edge
                px, py = _on_block(point[k, 0], point[k, 1], cx, cy, cb, sb, dx, dy)
                ax, ay = _on_peg(edge_a[k, 0], edge_a[k, 1], ox, oy, ct, st)
                bx, by = _on_peg(edge_b[k, 0], edge_b[k, 1], ox, oy, ct, st)
            ex, ey = bx - ax, by - ay
            wx, wy = px - ax, py - ay
            t = min(max((wx * ex + wy * ey) / max(ex * ex + ey * ey, 1e-300), 0.0), 1.0)
            rx, ry = wx - t * ex, wy - t * ey
            d = math.sqrt(rx * rx + ry * ry)
            total += d * d
        out[i] = total
    return out


def residual2(x: NDArray[np.float64], dev: NDArray[np.float64], states: NDArray[np.int64], state_contacts, features,
              centroid, grasp) -> NDArray[np.float64]:
    """The particle filter's configuration residual of ``n`` particles, compiled: what
    :meth:`~contactbench.analytic.particles.ParticleFilter.residual2` computes with numpy (its
    reference).

    Parameters
    ----------
    x : ndarray of shape (>= 3,)
        The sensed sample [m, m, rad, ...].
    dev : ndarray of shape (n, 9)
        The particles' deviations (:data:`~contactbench.analytic.particles.DEVIATION_NAMES`).
    states : ndarray of shape (n,), int
        The particles' states, as catalogue indices.
    state_contacts : ndarray of shape (S, width), int
        Each state's contacts as indices into ``features``, padded with -1.
    features : contactbench.contacts.ContactFeatures
        The task's basic contacts on its nominal geometry.
    centroid : array_like of shape (2,)
        The block's centroid [m], about which its rigid motion turns.
    grasp : array_like of shape (3,)
        The nominal grasp [m, m, rad].

    Returns
    -------
    ndarray of shape (n,)
        The sum over each particle's contacts of the squared vertex–edge distance [m²].
    """
    return _residual2(np.ascontiguousarray(x, dtype=np.float64), np.ascontiguousarray(dev, dtype=np.float64),
                      np.ascontiguousarray(states, dtype=np.int64), state_contacts, features.type1, features.point,
                      features.edge_a, features.edge_b, np.asarray(centroid, dtype=np.float64),
                      np.asarray(grasp, dtype=np.float64))


@njit(cache=True)
def _moved_states(cum, state, u):
    n, S = state.shape[0], cum.shape[1]
    out = np.empty(n, dtype=np.int64)
    for i in range(n):
        k = 0
        row = cum[state[i]]
        for j in range(S):
            if row[j] < u[i]:
                k += 1
        out[i] = min(k, S - 1)
    return out


def moved_states(cum: NDArray[np.float64], state: NDArray[np.int64], u: NDArray[np.float64]) -> NDArray[np.int64]:
    """The particle filter's move of ``n`` particles' states, compiled:
    ``np.minimum((cum[state] < u[:, None]).sum(1), S - 1)`` without the ``(n, S)`` array.

    Parameters
    ----------
    cum : ndarray of shape (S, S)
        The transition matrix's rows, cumulated.
    state : ndarray of shape (n,), int
        The particles' states.
    u : ndarray of shape (n,)
        One uniform draw in [0, 1) per particle.

    Returns
    -------
    ndarray of shape (n,), int
        The new states: for each particle, how many entries of its row lie below its draw (at
        most ``S - 1``).
    """
    return _moved_states(np.ascontiguousarray(cum), np.ascontiguousarray(state, dtype=np.int64),
                         np.ascontiguousarray(u, dtype=np.float64))
