"""Where a command's parallel jobs run: a pool of local processes, or Ray.

``generate``, ``study``, ``plan`` and ``execute`` hand their jobs (a dataset's episodes, a
study's units, a plan's rollouts, an execution's episode chunks) to :func:`pool`, which returns a
:class:`concurrent.futures.Executor` either way, so the commands' code is the same for both:

* ``"local"``: a :class:`~concurrent.futures.ProcessPoolExecutor` whose workers end with this
  process and run one compute thread (:func:`~contactbench.workers.init_worker`).
* ``"ray"``: each job is a Ray task of one CPU (:class:`RayPool`), on a Ray instance of this
  machine with ``workers`` CPUs, or on the cluster at ``address`` (``ray start --head`` prints
  it; ``"auto"`` finds the one this machine belongs to).

Neither backend changes an answer: every job carries its own seed, and the commands key results
by the job, never by the order jobs finish in. Nor is the backend part of any run's arguments,
so a run started on one backend resumes on the other.

Ray reuses its worker processes between tasks, where a pool's ``initializer`` would run once
per process. :class:`RayPool` runs the pool's ``setup`` in a worker the first time that worker
takes one of the pool's jobs (and again when it comes back from another pool's), and limits the
worker's compute threads then: through threadpoolctl and torch, which act on the libraries
already loaded, where an environment variable set after numpy loaded would do nothing (Ray
itself starts each worker with ``OMP_NUM_THREADS`` at the task's CPUs, 1).
"""

from __future__ import annotations

import logging
import os
import uuid
from collections.abc import Callable
from concurrent.futures import Executor, Future, ProcessPoolExecutor
from multiprocessing import get_all_start_methods, get_context
from typing import Any

from contactbench.errors import ContactBenchError
from contactbench.extras import require
from contactbench.threads import limit_worker_threads
from contactbench.workers import init_worker

__all__ = ["BACKENDS", "DEFAULT_BACKEND", "RayPool", "check_backend", "pool"]

BACKENDS = ("local", "ray")
DEFAULT_BACKEND = "local"


def check_backend(backend: str, address: str | None = None) -> str:
    """Check a command's backend before anything is written.

    Parameters
    ----------
    backend : str
        One of :data:`BACKENDS`.
    address : str, optional
        A Ray cluster's address: only with ``backend="ray"``.

    Returns
    -------
    str
        ``backend``; an unknown one, an address without Ray, or Ray without its extra raise a
        :class:`~contactbench.errors.ContactBenchError` that says what to do.

    Examples
    --------
    >>> check_backend("local")
    'local'
    >>> check_backend("dask")
    Traceback (most recent call last):
    ...
    contactbench.errors.ContactBenchError: backend 'dask' is not one of local, ray
    """
    if backend not in BACKENDS:
        raise ContactBenchError(f"backend {backend!r} is not one of {', '.join(BACKENDS)}")
    if address is not None and backend != "ray":
        raise ContactBenchError(f"an address ({address}) is for the Ray backend; add --backend ray")
    if backend == "ray":
        require("ray")
    return backend


def pool(workers: int, *, backend: str = DEFAULT_BACKEND, address: str | None = None,
         setup: Callable[..., None] | None = None, setup_args: tuple = (), start: str = "spawn") -> Executor:
    """An executor for a command's jobs.

    Parameters
    ----------
    workers : int
        Local processes; with Ray, the CPUs of the instance it starts on this machine (a cluster
        at ``address`` has its own).
    backend : {"local", "ray"}
    address : str, optional
        A Ray cluster's address (``"auto"``, ``"HOST:PORT"`` or ``"ray://HOST:10001"``); without
        it, Ray runs a private instance on this machine for as long as this process.
    setup : callable, optional
        What each worker runs, with ``setup_args``, before its first job of this pool (a
        pool's ``initializer``).
    start : {"spawn", "fork"}
        How local workers start (``"fork"`` falls back to spawn where there is none).

    Returns
    -------
    concurrent.futures.Executor
        Use it in a ``with`` block: leaving it waits for the jobs, or, on an error or an
        interrupt, cancels those not finished.
    """
    check_backend(backend, address)
    if backend == "ray":
        return RayPool(workers, address=address, setup=setup, setup_args=setup_args)
    method = start if start in get_all_start_methods() else "spawn"
    return ProcessPoolExecutor(int(workers), mp_context=get_context(method), initializer=_local_start,
                               initargs=(os.getpid(), setup, tuple(setup_args)))


def _local_start(parent: int, setup: Callable[..., None] | None, setup_args: tuple) -> None:
    init_worker(parent)
    if setup is not None:
        setup(*setup_args)


# ------------------------------------------------------------------------------------- Ray
_STARTED: str | None = None    # the pool whose setup this (Ray worker) process ran last


def _ray_job(pool_id: str, setup: tuple | None, fn: Callable, args: tuple, kwargs: dict) -> Any:
    """One job in a Ray worker: the pool's setup first if this process has not run it."""
    global _STARTED
    if _STARTED != pool_id:
        limit_worker_threads()
        if setup is not None:
            setup[0](*setup[1])
        _STARTED = pool_id
    return fn(*args, **kwargs)


def _connect(ray, workers: int, address: str | None) -> None:
    """Join the cluster at ``address``, or start this process's own instance (once)."""
    if ray.is_initialized():
        return
    quiet = {"include_dashboard": False, "log_to_driver": False, "logging_level": logging.WARNING,
             "configure_logging": True}
    if address is None:
        # "local": a new instance even where RAY_ADDRESS or a `ray start` of this machine names one
        ray.init(address="local", num_cpus=int(workers), **quiet)
    else:
        quiet.pop("include_dashboard")
        ray.init(address=address, **quiet)


class RayPool(Executor):
    """A :class:`concurrent.futures.Executor` whose jobs are Ray tasks of one CPU each.

    Parameters are those of :func:`pool`. ``submit`` returns a standard
    :class:`~concurrent.futures.Future` (Ray's ``ObjectRef.future()``), so ``wait``,
    ``as_completed`` and ``map`` work as with a process pool. The ``setup`` and its arguments
    go to Ray's object store once, not with every job.

    Examples
    --------
    >>> with RayPool(2) as jobs:                            # doctest: +SKIP
    ...     sorted(jobs.map(abs, [-2, 1]))
    [1, 2]
    """

    def __init__(self, workers: int, *, address: str | None = None, setup: Callable[..., None] | None = None,
                 setup_args: tuple = ()) -> None:
        self._ray = require("ray")
        _connect(self._ray, workers, address)
        self._id = uuid.uuid4().hex
        self._setup = self._ray.put((setup, tuple(setup_args))) if setup is not None else None
        self._remote = self._ray.remote(num_cpus=1)(_ray_job)
        self._running: set = set()

    def submit(self, fn: Callable, /, *args: Any, **kwargs: Any) -> Future:
        ref = self._remote.remote(self._id, self._setup, fn, args, kwargs)
        self._running.add(ref)
        future = ref.future()
        future.add_done_callback(lambda _, r=ref: self._running.discard(r))
        return future

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        """Wait for the jobs submitted, or cancel those not finished when ``cancel_futures`` (or
        ``wait`` is false); the Ray instance stays up for the rest of this process (a later pool
        reuses it)."""
        running = list(self._running)
        if cancel_futures or not wait:
            for ref in running:
                self._ray.cancel(ref, force=True)
        elif running:
            self._ray.wait(running, num_returns=len(running))
        self._running.clear()

    def __exit__(self, exc_type, exc, tb) -> bool:
        self.shutdown(wait=exc_type is None, cancel_futures=exc_type is not None)
        return False
