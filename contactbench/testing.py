"""The independent ground truth of the analytic classifier's soundness (public, as
``sklearn.utils.estimator_checks`` is for scikit-learn's contract): the tests and
``benchmarks/analytic_soundness.py`` use it, and so can a user checking another model.

It draws deviations inside the task's bounds, places the actual peg *exactly* in contact on
the deviated geometry (the catalogue's geometric search: exact contacts, no
interpenetration), applies forces inside the friction cones at the real contact points,
computes the wrench on the peg in the actual gripper frame about P_r, and adds the robot's
and the sensor's errors. Nothing here imports :mod:`contactbench.analytic` (or any
classifier): a contract in ``pyproject.toml`` forbids it, checked by ``tests/test_layers.py``.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from contactbench.catalogue import contact_poses, contacts_at
from contactbench.geometry import Geometry, peg_frame, rotate

# the bounds the configuration domains and the force domains depend on (the mutation tests)
CONFIG_BOUNDS = ("shape", "block_position", "robot_position", "robot_angle", "grasp_position", "grasp_angle")
FORCE_BOUNDS = ("mu", "sensor_force", "sensor_torque", "grasp_angle", "shape")


def shrunk(task, bound, factor=0.95):
    """The task with one of its nine bounds (or μ) scaled by ``factor``.

    A shrunk ``shape`` or ``block_position`` bound is a task of its own catalogue (fewer
    deviated geometries realise fewer states); compare its classifier's answers by state name.
    """
    if bound == "mu":
        return dataclasses.replace(task, mu=task.mu * factor)
    b = task.bounds
    return dataclasses.replace(task, bounds=dataclasses.replace(b, **{bound: getattr(b, bound) * factor}))


def catalogued(task, X, sets):
    """The samples whose true contact set is a catalogue state and that lie in the workspace,
    and each one's state column."""
    index = {s.contacts: i for i, s in enumerate(task.states)}
    keep = np.array([s in index for s in sets]) & task.workspace.contains(X[:, :3])
    return X[keep], np.array([index[s] for s, k in zip(sets, keep) if k], dtype=int)


def contact_geometry(geometry, contact, q):
    """World contact points and unit contact normals ``(N, 2)`` (the direction of the force on
    the peg) of one basic contact at gripper poses ``q (N, 3)``; up to its sign, the normal is
    also the direction in which P_r leaves the contact (its C-space normal)."""
    peg_w = geometry.peg_world(q)
    nb, npg = len(geometry.block), len(geometry.peg)
    c = contact
    if c.kind == 1:
        a, b = geometry.block[c.edge_index], geometry.block[(c.edge_index + 1) % nb]
        d = (b - a) / np.linalg.norm(b - a)
        return peg_w[:, c.vertex_index], np.broadcast_to(np.array([d[1], -d[0]]), (len(q), 2))  # out of the block
    a, b = peg_w[:, c.edge_index], peg_w[:, (c.edge_index + 1) % npg]
    d = (b - a) / np.linalg.norm(b - a, axis=-1, keepdims=True)
    return np.broadcast_to(geometry.block[c.vertex_index], (len(q), 2)), -np.stack([d[:, 1], -d[:, 0]], -1)  # into the peg


def _holds_exactly(task, geometry, q, contacts):
    """Whether exactly ``contacts`` hold at the gripper pose ``q (3,)``, admissibly (no
    interpenetration, in the workspace)."""
    holds, ok = contacts_at(task, geometry, np.asarray(q, dtype=float)[None])
    return bool(ok[0]) and {c.name for c, h in zip(task.all_contacts, holds[0]) if h} == set(contacts)


def _disk(rng, n, radius, rim=False):
    r = radius * (np.ones(n) if rim else np.sqrt(rng.uniform(0, 1, n)))
    a = rng.uniform(0, 2 * np.pi, n)
    return np.stack([r * np.cos(a), r * np.sin(a)], -1)


