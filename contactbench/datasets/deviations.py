"""One episode's draw of the uncertainty model (docs/architecture.md §4): the actual geometry and errors.

Every deviation is drawn uniformly inside its set (disks by area, intervals evenly):

* **shape** (a): every vertex of both parts within a disk of ``bounds.shape``;
* **block placement** (b): ``mode="rigid"`` (the default) moves the whole block by one rigid
  motion with every vertex within ``bounds.block_position`` — a rotation ``α`` uniform in
  ``±b / (2 r)`` (``r`` the farthest block vertex from its centroid), then a translation
  uniform in the disk of radius ``b − |α| r`` — and adds the per-vertex shape error;
  ``mode="per-vertex"`` moves every block vertex independently within a disk of
  ``shape + block_position`` (the paper's worst case);
* **grasp** (d): P_g within a disk of ``grasp_position`` of its nominal place, the peg's
  angle within ``±grasp_angle``;
* **robot** (c): one sensing error per episode (a calibration offset), P_r within a disk of
  ``robot_position`` and the angle within ``±robot_angle``: sensed pose = actual + error.

The F/T sensor's noise is drawn per sample by the episode runner, not here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from contactbench.geometry import Geometry
from contactbench.errors import ContactBenchError
from contactbench.params import OneOf, check_arguments
from contactbench.geometry import convex_mask, rotate, signed_area
from contactbench.task import Task

__all__ = ["DEVIATION_MODES", "Deviations", "draw_deviations", "uniform_disk"]

DEVIATION_MODES = ("rigid", "per-vertex")


def uniform_disk(rng: np.random.Generator, radius: float, n: int) -> NDArray[np.float64]:
    """``n`` points ``(n, 2)`` drawn uniformly (by area) in a disk of ``radius`` about 0."""
    r = radius * np.sqrt(rng.uniform(0.0, 1.0, n))
    a = rng.uniform(0.0, 2 * np.pi, n)
    return np.stack([r * np.cos(a), r * np.sin(a)], -1)


@dataclass(frozen=True, eq=False)
class Deviations:
    """The actual geometry of one episode and the robot's sensing error.

    ``geometry``: the deviated block (world), peg (peg frame) and grasp (gripper frame).
    ``robot (3,)``: sensed minus actual gripper pose [m, m, rad].
    """

    mode: str
    geometry: Geometry
    robot: NDArray[np.float64]

    def to_dict(self) -> dict:
        return {"mode": self.mode, **self.geometry.to_dict(), "robot": self.robot.tolist()}

    @classmethod
    def from_dict(cls, d: dict) -> "Deviations":
        return cls(d["mode"], Geometry.from_dict(d), np.array(d["robot"], float))


def check_mode(mode: str) -> str:
    check_arguments("draw_deviations", {"mode": OneOf(DEVIATION_MODES)}, mode=mode)
    return mode


def draw_deviations(task: Task, rng: np.random.Generator, mode: str = "rigid") -> Deviations:
    """Draw one episode's deviations inside the task's bounds (see the module docstring)."""
    check_mode(mode)
    b = task.bounds
    nominal = task.block.vertices
    for _ in range(100):  # a redraw only when a drawn polygon is no longer simple (never at the paper's bounds)
        if mode == "rigid":
            centroid = nominal.mean(axis=0)
            reach = float(np.max(np.linalg.norm(nominal - centroid, axis=1)))
            alpha = rng.uniform(-1.0, 1.0) * b.block_position / (2 * reach)
            shift = uniform_disk(rng, b.block_position - abs(alpha) * reach, 1)[0]
            block = centroid + rotate(alpha, nominal - centroid) + shift
            block = block + uniform_disk(rng, b.shape, len(nominal))
        else:
            block = nominal + uniform_disk(rng, b.shape + b.block_position, len(nominal))
        peg = task.peg.vertices + uniform_disk(rng, b.shape, len(task.peg.vertices))
        grasp = task.grasp + np.r_[uniform_disk(rng, b.grasp_position, 1)[0], rng.uniform(-1, 1) * b.grasp_angle]
        robot = np.r_[uniform_disk(rng, b.robot_position, 1)[0], rng.uniform(-1, 1) * b.robot_angle]
        if _simple(block) and _simple(peg) and np.array_equal(convex_mask(peg), task.peg.convex) \
                and np.array_equal(convex_mask(block), task.block.convex):
            return Deviations(mode, Geometry(block, peg, grasp), robot)
    raise ContactBenchError(f"task {task.source}: deviations inside the bounds keep breaking the polygons; "
                            "the bounds are too wide for this geometry")


def _simple(vertices: NDArray) -> bool:
    import shapely

    return signed_area(vertices) > 0 and shapely.Polygon(vertices).is_valid
