"""How generation, a study, a plan and an execution scale with workers and with the catalogue.

    python benchmarks/scaling.py [--tasks paper,chamfered] [--episodes 40] [--study-episodes 160]
                                 [--out FILE.json]

For each task (the paper's, 45 states; the chamfered one, 112) and each of the four commands'
jobs, run in one run on this machine, each in a fresh process of its own:

* **local, 1 worker** and **local, 2 workers**: the command's process pool
  (``contactbench.backends.pool``; a study's units and a dataset's episodes alike);
* **Ray, 2 CPUs**: ``backend="ray"``, a private Ray instance of 2 CPUs started by the command;
  its start (``ray.init``) is timed apart and left out of the job's time.

The jobs, small enough for one session of this machine and the same in every mode:

* ``generate``: ``--episodes`` episodes (seed 0);
* ``study``: 2 dataset seeds of ``--study-episodes`` episodes, ``analytic``, ``analytic+bayes``
  and ``mlp`` (training seed 0), the datasets' generation, each worker's start (its imports) and
  the report included (2 units: at most 2× on 2 workers; with small datasets the start and the
  report, which do not shrink with workers, are most of the time);
* ``plan``: a search of 8 episodes, 1 sweep of 1 slot, 8 evaluation episodes;
* ``execute``: ``analytic`` and the oracle on 20 episodes of a fixed plan (every state "down"),
  in chunks of 10, the 60-episode training set made beforehand and not timed.

Each job's answer is checked to be the same in every mode (``content_hash``, the study's cell
rows, the plan, the execution's scores). Memory: the largest peak resident set (``VmHWM``) of
the command's own process, of any one of its workers (local pool processes, Ray's
``default_worker`` processes) and the sum over Ray's own services (GCS, raylet, dashboard
agent...), sampled every 0.2 s from ``/proc`` (Linux). Times are wall seconds on a machine whose
load is recorded at the start of each job: 2 workers need 2 free cores to reach 2×.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import pandas as pd

MODES = {"local-1": ("local", 1), "local-2": ("local", 2), "ray-2": ("ray", 2)}
JOBS = ("generate", "study", "plan", "execute")
HERE = Path(__file__).resolve().parent

STUDY = """tasks = ["{task}"]
dataset_seeds = [1, 2]
episodes = {episodes}
training_seeds = [0]
methods = ["analytic", "analytic+bayes", "mlp"]
n_boot = 100
workers = {workers}

[settings]
mlp_hidden = [64, 64]
mlp_epochs = 30
"""


# ---------------------------------------------------------------- memory, from /proc
def _status_kb(pid: int, key: str) -> int:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith(key + ":"):
                return int(line.split()[1])
    except (OSError, ValueError):
        pass
    return 0


def _descendants(root: int) -> dict[int, str]:
    """Every live process under ``root`` with its command line."""
    parent, cmd = {}, {}
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
            parent[int(d.name)] = int(stat.rsplit(")", 1)[1].split()[1])
            cmd[int(d.name)] = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except (OSError, ValueError, IndexError):
            continue
    out, frontier = {}, [root]
    while frontier:
        p = frontier.pop()
        for child, pp in parent.items():
            if pp == p and child not in out:
                out[child] = cmd.get(child, "")
                frontier.append(child)
    return out


class PeakMemory:
    """The peak resident sets of this process and its descendants while the block runs."""

    def __init__(self, every: float = 0.2) -> None:
        self.every, self.peaks, self.names = every, {}, {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _sample(self) -> None:
        for pid, cmd in _descendants(os.getpid()).items():
            self.names[pid] = cmd
            self.peaks[pid] = max(self.peaks.get(pid, 0), _status_kb(pid, "VmHWM"))

    def _run(self) -> None:
        while not self._stop.wait(self.every):
            self._sample()

    def __enter__(self) -> "PeakMemory":
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join()

    def summary(self, backend: str) -> dict:
        """Peaks in MB: this process, the largest worker, and Ray's own services (summed)."""
        def is_worker(pid: int) -> bool:
            cmd = self.names[pid]
            if backend == "ray":
                return "default_worker" in cmd or cmd.startswith("ray::")
            return "resource_tracker" not in cmd     # every other child of a local run is a pool process

        workers = [kb for pid, kb in self.peaks.items() if is_worker(pid)]
        services = [kb for pid, kb in self.peaks.items() if not is_worker(pid)] if backend == "ray" else []
        return {"driver_peak_mb": _status_kb(os.getpid(), "VmHWM") / 1024,
                "worker_peak_mb": max(workers, default=0) / 1024, "workers_seen": len(workers),
                "ray_services_mb": sum(services) / 1024}


