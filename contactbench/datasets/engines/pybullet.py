"""The cell in PyBullet: one DIRECT world of one episode's actual geometry (:class:`PyBulletCell`).

* **Bodies**: the static block is one body per convex piece: a mesh collision shape is its
  convex hull, and PyBullet sets a collision margin only on a body's base, not on a link
  (measured: a link keeps the default 1 mm). The chain is a multibody on a fixed base with no
  collision shapes; the peg is a body of its own held at its last link by a fixed constraint,
  its pose the actual gripper pose.
* **Friction**: Bullet multiplies the two bodies' ``lateralFriction``; the block gets 1 and
  the peg the simulated μ, so the pair's coefficient is μ (tested by a sliding measurement).
* **Margins**: every collision shape gets ``COLLISION_MARGIN``; the default margins would
  leave about 2 mm between the meshes (see ``tests/test_cell.py`` for the measured gap).

The model of the cell — chain, control, gravity — is :mod:`contactbench.datasets.cell`'s.
"""

from __future__ import annotations

import atexit
import contextlib
import os
import sys
from functools import partial
from importlib import metadata

import numpy as np
from numpy.typing import NDArray

from contactbench.datasets.cell import (CARRIAGE_MASS, PEG_MASS, THICKNESS, TIME_STEP, WRIST_INERTIA, ContactPoints,
                                        damper, peg_inertia, peg_outline)
from contactbench.datasets.payload import GRAVITY, Payload
from contactbench.extras import require
from contactbench.geometry import Geometry, convex_pieces

__all__ = ["PyBulletCell", "CELL", "COLLISION_MARGIN", "BLOCK_MARGIN", "version"]

COLLISION_MARGIN = 1e-5               # m, the peg's (the default margins leave about 2 mm, measured)
BLOCK_MARGIN = 1e-4                   # m, the block's: rounds its corners, so a corner on a peg face
#                                       gets the face's normal (with 1e-5, GJK/EPA kept stale normals)
CONTACT_BREAKING = 2e-5              # m: Bullet keeps a contact point (and its normal) while it drifts
#                                       less than this (default 20 mm: stale normals broke Coulomb's cone)
BLOCK_FRICTION = 1.0                  # Bullet multiplies: pair coefficient = peg's = task's μ


def version() -> str:
    """PyBullet's version (its distribution's: the module has no ``__version__``)."""
    require("pybullet")
    return metadata.version("pybullet")


