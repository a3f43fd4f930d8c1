"""Speed, memory and tightness of the analytic classifier against a simple conservative reference.

    python benchmarks/analytic_speed.py [--samples 100000] [--reference 600] [--out FILE.json]

Samples come from the tests' independent ground truth (``contactbench.testing``): deviated
geometries inside the bounds, exact contacts, forces in the friction cones, robot and sensor
errors. The reference is deliberately simple and conservative: a disk bound on each peg
point's swept region for the configuration test, and one ``scipy.optimize.linprog``
feasibility test of box ∩ cone per (sample, configuration-compatible state), on the same
cone generators. It prints sample·state tests per second over the whole catalogue (the
compiled tests of ``contactbench/analytic/kernel.py`` where numba is installed, and the numpy
reference path on the same samples), the single-sample latency (compiled, and the numpy
reference), the same for the chamfered task (112 states), the first call's cost in a fresh
process (compiling, and from numba's cache), the paper's figures for comparison, the mean
candidate-set size and unique rate of both (and of the classifier's variants on the same
samples), and the peak memory; on one thread (:mod:`contactbench.benchmarking`).

Goals (issue 28): one sample ≤ 50 µs median (paper) and ≤ 100 µs (chamfered), batches ≥ 10 M
sample·state tests/s, ≥ 5,000× the LP reference. The absolute goals hold where the reference
runs at ≥ 2,000 tests/s; on a slower machine they are scaled by the reference's rate
(``goals``, beside ``reference_tests_per_s``).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.optimize import linprog

from contactbench import Task
from contactbench.analytic import AnalyticClassifier, ForceDomains, kernel
from contactbench.benchmarking import Benchmark, invocation
from contactbench.geometry import point_segment_distance, rotate
from contactbench.testing import samples

PAPER_US = {"configuration": (70, 400), "force": (50, 300)}  # per state, 1995 workstation
GOALS = {"candidates_tests_per_s": 10_000_000, "speedup_vs_reference": 5000, "single_sample_latency_us_median": 50,
         "chamfered_single_sample_latency_us_median": 100}
GOAL_REFERENCE_RATE = 2000    # tests/s of the LP reference at which the absolute goals hold


def scaled_goals(reference_rate: float) -> dict:
    """The goals on this machine: the absolute ones scaled by the LP reference's rate where it
    is below :data:`GOAL_REFERENCE_RATE` (a slower machine: lower rates, longer latencies)."""
    f = min(1.0, reference_rate / GOAL_REFERENCE_RATE)
    return {k: (v if k == "speedup_vs_reference" else v / f if k.endswith("_us_median") else v * f)
            for k, v in GOALS.items()}


def _single(clf, X, n: int = 1000) -> float:
    """The median time [µs] of one sample's candidates, over the first ``n`` samples."""
    for r in range(min(n, 20)):
        clf.candidates(X[r:r + 1])
    times = []
    for r in range(min(n, len(X))):
        t0 = time.perf_counter()
        clf.candidates(X[r:r + 1])
        times.append(time.perf_counter() - t0)
    return 1e6 * float(np.median(times))


def chamfered(n_samples: int) -> dict:
    """The larger catalogue: batch rates (compiled and numpy) and one sample's latency."""
    task = Task.load("chamfered")
    X, _, _ = samples(task, 24, 120, seed=13)
    X = X[task.workspace.contains(X[:, :3])]
    X = np.tile(X, (int(np.ceil(n_samples / len(X))), 1))[:n_samples]
    clf = AnalyticClassifier(task).fit(X[:10], None)
    clf.candidates(X[:10])
    t0 = time.perf_counter()
    clf.candidates(X)
    t = time.perf_counter() - t0
    n_numpy = min(len(X), 5000)
    t0 = time.perf_counter()
    clf.candidates(X[:n_numpy], compiled=False)
    t_numpy = time.perf_counter() - t0
    S = len(task.states)
    return {"states": S, "samples": len(X), "candidates_tests_per_s": round(len(X) * S / t),
            "candidates_tests_per_s_numpy": round(n_numpy * S / t_numpy),
            "single_sample_latency_us_median": round(_single(clf, X), 1)}


