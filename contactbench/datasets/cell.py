"""The simulated planar cell: what every engine builds, and the controller they share.

One episode's world holds its actual (deviated) geometry:

* **Bodies**: the block and the peg are their deviated polygons extruded ``THICKNESS`` in z. The
  block is static, one convex piece at a time (:func:`contactbench.geometry.convex_pieces`). The
  peg hangs on a 3-DOF planar chain — prismatic x, prismatic y, revolute z — whose joint
  positions are exactly the actual gripper pose ``(x_r, y_r, φ_r)`` (the revolute joint sits at
  P_r); its shape is placed at the episode's grasp.
* **Friction**: the pair's coefficient is the simulated μ (tested by a sliding measurement).
* **Control**: a generalized damper (Whitney's damping control, the paper's operators):
  ``F = B (v_cmd − v)`` per joint, clipped at ``F_MAX``, applied as joint torques each step
  (:func:`damper`); in contact the peg presses with ``B·v_cmd`` and slides along the
  constraints. Nothing is moved by hand after :meth:`Cell.reset`.
* **Gravity** (only with a ``payload``, :mod:`~contactbench.datasets.payload`): the peg's weight
  along the world's −y at its centre of mass, applied each step as its generalized force on the
  joints (``(0, −m G)`` and its moment about P_r: exact for a peg held rigidly, and no other body
  has weight — the robot carries its own links). The controller adds the ``compensated``
  payload's weight, negated, to the damper's force (a feedforward after the damper's clip), as a
  robot told its tool's load does. Without a payload the plane has no gravity.

An engine (:mod:`contactbench.datasets.engines`: PyBullet, MuJoCo) implements :class:`Cell`;
everything else — the episodes, the labels, the control loop of an execution — knows only this
interface.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from contactbench.geometry import rotate

__all__ = ["Cell", "ContactPoints", "damper", "wrist_wrench", "TIME_STEP", "DAMPING", "F_MAX", "THICKNESS",
           "PEG_MASS", "CARRIAGE_MASS", "WRIST_INERTIA", "peg_outline", "peg_inertia"]

TIME_STEP = 1e-3                      # s
THICKNESS = 0.02                      # m, extrusion of both bodies in z
DAMPING = np.array([400.0, 400.0, 5.0])   # N·s/m, N·s/m, N·m·s/rad
F_MAX = np.array([40.0, 40.0, 4.0])       # N, N, N·m
# The damper is explicit (a torque per step), so each joint must carry enough inertia of its
# own for B·dt/m < 1: a light link behind the peg chatters at F_MAX (measured).
PEG_MASS = 0.2                        # kg, the peg body
CARRIAGE_MASS = 0.5                   # kg, each link of the chain
WRIST_INERTIA = 0.02                  # kg·m², the revolute link about P_r (B_rot·dt/I = 0.25)
_DAMPING, _F_MAX = DAMPING.tolist(), F_MAX.tolist()


@dataclass(frozen=True)
class ContactPoints:
    """The peg's contact points of the last step, world frame.

    ``position (n, 2)`` [m] on the peg; ``force (n, 2)`` [N] the force the block exerts on
    the peg at each point (normal plus both friction components, z dropped); ``direction
    (n, 2)`` the unit contact normal from the block toward the peg; ``normal (n,)`` [N] the
    normal force's magnitude.
    """

    position: NDArray[np.float64]
    force: NDArray[np.float64]
    direction: NDArray[np.float64]
    normal: NDArray[np.float64]


class Cell(Protocol):
    """One episode's world (a context manager; worlds are never reused across episodes)."""

    def reset(self, q: NDArray) -> None:
        """Place the gripper at ``q = (x_r, y_r, φ_r)`` at rest (only at an episode's start)."""

    def pose(self) -> NDArray[np.float64]:
        """The actual gripper pose ``(x_r, y_r, φ_r)`` [m, m, rad]."""

    def step(self, command, low=None, high=None, f_max=None) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """One time step of :func:`damper` toward the commanded velocity; returns the command
        executed and the generalized force the controller applied."""

    def contact_points(self) -> ContactPoints:
        """The peg–block contact points of the last step."""

    def contact_force(self) -> float:
        """The magnitude [N] of the block's resultant force on the peg in the last step."""

    def close(self) -> None:
        """Release the engine's world."""

    def __enter__(self) -> "Cell": ...

    def __exit__(self, *exc) -> None: ...


def damper(positions, velocities, command, low=None, high=None, f_max=None, weight=None, feedforward=None):
    """The controller of one time step, from the joints' ``positions`` and ``velocities`` (3 each).

    A command component is dropped while the joint pose lies beyond ``low``/``high`` (``(3,)``
    each) in its direction: the motion stays inside a box. ``f_max (3,)`` [N, N, N·m] replaces
    ``F_MAX`` as the damper's saturation per joint (an operator's force limit). ``weight`` and
    ``feedforward`` are ``(m G, c_x, c_y)`` of the payload and of the compensated payload (or
    None). Returns ``(command executed, force, torques)``: the force the controller applied
    (world axes, torque about P_r; the damper's plus the feedforward, the weight not included)
    and the joint torques to apply (the force plus the weight's generalized force). Plain
    floats: this runs every millisecond of simulated time.
    """
    cmd, force = [], []
    limit = _F_MAX if f_max is None else f_max
    for i, (p, qd, v) in enumerate(zip(positions, velocities, command)):
        if low is not None and ((v < 0 and p <= low[i]) or (v > 0 and p >= high[i])):
            v = 0.0
        f = _DAMPING[i] * (v - qd)
        cmd.append(v)
        force.append(limit[i] if f > limit[i] else -limit[i] if f < -limit[i] else f)
    torques = force
    if weight is not None:
        c, s_ = math.cos(positions[2]), math.sin(positions[2])
        if feedforward is not None:
            mg, cx, cy = feedforward    # +m G up, and minus the weight's moment
            force = [force[0], force[1] + mg, force[2] + mg * (c * cx - s_ * cy)]
        mg, cx, cy = weight             # (0, -m G) at the centre of mass R(φ) c
        torques = [force[0], force[1] - mg, force[2] - mg * (c * cx - s_ * cy)]
    return tuple(cmd), tuple(force), torques


def peg_outline(geometry) -> NDArray[np.float64]:
    """The peg's outline ``(n, 2)`` [m] in the gripper frame (origin P_r): the episode's grasp
    applied to the peg's polygon."""
    return geometry.grasp[:2] + rotate(geometry.grasp[2], geometry.peg)


def peg_inertia(outline: NDArray, mass: float) -> float:
    """The peg's moment of inertia [kg·m²] about P_r: its bounding box's about the centroid, moved
    to P_r (an estimate both engines share)."""
    centroid = outline.mean(axis=0)
    span = outline.max(axis=0) - outline.min(axis=0)
    return mass * (float(span @ span) / 12 + float(centroid @ centroid))


def wrist_wrench(q: NDArray, applied) -> NDArray[np.float64]:
    """What a wrist F/T sensor between the joints and the peg reads: the joints' generalized
    force ``applied (3,)`` [N, N, N·m] (world axes, torque about P_r, as :meth:`Cell.step`
    returns it) negated and expressed in the gripper frame at pose ``q (3,)``. At rest it
    equals the contact wrench; while the peg accelerates it carries the controller's and the
    inertial forces too."""
    # rotate's operations in floats: this runs at every sample
    c, s = float(np.cos(-q[2])), float(np.sin(-q[2]))
    fx, fy, tau = map(float, applied)
    return np.array([-(c * fx - s * fy), -(s * fx + c * fy), -tau])
