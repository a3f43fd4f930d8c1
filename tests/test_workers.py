"""A pool's workers end with their parent: a generation, a study, an execution or a plan search
killed with ``kill -9`` leaves no worker running its jobs (the pools' initializer,
contactbench.workers)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads the process tree from /proc")

PARENT = textwrap.dedent("""
    import os, sys, time
    from concurrent.futures import ProcessPoolExecutor
    from multiprocessing import get_context
    from contactbench.workers import init_worker

    if __name__ == "__main__":
        with ProcessPoolExecutor(2, mp_context=get_context("spawn"), initializer=init_worker,
                                 initargs=(os.getpid(),)) as pool:
            pids = {pool.submit(os.getpid).result() for _ in range(8)}
            for _ in range(2):
                pool.submit(time.sleep, 120)         # a long job in each worker, like a study's unit
            print(" ".join(map(str, sorted(pids))), flush=True)
            time.sleep(120)
""")


def _children(pid: int) -> set[int]:
    """The live child processes of ``pid`` (Linux /proc)."""
    out = set()
    for task in os.listdir(f"/proc/{pid}/task"):
        try:
            out |= {int(c) for c in open(f"/proc/{pid}/task/{task}/children").read().split()}
        except OSError:
            pass
    return out


def _alive(pid: int) -> bool:
    """Whether ``pid`` runs (a zombie, ended but not yet reaped by its new parent, does not)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(")")[-1].split()[0] != "Z"
    except OSError:
        return False


def _kill_and_expect_no_workers(proc: subprocess.Popen, workers: set[int]) -> None:
    assert workers and all(_alive(w) for w in workers), "the workers did not start"
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    deadline = time.time() + 10
    while time.time() < deadline and any(_alive(w) for w in workers):
        time.sleep(0.05)
    assert not any(_alive(w) for w in workers), "workers outlived their parent"


def test_the_workers_of_a_killed_pool_end(tmp_path):
    """The initializer every pool of the package uses (study, execution, plan search)."""
    script = tmp_path / "parent.py"
    script.write_text(PARENT)
    proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True)
    _kill_and_expect_no_workers(proc, {int(p) for p in proc.stdout.readline().split()})


def test_the_workers_of_a_killed_generation_end(tmp_path):
    cmd = [sys.executable, "-m", "contactbench.cli.main", "generate", "--episodes", "40", "--seed", "3",
           "--out", str(tmp_path / "orphans"), "--workers", "2", "--quiet"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    workers: set[int] = set()
    while time.time() < deadline and len(workers) < 2 and proc.poll() is None:
        workers = {c for c in _children(proc.pid) if "python" in open(f"/proc/{c}/cmdline").read()}
        time.sleep(0.05)
    assert len(workers) >= 2, "the two workers did not start"
    _kill_and_expect_no_workers(proc, workers)
