"""Thread limits that hold: in a worker process (numpy loaded before the limit, torch after) and
for a block of the caller's own process."""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context

import pytest

from contactbench.threads import limit_worker_threads, one_thread


def _threads_in_worker() -> tuple[list[int], int]:
    import numpy  # noqa: F401 - its BLAS pool, loaded after the worker's limit
    import torch
    from threadpoolctl import threadpool_info

    return [p["num_threads"] for p in threadpool_info()], torch.get_num_threads()


@pytest.mark.requires("torch")
def test_a_worker_runs_one_thread_in_every_pool():
    with ProcessPoolExecutor(1, mp_context=get_context("spawn"), initializer=limit_worker_threads) as pool:
        pools, torch_threads = pool.submit(_threads_in_worker).result(timeout=120)
    assert pools and set(pools) == {1} and torch_threads == 1


@pytest.mark.requires("torch")
def test_one_thread_holds_in_the_block_and_restores_after():
    import torch
    from threadpoolctl import threadpool_info

    before = torch.get_num_threads(), [p["num_threads"] for p in threadpool_info()]
    with one_thread():
        assert torch.get_num_threads() == 1
        assert {p["num_threads"] for p in threadpool_info()} == {1}
    assert (torch.get_num_threads(), [p["num_threads"] for p in threadpool_info()]) == before
