"""The force-domain test of one sample, compiled: what a stream pays per row.

:meth:`~contactbench.analytic.forces.ForceDomains.compatible` is numpy over batches; on one sample
its cost is numpy's per-call overhead (about 0.4 ms). :class:`ForceTables` is the same test
written as loops and compiled with numba (:class:`ConfigTables` the configuration test likewise,
:class:`CandidateTables` both in one call): the generators of each needed contact (the widened
friction cone's edges with the torques of the contact-point region's support,
:mod:`~contactbench.analytic.forces`), then each masked state's cone ⊕ sensor box in H-form over
the same candidate facets (:func:`~contactbench.analytic.cones.in_cone_plus_box`: ``g_i × g_j``,
``g_i × e_m``, ``e_r``) with the same tolerances. The numpy path stays the reference: a test
checks that the two give the same candidates on the soundness data.

numba is an optional extra (``[fast]``, in ``[all]``); without it :data:`AVAILABLE` is False and
the numpy path runs. Compiled code is cached beside this module, so only the first run compiles.
"""

from __future__ import annotations

import math
from importlib.util import find_spec

import numpy as np
from numpy.typing import NDArray

__all__ = ["AVAILABLE", "ForceTables", "ConfigTables", "CandidateTables"]

try:
    AVAILABLE = find_spec("numba") is not None
except (ImportError, ValueError):     # an import hook that refuses it, a broken install
    AVAILABLE = False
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

    def __call__(self, x: NDArray[np.float64], mask: NDArray[np.bool_]) -> NDArray[np.bool_]:
        """The states' compatibility ``(S,)`` with one sample ``x (6,)``, of the states in ``mask`` only."""
        return _compatible_one(np.ascontiguousarray(x, dtype=np.float64), np.ascontiguousarray(mask), self.members,
                              self.kind1, self.normal, self.half, self.radius, self.point, self.end1, self.end2,
                              self.vertex, self.cond_radius, self.g, self.spin, self.alpha_c, self.length, self.box,
                              self.conditioned)


@njit(cache=True)
def _arc(vx, vy, half, ux, uy):
    """:func:`~contactbench.geometry.arc_support` of one vector and one direction."""
    dot = vx * ux + vy * uy
    cross = abs(vx * uy - vy * ux)
    full = math.sqrt((vx ** 2 + vy ** 2) * (ux ** 2 + uy ** 2))
    c, s = math.cos(half), math.sin(half)
    return full if dot >= full * c else dot * c + cross * s


@njit(cache=True)
def _support(k, ux, uy, q, kind1, radius, point, end1, end2, vertex, cond_radius, g, spin, alpha_c, conditioned):
    """The support ``h_D(u)`` of contact ``k``'s contact-point region (ForceDomains._support)."""
    nu = math.sqrt(ux * ux + uy * uy)
    ug = ux * g[0] + uy * g[1]
    if kind1[k]:
        return ug + _arc(point[k, 0], point[k, 1], spin, ux, uy) + radius[k] * nu
    h = ug + max(_arc(end1[k, 0], end1[k, 1], spin, ux, uy), _arc(end2[k, 0], end2[k, 1], spin, ux, uy)) + radius[k] * nu
    if conditioned:
        c, s = math.cos(-q[2]), math.sin(-q[2])
        dx, dy = vertex[k, 0] - q[0], vertex[k, 1] - q[1]
        mx, my = c * dx - s * dy, s * dx + c * dy
        h = min(h, _arc(mx, my, alpha_c, ux, uy) + cond_radius[k] * nu)
    return h


