"""Per-sample latency of the online (streaming) interface, ``stream(model).update(x)``.

    python benchmarks/streaming_latency.py [--episodes 40] [--seed 0]

Fits each method on a generated dataset (the demo's sizes), then feeds the test episodes
one sample at a time and reports the median and 95th percentile of ``update`` [µs], beside
the batched cost per sample, on this machine. Writes ``benchmarks/results/streaming_latency.json``.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from contactbench.benchmarking import Benchmark, invocation
from contactbench.datasets import generate
from contactbench.evaluation.demo import SETTINGS
from contactbench.evaluation.methods import method
from contactbench.evaluation.scoring import scored_rows
from contactbench.learned.streaming import stream

RESULTS = Path(__file__).parent / "results" / "streaming_latency.json"
NAMES = ("analytic", "analytic+graph", "analytic+hmm", "svm", "hgb", "mlp", "gru", "hybrid-mlp", "hybrid-gru")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--episodes", type=int, default=40)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--samples", type=int, default=400, help="streamed samples per method")
    ap.add_argument("--out", default=str(RESULTS))
    args = ap.parse_args()
    with Benchmark(args.out, invocation(ap, args)) as bench:
        bench.result = measure(args)
    print(f"wrote {args.out}")


def measure(args: argparse.Namespace) -> dict:
    """Each method's streamed and batched cost per sample."""
    with tempfile.TemporaryDirectory() as tmp:
        ds = generate(Path(tmp) / "ds", args.episodes, args.seed, workers=2, progress=False)
    task = ds.task
    train, test = scored_rows(ds.rows("train"), task), scored_rows(ds.rows("test"), task)
    out = {"methods": {}}
    for name in NAMES:
        m = method(name)
        model = m.build(task, SETTINGS)
        kw = {"episode": train.episode} if m.history else {}
        model.fit(train.X, train.y, **kw)
        n = min(args.samples, len(test))
        s = stream(model)
        times = []
        episode = test.episode[0]
        for i in range(n):
            if test.episode[i] != episode:
                s.reset()
                episode = test.episode[i]
            t0 = time.perf_counter()
            s.update(test.X[i])
            times.append(time.perf_counter() - t0)
        kwb = {"episode": test.episode} if m.history else {}
        t0 = time.perf_counter()
        model.predict_proba(test.X, **kwb)
        batched = (time.perf_counter() - t0) / len(test) * 1e6
        t = np.array(times) * 1e6
        out["methods"][name] = {"median_us": float(np.median(t)), "p95_us": float(np.percentile(t, 95)),
                                "batched_us_per_sample": batched, "streamed_samples": n}
        print(f"{name:<16} update: median {np.median(t):9.1f} µs, p95 {np.percentile(t, 95):9.1f} µs; "
              f"batched {batched:8.1f} µs/sample")
    return out


if __name__ == "__main__":
    main()