@contextlib.contextmanager
def _silenced_stdio():
    """Send file descriptors 1 and 2 to /dev/null for the duration (C-level prints included)."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
        yield
    finally:
        _libc_flush()  # C stdio may hold the text in its buffer until after the fds are restored
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (*saved, devnull):
            os.close(fd)


def _libc_flush() -> None:
    try:
        import ctypes

        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):  # pragma: no cover - no C library to flush
        pass


_IDLE: list = []      # an emptied client of this process, for its next cell (PyBulletCell.close)


@atexit.register
def _release_idle() -> None:
    """Disconnect the kept client before the interpreter tears pybullet down (its client's
    ``__del__`` would then fail, loudly)."""
    while _IDLE:
        client = _IDLE.pop()
        try:
            client.disconnect()
            client._client = -1          # BulletClient.__del__: nothing left to disconnect
        except Exception:  # pragma: no cover - already gone
            pass


def _prism(vertices_2d: NDArray) -> list[list[float]]:
    h = THICKNESS / 2
    return [[float(x), float(y), z] for z in (-h, h) for x, y in vertices_2d]


class PyBulletCell:
    """One episode's world (a :class:`~contactbench.datasets.cell.Cell`). ``geometry`` is the
    actual (deviated) geometry; ``mu`` the simulated friction coefficient.

    Holds one PyBullet DIRECT client (``pybullet_utils.bullet_client``) for its episode. A
    world is never carried from one episode to the next (PyBullet's restoreState with contacts
    can diverge): :meth:`close` empties it (``resetSimulation``, everything removed) and keeps
    the client for the process's next cell, which sets every engine parameter again, because
    connecting costs 20 ms, a tenth of an episode (measured); the same datasets to the bit
    (tested: a worker's episodes, in any order, give the content hash of one process per episode).
    """

    def __init__(self, geometry: Geometry, mu: float, *, time_step: float = TIME_STEP,
                 payload: Payload | None = None, compensated: Payload | None = None):
        with _silenced_stdio():  # PyBullet's C code prints its build time and argv[0] at start
            pybullet = require("pybullet")
            from pybullet_utils.bullet_client import BulletClient

            self._pb = pybullet
            self.client = _IDLE.pop() if _IDLE else BulletClient(connection_mode=pybullet.DIRECT)
        self.geometry, self.mu, self.time_step = geometry, float(mu), float(time_step)
        self.payload, self.compensated = payload, compensated
        # (m G, c_x, c_y) of the weight and of the feedforward, plain floats for the step's loop
        self._weight = (payload.mass * GRAVITY, *payload.com) if payload else None
        self._feedforward = (compensated.mass * GRAVITY, *compensated.com) if compensated else None
        c = self.client
        c.setPhysicsEngineParameter(fixedTimeStep=self.time_step, deterministicOverlappingPairs=1,
                                     contactBreakingThreshold=CONTACT_BREAKING, enableSAT=1)
        c.setGravity(0, 0, 0)
        self.block = self._build_block(geometry.block)
        self.chain, self.peg = self._build_peg(geometry)
        self.joints = [0, 1, 2]
        # the per-step calls, bound once: BulletClient's attribute wrapper costs more than the call
        cid = self.client._client
        self._joint_states = partial(pybullet.getJointStates, self.chain, self.joints, physicsClientId=cid)
        self._torques = partial(pybullet.setJointMotorControlArray, self.chain, self.joints, pybullet.TORQUE_CONTROL,
                                physicsClientId=cid)
        self._step = partial(pybullet.stepSimulation, physicsClientId=cid)
        self._base = partial(pybullet.getBasePositionAndOrientation, self.peg, physicsClientId=cid)
        self._contacts = [partial(pybullet.getContactPoints, bodyA=self.peg, bodyB=b, physicsClientId=cid)
                          for b in self.block]

    # ------------------------------------------------------------------ building
    def _build_block(self, vertices: NDArray) -> list[int]:
        """The static block: one body per convex piece (a mesh shape is its convex hull, and a
        collision margin can be set only on a body's base)."""
        c, pb = self.client, self._pb
        bodies = []
        for piece in convex_pieces(vertices):
            shape = c.createCollisionShape(pb.GEOM_MESH, vertices=_prism(piece))
            body = c.createMultiBody(baseMass=0, baseCollisionShapeIndex=shape, baseVisualShapeIndex=-1)
            c.changeDynamics(body, -1, lateralFriction=BLOCK_FRICTION)
            c.changeDynamics(body, -1, collisionMargin=BLOCK_MARGIN)
            c.changeDynamics(body, -1, restitution=0.0, spinningFriction=0.0, rollingFriction=0.0)
            bodies.append(body)
        return bodies

    def _build_peg(self, g: Geometry) -> tuple[int, int]:
        """The planar chain (no collision shapes) and the peg, a body of its own held by a
        fixed constraint at the chain's last link: PyBullet sets a collision margin only on a
        body's base (on a link, ``changeDynamics(collisionMargin=)`` is ignored, measured)."""
        c, pb = self.client, self._pb
        chain = c.createMultiBody(
            baseMass=0, baseCollisionShapeIndex=-1,
            linkMasses=[CARRIAGE_MASS] * 3,
            linkCollisionShapeIndices=[-1] * 3, linkVisualShapeIndices=[-1] * 3,
            linkPositions=[[0, 0, 0]] * 3, linkOrientations=[[0, 0, 0, 1]] * 3,
            linkInertialFramePositions=[[0, 0, 0]] * 3, linkInertialFrameOrientations=[[0, 0, 0, 1]] * 3,
            linkParentIndices=[0, 1, 2], linkJointTypes=[pb.JOINT_PRISMATIC, pb.JOINT_PRISMATIC, pb.JOINT_REVOLUTE],
            linkJointAxis=[[1, 0, 0], [0, 1, 0], [0, 0, 1]])
        for link in range(3):
            c.changeDynamics(chain, link, linearDamping=0.0, angularDamping=0.0, jointDamping=0.0)
        c.changeDynamics(chain, 2, localInertiaDiagonal=[WRIST_INERTIA] * 3)
        # the default velocity motors would hold the joints: switch them off for torque control
        c.setJointMotorControlArray(chain, [0, 1, 2], pb.VELOCITY_CONTROL, forces=[0, 0, 0])

        # the peg's outline in the gripper frame (its body frame, origin P_r); the inertial
        # frame stays at the body frame (an offset one wraps the hull in a compound shape)
        outline = peg_outline(g)
        shape = c.createCollisionShape(pb.GEOM_MESH, vertices=_prism(outline))
        mass = self.payload.mass if self.payload else PEG_MASS
        peg = c.createMultiBody(baseMass=mass, baseCollisionShapeIndex=shape, baseVisualShapeIndex=-1)
        izz = peg_inertia(outline, mass)
        # one property per call: a call that also set localInertiaDiagonal was silently ignored
        c.changeDynamics(peg, -1, lateralFriction=self.mu)
        c.changeDynamics(peg, -1, collisionMargin=COLLISION_MARGIN)
        c.changeDynamics(peg, -1, restitution=0.0, spinningFriction=0.0, rollingFriction=0.0)
        c.changeDynamics(peg, -1, linearDamping=0.0, angularDamping=0.0)
        c.changeDynamics(peg, -1, localInertiaDiagonal=[izz, izz, izz])
        grip = c.createConstraint(chain, 2, peg, -1, pb.JOINT_FIXED, [0, 0, 0], [0, 0, 0], [0, 0, 0])
        c.changeConstraint(grip, maxForce=1e5)
        return chain, peg

    # ------------------------------------------------------------------- running
    def reset(self, q: NDArray) -> None:
        """Place the gripper at ``q = (x_r, y_r, φ_r)`` at rest (only at an episode's start)."""
        q = np.asarray(q, dtype=float)
        for j, v in zip(self.joints, q):
            self.client.resetJointState(self.chain, j, float(v), 0.0)
        self.client.resetBasePositionAndOrientation(
            self.peg, [q[0], q[1], 0.0], self.client.getQuaternionFromEuler([0.0, 0.0, q[2]]))
        self.client.resetBaseVelocity(self.peg, [0, 0, 0], [0, 0, 0])

    def pose(self) -> NDArray[np.float64]:
        """The actual gripper pose ``(x_r, y_r, φ_r)`` of the peg body [m, m, rad]."""
        (x, y, _), quat = self._base()
        return np.array([x, y, self._pb.getEulerFromQuaternion(quat)[2]])

    def step(self, command, low=None, high=None, f_max=None) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """One time step of :func:`~contactbench.datasets.cell.damper` toward the commanded
        velocity ``(3,)`` in C; returns the command executed and the generalized force ``(3,)``
        [N, N, N·m] the controller applied."""
        states = self._joint_states()
        cmd, force, torques = damper([s[0] for s in states], [s[1] for s in states], command, low, high, f_max,
                                     self._weight, self._feedforward)
        self._torques(forces=torques)
        self._step()
        return cmd, force

    def contact_points(self) -> ContactPoints:
        """The peg–block contact points of the last step (see :class:`ContactPoints`)."""
        rows = [r for points in self._contacts for r in points()]
        if not rows:
            z = np.zeros((0, 2))
            return ContactPoints(z, z, z, np.zeros(0))
        position, force, direction, normal = [], [], [], []
        for r in rows:
            (nx, ny, _), fn, f1, (ax, ay, _), f2, (bx, by, _) = r[7], r[9], r[10], r[11], r[12], r[13]
            position.append(r[5][:2])
            # n on B (block), pointing toward A (the peg); Bullet reports the friction impulses
            # along its directions as acting on B: negated on A
            force.append((fn * nx - f1 * ax - f2 * bx, fn * ny - f1 * ay - f2 * by))
            direction.append((nx, ny))
            normal.append(fn)
        return ContactPoints(np.array(position), np.array(force), np.array(direction), np.array(normal))

    def contact_force(self) -> float:
        """The magnitude [N] of the block's resultant force on the peg in the last step (normal
        and friction, every contact point): what a force limit watches at every step."""
        fx = fy = 0.0
        for b in self.block:
            for r in self.client.getContactPoints(bodyA=self.peg, bodyB=b):
                n, d1, d2 = r[7], r[11], r[13]
                fx += r[9] * n[0] - r[10] * d1[0] - r[12] * d2[0]
                fy += r[9] * n[1] - r[10] * d1[1] - r[12] * d2[1]
        return (fx * fx + fy * fy) ** 0.5

    def close(self) -> None:
        """Empty the world and keep its client for the process's next cell (at most one kept)."""
        client, self.client = self.client, None
        if client is None:
            return
        try:
            if len(_IDLE) < 1:
                client.resetSimulation()
                _IDLE.append(client)
            else:
                client.disconnect()
        except Exception:  # pragma: no cover - already gone
            pass

    def __enter__(self) -> "PyBulletCell":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


CELL = PyBulletCell