# ---------------------------------------------------------------- one job in this process
def _digest(frame: pd.DataFrame) -> str:
    return hashlib.sha256(pd.util.hash_pandas_object(frame, index=False).to_numpy().tobytes()).hexdigest()[:16]


def run_one(job: str, task: str, mode: str, episodes: int, study_episodes: int, work: Path) -> dict:
    """Time one job in one mode here; returns its seconds, what identifies its answer and memory."""
    from contactbench.cli.main import main as cli
    from contactbench.datasets import generate
    from contactbench.execution.control import goal_state
    from contactbench.execution.operators import OperatorSet
    from contactbench.execution.plan import Plan
    from contactbench.execution.planner import make_plan
    from contactbench.execution.run import run_execution
    from contactbench.task import Task

    backend, workers = MODES[mode]
    the_task = Task.load(task)
    the_task.states  # noqa: B018 - the catalogue is computed (or read from its cache) before timing
    out = work / f"{job}-{task}-{mode}"
    start_s = None
    if backend == "ray":
        from contactbench.backends import RayPool
        t = time.perf_counter()
        with RayPool(workers) as jobs:            # the instance every later pool of this process reuses
            jobs.submit(abs, -1).result()
        start_s = time.perf_counter() - t
    load = os.getloadavg()[0]
    where = {"backend": backend}
    with PeakMemory() as memory:
        t = time.perf_counter()
        if job == "generate":
            ds = generate(out, episodes, 0, task=the_task, workers=workers, progress=False, **where)
            answer = ds.content_hash
            size = {"episodes": episodes, "samples": len(ds.frame)}
        elif job == "study":
            config = work / f"study-{task}-{mode}.toml"
            config.write_text(STUDY.format(task=task, episodes=study_episodes, workers=workers))
            assert cli(["study", "--config", str(config), "--out", str(out), "--quiet", "--backend", backend]) == 0
            cells = sorted((out / "cells").rglob("*.parquet"))
            answer = _digest(pd.concat([pd.read_parquet(p) for p in cells], ignore_index=True))
            size = {"cells": len(cells), "episodes_per_dataset": study_episodes, "dataset_seeds": 2}
        elif job == "plan":
            plan = make_plan(the_task, operators=OperatorSet.load(), batch=8, sweeps=1, entries=1, evaluate=8,
                             workers=workers, progress=False, log=lambda *_: None, **where)
            answer = hashlib.sha256(json.dumps(plan.to_dict(), sort_keys=True).encode()).hexdigest()[:16]
            size = {"batch": 8, "sweeps": 1, "entries": 1, "evaluate": 8}
        else:
            plan = Plan(the_task, OperatorSet.load(), {s.name: "down" for s in the_task.states},
                        goal_state(the_task), 50.0, {}, {}).save(work / f"plan-{task}.json")
            run_execution(plan, ["analytic"], episodes=20, seed=0, out=out, data=work / f"train-{task}",
                                workers=workers, progress=False, log=lambda *_: None, **where)
            scores = json.loads((out / "execution.json").read_text())
            answer = hashlib.sha256(json.dumps(scores["methods"], sort_keys=True).encode()).hexdigest()[:16]
            size = {"episodes": 20, "methods": ["oracle", "analytic"]}
        seconds = time.perf_counter() - t
    return {"job": job, "task": task, "mode": mode, "backend": backend, "workers": workers, "seconds": seconds,
            "ray_start_s": start_s, "load_average_1min_at_start": load, "answer": answer, "size": size,
            **memory.summary(backend)}


