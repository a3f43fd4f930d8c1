"""The cell's contact physics, measured: the sliding friction/normal ratio and the resting gap.

    python benchmarks/cell_contact.py

A flat peg pressed on the block's top and slid (``contactbench.datasets.calibration``, which ``tests/test_cell.py`` asserts on),
for the paper's μ and for μ = 0.3: Bullet multiplies the bodies' coefficients, so the ratio
should be μ; the gap is what the labelling tolerance (0.15 mm) must cover.
"""

from __future__ import annotations

from contactbench import Task
from contactbench.datasets.calibration import press_and_slide
from contactbench.datasets.labels import TOLERANCE


def main() -> None:
    task = Task.paper()
    for mu in (task.mu, 0.3):
        m = press_and_slide(task.nominal_geometry(), mu)
        print(f"mu = {mu}: sliding friction/normal = {m.friction_ratio:.5f}, resting gap = {m.rest_gap * 1e3:.4f} mm "
              f"(labelling tolerance {TOLERANCE * 1e3:.2f} mm)")


if __name__ == "__main__":
    main()
