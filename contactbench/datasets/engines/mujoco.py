"""The cell in MuJoCo: one model and data of one episode's actual geometry (:class:`MuJoCoCell`).

The model is MJCF built from the geometry (:func:`mjcf`): the block one static mesh geom per
convex piece (a mesh geom is its convex hull), the chain three nested bodies on a slide x, a
slide y and a hinge at P_r, and the peg a mesh geom in a body welded to the hinge's, at the
episode's grasp. Joint positions are the actual gripper pose.

The contact model (the chosen settings measured by ``benchmarks/cell_contact.py``, each against
its alternatives by ``benchmarks/mujoco_contact_model.py``, whose committed figures these are):

* **Friction**: elliptic cones (``cone="elliptic"``) with ``impratio = 100`` and the Newton solver at
  a small tolerance. MuJoCo's friction is regularized: under a tangential load below the friction
  limit a pressed peg creeps, and a large ``impratio`` (the friction rows' impedance over the
  normal's) slows the creep — measured: 26.5 µm/s at ``impratio = 1``, 4.1 at 10, 1.9 at 100, for
  a peg pressed by 8 N and pulled sideways by half the limit. The pair's coefficient is the larger of the two geoms' (MuJoCo's
  default): both get μ, torsional and rolling 0 (``condim = 3``). ``noslip_iterations`` changed
  nothing measurable here, so it is off.
* **Penetration**: soft contacts penetrate, the more the harder they are pressed or hit.
  ``solref = (0.01 s, 1)`` (a time constant of 10 time steps) with MuJoCo's default ``solimp``
  rests a pressed peg 0.011 mm deep and leaves 0.6 % of the contact samples of scripted episodes
  with a force no contact within the labelling tolerance (0.15 mm) explains (``other``; PyBullet:
  0.2 %); MuJoCo's default time constant (0.02 s) rests it 0.042 mm deep and leaves 13.6 %.
* **A sliding peg chatters**: MuJoCo's convex contact model lifts a sliding body at μ times its
  slip speed, so a pressed peg sliding at 20 mm/s loses its contact force on 4 % of the steps at
  μ = 0.1 (10 % at μ = 0.3), and a contact state flickers to free space for one sample in about
  6 % of the contact samples (PyBullet: none). Stiffer contacts chatter more (a 2 ms time constant:
  a third of the steps at μ = 0.1, half at 0.3), softer ones penetrate more. The force
  averaged over the slide keeps the ratio μ. This is the engine's physics, kept, not hidden: the
  labels are the geometric truth of each sample, as in PyBullet.
* **Several points per face**: a mesh face on a mesh face gives its contact points at both ends
  (four on the prisms: two ends times two faces in z), so each vertex's force is its own.

Contact forces come from ``mj_contactForce`` (the contact frame, normal first, from geom1 toward
geom2), rotated to the world and signed as the block's force on the peg.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from contactbench.datasets.cell import (CARRIAGE_MASS, PEG_MASS, THICKNESS, TIME_STEP, WRIST_INERTIA, ContactPoints,
                                        damper, peg_inertia, peg_outline)
from contactbench.datasets.payload import GRAVITY, Payload
from contactbench.extras import require
from contactbench.geometry import Geometry, convex_pieces

__all__ = ["MuJoCoCell", "CELL", "mjcf", "version", "SOLREF", "SOLIMP", "IMPRATIO"]

SOLREF = (0.01, 1.0)                       # s, damping ratio (see the module docstring)
SOLIMP = (0.9, 0.95, 0.001, 0.5, 2.0)      # impedance 0.9 → 0.95 over the first mm
IMPRATIO = 100.0                           # the friction rows' impedance over the normal's
SOLVER_TOLERANCE = 1e-10
CARRIAGE_INERTIA = 1e-4                    # kg·m², the slides' links (they do not rotate)


def version() -> str:
    """MuJoCo's version."""
    return str(require("mujoco").__version__)


def _mesh(name: str, outline: NDArray) -> str:
    h = THICKNESS / 2
    vertex = " ".join(f"{x!r} {y!r} {z!r}" for z in (-h, h) for x, y in np.asarray(outline, dtype=float).tolist())
    return f'<mesh name="{name}" vertex="{vertex}"/>'


def _inertial(mass: float, inertia: float) -> str:
    """A body's mass [kg] and its moment of inertia [kg·m²] about each axis of the body frame."""
    return f'<inertial pos="0 0 0" mass="{float(mass)!r}" diaginertia="{float(inertia)!r} {float(inertia)!r} {float(inertia)!r}"/>'


