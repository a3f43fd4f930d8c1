"""The physics engines behind :class:`~contactbench.datasets.cell.Cell`: one module per engine.

* ``pybullet`` (:class:`~contactbench.datasets.engines.pybullet.PyBulletCell`): the reference
  engine, the one every committed result is made with;
* ``mujoco`` (:class:`~contactbench.datasets.engines.mujoco.MuJoCoCell`): a second contact solver
  (soft contacts, elliptic friction cones), for asking whether a result is an engine's artefact.

:func:`open_cell` builds an episode's world in either; :func:`engine_version` says which release ran
(``dataset.json`` records both). Each engine's library is an optional extra, imported when a world
is first built.

:data:`DEFAULT_ENGINE` is PyBullet where it is installed and MuJoCo elsewhere: pybullet publishes
wheels for CPython up to 3.11 only, so on 3.12 and later the cell runs in MuJoCo. Records (a
dataset's conditions, a plan's meta) name the engine whenever it is not :data:`REFERENCE_ENGINE`,
whichever the install's default, so a file means the same on every install.
"""

from __future__ import annotations

from importlib.util import find_spec

from contactbench.datasets.cell import TIME_STEP, Cell
from contactbench.datasets.engines import mujoco as _mujoco
from contactbench.datasets.engines import pybullet as _pybullet
from contactbench.datasets.payload import Payload
from contactbench.errors import ContactBenchError
from contactbench.geometry import Geometry

__all__ = ["ENGINES", "REFERENCE_ENGINE", "DEFAULT_ENGINE", "installed_engines", "open_cell", "engine_version"]

_MODULES = {"pybullet": _pybullet, "mujoco": _mujoco}
ENGINES = tuple(_MODULES)
REFERENCE_ENGINE = "pybullet"    # every committed result's; a record that names no engine was made in it


def installed_engines() -> tuple[str, ...]:
    """The engines whose library is installed, in :data:`ENGINES`' order (none imported)."""
    def found(name: str) -> bool:
        try:
            return find_spec(name) is not None
        except (ImportError, ValueError):       # an import hook that refuses it, a broken install
            return False

    return tuple(e for e in ENGINES if found(e))


# The reference where it is installed, else the first that is (else the reference, whose error
# names its extra).
DEFAULT_ENGINE = (installed_engines() or (REFERENCE_ENGINE,))[0]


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
