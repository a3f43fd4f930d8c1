"""A pool's workers end with their parent: a study, an execution or a plan search killed with
``kill -9`` leaves no worker running its cells (the pools' initializer, contactbench.workers)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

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


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:     # a zombie (exited, not yet reaped by its new parent) has ended
        return open(f"/proc/{pid}/stat").read().split(") ")[1][0] != "Z"
    except (FileNotFoundError, IndexError):
        return False


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads the process states from /proc")
def test_the_workers_of_a_killed_parent_end(tmp_path):
    script = tmp_path / "parent.py"
    script.write_text(PARENT)
    proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True)
    workers = [int(p) for p in proc.stdout.readline().split()]
    assert workers and all(_alive(w) for w in workers), "the workers did not start"
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    deadline = time.time() + 10
    while time.time() < deadline and any(_alive(w) for w in workers):
        time.sleep(0.05)
    assert not any(_alive(w) for w in workers), "workers outlived their parent"
