"""The particle filter (analytic+particles): streaming cost, state accuracy, calibration.

    python benchmarks/particle_filter.py [--episodes 80] [--seed 0]

On a generated dataset (the demo's size and seed by default) it fits the filter on the train
split and streams the test episodes at 100, 250, 500, 1,000 (the registry's) and 2,000
particles: the median, 95th and 99th percentile of ``update`` [ms per sample], whether that
keeps up with a 1 kHz sensor (p99 ≤ 1 ms and 1,000 samples/s), and, from the same streams, the
accuracy and hard-ambiguity accuracy (rows in contact with more than one analytic candidate)
with paired 95 % intervals over the test episodes against 1,000 particles (a demo's few
episodes: wide); the registry's ``analytic``, ``analytic+bayes`` and ``analytic+particles`` beside;
and the calibration by-product — the error of the relative peg–block placement at each test
episode's last sample, against the prior's (what contact can observe; the deviations one by
one are not identifiable). Peak resident memory of the process. On this machine; writes
``benchmarks/results/particle_filter.json``.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from contactbench.analytic import AnalyticClassifier
from contactbench.analytic.particles import ParticleFilter
from contactbench.benchmarking import Benchmark, invocation
from contactbench.evaluation.scoring import scored_rows
from contactbench.evaluation.statistics import paired_bootstrap
from contactbench.evaluation.methods import Settings, method
from contactbench.datasets import generate
from contactbench.geometry import rotate

RESULTS = Path(__file__).resolve().parent / "results" / "particle_filter.json"
COUNTS = (100, 250, 500, 1000, 2000)
DEFAULT = 1000          # the registry's analytic+particles


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--episodes", type=int, default=80)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=str(RESULTS))
    args = ap.parse_args()
    with Benchmark(args.out, invocation(ap, args)) as bench:
        bench.result = measure(args)
    print(f"wrote {args.out}")


def measure(args: argparse.Namespace) -> dict:
    """The filter's cost and accuracy by particle count, the history methods' accuracy, its calibration."""
    with tempfile.TemporaryDirectory() as tmp:
        ds = generate(Path(tmp) / "ds", args.episodes, args.seed, workers=2, progress=False)
    task = ds.task
    train, test = scored_rows(ds.rows("train"), task), scored_rows(ds.rows("test"), task)
    hard = (AnalyticClassifier(task).fit(train.X, train.y).candidates(test.X).sum(axis=1) > 1) & (test.y != "E0")
    out = {"test_rows": int(len(test)), "hard_rows": int(hard.sum()), "speed": {}, "by_particles": {}, "accuracy": {}}
    right = {}
    for n in COUNTS:
        pf = ParticleFilter(task, n_particles=n).fit(train.X, train.y, episode=train.episode)
        s, times, pred = pf.stream(), [], []
        for i, x in enumerate(test.X):
            if i and test.episode[i] != test.episode[i - 1]:
                s.reset()
            t0 = time.perf_counter()
            state, _ = s.update(x)
            times.append(time.perf_counter() - t0)
            pred.append(state)
        right[str(n)] = np.asarray(pred, dtype=object) == test.y
        p99 = float(np.quantile(times, 0.99) * 1e3)
        out["speed"][str(n)] = {"median_ms": float(np.median(times) * 1e3), "p95_ms": float(np.quantile(times, 0.95) * 1e3),
                                "p99_ms": p99, "keeps_up_with_1khz": bool(p99 <= 1.0 and np.sum(times) <= len(times) / 1e3)}
        print(f"{n} particles: {out['speed'][str(n)]}", flush=True)
    # the accuracy at each count, from the same streams, with paired intervals over test episodes
    # against the default count (a few test episodes: a demo's intervals, wide)
    for metric, rows in (("accuracy", np.ones(len(test), bool)), ("hard_ambiguity_accuracy", hard)):
        boot = paired_bootstrap({k: v[rows] for k, v in right.items()}, [test.episode[rows]], reference=str(DEFAULT),
                                n_boot=2000, seed=0)
        for k, e in boot["methods"].items():
            out["by_particles"].setdefault(k, {})[metric] = {
                key: e.get(key) for key in ("value", "lo", "hi", "diff", "diff_lo", "diff_hi", "significant")}
    out["test_episodes"] = int(len(np.unique(test.episode)))
    for k, v in out["by_particles"].items():
        a, h = v["accuracy"], v["hard_ambiguity_accuracy"]
        print(f"{k:>5} particles: accuracy {a['value']:.3f} [{a['lo']:.3f}, {a['hi']:.3f}], hard-ambiguity "
              f"{h['value']:.3f} [{h['lo']:.3f}, {h['hi']:.3f}]"
              + (f"; against {DEFAULT}: {a['diff']:+.3f} [{a['diff_lo']:+.3f}, {a['diff_hi']:+.3f}]" if k != str(DEFAULT)
                 else ""), flush=True)
    for name in ("analytic", "analytic+bayes", "analytic+particles"):
        m = method(name)
        model = m.build(task, Settings())
        model.fit(train.X, train.y, **({"episode": train.episode} if m.history else {}))
        pred = model.predict(test.X, **({"episode": test.episode} if m.history else {}))
        ok = pred == test.y
        out["accuracy"][name] = {"accuracy": float(ok.mean()), "hard_ambiguity_accuracy": float(ok[hard].mean()),
                                 "e5_recall": float(ok[test.y == "E5"].mean()) if (test.y == "E5").any() else None}
        print(name, out["accuracy"][name], flush=True)
    # calibration: the relative placement at each test episode's last sample, against the prior's
    pf = ParticleFilter(task, n_particles=1000).fit(train.X, train.y, episode=train.episode)
    meta = {m["episode"]: m for m in ds.meta["episodes_meta"]}
    errors, prior_errors, fit = [], [], {"estimate": [], "nominal": [], "recorded": []}
    index = {st: i for i, st in enumerate(task.state_order)}
    for ep in np.unique(test.episode):
        rows = test.episode == ep
        s = pf.stream()
        for x in test.X[rows]:
            s.update(x)
        # how well each geometry explains the episode's true contacts: the RMS residual [m] of the
        # labelled state's contacts, with the filter's final deviations, none, and the recorded ones
        contact = rows & (test.y != "E0")
        d = meta[int(ep)]["deviations"]
        B, N = np.array(d["block"]), task.block.vertices
        turn = np.arctan2(*(B[1] - B[0])[::-1]) - np.arctan2(*(N[1] - N[0])[::-1])
        recorded = np.r_[B.mean(axis=0) - N.mean(axis=0), turn, np.array(d["grasp"]) - task.grasp, d["robot"]]
        for key, dev in (("estimate", s.deviations), ("nominal", np.zeros(9)), ("recorded", recorded)):
            r2 = [pf.residual2(x, dev[None], np.array([index[y]]))[0] for x, y in zip(test.X[contact], test.y[contact])]
            if r2:
                fit[key].append(float(np.sqrt(np.mean(r2))))
        phi = test.X[rows][-1, 2]
        d = meta[int(ep)]["deviations"]
        shift = np.array(d["block"]).mean(axis=0) - task.block.vertices.mean(axis=0)
        g, r = np.array(d["grasp"]) - task.grasp, np.array(d["robot"])
        truth = rotate(phi - r[2], g[:2]) - r[:2] - shift
        errors.append(float(np.linalg.norm(s.relative_placement(phi) - truth)))
        p = pf.prior_particles(np.random.default_rng(int(ep)))
        prior = rotate(phi - p[:, 8], p[:, 3:5]) - p[:, 6:8] - p[:, 0:2]
        prior_errors.append(float(np.linalg.norm(prior.mean(axis=0) - truth)))
    out["calibration"] = {"episodes": len(errors), "relative_placement_error_mm": float(np.mean(errors) * 1e3),
                          "prior_error_mm": float(np.mean(prior_errors) * 1e3),
                          "contact_residual_rms_mm": {k: float(np.mean(v) * 1e3) for k, v in fit.items()},
                          "note": "relative placement: mean over test episodes of |estimate - truth| at the last "
                                  "sample, the prior's estimate being its mean (zero offset); contact residual: the "
                                  "RMS distance of the labelled state's contacts' vertices to their edges over an "
                                  "episode's contact rows, under the filter's final deviations, under none "
                                  "(nominal) and under the recorded ones (block as a rigid shift and turn)"}
    print(out["calibration"], flush=True)
    return out


if __name__ == "__main__":
    main()
