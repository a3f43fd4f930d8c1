"""A long soundness sweep of the analytic classifier: misses per state on both built-in tasks.

    python benchmarks/analytic_soundness.py [--geometries 60] [--per-geometry 300] [--seed 0]
                                            [--tasks paper,chamfered] [--out FILE.json]

The test suite's checks, at a larger scale and on every task shipped. For each task, from the
tests' independent ground truth (``contactbench.testing``):

* random deviations inside the bounds and deviations on the rim of every bound, with the
  block's vertices moving each on their own (classified with ``block="per-vertex"``) and
  with one rigid block motion (``block="rigid"``), each with both ``contact`` options;
* the closed-form worst cases of every state (configuration and force, single and
  multi-contact) with the default classifier;
* the mutation sweep: each of the nine bounds shrunk by 5 % in the classifier, the data still
  at the full bounds — the worst cases must then miss.

A miss is a sample whose true state is not among the candidates; the requirement is zero.
Prints the counts, the time and the peak memory, and writes them to JSON.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from contactbench import Task
from contactbench.analytic import AnalyticClassifier, ConfigurationDomains
from contactbench.benchmarking import Benchmark, invocation
from contactbench.testing import (CONFIG_BOUNDS, FORCE_BOUNDS, catalogued, config_worst_cases, force_worst_cases,
                                  multi_config_worst_cases, multi_force_worst_cases, samples, shrunk)


def _misses(task: Task, cand: np.ndarray, y: np.ndarray) -> dict:
    missed = ~cand[np.arange(len(y)), y]
    per_state = {task.state_order[j]: int(n) for j, n in zip(*np.unique(y[missed], return_counts=True))}
    return {"samples": int(len(y)), "states": int(len(set(y.tolist()))), "misses": int(missed.sum()),
            "misses_per_state": per_state}


def sweep(task: Task, geometries: int, per_geometry: int, seed: int) -> dict:
    out: dict = {"random": {}, "worst_cases": {}, "mutation": {}}
    for block in ("per-vertex", "rigid"):
        for rim in (False, True):
            X, sets, _ = samples(task, geometries, per_geometry, seed + 2 * rim + 4 * (block == "rigid"),
                                 rim=rim, block=block)
            X, y = catalogued(task, X, sets)
            for contact in ("conditioned", "paper"):
                cand = AnalyticClassifier(task, contact=contact, block=block).candidates(X)
                out["random"][f"{block}, {'rim' if rim else 'inside'}, {contact}"] = _misses(task, cand, y)
    # configuration worst cases of single contacts: per contact; of multi-contact states: per state
    Xc, cnames = config_worst_cases(task)
    ccols = np.array([[c.name for c in task.contacts].index(n) for n in cnames])
    Xm, mnames = multi_config_worst_cases(task)
    mcols = np.array([task.state_order.index(n) for n in mnames])
    Xf, fnames = force_worst_cases(task)
    Xmf, mfnames = multi_force_worst_cases(task)
    Xforce = np.concatenate([Xf, Xmf])
    fcols = np.array([task.state_order.index(n) for n in fnames + mfnames])

    def config_misses(t: Task) -> tuple[int, int]:
        single = ~ConfigurationDomains(t).contains(Xc)[np.arange(len(Xc)), ccols]
        multi = ~AnalyticClassifier(t).config_compatible(Xm)[np.arange(len(Xm)), mcols]
        return int(single.sum()), int(multi.sum())

    def force_misses(t: Task) -> tuple[int, int]:
        ok = AnalyticClassifier(t).candidates(Xforce)[np.arange(len(Xforce)), fcols]
        return int((~ok[:len(Xf)]).sum()), int((~ok[len(Xf):]).sum())

    out["worst_cases"] = {
        "configuration": {"single_contact_cases": len(Xc), "multi_contact_cases": len(Xm),
                          "misses": config_misses(task)},
        "force": {"single_contact_cases": len(Xf), "multi_contact_cases": len(Xmf), "misses": force_misses(task)},
    }
    for bound in sorted(set(CONFIG_BOUNDS) | set(FORCE_BOUNDS)):
        t = shrunk(task, bound)
        row = {}
        if bound in CONFIG_BOUNDS:
            row["configuration (single, multi)"] = config_misses(t)
        if bound in FORCE_BOUNDS:
            row["force (single, multi)"] = force_misses(t)
        out["mutation"][bound] = row
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--geometries", type=int, default=60, help="deviated geometries per kind of draw")
    ap.add_argument("--per-geometry", type=int, default=300, help="samples drawn per geometry")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--tasks", default="paper,chamfered")
    ap.add_argument("--out", default=str(Path(__file__).with_name("results") / "analytic_soundness.json"))
    args = ap.parse_args()
    with Benchmark(args.out, invocation(ap, args)) as bench:
        bench.result["tasks"] = {name: bench.part(name, lambda: _timed_sweep(name, args)) for name in args.tasks.split(",")}
        tasks = bench.result["tasks"]
        bench.result["sound"] = (all(r["misses"] == 0 for res in tasks.values() for r in res["random"].values())
                                 and all(sum(r["misses"]) == 0 for res in tasks.values() for r in res["worst_cases"].values()))
    print(f"sound: {bench.result['sound']}; wrote {args.out}")


def _timed_sweep(name: str, args: argparse.Namespace) -> dict:
    task = Task.load(name)
    task.states  # noqa: B018 - the catalogue, outside the sweep's own time
    t = time.perf_counter()
    res = sweep(task, args.geometries, args.per_geometry, args.seed)
    res["seconds"] = round(time.perf_counter() - t, 1)
    print(f"{name}: {res['seconds']} s")
    for key, r in res["random"].items():
        print(f"  {key:<34} {r['samples']:>7} samples, {r['states']:>3} states, misses {r['misses']}")
    for key, r in res["worst_cases"].items():
        print(f"  worst cases, {key:<21} {r['single_contact_cases']:>7} single + {r['multi_contact_cases']} "
              f"multi-contact, misses (single, multi) {r['misses']}")
    for bound, row in res["mutation"].items():
        print(f"  {bound} shrunk by 5 %: " + "; ".join(f"{k} misses {v}" for k, v in row.items()))
    return res


if __name__ == "__main__":
    main()