@njit(cache=True)
def _generators(k, q, out, start, kind1, normal, half, radius, point, end1, end2, vertex, cond_radius, g, spin,
                alpha_c, length, conditioned):
    """Write contact ``k``'s generators into ``out[start:]``; return how many (4, or 8 for a cone
    wider than a half-plane), in ForceDomains.generators' order."""
    centre = normal[k] - (q[2] if kind1[k] else 0.0)
    n = 0
    if half[k] < math.pi / 2:
        angles = (centre - half[k], centre + half[k], 0.0, 0.0)
        count = 2
    else:
        angles = (centre, centre + math.pi / 2, centre + math.pi, centre + 3 * math.pi / 2)
        count = 4
    for d in range(count):
        ex, ey = math.cos(angles[d]), math.sin(angles[d])
        px, py = ey, -ex
        lo = -_support(k, -px, -py, q, kind1, radius, point, end1, end2, vertex, cond_radius, g, spin, alpha_c,
                       conditioned)
        hi = _support(k, px, py, q, kind1, radius, point, end1, end2, vertex, cond_radius, g, spin, alpha_c, conditioned)
        for t in (lo, hi):
            out[start + n, 0] = ex
            out[start + n, 1] = ey
            out[start + n, 2] = t / length
            n += 1
    return n


@njit(cache=True)
def _in_cone_plus_box(w, U, n, box):
    """in_cone_plus_box of one point ``w (3,)`` and ``n`` unit generators ``U[:n]``."""
    wn = math.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
    a = np.empty(3)
    total = n * (n - 1) // 2 + 3 * n + 3
    for f in range(total):
        if f < n * (n - 1) // 2:                 # g_i × g_j, i < j in combinations' order
            i, rem = 0, f
            while rem >= n - 1 - i:
                rem -= n - 1 - i
                i += 1
            j = i + 1 + rem
            a[0] = U[i, 1] * U[j, 2] - U[i, 2] * U[j, 1]
            a[1] = U[i, 2] * U[j, 0] - U[i, 0] * U[j, 2]
            a[2] = U[i, 0] * U[j, 1] - U[i, 1] * U[j, 0]
        elif f < n * (n - 1) // 2 + 3 * n:      # g_i × e_m
            r = f - n * (n - 1) // 2
            m, i = r // n, r % n
            if m == 0:
                a[0], a[1], a[2] = 0.0, U[i, 2], -U[i, 1]
            elif m == 1:
                a[0], a[1], a[2] = -U[i, 2], 0.0, U[i, 0]
            else:
                a[0], a[1], a[2] = U[i, 1], -U[i, 0], 0.0
        else:                                     # e_r
            r = f - n * (n - 1) // 2 - 3 * n
            a[0], a[1], a[2] = 0.0, 0.0, 0.0
            a[r] = 1.0
        an = math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])
        if an <= 1e-12:
            continue
        slack = TOL * an
        below, above = True, True
        for k in range(n):
            t = a[0] * U[k, 0] + a[1] * U[k, 1] + a[2] * U[k, 2]
            if t > slack:
                below = False
            if t < -slack:
                above = False
        aw = a[0] * w[0] + a[1] * w[1] + a[2] * w[2]
        bound = abs(a[0]) * box[0] + abs(a[1]) * box[1] + abs(a[2]) * box[2] + TOL * an * (1.0 + wn)
        if (below and aw > bound) or (above and -aw > bound):
            return False
    return True


