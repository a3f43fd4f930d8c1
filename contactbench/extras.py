"""The optional parts of the install and the one message a missing one gives.

The core (``pip install contactbench``: the task, the catalogue, the analytic classifier, the
observation model, reading datasets and logs) needs numpy, scipy, shapely, pandas, pyarrow and
scikit-learn. The rest comes with extras, each imported only where it is used:

========== =================== ==========================================
extra      packages            for
========== =================== ==========================================
``sim``    pybullet            the simulated cell: generate, plan, execute
``mujoco`` mujoco              the cell in a second engine (``--engine mujoco``)
``fast``   numba               the compiled one-sample force test (numpy without it)
``learned`` torch, skops       the learned and hybrid classifiers, model files
``mlflow`` mlflow              tracking, the registry, served models
``figures`` matplotlib         every figure and report image
``ray``    ray                 ``--backend ray``: jobs on a Ray instance or cluster
``all``    all of the above    what the README's commands use
========== =================== ==========================================
"""

from __future__ import annotations

import importlib
from functools import lru_cache
from importlib.util import find_spec
from types import ModuleType

from contactbench.errors import ContactBenchError

__all__ = ["EXTRAS", "MissingExtra", "require", "missing_extra"]

EXTRAS = {"pybullet": "sim", "pybullet_utils": "sim", "mujoco": "mujoco", "numba": "fast", "torch": "learned", "skops": "learned", "mlflow": "mlflow",
          "matplotlib": "figures", "ray": "ray"}


class MissingExtra(ContactBenchError, ImportError):
    """An optional package is not installed; the message names the extra that brings it.

    Examples
    --------
    >>> isinstance(missing_extra("mlflow"), ImportError)
    True
    """


def missing_extra(module: str) -> MissingExtra | None:
    """The error for a missing optional ``module`` (a dotted name), or None when it is not one
    of :data:`EXTRAS`' packages.

    Parameters
    ----------
    module : str
        The module that could not be imported.

    Returns
    -------
    MissingExtra or None

    Examples
    --------
    >>> print(missing_extra("torch.nn"))
    this needs torch, which comes with the extra [learned]: pip install 'contactbench[learned]' (or 'contactbench[all]')
    >>> missing_extra("numpy") is None
    True
    """
    top = module.split(".")[0]
    if top not in EXTRAS:
        return None
    extra = EXTRAS[top]
    return MissingExtra(f"this needs {top}, which comes with the extra [{extra}]: pip install 'contactbench[{extra}]' "
                        "(or 'contactbench[all]')")


@lru_cache(maxsize=None)
def installed(module: str) -> bool:
    """Whether an optional module can be imported, found without importing it (a broken install
    or an import hook that refuses it: not installed)."""
    try:
        return find_spec(module) is not None
    except (ImportError, ValueError):
        return False


def require(module: str) -> ModuleType:
    """Import an optional module, or raise :class:`MissingExtra` naming its extra.

    Parameters
    ----------
    module : str
        A dotted module name (``"torch"``, ``"skops.io"``).

    Returns
    -------
    ModuleType

    Examples
    --------
    >>> require("json").__name__
    'json'
    """
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as exc:
        error = missing_extra(exc.name or module)
        if error is None:
            raise
        raise error from None
