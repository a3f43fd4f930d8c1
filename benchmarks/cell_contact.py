"""The cell's contact physics, measured: the sliding friction/normal ratio and the resting gap.

    python benchmarks/cell_contact.py

A flat peg pressed on the block's top and slid (the same motion as ``tests/test_cell.py``),
for the paper's μ and for μ = 0.3: Bullet multiplies the bodies' coefficients, so the ratio
should be μ; the gap is what the labelling tolerance (0.15 mm) must cover.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from test_cell import _press_and_slide  # noqa: E402

from contactbench import Task  # noqa: E402
from contactbench.datasets.labels import TOLERANCE  # noqa: E402


def main() -> None:
    task = Task.paper()
    for mu in (task.mu, 0.3):
        gap, f, _, _ = _press_and_slide(task, mu)
        print(f"mu = {mu}: sliding friction/normal = {-f[0] / f[1]:.5f}, resting gap = {gap * 1e3:.4f} mm "
              f"(labelling tolerance {TOLERANCE * 1e3:.2f} mm)")


if __name__ == "__main__":
    main()
