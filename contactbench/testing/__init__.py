"""The independent ground truth of the analytic classifier's soundness (public, as
``sklearn.utils.estimator_checks`` is for scikit-learn's contract): the tests and
``benchmarks/analytic_soundness.py`` use it, and so can a user checking another model.

It draws deviations inside the task's bounds, places the actual peg *exactly* in contact on
the deviated geometry (the catalogue's geometric search: exact contacts, no
interpenetration), applies forces inside the friction cones at the real contact points,
computes the wrench on the peg in the actual gripper frame about P_r, and adds the robot's
and the sensor's errors. Nothing here imports :mod:`contactbench.analytic` (or any
classifier): a contract in ``pyproject.toml`` forbids it, checked by ``tests/test_layers.py``.

Two modules: :mod:`~contactbench.testing.samples` (random deviations inside the bounds, exact
contacts and wrenches in the cones) and :mod:`~contactbench.testing.worst_cases` (the closed-form
samples on the outer edge of every domain, single and multi-contact).
"""

from __future__ import annotations

from contactbench.testing.samples import (CONFIG_BOUNDS, FORCE_BOUNDS, catalogued, contact_geometry, deviated, samples,
                                          shrunk, wrenches)
from contactbench.testing.worst_cases import (config_worst_cases, force_worst_cases, multi_config_worst_cases,
                                              multi_force_worst_cases)

__all__ = ["CONFIG_BOUNDS", "FORCE_BOUNDS", "catalogued", "contact_geometry", "deviated", "samples", "shrunk", "wrenches",
           "config_worst_cases", "force_worst_cases", "multi_config_worst_cases", "multi_force_worst_cases"]
