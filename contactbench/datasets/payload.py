"""The peg's weight: gravity in the cell, and the wrench it adds to what a wrist sensor reads.

Gravity points along the world's −y (the task's "down"). A peg of mass ``m`` with its centre of
mass at ``c`` (gripper frame, metres from P_r) carries the force ``g = (0, −m G)``, which is
``R(−φ) g`` in the gripper frame at the gripper angle ``φ``, with the moment ``c × R(−φ) g``
about P_r (:func:`weight_wrench`). It changes with the angle, so no constant offset — no tare —
removes it: a reading is compensated by subtracting the weight of the payload one believes one
holds (``read_log(peg_mass=, peg_com=)``, ``classify --peg-mass --peg-com``).

In simulation (:class:`~contactbench.datasets.conditions.Conditions` ``peg_mass > 0``) each
episode draws its actual payload (:func:`draw_payload`): the mass uniform in
``peg_mass · (1 ± mass_spread)`` and the centre of mass the centroid of the episode's actual peg
outline in the gripper frame (so a deviated grasp moves it) plus an offset uniform in
``± com_spread`` on each gripper axis (a peg that is not homogeneous). The robot's controller
compensates the *nominal* payload (:func:`nominal_payload`: ``peg_mass`` at the nominal
outline's centroid), as a robot configured with its tool's load does; the rest of the weight
the damper carries.

Examples
--------
>>> weight_wrench(np.array([-np.pi / 3]), 0.5, (0.01, 0.0)).round(3).tolist()   # 30° from pointing down
[[4.248, -2.453, -0.025]]
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from contactbench.geometry import Geometry, rotate
from contactbench.task import Task

__all__ = ["GRAVITY", "Payload", "weight_wrench", "draw_payload", "nominal_payload", "outline_centroid"]

GRAVITY = 9.81   # m/s², along the world's -y


def weight_wrench(phi: NDArray, peg_mass: float, peg_com=(0.0, 0.0)) -> NDArray[np.float64]:
    """``(N, 3)`` the peg's weight as a wrench on the peg, in the gripper frame about P_r, at
    gripper angles ``phi (N,)`` [rad]: ``peg_mass`` [kg] at ``peg_com`` [m, gripper frame]."""
    phi = np.asarray(phi, dtype=float)
    g = np.tile([0.0, -float(peg_mass) * GRAVITY], (len(phi), 1))
    f = rotate(-phi, g)
    cx, cy = (float(v) for v in peg_com)
    return np.c_[f, cx * f[:, 1] - cy * f[:, 0]]


@dataclass(frozen=True)
class Payload:
    """A peg's mass [kg] and centre of mass ``com (2,)`` [m, gripper frame]."""

    mass: float
    com: tuple[float, float]

    def wrench(self, phi: NDArray) -> NDArray[np.float64]:
        """Its weight at gripper angles ``phi (N,)``, as :func:`weight_wrench`."""
        return weight_wrench(phi, self.mass, self.com)

    def to_dict(self) -> dict:
        return {"mass": float(self.mass), "com": [float(v) for v in self.com]}


def outline_centroid(geometry: Geometry) -> NDArray[np.float64]:
    """The area centroid ``(2,)`` [m] of the peg's outline in the gripper frame."""
    import shapely

    outline = geometry.grasp[:2] + rotate(geometry.grasp[2], geometry.peg)
    c = shapely.Polygon(outline).centroid
    return np.array([c.x, c.y])


def nominal_payload(task: Task, mass: float) -> Payload:
    """The payload one believes one holds: ``mass`` at the nominal outline's centroid (what to
    give ``--peg-mass``/``--peg-com`` for data generated with ``peg_mass=mass``)."""
    return Payload(float(mass), tuple(outline_centroid(task.nominal_geometry()).tolist()))


def draw_payload(geometry: Geometry, mass: float, mass_spread: float, com_spread: float,
                 rng: np.random.Generator) -> Payload:
    """An episode's actual payload (see the module docstring); three draws from ``rng``."""
    m = mass * (1.0 + mass_spread * rng.uniform(-1.0, 1.0))
    com = outline_centroid(geometry) + com_spread * rng.uniform(-1.0, 1.0, 2)
    return Payload(float(m), tuple(com.tolist()))
