"""Coverage of a 200-episode dataset: samples per state, transitions, `other` share, and the
agreement of its labels with the analytic classifier at the paper's bounds.

    python benchmarks/dataset_coverage.py [--episodes 200] [--seed 0] [--workers 2] [--deviations rigid]

Issue 4's bar: every E1–E6 state, the jam E5 and the seated goal above 100 samples; `other`
under 1 % of contact samples. Writes ``benchmarks/results/dataset_coverage[-DEVIATIONS].json``.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from contactbench.analytic import AnalyticClassifier
from contactbench.benchmarking import Benchmark, invocation
from contactbench.datasets import generate
from contactbench.evaluation.metrics import candidate_summary, label_columns

RESULTS = Path(__file__).parent / "results"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--episodes", type=int, default=200)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--deviations", default="rigid")
    ap.add_argument("--out", help="the result file (default: results/dataset_coverage[-DEVIATIONS].json)")
    args = ap.parse_args()
    suffix = "" if args.deviations == "rigid" else f"-{args.deviations}"
    with Benchmark(args.out or RESULTS / f"dataset_coverage{suffix}.json", invocation(ap, args)) as bench:
        bench.result = coverage(args)
    print(f"wrote {bench.out}")


def coverage(args: argparse.Namespace) -> dict:
    """What one dataset holds, and its labels against the analytic candidates."""
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        ds = generate(Path(tmp) / "ds", args.episodes, args.seed, workers=args.workers,
                      deviations=args.deviations, progress=False)
        seconds = time.perf_counter() - t0
    task = ds.task
    counts = ds.meta["counts"]
    goal = next(s.name for s in task.states if s.contacts == task.goal)
    required = ["E1", "E2", "E3", "E4", "E5", "E6", goal]
    y = ds.y()
    keep = np.isin(y, task.state_order)
    clf = AnalyticClassifier(task)
    cand = clf.candidates(ds.X()[keep])
    summary = candidate_summary(cand, y[keep], clf.states)
    hit = cand[np.arange(keep.sum()), label_columns(y[keep], clf.states)]
    misses = {}
    for s in y[keep][~hit]:
        misses[s] = misses.get(s, 0) + 1
    result = {
        "episodes": args.episodes, "samples": int(len(y)), "seconds": seconds, "content_hash": ds.content_hash,
        "required_states": {s: int(counts["per_state"].get(s, 0)) for s in required},
        "all_required_above_100": all(counts["per_state"].get(s, 0) > 100 for s in required),
        "other_share_of_contact_samples": counts["other_share_of_contact_samples"],
        "analytic_at_paper_bounds": {**summary, "misses": misses},
        "per_state": counts["per_state"],
        "transitions": counts["transitions"],
    }
    print(f"{args.episodes} episodes, {len(y)} samples in {seconds:.1f} s ({args.workers} workers)")
    for s in required:
        print(f"  {s:<24} {result['required_states'][s]:>6}")
    print(f"every required state above 100 samples: {result['all_required_above_100']}")
    print(f"other: {100 * result['other_share_of_contact_samples']:.2f} % of contact samples (goal < 1 %)")
    print(f"labels among the analytic candidates (paper bounds): {100 * summary['soundness']:.3f} % "
          f"(misses {misses}); mean candidates {summary['mean_candidates']:.2f}, "
          f"unique {100 * summary['unique_rate']:.1f} %")
    return result


if __name__ == "__main__":
    main()