def reference_candidates(task: Task, X: np.ndarray) -> np.ndarray:
    """Disk-bound DC and an LP per (sample, state) on the same cone generators."""
    b = task.bounds
    R = 2 * b.shape + b.block_position + b.grasp_position + b.robot_position
    g, ga = task.grasp[:2], task.grasp[2]
    peg, bv = task.peg.vertices, task.block.vertices
    nominal = g + rotate(ga, peg)
    rho = (np.linalg.norm(g) + np.linalg.norm(peg, axis=1)) * b.robot_angle + np.linalg.norm(peg, axis=1) * b.grasp_angle
    p, phi = X[:, :2], X[:, 2]
    ok = {}
    for c in task.contacts:
        if c.kind == 1:
            pt = p + rotate(phi, nominal[c.vertex_index])
            d = point_segment_distance(pt, bv[c.edge_index], bv[(c.edge_index + 1) % len(bv)])
            ok[c.name] = d <= R + rho[c.vertex_index]
        else:
            i, j = c.edge_index, (c.edge_index + 1) % len(peg)
            d = point_segment_distance(bv[c.vertex_index], p + rotate(phi, nominal[i]), p + rotate(phi, nominal[j]))
            ok[c.name] = d <= R + max(rho[i], rho[j])
    fd = ForceDomains(task)
    gens = fd.generators(X)
    w = X[:, 3:6] / np.array([1, 1, fd.length])
    out = np.zeros((len(X), len(task.states)), dtype=bool)
    inside = task.workspace.contains(X[:, :3])
    for j, s in enumerate(task.states):
        conf = inside.copy()
        for c in s.contacts:
            conf &= ok[c]
        for r in np.flatnonzero(conf):
            if not s.contacts:
                out[r, j] = np.all(np.abs(w[r]) <= fd.box)
                continue
            G = fd.state_generators(gens, s.contacts)[r]
            res = linprog(np.zeros(len(G)), A_ub=np.vstack([G.T, -G.T]),
                          b_ub=np.concatenate([w[r] + fd.box, fd.box - w[r]]),
                          bounds=[(0, None)] * len(G), method="highs")
            out[r, j] = res.status == 0
    return out


COLD = """
import time, numpy as np
from contactbench import Task
from contactbench.analytic import AnalyticClassifier
from contactbench.testing import samples
task = Task.paper()
X, _, _ = samples(task, 2, 40, seed=5)
clf = AnalyticClassifier(task).fit(X[:5], None)
clf._model()
x = X[np.argmax(clf.config_compatible(X).sum(1))][None]      # a sample with contact states to test
t0 = time.perf_counter()
clf.candidates(x)
print(time.perf_counter() - t0)
"""