@njit(cache=True)
def _compatible_one(x, mask, members, kind1, normal, half, radius, point, end1, end2, vertex, cond_radius, g, spin,
                   alpha_c, length, box, conditioned):
    """``(S,)`` bool: one sample ``x (6,)`` against each state of ``members (S, width)`` (padded
    with -1; a state without contacts is free space) where ``mask`` holds (the others False)."""
    S = members.shape[0]
    out = np.zeros(S, dtype=np.bool_)
    w = np.array([x[3], x[4], x[5] / length])
    q = x[:3]
    C = len(normal)
    gens = np.empty((C, 8, 3))
    count = np.zeros(C, dtype=np.int64)        # 0: not computed yet
    G = np.empty((members.shape[1] * 8, 3))
    for j in range(S):
        if not mask[j]:
            continue
        if members[j, 0] < 0:                   # free space: the box holds the zero wrench
            out[j] = abs(w[0]) <= box[0] + FREE_TOL and abs(w[1]) <= box[1] + FREE_TOL and abs(w[2]) <= box[2] + FREE_TOL
            continue
        n = 0
        for c in range(members.shape[1]):
            k = members[j, c]
            if k < 0:
                break
            if count[k] == 0:
                count[k] = _generators(k, q, gens[k], 0, kind1, normal, half, radius, point, end1, end2, vertex,
                                       cond_radius, g, spin, alpha_c, length, conditioned)
            for r in range(count[k]):
                norm = math.sqrt(gens[k, r, 0] ** 2 + gens[k, r, 1] ** 2 + gens[k, r, 2] ** 2)
                scale = norm if norm > 0 else 1.0
                G[n, 0] = gens[k, r, 0] / scale
                G[n, 1] = gens[k, r, 1] / scale
                G[n, 2] = gens[k, r, 2] / scale
                n += 1
        out[j] = _in_cone_plus_box(w, G, n, box)
    return out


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

    def __call__(self, x: NDArray[np.float64]) -> NDArray[np.bool_]:
        """The states' configuration test ``(S,)`` of one sample ``x (>= 3,)``."""
        return _config_one(np.ascontiguousarray(x[:3], dtype=np.float64), self.members, self.seg_fixed, self.seg_peg,
                          self.radius, self.rho, self.directions, self.fixed, self.table, self.tables, self.stride,
                          self.n_directions, self.n_table, self.low, self.high)


@njit(cache=True)
def _config_one(q, members, seg_fixed, seg_peg, radius, rho, directions, fixed, table, tables, stride, n_directions,
               n_table, low, high):
    """``(S,)`` bool: each state's DC holds the sensed configuration ``q (3,)`` (every one of its
    contacts' domains; ConfigurationDomains.contains and the classifier's state test), inside the
    workspace box ``[low, high]``."""
    S = members.shape[0]
    out = np.zeros(S, dtype=np.bool_)
    for r in range(3):
        if not (q[r] >= low[r] and q[r] <= high[r]):
            return out
    px, py, phi = q[0], q[1], q[2]
    c, s = math.cos(phi), math.sin(phi)
    C = seg_fixed.shape[0]
    state = np.zeros(C, dtype=np.int8)          # 0: not tested yet, 1: in its DC, 2: not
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
    return out


@njit(cache=True)
def _candidates_one(x, config_members, seg_fixed, seg_peg, radius, rho, directions, fixed, table, tables, stride,
                   n_directions, n_table, low, high, members, kind1, normal, half, cradius, point, end1, end2, vertex,
                   cond_radius, g, spin, alpha_c, length, box, conditioned):
    """``(S,)`` bool: :func:`_config_one` then :func:`_compatible_one` of the states it passes, in one call."""
    mask = _config_one(x[:3], config_members, seg_fixed, seg_peg, radius, rho, directions, fixed, table, tables, stride,
                      n_directions, n_table, low, high)
    return _compatible_one(x, mask, members, kind1, normal, half, cradius, point, end1, end2, vertex, cond_radius, g,
                          spin, alpha_c, length, box, conditioned)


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
        c, f = config, force
        self._args = (c.members, c.seg_fixed, c.seg_peg, c.radius, c.rho, c.directions, c.fixed, c.table, c.tables,
                      c.stride, c.n_directions, c.n_table, c.low, c.high, f.members, f.kind1, f.normal, f.half,
                      f.radius, f.point, f.end1, f.end2, f.vertex, f.cond_radius, f.g, f.spin, f.alpha_c, f.length,
                      f.box, f.conditioned)

    def __call__(self, x: NDArray[np.float64]) -> NDArray[np.bool_]:
        return _candidates_one(np.ascontiguousarray(x, dtype=np.float64), *self._args)