def mjcf(geometry: Geometry, mu: float, *, time_step: float = TIME_STEP, peg_mass: float = PEG_MASS) -> str:
    """The MJCF of one episode's world (see the module docstring); ``mu`` the simulated friction."""
    pieces = convex_pieces(geometry.block)
    outline = peg_outline(geometry)
    izz = peg_inertia(outline, peg_mass)
    meshes = [_mesh(f"block{k}", p) for k, p in enumerate(pieces)] + [_mesh("peg", outline)]
    blocks = [f'<geom name="block{k}" type="mesh" mesh="block{k}"/>' for k in range(len(pieces))]
    solref = " ".join(map(repr, SOLREF))
    solimp = " ".join(map(repr, SOLIMP))
    return f"""<mujoco model="contactbench-cell">
  <compiler angle="radian"/>
  <option timestep="{time_step!r}" gravity="0 0 0" cone="elliptic" impratio="{IMPRATIO!r}" solver="Newton"
          tolerance="{SOLVER_TOLERANCE!r}" integrator="Euler"/>
  <default>
    <geom condim="3" friction="{float(mu)!r} 0 0" solref="{solref}" solimp="{solimp}" margin="0" gap="0"/>
    <joint damping="0" armature="0" frictionloss="0"/>
  </default>
  <asset>
    {chr(10).join(meshes)}
  </asset>
  <worldbody>
    {chr(10).join(blocks)}
    <body name="carriage_x">
      <joint name="x" type="slide" axis="1 0 0"/>
      {_inertial(CARRIAGE_MASS, CARRIAGE_INERTIA)}
      <body name="carriage_y">
        <joint name="y" type="slide" axis="0 1 0"/>
        {_inertial(CARRIAGE_MASS, CARRIAGE_INERTIA)}
        <body name="wrist">
          <joint name="phi" type="hinge" axis="0 0 1"/>
          {_inertial(CARRIAGE_MASS, WRIST_INERTIA)}
          <body name="peg">
            {_inertial(peg_mass, izz)}
            <geom name="peg" type="mesh" mesh="peg"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


class MuJoCoCell:
    """One episode's world (a :class:`~contactbench.datasets.cell.Cell`) in MuJoCo. ``geometry``
    is the actual (deviated) geometry; ``mu`` the simulated friction coefficient."""

    def __init__(self, geometry: Geometry, mu: float, *, time_step: float = TIME_STEP,
                 payload: Payload | None = None, compensated: Payload | None = None):
        mujoco = require("mujoco")
        self._mj = mujoco
        self.geometry, self.mu, self.time_step = geometry, float(mu), float(time_step)
        self.payload, self.compensated = payload, compensated
        self._weight = (payload.mass * GRAVITY, *payload.com) if payload else None
        self._feedforward = (compensated.mass * GRAVITY, *compensated.com) if compensated else None
        self.model = mujoco.MjModel.from_xml_string(
            mjcf(geometry, mu, time_step=time_step, peg_mass=payload.mass if payload else PEG_MASS))
        self.data = mujoco.MjData(self.model)
        self._peg = self.model.geom("peg").id
        self._block = frozenset(range(self.model.ngeom)) - {self._peg}     # every other geom is the block's
        self._f6 = np.zeros(6)

    def reset(self, q: NDArray) -> None:
        """Place the gripper at ``q = (x_r, y_r, φ_r)`` at rest (only at an episode's start)."""
        self._mj.mj_resetData(self.model, self.data)
        self.data.qpos[:] = np.asarray(q, dtype=float)
        self._mj.mj_forward(self.model, self.data)

    def pose(self) -> NDArray[np.float64]:
        """The actual gripper pose ``(x_r, y_r, φ_r)`` [m, m, rad]: the joints' positions."""
        return self.data.qpos[:3].copy()

    def step(self, command, low=None, high=None, f_max=None) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """One time step of :func:`~contactbench.datasets.cell.damper` toward the commanded
        velocity ``(3,)`` in C; returns the command executed and the generalized force ``(3,)``
        [N, N, N·m] the controller applied."""
        d = self.data
        cmd, force, torques = damper(d.qpos.tolist(), d.qvel.tolist(), command, low, high, f_max,
                                     self._weight, self._feedforward)
        d.qfrc_applied[:] = torques
        self._mj.mj_step(self.model, d)
        return cmd, force

    def _contacts(self):
        """``(index, sign)`` of the peg–block contacts of the last step: sign +1 where the peg is
        geom2 (the contact force acts on it as reported), −1 where it is geom1."""
        out = []
        for i in range(self.data.ncon):
            c = self.data.contact[i]
            if c.efc_address < 0:                 # no constraint: no force
                continue
            if c.geom2 == self._peg and c.geom1 in self._block:
                out.append((i, 1.0))
            elif c.geom1 == self._peg and c.geom2 in self._block:
                out.append((i, -1.0))
        return out

    def _world_force(self, i: int, sign: float) -> tuple[NDArray, NDArray, float]:
        """Contact ``i``'s force on the peg (world, 3D), its normal toward the peg and the normal
        force's magnitude."""
        self._mj.mj_contactForce(self.model, self.data, i, self._f6)
        frame = self.data.contact[i].frame.reshape(3, 3)      # rows: normal, tangent 1, tangent 2
        return sign * (frame.T @ self._f6[:3]), sign * frame[0], float(self._f6[0])

    def contact_points(self) -> ContactPoints:
        """The peg–block contact points of the last step (see
        :class:`~contactbench.datasets.cell.ContactPoints`)."""
        found = self._contacts()
        if not found:
            z = np.zeros((0, 2))
            return ContactPoints(z, z, z, np.zeros(0))
        pos, force, direction, normal = [], [], [], []
        for i, sign in found:
            f, n, fn = self._world_force(i, sign)
            pos.append(self.data.contact[i].pos[:2].copy())
            force.append(f[:2])
            direction.append(n[:2])
            normal.append(fn)
        return ContactPoints(np.array(pos), np.array(force), np.array(direction), np.array(normal))

    def contact_force(self) -> float:
        """The magnitude [N] of the block's resultant force on the peg in the last step."""
        total = np.zeros(3)
        for i, sign in self._contacts():
            total += self._world_force(i, sign)[0]
        return float(np.hypot(total[0], total[1]))

    def close(self) -> None:
        self.model = self.data = None

    def __enter__(self) -> "MuJoCoCell":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


CELL = MuJoCoCell