def cold_start() -> dict:
    """The first one-sample call of a fresh process [s]: compiling the kernel (an empty numba
    cache) and loading it from the cache a first run left."""
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        first, second = (float(subprocess.run([sys.executable, "-c", COLD], env=env, capture_output=True, text=True,
                                              check=True).stdout.split()[-1]) for _ in range(2))
    return {"compiling": round(first, 3), "from_cache": round(second, 4)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--samples", type=int, default=100_000)
    ap.add_argument("--reference", type=int, default=600, help="samples for the slow reference")
    ap.add_argument("--out", default=str(Path(__file__).with_name("results") / "analytic_speed.json"))
    args = ap.parse_args()
    with Benchmark(args.out, invocation(ap, args)) as bench:
        bench.result = measure(args)
    for k, v in bench.result.items():
        print(f"{k:>34}: {v}")


def measure(args: argparse.Namespace) -> dict:
    """Every rate and latency of the module docstring, in one run."""
    task = Task.paper()
    S = len(task.states)
    t0 = time.perf_counter()
    X, _, _ = samples(task, max(4, args.samples // 380), 400, seed=11)
    X = X[task.workspace.contains(X[:, :3])]
    reps = int(np.ceil(args.samples / len(X)))
    X = np.tile(X, (reps, 1))[: args.samples]
    gen_s = time.perf_counter() - t0
    clf = AnalyticClassifier(task).fit(X[:10], None)
    clf.candidates(X[:10])  # build the models outside the timings

    t0 = time.perf_counter()
    cand = clf.candidates(X)
    t_cand = time.perf_counter() - t0
    n_numpy = min(len(X), 20_000)
    t0 = time.perf_counter()
    cand_numpy = clf.candidates(X[:n_numpy], compiled=False)
    t_numpy = time.perf_counter() - t0
    t0 = time.perf_counter()
    clf.config_compatible(X)
    t_conf = time.perf_counter() - t0
    n_force = min(len(X), 20_000)
    t0 = time.perf_counter()
    clf.force_compatible(X[:n_force])
    t_force = time.perf_counter() - t0

    single = _single(clf, X, 200)
    # the same samples through the numpy reference of the one-sample tests
    single_numpy = []
    for r in range(200):
        t0 = time.perf_counter()
        clf.candidates(X[r:r + 1], compiled=False)
        single_numpy.append(time.perf_counter() - t0)

    n_ref = min(args.reference, len(X))
    t0 = time.perf_counter()
    ref = reference_candidates(task, X[:n_ref])
    t_ref = time.perf_counter() - t0
    ours = cand[:n_ref]

    result = {
        "samples": len(X), "states": S, "sample_generation_s": round(gen_s, 2),
        "candidates_tests_per_s": round(len(X) * S / t_cand),
        "candidates_tests_per_s_numpy": round(n_numpy * S / t_numpy),
        "compiled_equals_numpy": bool(np.array_equal(cand[:n_numpy], cand_numpy)),
        "config_tests_per_s": round(len(X) * S / t_conf),
        "force_all_pairs_tests_per_s": round(n_force * S / t_force),
        "single_sample_latency_us_median": round(single, 1),
        "single_sample_compiled": kernel.AVAILABLE,
        "single_sample_latency_us_median_numpy": round(1e6 * float(np.median(single_numpy)), 1),
        "single_sample_numpy_over_default": round(float(np.median(single_numpy)) * 1e6 / single, 2),
        "chamfered": chamfered(min(len(X), 20_000)),
        "cold_start_s": cold_start() if kernel.AVAILABLE else None,
        "reference_tests_per_s": round(n_ref * S / t_ref),
        "speedup_vs_reference": round((len(X) / t_cand) / (n_ref / t_ref), 1),
        "paper_us_per_state": PAPER_US,
        "mean_candidates": round(float(ours.sum(1).mean()), 3),
        "unique_rate": round(float((ours.sum(1) == 1).mean()), 4),
        "reference_mean_candidates": round(float(ref.sum(1).mean()), 3),
        "reference_unique_rate": round(float((ref.sum(1) == 1).mean()), 4),
        "ours_subset_of_reference": bool(np.all(ours <= ref)),
    }
    result["goals"] = {k: round(v, 1) for k, v in scaled_goals(result["reference_tests_per_s"]).items()}
    measured = {**result, "chamfered_single_sample_latency_us_median":
                result["chamfered"]["single_sample_latency_us_median"]}
    result["goals_met"] = {k: bool(measured[k] <= v if k.endswith("_us_median") else measured[k] >= v)
                           for k, v in result["goals"].items()}
    # the variants on the same samples: where the model allows, a variant is tighter
    variants = {"configuration only": dict(force=False), "contact=paper": dict(contact="paper"),
                "block=rigid (samples drawn per-vertex)": dict(block="rigid")}
    result["mean_candidates_by_variant"] = {"default": result["mean_candidates"]}
    for name, kw in variants.items():
        c = AnalyticClassifier(task, **kw).candidates(X[:n_ref])
        result["mean_candidates_by_variant"][name] = round(float(c.sum(1).mean()), 3)
    return result


if __name__ == "__main__":
    main()
