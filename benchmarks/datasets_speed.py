"""Speed and memory of dataset generation against raw stepping of the same world in contact,
in each physics engine.

    python benchmarks/datasets_speed.py [--episodes 100] [--engines pybullet,mujoco] [--out FILE.json]

In one run, on this machine, for each engine:

* **raw**: the engine's own step of the paper's nominal world with the peg pressed flat on the
  block's top (in contact, by a constant joint force), nothing but the loop between steps
  (PyBullet's ``stepSimulation``, MuJoCo's ``mj_step``);
* **controlled**: the same pressed world stepped through the cell's own step — the damping
  controller's joint states, torques and Python every step, as generation steps it — but nothing
  sampled, labelled or stored: what generation would reach if sampling cost nothing, the floor
  the engine's per-step interface sets;
* **generation, 1 worker**: ``contactbench.datasets.generate`` of ``--episodes`` episodes —
  damping control every step, sampling, geometric labels, files — in simulated steps per
  second and labelled samples per second;
* **generation, 2 workers**: the same episodes (the same ``content_hash``), and the ratio.

Goals (issue 28's, raised from issue 4's 0.5 and 1.7): generation ≥ 0.6 of the raw rate; 2
workers ≥ 1.8× one, which needs two free cores. Each rate is the fastest of its runs (raw: three,
controlled: three, one worker: two). Raw rates are comparable across engines only within one run.
Peak memory is the largest resident set of this process and of the worker processes
(``ru_maxrss``), over the whole run. The engines are timed in one run, never resumed from parts:
their ratios are of one run.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from contactbench import Task
from contactbench.benchmarking import Benchmark, invocation
from contactbench.datasets import generate
from contactbench.datasets.cell import TIME_STEP
from contactbench.datasets.conditions import Conditions
from contactbench.datasets.engines import installed_engines, open_cell
from contactbench.datasets.episodes import inner_box
from contactbench.geometry import peg_vertices_world

PRESS = (0.0, -8.0, 0.0)        # the constant joint force [N, N, N·m] that keeps the peg pressed
PRESS_COMMAND = [0.0, -0.02, 0.0]   # the commanded velocity [m/s, m/s, rad/s] that presses it (8 N)


def _pressed(cell, task: Task):
    """Place the peg flat on the block's top and press it down (damping control)."""
    g = task.nominal_geometry()
    top = g.block[:, 1].max()
    x0 = g.block[:, 0].min() + 0.06
    low = peg_vertices_world(np.array([x0, 0.0, -np.pi / 2]), g.peg, g.grasp)[:, 1].min()
    cell.reset([x0, top - low + 0.001, -np.pi / 2])
    for _ in range(500):
        cell.step(PRESS_COMMAND)
    assert cell.contact_points().normal.sum() > 1.0, "the peg should be in contact"


def _raw_steps(cell, engine: str):
    """A function of no argument that steps ``cell``'s world once, the joint force constant."""
    if engine == "pybullet":
        # a velocity motor persists across steps (torques do not): it keeps pressing with 8 N
        cell.client.setJointMotorControlArray(cell.chain, cell.joints, cell._pb.VELOCITY_CONTROL,
                                              targetVelocities=[0.0, -0.02, 0.0], forces=[8.0, 8.0, 0.5])
        return cell.client.stepSimulation
    cell.data.qfrc_applied[:] = PRESS       # MuJoCo keeps an applied force until it is changed
    mj_step, model, data = cell._mj.mj_step, cell.model, cell.data
    return lambda: mj_step(model, data)


def raw_rate(task: Task, steps: int, engine: str) -> float:
    """Raw steps per second of the pressed world in ``engine``."""
    with open_cell(task.nominal_geometry(), task.mu, engine=engine) as cell:
        _pressed(cell, task)
        step = _raw_steps(cell, engine)
        t0 = time.perf_counter()
        for _ in range(steps):
            step()
        dt = time.perf_counter() - t0
        assert cell.contact_points().normal.sum() > 0.0, "the peg left the block while stepping"
    return steps / dt


def controlled_rate(task: Task, steps: int, engine: str) -> float:
    """Steps per second of the pressed world through :meth:`Cell.step` (the damping controller
    pressing down, in the workspace box of generation), nothing sampled."""
    with open_cell(task.nominal_geometry(), task.mu, engine=engine) as cell:
        _pressed(cell, task)
        low, high = inner_box(task)
        t0 = time.perf_counter()
        for _ in range(steps):
            cell.step(PRESS_COMMAND, low, high)
        dt = time.perf_counter() - t0
        assert cell.contact_points().normal.sum() > 0.0, "the peg left the block while stepping"
    return steps / dt


def simulated_steps(ds) -> int:
    return sum(int(round(s[2] / TIME_STEP)) for m in ds.meta["episodes_meta"] for s in m["script"]["segments"])


