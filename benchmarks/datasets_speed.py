"""Speed and memory of dataset generation against raw stepping of the same world in contact.

    python benchmarks/datasets_speed.py [--episodes 100] [--out FILE.json]

In one run, on this machine:

* **raw**: ``stepSimulation`` of the paper's nominal world with the peg pressed flat on the
  block's top (in contact, by Bullet's own joint motors), nothing but the loop between steps;
* **generation, 1 worker**: ``contactbench.datasets.generate`` of ``--episodes`` episodes —
  damping control every step, sampling, geometric labels, files — in simulated steps per
  second and labelled samples per second;
* **generation, 2 workers**: the same episodes (the same ``content_hash``), and the ratio.

Goals (issue 4): generation ≥ 50 % of the raw rate; 2 workers ≥ 1.7× one. Peak memory is
the largest resident set of this process and of the worker processes (``ru_maxrss``).
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from contactbench import Task  # noqa: E402
from contactbench.datasets import generate  # noqa: E402
from contactbench.datasets.cell import TIME_STEP  # noqa: E402
from contactbench.datasets.engines import open_cell  # noqa: E402
from contactbench.geometry import peg_vertices_world  # noqa: E402
from contactbench.files import write_json


def raw_rate(task: Task, steps: int) -> float:
    g = task.nominal_geometry()
    top = g.block[:, 1].max()
    with open_cell(g, task.mu) as cell:
        x0 = g.block[:, 0].min() + 0.06
        low = peg_vertices_world(np.array([x0, 0.0, -np.pi / 2]), g.peg, g.grasp)[:, 1].min()
        cell.reset([x0, top - low + 0.001, -np.pi / 2])
        for _ in range(500):                      # press it down: constant joint force from here on
            cell.step([0.0, -0.02, 0.0])
        # a velocity motor persists across steps (torques do not): it keeps pressing with 8 N
        cell.client.setJointMotorControlArray(cell.chain, cell.joints, cell._pb.VELOCITY_CONTROL,
                                              targetVelocities=[0.0, -0.02, 0.0], forces=[8.0, 8.0, 0.5])
        assert cell.contact_points().normal.sum() > 1.0, "the peg should be in contact"
        step = cell.client.stepSimulation
        t0 = time.perf_counter()
        for _ in range(steps):
            step()
        dt = time.perf_counter() - t0
        assert cell.contact_points().normal.sum() > 0.0
    return steps / dt


def simulated_steps(ds) -> int:
    return sum(int(round(s[2] / TIME_STEP)) for m in ds.meta["episodes_meta"] for s in m["script"]["segments"])


def timed_generation(episodes: int, workers: int, seed: int) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        ds = generate(Path(tmp) / "ds", episodes, seed, workers=workers, progress=False)
        dt = time.perf_counter() - t0
        steps = simulated_steps(ds)
        return {"workers": workers, "seconds": dt, "simulated_steps": steps, "samples": len(ds.frame),
                "steps_per_s": steps / dt, "samples_per_s": len(ds.frame) / dt, "content_hash": ds.content_hash}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--raw-steps", type=int, default=50_000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=str(Path(__file__).parent / "results" / "datasets_speed.json"))
    args = ap.parse_args()
    task = Task.paper()
    task.states  # noqa: B018 - the catalogue is computed (or read from its cache) before timing

    # the machine is shared and noisy: raw stepping is timed before, between and after the
    # generations, and the ratio uses the fastest of the three (the conservative choice)
    raws = [raw_rate(task, args.raw_steps)]
    one = timed_generation(args.episodes, 1, args.seed)
    raws.append(raw_rate(task, args.raw_steps))
    two = timed_generation(args.episodes, 2, args.seed)
    raws.append(raw_rate(task, args.raw_steps))
    raw = max(raws)
    peak_mb = max(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss,
                  resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss) / 1024
    result = {
        "machine": {"python": platform.python_version(), "cpu_count": os.cpu_count(), "platform": platform.platform()},
        "command": f"python benchmarks/datasets_speed.py --episodes {args.episodes}",
        "raw_steps_per_s_in_contact": raw,
        "raw_runs_steps_per_s": raws,
        "generation_1_worker": one,
        "generation_2_workers": two,
        "generation_over_raw": one["steps_per_s"] / raw,
        "two_over_one_worker": two["steps_per_s"] / one["steps_per_s"],
        "same_content_hash": one["content_hash"] == two["content_hash"],
        "peak_rss_mb": peak_mb,
        "goals": {"generation_over_raw": 0.5, "two_over_one_worker": 1.7},
    }
    print(f"raw stepSimulation in contact:     {raw:10.0f} steps/s (fastest of {', '.join(f'{r:.0f}' for r in raws)})")
    for r in (one, two):
        print(f"generation, {r['workers']} worker(s):          {r['steps_per_s']:10.0f} simulated steps/s, "
              f"{r['samples_per_s']:8.0f} labelled samples/s ({args.episodes} "
              f"episodes, {r['seconds']:.1f} s)")
    print(f"generation / raw (1 worker):       {result['generation_over_raw']:10.2f}   (goal >= 0.5)")
    print(f"2 workers / 1 worker:              {result['two_over_one_worker']:10.2f}   (goal >= 1.7)")
    print(f"same content_hash with 1 and 2 workers: {result['same_content_hash']}")
    print(f"peak RSS: {peak_mb:.0f} MB")
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    write_json(args.out, result)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
