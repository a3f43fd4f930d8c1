"""The cell's calibration motion: a flat peg pressed on the block's top, then slid.

It measures what the cell must get right for the labels and the sensed wrench to mean what
docs/architecture.md §6 says: the resting gap the collision margins leave (under the labelling
tolerance) and the sliding friction/normal ratio (the task's μ, since Bullet multiplies the
bodies' coefficients). ``tests/test_cell.py`` asserts both; ``benchmarks/cell_contact.py``
prints them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from contactbench.datasets.cell import Cell
from contactbench.datasets.labels import contact_wrench
from contactbench.geometry import Geometry, peg_vertices_world

__all__ = ["Slide", "press_and_slide"]


@dataclass(frozen=True)
class Slide:
    """What :func:`press_and_slide` measured.

    ``rest_gap`` [m]: the peg's lowest vertex above the block's top after pressing;
    ``force_world (2,)`` [N]: the contact force on the peg in the world at the slide's end;
    ``wrench (3,)`` [N, N, N·m]: the same as the sensed wrench (gripper frame, about P_r);
    ``pose (3,)`` [m, m, rad]: the gripper pose at the end.
    """

    rest_gap: float
    force_world: NDArray[np.float64]
    wrench: NDArray[np.float64]
    pose: NDArray[np.float64]

    @property
    def friction_ratio(self) -> float:
        """Sliding friction over normal force (the peg slides right on a horizontal face)."""
        return float(-self.force_world[0] / self.force_world[1])


def press_and_slide(geometry: Geometry, mu: float, push: float = 0.02, slide: float = 0.02) -> Slide:
    """Press a flat peg (φ = −90°) onto the block's top left part at ``push`` [m/s], then slide
    it right at ``slide`` [m/s] while pressing; friction ``mu`` on the peg (block 1)."""
    top = geometry.block[:, 1].max()
    with Cell(geometry, mu) as cell:
        x0 = geometry.block[:, 0].min() + 0.06
        low = peg_vertices_world(np.array([x0, 0.0, -np.pi / 2]), geometry.peg, geometry.grasp)[:, 1].min()
        cell.reset([x0, top - low + 0.003, -np.pi / 2])
        for _ in range(800):
            cell.step([0.0, -push, 0.0])
        q = cell.pose()
        rest_gap = float(peg_vertices_world(q, geometry.peg, geometry.grasp)[:, 1].min() - top)
        for _ in range(600):
            cell.step([slide, -push, 0.0])
        q = cell.pose()
        pts = cell.contact_points()
        wrench = contact_wrench(q, pts.position, pts.force)
        world = pts.force.sum(axis=0)
    return Slide(rest_gap, world, wrench, q)
