"""How every worker process of the package's pools starts: it ends with its parent, and it runs
one compute thread.

A study, an execution, a plan search or a generation killed with ``kill -9`` cannot tell its
workers; a worker left running would finish its job (minutes of a study's cells), compete with a
resumed run for the cores and write files the resumed run writes too. So each worker watches its
parent: Linux's parent-death signal where there is one, and everywhere a watchdog thread that
polls the parent's pid (a process whose parent died is re-parented, so ``getppid`` changes).
"""

from __future__ import annotations

import os
import sys
import threading
import time

from contactbench.threads import limit_worker_threads

__all__ = ["default_workers", "WATCHDOG_SECONDS", "die_with_parent", "init_worker"]

WATCHDOG_SECONDS = 0.5   # how often a worker checks that its parent is alive


def die_with_parent(parent: int) -> None:
    """End this process when its parent dies, ``kill -9`` included.

    Parameters
    ----------
    parent : int
        The parent's pid, as the parent saw it (``os.getpid()`` passed to the pool).
    """
    if sys.platform.startswith("linux"):
        try:
            import ctypes
            import signal

            ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGKILL))   # PR_SET_PDEATHSIG
        except (OSError, AttributeError):   # pragma: no cover - no prctl: the watchdog does it
            pass

    def watch() -> None:
        while True:
            if os.getppid() != parent:
                os._exit(1)
            time.sleep(WATCHDOG_SECONDS)

    threading.Thread(target=watch, name="contactbench-parent-watchdog", daemon=True).start()


def init_worker(parent: int) -> None:
    """A pool's ``initializer`` (``initargs=(os.getpid(),)``): this worker ends with its parent and
    runs one thread for good (:func:`~contactbench.threads.limit_worker_threads`).

    Parameters
    ----------
    parent : int
        The parent's pid (see :func:`die_with_parent`).
    """
    die_with_parent(parent)
    limit_worker_threads()


def default_workers() -> int:
    """The processes a command runs in when the user does not say: two, or fewer on fewer cores
    (every command's default: generate, plan, execute, the demo).

    Returns
    -------
    int
    """
    return max(1, min(2, os.cpu_count() or 1))