def _rigid_motion(vertices, rng, bound, rim=False):
    """The vertices moved by one random rigid motion that displaces none of them more than
    ``bound`` [m] (at the bound when ``rim``): a rotation about their centroid and a
    translation, scaled by the largest factor that keeps the farthest vertex within the bound
    (bisection between a factor that fits and one that does not; the result always fits)."""
    c = vertices.mean(0)
    reach = np.linalg.norm(vertices - c, axis=1).max()
    alpha = rng.uniform(-1, 1) * 2 * np.arcsin(min(1.0, bound / (2 * reach)))
    t = _disk(rng, 1, bound)[0]

    def moved(lam):
        return c + rotate(lam * alpha, vertices - c) + lam * t

    def fits(lam):
        return np.linalg.norm(moved(lam) - vertices, axis=1).max() <= bound

    lo, hi = 0.0, 1.0
    if fits(hi) and not rim:
        return moved(hi)
    while fits(hi) and hi < 1e3:       # on the rim: grow until the bound is crossed
        lo, hi = hi, 2 * hi
    for _ in range(60):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if fits(mid) else (lo, mid)
    return moved(lo)


def deviated(task, rng, *, rim=False, block="per-vertex"):
    """A geometry with block deviations (each vertex on its own, or one rigid motion of the
    whole block), per-vertex shape deviations of both parts and a grasp error."""
    b = task.bounds
    nb = len(task.block.vertices)
    shape = _disk(rng, nb, b.shape, rim)
    if block == "rigid":
        block = _rigid_motion(task.block.vertices, rng, b.block_position, rim) + shape
    else:
        block = task.block.vertices + shape + _disk(rng, nb, b.block_position, rim)
    peg = task.peg.vertices + _disk(rng, len(task.peg.vertices), b.shape, rim)
    g = task.grasp.copy()
    g[:2] += _disk(rng, 1, b.grasp_position, rim)[0]
    g[2] += b.grasp_angle * (rng.choice([-1, 1]) if rim else rng.uniform(-1, 1))
    return Geometry(block, peg, g)


def wrenches(task, geometry, holds, q, rng):
    """True contact wrenches ``(N, 3)`` on the peg, actual gripper frame, torque about P_r.

    Each holding contact carries a force of random magnitude inside its friction cone.
    """
    mu = task.mu
    out = np.zeros((len(q), 3))
    for k, c in enumerate(task.all_contacts):
        rows = np.flatnonzero(holds[:, k])
        if not len(rows):
            continue
        point, n = contact_geometry(geometry, c, q[rows])
        t = np.stack([-n[:, 1], n[:, 0]], -1)
        f = (n + mu * rng.uniform(-1, 1, len(rows))[:, None] * t) * rng.uniform(0.5, 20, len(rows))[:, None]
        lever = point - q[rows, :2]
        out[rows, :2] += f
        out[rows, 2] += lever[:, 0] * f[:, 1] - lever[:, 1] * f[:, 0]
    # into the actual gripper frame (torque is frame-independent in the plane)
    out[:, :2] = rotate(-q[:, 2], out[:, :2])
    return out


