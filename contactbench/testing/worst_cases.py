"""Closed-form worst cases: sensed configurations on the outer edge of each contact's and each
multi-contact state's configuration domain, and wrenches on the edge of its force domain, which a
sound classifier must still accept (and one with a bound shrunk must miss).
"""

from __future__ import annotations

import numpy as np

from contactbench.geometry import Geometry, peg_frame, rotate
from contactbench.testing.samples import holds_exactly, contact_geometry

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
                if not holds_exactly(task, geom, q_a, {c.name}):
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
                if not holds_exactly(task, geom, q_a, {c.name}):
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
            if not holds_exactly(task, geom, q0, {c.name}):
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
                if not holds_exactly(task, geom, q, {c.name}):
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
                if not holds_exactly(task, geom, [*p_a, phi_a], state.contacts):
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
            if not holds_exactly(task, Geometry(gw.block, gw.peg, grasp), [*p_a, phi_a], state.contacts):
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
                        if not holds_exactly(task, Geometry(gw.block, gw.peg, g2), [*p_g, phi_a], state.contacts):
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
