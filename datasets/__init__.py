"""The simulated planar cell (PyBullet) and contact-episode datasets.

Not yet implemented (issue 4); the package exists so that the layout of DESIGN.md §1 holds.
"""

__all__: list[str] = []