def timed_generation(episodes: int, workers: int, seed: int, engine: str) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        ds = generate(Path(tmp) / "ds", episodes, seed, workers=workers, progress=False,
                      conditions=Conditions(engine=engine))
        dt = time.perf_counter() - t0
        steps = simulated_steps(ds)
        return {"workers": workers, "seconds": dt, "simulated_steps": steps, "samples": len(ds.frame),
                "steps_per_s": steps / dt, "samples_per_s": len(ds.frame) / dt, "content_hash": ds.content_hash}


GOALS = {"generation_over_raw": 0.6, "two_over_one_worker": 1.8}


def measure(task: Task, engine: str, episodes: int, raw_steps: int, seed: int) -> dict:
    """One engine's raw rate, generation with 1 and 2 workers, and their ratios."""
    # the machine is shared and noisy: raw and controlled stepping are timed before, between and after the
    # generations, and the ratio uses the fastest of the three (the conservative choice); the
    # one-worker generation runs twice, around the two-worker one, and its faster run counts
    # (another job's burst otherwise lands on the ratio: 0.40 and 0.36 in two runs of one
    # revision three minutes apart, measured)
    raws, controlled = [raw_rate(task, raw_steps, engine)], [controlled_rate(task, raw_steps, engine)]
    ones = [timed_generation(episodes, 1, seed, engine)]
    raws.append(raw_rate(task, raw_steps, engine))
    controlled.append(controlled_rate(task, raw_steps, engine))
    two = timed_generation(episodes, 2, seed, engine)
    raws.append(raw_rate(task, raw_steps, engine))
    controlled.append(controlled_rate(task, raw_steps, engine))
    ones.append(timed_generation(episodes, 1, seed, engine))
    raw = max(raws)
    one = max(ones, key=lambda g: g["steps_per_s"])
    r = {"raw_steps_per_s_in_contact": raw, "raw_runs_steps_per_s": raws,
         "controlled_steps_per_s_in_contact": max(controlled), "controlled_runs_steps_per_s": controlled,
         "controlled_over_raw": max(controlled) / raw,
         "generation_over_controlled": one["steps_per_s"] / max(controlled),
         "generation_1_worker": one, "generation_1_worker_runs_steps_per_s": [g["steps_per_s"] for g in ones],
         "generation_2_workers": two,
         "generation_over_raw": one["steps_per_s"] / raw,
         "two_over_one_worker": two["steps_per_s"] / one["steps_per_s"],
         "same_content_hash": one["content_hash"] == two["content_hash"] == ones[0]["content_hash"]}
    print(f"[{engine}] raw step in contact:        {raw:10.0f} steps/s (fastest of {', '.join(f'{r:.0f}' for r in raws)})")
    print(f"[{engine}] through the controller:     {max(controlled):10.0f} steps/s ({r['controlled_over_raw']:.2f} of raw)")
    for g in (one, two):
        print(f"[{engine}] generation, {g['workers']} worker(s):   {g['steps_per_s']:10.0f} simulated steps/s, "
              f"{g['samples_per_s']:8.0f} labelled samples/s ({episodes} episodes, {g['seconds']:.1f} s)")
    print(f"[{engine}] generation / raw (1 worker): {r['generation_over_raw']:10.2f}   (goal >= {GOALS['generation_over_raw']})")
    print(f"[{engine}] 2 workers / 1 worker:        {r['two_over_one_worker']:10.2f}   (goal >= {GOALS['two_over_one_worker']})")
    print(f"[{engine}] same content_hash with 1 and 2 workers: {r['same_content_hash']}")
    return r


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--raw-steps", type=int, default=50_000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--engines", default=",".join(installed_engines()),
                    help="comma-separated engines (default: every installed one)")
    ap.add_argument("--out", default=str(Path(__file__).parent / "results" / "datasets_speed.json"))
    args = ap.parse_args()
    engines = [e for e in args.engines.split(",") if e]
    task = Task.paper()
    task.states  # noqa: B018 - the catalogue is computed (or read from its cache) before timing
    with Benchmark(args.out, invocation(ap, args)) as bench:
        by_engine = {e: measure(task, e, args.episodes, args.raw_steps, args.seed) for e in engines}
        bench.result = result = {"engines": by_engine, "goals": GOALS}
        if len(engines) > 1:
            base = by_engine[engines[0]]
            result["relative_to_" + engines[0]] = {
                e: {"raw": r["raw_steps_per_s_in_contact"] / base["raw_steps_per_s_in_contact"],
                    "generation_1_worker": r["generation_1_worker"]["steps_per_s"] / base["generation_1_worker"]["steps_per_s"]}
                for e, r in by_engine.items() if e != engines[0]}
            for e, rel in result["relative_to_" + engines[0]].items():
                print(f"{e} / {engines[0]}: raw {rel['raw']:.2f}x, generation (1 worker) {rel['generation_1_worker']:.2f}x")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
