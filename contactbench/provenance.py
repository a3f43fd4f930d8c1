"""Where a result comes from: the one record written beside every results file.

asv and pytest-benchmark store each measurement with the machine and the commit that made it, so
that results of two machines or two revisions are never mixed in one comparison; this module is
contactbench's one way of saying so. :class:`Measured` times a block of work and gives
:func:`provenance`'s record for it:

``commit``, ``dirty``
    The git commit of the source tree the package runs from, and whether that tree had
    uncommitted changes to tracked files (None for both outside a git checkout); the files of
    ``benchmarks/results/`` apart: a result re-made before another is no change of the code.
``version``, ``python``, ``platform``, ``cpu``, ``cores``, ``memory_gib``
    The package, the interpreter, the operating system, the processor's model name, the cores
    and the memory of the machine.
``versions``
    The installed versions of the libraries a result depends on (the physics engines among them),
    read from the installed distributions' metadata, so nothing is imported for it; an absent
    library is left out.
``started``, ``wall_seconds``, ``peak_rss_mib``
    When the work started (UTC, ISO 8601), how long it took, and the peak resident memory of
    this process or of its largest finished child process (workers), in MiB.
"""

from __future__ import annotations

import os
import platform
import resource
import subprocess
import sys
import time
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path

__all__ = ["provenance", "Measured", "LIBRARIES", "peak_rss_mib", "source_commit"]

LIBRARIES = ("numpy", "scipy", "scikit-learn", "pandas", "pyarrow", "shapely", "torch", "pybullet", "mujoco",
             "numba", "mlflow", "ray", "matplotlib")


def peak_rss_mib() -> float:
    """The peak resident memory [MiB] of this process or of its largest finished child.

    Returns
    -------
    float
    """
    own = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    children = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    scale = 1 / 1024 if sys.platform != "darwin" else 1 / 2**20   # KiB on Linux, bytes on macOS
    return round(max(own, children) * scale, 1)


def source_commit(root: str | Path | None = None) -> tuple[str | None, bool | None]:
    """The git commit of ``root`` (default: the tree this package runs from) and whether its
    tracked files, ``benchmarks/results/`` apart, have uncommitted changes; ``(None, None)``
    outside a git checkout.

    Parameters
    ----------
    root : str or Path, optional
        A folder inside the checkout.

    Returns
    -------
    (str or None, bool or None)
    """
    root = Path(root) if root is not None else Path(__file__).resolve().parent.parent

    def git(*args: str) -> str | None:
        try:
            run = subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True, timeout=20)
        except (OSError, subprocess.TimeoutExpired):
            return None
        return run.stdout.strip() if run.returncode == 0 else None

    commit = git("rev-parse", "HEAD")
    if commit is None:
        return None, None
    status = git("status", "--porcelain", "--untracked-files=no", "--", ":/", ":(top,exclude)benchmarks/results")
    return commit, (None if status is None else bool(status))


def _cpu() -> str:
    info = Path("/proc/cpuinfo")
    if info.exists():
        for line in info.read_text(errors="replace").splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    return platform.processor() or platform.machine()


def _memory_gib() -> float | None:
    info = Path("/proc/meminfo")
    if not info.exists():
        return None
    kib = next((int(line.split()[1]) for line in info.read_text().splitlines() if line.startswith("MemTotal")), 0)
    return round(kib / 2**20, 1)


def _version(name: str) -> str | None:
    """The installed version of distribution ``name`` (None when it is not installed)."""
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return None


def _versions() -> dict[str, str]:
    return {name: v for name in LIBRARIES if (v := _version(name)) is not None}


def provenance(started: float | None = None, *, wall_seconds: float | None = None,
               source: tuple[str | None, bool | None] | None = None) -> dict:
    """The provenance record of a result (see the module docstring).

    Parameters
    ----------
    started : float, optional
        When the work started, as ``time.time()`` (default: now).
    wall_seconds : float, optional
        How long it took (default: ``time.time() - started``).
    source : (str, bool), optional
        The commit and dirtiness of the code that ran (default: the checkout's now,
        :func:`source_commit`); a long run gives the ones it started with, since the checkout may
        move while it runs.

    Returns
    -------
    dict
        Plain data, in the key order of the module docstring.

    Examples
    --------
    >>> record = provenance()
    >>> sorted(record) == sorted(["commit", "dirty", "version", "python", "platform", "cpu", "cores",
    ...                           "memory_gib", "versions", "started", "wall_seconds", "peak_rss_mib"])
    True
    >>> record["versions"]["numpy"] == metadata.version("numpy")
    True
    """
    now = time.time()
    started = now if started is None else started
    commit, dirty = source if source is not None else source_commit()
    return {"commit": commit, "dirty": dirty, "version": _version("contactbench"), "python": platform.python_version(),
            "platform": platform.platform(), "cpu": _cpu(), "cores": os.cpu_count(), "memory_gib": _memory_gib(),
            "versions": _versions(),
            "started": datetime.fromtimestamp(started, timezone.utc).isoformat(timespec="seconds"),
            "wall_seconds": round(now - started if wall_seconds is None else wall_seconds, 3),
            "peak_rss_mib": peak_rss_mib()}


class Measured:
    """Times a block of work; :meth:`provenance` is its record.

    Examples
    --------
    >>> with Measured() as run:
    ...     total = sum(range(1000))
    >>> record = run.provenance()
    >>> record["wall_seconds"] >= 0 and record["peak_rss_mib"] > 0
    True
    """

    def __init__(self):
        self.started = time.time()
        self._t0 = time.perf_counter()
        self.seconds: float | None = None
        self.source = source_commit()    # the code that runs is the code at the start

    def __enter__(self) -> "Measured":
        self.started, self._t0 = time.time(), time.perf_counter()
        return self

    def __exit__(self, *exc) -> None:
        self.seconds = time.perf_counter() - self._t0

    def provenance(self) -> dict:
        """The record of the block (of the work so far, while it runs)."""
        seconds = self.seconds if self.seconds is not None else time.perf_counter() - self._t0
        return provenance(self.started, wall_seconds=seconds, source=self.source)