def samples(task, n_geometries, per_geometry, seed, *, rim=False, block="per-vertex"):
    """Sensed samples ``X (N, 6)``, true contact sets (tuples of names) and true configurations;
    ``block`` is how the block's placement deviates (see :func:`deviated`)."""
    rng = np.random.default_rng(seed)
    b = task.bounds
    names = np.array([c.name for c in task.all_contacts])
    X, sets, truth = [], [], []
    for _ in range(n_geometries):
        g = deviated(task, rng, rim=rim, block=block)
        holds, q = contact_poses(task, g)
        if not len(q):
            continue
        # spread the draw over the contact sets found, so that rare states are represented
        keys, inv = np.unique(holds, axis=0, return_inverse=True)
        inv = inv.ravel()
        pick = []
        for k in range(len(keys)):
            members = np.flatnonzero(inv == k)
            pick.extend(rng.choice(members, min(len(members), max(1, per_geometry // len(keys))), replace=False))
        pick = np.array(pick)
        holds, q = holds[pick], q[pick]
        w = wrenches(task, g, holds, q, rng)
        sensed_q = q.copy()
        sensed_q[:, :2] += _disk(rng, len(q), b.robot_position, rim)
        sensed_q[:, 2] += b.robot_angle * (rng.choice([-1, 1], len(q)) if rim else rng.uniform(-1, 1, len(q)))
        noise = rng.uniform(-1, 1, (len(q), 3)) * [b.sensor_force, b.sensor_force, b.sensor_torque]
        X.append(np.concatenate([sensed_q, w + noise], 1))
        sets.extend(frozenset(names[row]) for row in holds)
        truth.append(q)
    return np.concatenate(X), sets, np.concatenate(truth)


def config_worst_cases(task, *, inward=1e-5, orientations=9, along=(0.25, 0.5, 0.75)):
    """Sensed configurations on the outer edge of each basic contact's DC (closed form):
    type-1 contacts here, type-2 in :func:`_type2_config_worst_cases`.

    Every positional error is aligned with the edge's outward normal n (block edge moved out
    by shape + block_position, the peg vertex, the grasp and the robot moved so that the
    sensed P_r goes out along n), and the two angular errors take the values that carry the
    vertex farthest along n (a fine search over the rectangle of angles). Each case is
    checked on its own deviated geometry: the contact holds, alone, without
    interpenetration. The sensed position is then pulled ``inward`` [m] along -n (the
    numerical tolerance). Returns the sensed configurations ``X (N, 3)`` and, per row, the
    name of the contact whose DC it tests.
    """
    b = task.bounds
    rB = b.shape + b.block_position
    g, ga = task.grasp[:2], task.grasp[2]
    psi = np.linspace(-b.robot_angle, b.robot_angle, 201)
    dl = np.linspace(-b.grasp_angle, b.grasp_angle, 201)
    lo, hi = task.workspace.low[2], task.workspace.high[2]
    phis = np.linspace(lo + 0.1 * (hi - lo), hi - 0.1 * (hi - lo), orientations)
    nb = len(task.block.vertices)
    out, names = [], []
    for c in task.contacts:
        if c.kind != 1:
            continue
        a, e = task.block.vertices[c.edge_index], task.block.vertices[(c.edge_index + 1) % nb]
        n = task.block.normals[c.edge_index]
        v = task.peg.vertices[c.vertex_index]
        for phi_s in phis:
            ps, ds = _farthest_angles(g, ga, v, rotate(-phi_s, -n), psi, dl)
            phi_a = phi_s + ps
            block = task.block.vertices.copy()
            block[[c.edge_index, (c.edge_index + 1) % nb]] += rB * n
            peg = task.peg.vertices.copy()
            peg[c.vertex_index] += rotate(-(phi_a + ga + ds), -b.shape * n)
            grasp = np.array([*(g + rotate(-phi_a, -b.grasp_position * n)), ga + ds])
            geom = Geometry(block, peg, grasp)
            for s in along:
                x_e = a + s * (e - a) + rB * n                       # on the moved edge
                p_a = x_e - rotate(phi_a, grasp[:2]) - rotate(phi_a + grasp[2], peg[c.vertex_index])
                q_a = np.array([*p_a, phi_a])
                if not _holds_exactly(task, geom, q_a, {c.name}):
                    continue
                p_s = p_a + (b.robot_position - inward) * n
                out.append([*p_s, phi_s])
                names.append(c.name)
    X2, names2 = _type2_config_worst_cases(task, inward=inward, phis=phis, psi=psi, dl=dl,
                                           along=(0.003, 0.5, 0.997))
    if len(X2):
        out.extend(X2.tolist())
        names.extend(names2)
    return np.array(out), names


def _farthest_angles(g, ga, v, direction, psi, dl) -> tuple[float, float]:
    """The robot-angle error ψ and grasp-angle error δ (from the grids ``psi``, ``dl``) that
    carry the peg point ``v`` (peg frame) farthest along ``direction`` (gripper frame):
    ``argmax over (ψ, δ) of R(ψ)[g + R(ga + δ) v] · direction``."""
    P, D = np.meshgrid(psi, dl, indexing="ij")
    k = rotate(P, g + rotate(ga + D, v))
    i = np.unravel_index(np.argmax(k @ direction), P.shape)
    return P[i], D[i]


def _type2_config_worst_cases(task, *, inward, phis, psi, dl, along):
    """The same for type-2 contacts (block vertex w on peg edge u1–u2), closed form.

    With N the peg edge's outward normal in the world at the sensed orientation and
    ``k(ψ, δ) = R(ψ)[g + R(g_angle + δ) p]`` for the contact point p on the edge, the angles
    minimise ``k·R(−φ_s)N``; then the block vertex moves by ``+(shape + block_position) N``,
    both edge vertices by ``−shape N`` and P_g by ``−grasp_position N`` (each in its own
    frame), and the robot's error is ``+robot_position N``: the sensed P_r lands at distance R
    from the domain's core, along N. Each case is checked on its own geometry (the contact
    holds alone, no interpenetration). The domain's support along N is reached at an end of
    the edge, so the contact points sit 0.3 % of the edge from each end (a vertex on a vertex
    is a transition, not a state) and at its middle.
    """
    b = task.bounds
    rB = b.shape + b.block_position
    g, ga = task.grasp[:2], task.grasp[2]
    npg = len(task.peg.vertices)
    out, names = [], []
    for c in task.contacts:
        if c.kind != 2:
            continue
        u1, u2 = task.peg.vertices[c.edge_index], task.peg.vertices[(c.edge_index + 1) % npg]
        n_e = task.peg.normals[c.edge_index]
        w = task.block.vertices[c.vertex_index]
        for phi_s in phis:
            N = rotate(phi_s + ga, n_e)
            n_g = rotate(-phi_s, N)
            for s in along:
                p = (1 - s) * u1 + s * u2
                ps, ds = _farthest_angles(g, ga, p, -n_g, psi, dl)
                phi_a, ga_a = phi_s + ps, ga + ds
                block = task.block.vertices.copy()
                block[c.vertex_index] = w + rB * N
                peg = task.peg.vertices.copy()
                d_p = rotate(-(phi_a + ga_a), N)
                peg[[c.edge_index, (c.edge_index + 1) % npg]] -= b.shape * d_p
                grasp = np.array([*(g - b.grasp_position * rotate(-phi_a, N)), ga_a])
                geom = Geometry(block, peg, grasp)
                point = p - b.shape * d_p
                p_a = block[c.vertex_index] - rotate(phi_a, grasp[:2]) - rotate(phi_a + ga_a, point)
                q_a = np.array([*p_a, phi_a])
                if not _holds_exactly(task, geom, q_a, {c.name}):
                    continue
                p_s = p_a + (b.robot_position - inward) * N
                out.append([*p_s, phi_s])
                names.append(c.name)
    return np.array(out), names


def force_worst_cases(task, *, magnitude=10.0):
    """Sensed samples on the edge of each single-contact state's DG (closed form), and of E0's.

    For a contact at the middle of its block edge (shifted from the state's witness), the edge
    is turned about that point by ``σ 2 asin(r / L)`` (its end vertices then move by
    ``r = shape + block_position``, the per-vertex bound), the force lies on a friction-cone
    edge of the *actual* normal (ratio exactly μ, side ``σ_f``), the sensed orientation is off
    by ``σ_c · robot_angle``, and the sensor noise sits at one of the eight corners of its box:
    every combination, so the aligned ones reach the domain's edge (within the gap between
    ``2 asin(r/L)`` and the classifier's ``asin(2r/L)``, about 0.03°). A type-2 contact (a
    block vertex at the middle of a peg edge) has its peg edge turned by ``σ 2 asin(shape/L)``
    and the grasp angle at ``±grasp_angle``, with the same friction edges and box corners.
    E0's worst cases are the zero wrench plus a box corner. Sensed poses outside the
    workspace (answered ``outside`` by design) are left out. Returns ``X (N, 6)`` and, per
    row, the state's name.
    """
    b = task.bounds
    r = b.shape + b.block_position
    nb = len(task.block.vertices)
    corners = np.array([[sx, sy, st] for sx in (-1, 1) for sy in (-1, 1) for st in (-1, 1)], float)
    corners *= [b.sensor_force, b.sensor_force, b.sensor_torque]
    X, names = [], []
    singles = {next(iter(s.contacts)): s for s in task.states if len(s.contacts) == 1 and s.witness is not None}
    for c in task.contacts:
        if c.kind != 1 or c.name not in singles:
            continue
        state = singles[c.name]
        w = state.witness
        nominal = task.nominal_geometry()
        a, e = nominal.block[c.edge_index], nominal.block[(c.edge_index + 1) % nb]
        mid, length = (a + e) / 2, np.linalg.norm(e - a)
        q0 = w.pose.copy()
        q0[:2] += mid - nominal.peg_world(q0)[c.vertex_index]            # the vertex at the middle
        for sigma in (-1.0, 1.0):
            alpha = sigma * 2 * np.arcsin(r / length)
            block = nominal.block.copy()
            block[c.edge_index] = mid + rotate(alpha, a - mid)
            block[(c.edge_index + 1) % nb] = mid + rotate(alpha, e - mid)
            geom = Geometry(block, nominal.peg.copy(), nominal.grasp.copy())
            if not _holds_exactly(task, geom, q0, {c.name}):
                continue
            d = (block[(c.edge_index + 1) % nb] - block[c.edge_index]) / length
            n = np.array([d[1], -d[0]])                                    # out of the block
            point = geom.peg_world(q0)[c.vertex_index]
            for sf in (-1.0, 1.0):
                f = rotate(sf * np.arctan(task.mu), n) * magnitude
                lever = point - q0[:2]
                wrench = np.r_[rotate(-q0[2], f), lever[0] * f[1] - lever[1] * f[0]]
                for sc in (-1.0, 1.0):
                    sensed = q0 + [0.0, 0.0, sc * b.robot_angle]
                    if not task.workspace.contains(sensed):
                        continue
                    for noise in corners:
                        X.append(np.r_[sensed, wrench + noise])
                        names.append(state.name)
    for c in task.contacts:   # type 2: a block vertex at the middle of a peg edge
        if c.kind != 2 or c.name not in singles:
            continue
        state = singles[c.name]
        nominal = task.nominal_geometry()
        npg = len(nominal.peg)
        u1, u2 = nominal.peg[c.edge_index], nominal.peg[(c.edge_index + 1) % npg]
        mid, length = (u1 + u2) / 2, np.linalg.norm(u2 - u1)
        w = nominal.block[c.vertex_index]
        phi = state.witness.pose[2]
        for sigma in (-1.0, 1.0):           # the edge turned about its middle (shape bound)
            tilt = sigma * 2 * np.arcsin(b.shape / length)
            peg = nominal.peg.copy()
            peg[c.edge_index] = mid + rotate(tilt, u1 - mid)
            peg[(c.edge_index + 1) % npg] = mid + rotate(tilt, u2 - mid)
            for sd in (-1.0, 1.0):          # the peg turned in the gripper (grasp bound)
                grasp = nominal.grasp + [0.0, 0.0, sd * b.grasp_angle]
                theta = phi + grasp[2]
                q = np.r_[w - rotate(phi, grasp[:2]) - rotate(theta, mid), phi]
                geom = Geometry(nominal.block.copy(), peg, grasp)
                if not _holds_exactly(task, geom, q, {c.name}):
                    continue
                d = rotate(theta, peg[(c.edge_index + 1) % npg] - peg[c.edge_index])
                d /= np.linalg.norm(d)
                n = -np.array([d[1], -d[0]])                               # into the peg
                for sf in (-1.0, 1.0):
                    f = rotate(sf * np.arctan(task.mu), n) * magnitude
                    lever = w - q[:2]
                    wrench = np.r_[rotate(-q[2], f), lever[0] * f[1] - lever[1] * f[0]]
                    for noise in corners:
                        X.append(np.r_[q, wrench + noise])
                        names.append(state.name)
    e0 = next(s for s in task.states if not s.contacts)
    for noise in corners:
        X.append(np.r_[e0.witness.pose, noise])
        names.append(e0.name)
    return np.array(X), names


# ------------------------------------------------------------ multi-contact states
def _reach(dev, u, r):
    """Largest ``s >= 0`` with ``|dev_i + s u| <= r`` for every row of ``dev (k, 2)``."""
    du = dev @ u
    return float(np.min(-du + np.sqrt(np.maximum(du ** 2 - np.sum(dev ** 2, axis=1) + r ** 2, 0.0))))


def _involved(task, contacts):
    nb, npg = len(task.block.vertices), len(task.peg.vertices)
    vb, vp = set(), set()
    for name in contacts:
        c = task.contact(name)
        if c.kind == 1:
            vb |= {c.edge_index, (c.edge_index + 1) % nb}
            vp.add(c.vertex_index)
        else:
            vb.add(c.vertex_index)
            vp |= {c.edge_index, (c.edge_index + 1) % npg}
    return sorted(vb), sorted(vp)


def multi_config_worst_cases(task, *, inward=1e-5):
    """Sensed configurations on the edge of each multi-contact state's DC (closed form).

    From the state's witness (a geometry inside the bounds and a pose where exactly its
    contacts hold), every positional deviation is a translation along one direction ``u``,
    as far as what is left of its bound allows: the state's block features by ``s_b u``, its
    peg features by ``−s_p u`` in the peg, P_g by ``−s_g u`` in the gripper, so the actual
    P_r moves by ``(s_b + s_p + s_g) u`` with every contact still exact; the robot's error is
    ``robot_position · u`` on top. ``u`` runs over ± each contact's C-space normal (there
    the sensed P_r reaches distance ``R`` from that contact's core when the witness is
    nominal) and their pairwise bisectors; the grasp angle and the robot's angle take their
    extremes and zero. Each case is checked on its own geometry (exactly the state's
    contacts, no interpenetration); sensed poses outside the workspace (where the classifier
    answers ``outside`` by design) are left out. Returns ``X (N, 3)`` and, per row, the
    state's name.
    """
    b = task.bounds
    rB = b.shape + b.block_position
    nom = task.nominal_geometry()
    X, names = [], []
    for state in task.states:
        if len(state.contacts) < 2 or state.witness is None:
            continue
        gw, qw = state.witness.geometry, state.witness.pose
        origin, theta = peg_frame(qw, gw.grasp)
        normals = [contact_geometry(gw, task.contact(n), qw[None])[1][0] for n in sorted(state.contacts)]
        dirs = [s * n for n in normals for s in (-1, 1)]
        for i in range(len(normals)):
            for j in range(i + 1, len(normals)):
                for si in (-1, 1):
                    for sj in (-1, 1):
                        m = si * normals[i] + sj * normals[j]
                        if np.linalg.norm(m) > 1e-6:
                            dirs.append(m / np.linalg.norm(m))
        vb, vp = _involved(task, state.contacts)
        angles = sorted({gw.grasp[2], nom.grasp[2] - b.grasp_angle, nom.grasp[2] + b.grasp_angle})
        for u in dirs:
            s_b = _reach(gw.block[vb] - nom.block[vb], u, rB)
            u_p = -rotate(-theta, u)                                          # in the peg frame
            s_p = _reach(gw.peg[vp] - nom.peg[vp], u_p, b.shape)
            block = gw.block.copy()
            block[vb] += s_b * u
            peg = gw.peg.copy()
            peg[vp] += s_p * u_p
            o = origin + (s_b + s_p) * u                                       # the peg follows
            for ga in angles:
                phi_a = theta - ga
                u_g = -rotate(-phi_a, u)                                      # in the gripper frame
                s_g = _reach((gw.grasp[:2] - nom.grasp[:2])[None], u_g, b.grasp_position)
                grasp = np.array([*(gw.grasp[:2] + s_g * u_g), ga])
                p_a = o - rotate(phi_a, grasp[:2])
                geom = Geometry(block, peg, grasp)
                if not _holds_exactly(task, geom, [*p_a, phi_a], state.contacts):
                    continue
                p_s = p_a + (b.robot_position - inward) * u
                for psi in (-b.robot_angle, 0.0, b.robot_angle):
                    if task.workspace.contains(np.r_[p_s, phi_a + psi]):
                        X.append([*p_s, phi_a + psi])
                        names.append(state.name)
    return np.array(X), names


def multi_force_worst_cases(task, *, magnitude=10.0):
    """Sensed samples on the edge of each multi-contact state's DG (closed form).

    At the state's witness every contact's force lies on an edge of its friction cone (ratio
    exactly μ, each side: every combination), the contacts pushing equally or one of them
    ten times harder than the others; the grasp angle is at either extreme (the peg held
    where it is, so the gripper frame and P_r turn) and P_g is moved across the total force
    (both ways, as far as its bound allows: the torque about P_r at its extreme for the
    shared grasp error), the sensed orientation is off by
    ``±robot_angle`` and the sensor noise sits at each corner of its box. Sensed poses
    outside the workspace are left out. Returns ``X (N, 6)`` and, per row, the state's name.
    """
    from itertools import product

    b = task.bounds
    nom = task.nominal_geometry()
    corners = np.array(list(product((-1, 1), repeat=3)), float) * [b.sensor_force, b.sensor_force, b.sensor_torque]
    X, names = [], []
    for state in task.states:
        k = len(state.contacts)
        if k < 2 or state.witness is None:
            continue
        gw, qw = state.witness.geometry, state.witness.pose
        origin, theta = peg_frame(qw, gw.grasp)
        feats = [contact_geometry(gw, task.contact(n), qw[None]) for n in sorted(state.contacts)]
        points = np.array([p[0] for p, _ in feats])
        normals = np.array([n[0] for _, n in feats])
        weights = [np.ones(k)] + [np.where(np.arange(k) == i, 10.0, 1.0) for i in range(k)]
        for ga in (nom.grasp[2] - b.grasp_angle, nom.grasp[2] + b.grasp_angle):
            phi_a = theta - ga
            grasp = np.array([*gw.grasp[:2], ga])
            p_a = origin - rotate(phi_a, grasp[:2])
            if not _holds_exactly(task, Geometry(gw.block, gw.peg, grasp), [*p_a, phi_a], state.contacts):
                continue
            for sides in product((-1.0, 1.0), repeat=k):
                f = rotate(np.array(sides) * np.arctan(task.mu), normals)          # (k, 2) unit
                for wgt in weights:
                    F = magnitude * (wgt @ f)
                    # P_g moved in the gripper across the total force, as far as the bound allows:
                    # the lever of every contact shifts alike, the torque by up to grasp_position |F|
                    perp = np.array([-F[1], F[0]]) / max(np.linalg.norm(F), 1e-12)
                    for sg in (-1.0, 1.0):
                        u_g = rotate(-phi_a, sg * perp)
                        s_g = _reach((gw.grasp[:2] - nom.grasp[:2])[None], u_g, b.grasp_position)
                        g2 = np.array([*(gw.grasp[:2] + s_g * u_g), ga])
                        p_g = origin - rotate(phi_a, g2[:2])
                        if not _holds_exactly(task, Geometry(gw.block, gw.peg, g2), [*p_g, phi_a], state.contacts):
                            continue
                        lever = points - p_g
                        tau = magnitude * (wgt @ (lever[:, 0] * f[:, 1] - lever[:, 1] * f[:, 0]))
                        wrench = np.r_[rotate(-phi_a, F), tau]
                        for psi in (-b.robot_angle, b.robot_angle):
                            if not task.workspace.contains(np.r_[p_g, phi_a + psi]):
                                continue
                            for noise in corners:
                                X.append(np.r_[p_g, phi_a + psi, wrench + noise])
                                names.append(state.name)
    return np.array(X), names
