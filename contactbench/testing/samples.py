"""Random ground truth: deviations drawn inside the task's bounds (or on their rim), the actual
peg placed exactly in contact on the deviated geometry, forces inside the friction cones at the
real contact points, and the sensed pose and wrench with the robot's and the sensor's errors.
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


def holds_exactly(task, geometry, q, contacts):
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
