"""The physics engines behind :class:`~contactbench.datasets.cell.Cell`: one module per engine.

* ``pybullet`` (:class:`~contactbench.datasets.engines.pybullet.PyBulletCell`): the reference
  engine, the one every committed result is made with;
* ``mujoco`` (:class:`~contactbench.datasets.engines.mujoco.MuJoCoCell`): a second contact solver
  (soft contacts, elliptic friction cones), for asking whether a result is an engine's artefact.

:func:`open_cell` builds an episode's world in either; :func:`engine_version` says which release ran
(``dataset.json`` records both). Each engine's library is an optional extra, imported when a world
is first built.
"""

from __future__ import annotations

from contactbench.datasets.cell import TIME_STEP, Cell
from contactbench.datasets.engines import mujoco as _mujoco
from contactbench.datasets.engines import pybullet as _pybullet
from contactbench.datasets.payload import Payload
from contactbench.errors import ContactBenchError
from contactbench.geometry import Geometry

__all__ = ["ENGINES", "DEFAULT_ENGINE", "open_cell", "engine_version"]

_MODULES = {"pybullet": _pybullet, "mujoco": _mujoco}
ENGINES = tuple(_MODULES)
DEFAULT_ENGINE = "pybullet"


def _module(engine: str):
    try:
        return _MODULES[engine]
    except KeyError:
        raise ContactBenchError(f"unknown engine {engine!r}; known: {', '.join(ENGINES)}") from None


def open_cell(geometry: Geometry, mu: float, *, engine: str = DEFAULT_ENGINE, time_step: float = TIME_STEP,
              payload: Payload | None = None, compensated: Payload | None = None) -> Cell:
    """One episode's world in ``engine`` (see :mod:`contactbench.datasets.cell`): ``geometry`` the
    actual (deviated) geometry, ``mu`` the simulated friction coefficient, ``payload`` the peg's
    weight and ``compensated`` the controller's feedforward (None: no gravity)."""
    cls = _module(engine).CELL
    return cls(geometry, mu, time_step=time_step, payload=payload, compensated=compensated)


def engine_version(engine: str) -> str:
    """The installed release of ``engine``'s library (an error names the extra to install)."""
    return _module(engine).version()
