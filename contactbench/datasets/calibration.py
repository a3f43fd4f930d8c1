"""The cell's calibration motion: a flat peg pressed on the block's top, then slid.

It measures what the cell must get right for the labels and the sensed wrench to mean what
docs/architecture.md §6 says: the resting gap the collision margins leave (under the labelling
tolerance) and the sliding friction/normal ratio (the simulated μ). ``tests/test_cell.py`` asserts both; ``benchmarks/cell_contact.py``
prints them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from contactbench.datasets.engines import DEFAULT_ENGINE, open_cell
from contactbench.datasets.labels import contact_wrench
from contactbench.geometry import Geometry, peg_vertices_world

__all__ = ["Slide", "press_and_slide", "WINDOW"]

WINDOW = 200     # the slide's last steps the sliding force is averaged over (0.2 s)


@dataclass(frozen=True)
class Slide:
    """What :func:`press_and_slide` measured.

    ``rest_gap`` [m]: the peg's lowest vertex above the block's top after pressing;
    ``force_world (2,)`` [N]: the contact force on the peg in the world at the slide's end;
    ``sliding_force (2,)`` [N]: the same, averaged over the slide's last ``WINDOW`` steps (an
    engine whose contact force chatters while sliding still has its mean ratio);
    ``lost`` the share of those steps with no contact force at all;
    ``wrench (3,)`` [N, N, N·m]: the same as the sensed wrench (gripper frame, about P_r);
    ``pose (3,)`` [m, m, rad]: the gripper pose at the end.
    """

    rest_gap: float
    force_world: NDArray[np.float64]
    wrench: NDArray[np.float64]
    pose: NDArray[np.float64]
    sliding_force: NDArray[np.float64]
    lost: float

    @property
    def friction_ratio(self) -> float:
        """Sliding friction over normal force (the peg slides right on a horizontal face), of
        the force averaged over the slide's last steps."""
        return float(-self.sliding_force[0] / self.sliding_force[1])


def press_and_slide(geometry: Geometry, mu: float, push: float = 0.02, slide: float = 0.02, *,
                    engine: str = DEFAULT_ENGINE) -> Slide:
    """Press a flat peg (φ = −90°) onto the block's top left part at ``push`` [m/s], then slide
    it right at ``slide`` [m/s] while pressing, in ``engine``; the pair's friction ``mu``."""
    top = geometry.block[:, 1].max()
    with open_cell(geometry, mu, engine=engine) as cell:
        x0 = geometry.block[:, 0].min() + 0.06
        low = peg_vertices_world(np.array([x0, 0.0, -np.pi / 2]), geometry.peg, geometry.grasp)[:, 1].min()
        cell.reset([x0, top - low + 0.003, -np.pi / 2])
        for _ in range(800):
            cell.step([0.0, -push, 0.0])
        q = cell.pose()
        rest_gap = float(peg_vertices_world(q, geometry.peg, geometry.grasp)[:, 1].min() - top)
        forces = []
        for k in range(600):
            cell.step([slide, -push, 0.0])
            if k >= 600 - WINDOW:
                forces.append(cell.contact_points().force.sum(axis=0))
        q = cell.pose()
        pts = cell.contact_points()
        wrench = contact_wrench(q, pts.position, pts.force)
        world = pts.force.sum(axis=0)
    forces = np.array(forces)
    return Slide(rest_gap, world, wrench, q, forces.mean(axis=0), float(np.mean(np.hypot(*forces.T) == 0.0)))