# ---------------------------------------------------------------- the whole run
def _in_fresh_process(job: str, task: str, mode: str, episodes: int, study_episodes: int, work: Path) -> dict:
    cmd = [sys.executable, __file__, "--one", job, "--tasks", task, "--mode", mode, "--episodes", str(episodes),
           "--study-episodes", str(study_episodes), "--work", str(work)]
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed:\n{done.stderr[-3000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--tasks", default="paper,chamfered")
    ap.add_argument("--episodes", type=int, default=40, help="episodes of the generate job")
    ap.add_argument("--study-episodes", type=int, default=160, help="episodes per dataset of the study job")
    ap.add_argument("--out", default=str(HERE / "results" / "scaling.json"))
    ap.add_argument("--one", choices=JOBS, help=argparse.SUPPRESS)     # one job in this process
    ap.add_argument("--mode", choices=tuple(MODES), help=argparse.SUPPRESS)
    ap.add_argument("--work", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.one:
        print(json.dumps(run_one(args.one, args.tasks, args.mode, args.episodes, args.study_episodes, Path(args.work))))
        return

    from contactbench.benchmarking import Benchmark, invocation

    # the modes are timed in one run, never resumed from parts: their ratios are of one run
    with Benchmark(args.out, invocation(ap, args, leave_out=("out", "one", "mode", "work")), one_thread=False) as bench:
        bench.result = scaling(args)
    print(f"wrote {args.out} [{bench.result['wall_s']:.0f} s]")


def scaling(args: argparse.Namespace) -> dict:
    """Every job of every task in every mode, and their ratios."""
    from contactbench.datasets import generate

    tasks = [t for t in args.tasks.split(",") if t]
    t0 = time.time()
    runs = []
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        for task in tasks:
            generate(work / f"train-{task}", 60, 1, task=task, workers=2, progress=False)   # execute's training set
            for job in JOBS:
                for mode in MODES:
                    r = _in_fresh_process(job, task, mode, args.episodes, args.study_episodes, work)
                    runs.append(r)
                    print(f"[{task}] {job:8s} {mode:8s} {r['seconds']:7.1f} s"
                          + (f" (+ Ray start {r['ray_start_s']:.1f} s)" if r["ray_start_s"] else "")
                          + f"  driver {r['driver_peak_mb']:5.0f} MB, worker {r['worker_peak_mb']:5.0f} MB"
                          + (f", Ray services {r['ray_services_mb']:.0f} MB" if r["backend"] == "ray" else "")
                          + f"  load {r['load_average_1min_at_start']:.2f}", flush=True)
    summary = {}
    for task in tasks:
        for job in JOBS:
            mine = {r["mode"]: r for r in runs if r["task"] == task and r["job"] == job}
            one = mine["local-1"]["seconds"]
            summary[f"{task}/{job}"] = {
                "local_2_over_1": one / mine["local-2"]["seconds"],
                "ray_2_over_local_1": one / mine["ray-2"]["seconds"],
                "ray_2_over_local_2": mine["local-2"]["seconds"] / mine["ray-2"]["seconds"],
                "same_answer": len({r["answer"] for r in mine.values()}) == 1}
            s = summary[f"{task}/{job}"]
            print(f"[{task}] {job:8s} speed-up: 2 workers {s['local_2_over_1']:.2f}x, Ray 2 CPUs "
                  f"{s['ray_2_over_local_1']:.2f}x of 1 worker ({s['ray_2_over_local_2']:.2f}x of 2 local); "
                  f"same answer in every mode: {s['same_answer']}")
    if len(tasks) > 1:
        for job in JOBS:
            a, b = (next(r for r in runs if r["task"] == t and r["job"] == job and r["mode"] == "local-1")
                    for t in tasks[:2])
            summary[f"{tasks[1]}_over_{tasks[0]}/{job}"] = b["seconds"] / a["seconds"]
            print(f"{job:8s} {tasks[1]} / {tasks[0]} (1 worker): {b['seconds'] / a['seconds']:.2f}x the time")
    return {"runs": runs, "summary": summary, "wall_s": time.time() - t0,
            "note": ("each job in a fresh process; Ray's start (ray_start_s) is not in a job's seconds; the "
                     "machine has 2 cores, so 2 workers reach 2x only when both are free")}


if __name__ == "__main__":
    main()
