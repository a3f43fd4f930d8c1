"""One compute thread for a worker process or a block of code: the one home of thread limits.

Two workers on a 2-core machine, each with OpenMP, BLAS and torch pools of two threads, run four
threads on two cores (HGB's per-row OpenMP oversubscribed the execution's workers, measured). An
environment variable such as ``OMP_NUM_THREADS`` is read by a library when it loads, so setting it
after numpy or torch has loaded does nothing; threadpoolctl and ``torch.set_num_threads`` act on
the pools already running, which is what both functions here use.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["limit_worker_threads", "one_thread"]

_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def limit_worker_threads() -> None:
    """For a worker process's start (a pool's ``initializer``), for good: the variables for the
    libraries not loaded yet, threadpoolctl's limit for the pools already loaded, and torch's
    intra-op threads when torch is loaded.

    Examples
    --------
    >>> limit_worker_threads()  # doctest: +SKIP
    """
    for name in _VARIABLES:
        os.environ[name] = "1"
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - an install without it has no pools to limit
        pass
    else:
        threadpool_limits(1)
    torch = sys.modules.get("torch")
    if torch is not None:
        torch.set_num_threads(1)


@contextmanager
def one_thread() -> Iterator[None]:
    """One thread for BLAS/OpenMP (threadpoolctl) and torch (when loaded) while the block runs,
    then the limits as they were: for work done in the caller's own process (a stream, a
    generation with one worker).

    Returns
    -------
    contextmanager
        Nothing is bound by ``with``.

    Examples
    --------
    >>> with one_thread():
    ...     pass
    """
    from threadpoolctl import threadpool_limits

    torch = sys.modules.get("torch")
    before = torch.get_num_threads() if torch is not None else None
    if torch is not None:
        torch.set_num_threads(1)
    try:
        with threadpool_limits(limits=1):
            yield
    finally:
        if torch is not None:
            torch.set_num_threads(before)
