"""The tare under a sensor offset: the plain analytic classifier against analytic+tare.

    python benchmarks/tare_bias.py [--episodes 200] [--seed 11] [--offset 6]

On one scripted dataset of the paper's task (``--episodes``, ``--seed``), every test episode is
given a constant sensor offset drawn uniformly within ``--offset`` times the sensor box per
component (a drifting F/T sensor), and both classifiers, fitted on the clean training split, are
scored on the clean and the offset test split: soundness (the true state among the candidates)
and accuracy. ``analytic+tare`` is also run with the task's own box instead of the doubled one
(``TaredClassifier(AnalyticClassifier(task))``), to show why the matched region is needed.
Intervals: a bootstrap over test episodes (2000 draws). Writes
``benchmarks/results/tare_bias.json``.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

from contactbench.analytic import AnalyticClassifier
from contactbench.analytic.tare import TaredClassifier
from contactbench.benchmarking import Benchmark, invocation
from contactbench.datasets import generate
from contactbench.evaluation.intervals import difference, estimate
from contactbench.evaluation.statistics import episode_sums, ratio_bootstrap

RESULTS = Path(__file__).resolve().parents[1] / "benchmarks" / "results" / "tare_bias.json"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--episodes", type=int, default=200)
    ap.add_argument("--seed", type=int, default=11)
    ap.add_argument("--offset", type=float, default=6.0, help="the offset's bound, in sensor boxes")
    ap.add_argument("--out", default=str(RESULTS))
    args = ap.parse_args()
    with Benchmark(args.out, invocation(ap, args)) as bench:
        bench.result = measure(args)
    for name, v in bench.result["methods"].items():
        print(f"{name:<26} " + "  ".join(f"{split} sound {v[split]['soundness']['value']:.4f} acc "
                                         f"{v[split]['accuracy']['value']:.4f}" for split in ("clean", "offset")))


def measure(args: argparse.Namespace) -> dict:
    """Both classifiers' soundness and accuracy on the clean and the offset test split."""
    with tempfile.TemporaryDirectory() as tmp:
        ds = generate(Path(tmp) / "ds", args.episodes, args.seed, workers=2, progress=False)
        task = ds.task
        X, y, e = ds.X("train", trainable=True), ds.y("train", trainable=True), ds.episode("train", trainable=True)
        Xt, yt, et = ds.X("test", trainable=True), ds.y("test", trainable=True), ds.episode("test", trainable=True)
    b = task.bounds
    box = np.array([b.sensor_force, b.sensor_force, b.sensor_torque])
    rng = np.random.default_rng(args.seed)
    offsets = {k: rng.uniform(-1, 1, 3) * box * args.offset for k in np.unique(et)}
    biased = Xt.copy()
    biased[:, 3:6] += np.array([offsets[k] for k in et])
    models = {"analytic": (AnalyticClassifier(task).fit(X, y), False),
              "analytic+tare": (TaredClassifier(task=task).fit(X, y, episode=e), True),
              "analytic+tare (own box)": (TaredClassifier(AnalyticClassifier(task)).fit(X, y, episode=e), True)}
    eps = np.unique(et)
    scores: dict = {}
    for split, Z in (("clean", Xt), ("offset", biased)):
        sound, right = {}, {}
        for name, (m, tared) in models.items():
            kw = {"episode": et} if tared else {}
            cand = m.candidates(Z, **kw)
            idx = {s: i for i, s in enumerate(m.classes_)}
            sound[name] = [episode_sums(cand[np.arange(len(yt)), [idx[s] for s in yt]], et, episodes=eps)]
            right[name] = [episode_sums(m.predict(Z, **kw) == yt, et, episodes=eps)]
        for metric, sums in (("soundness", sound), ("accuracy", right)):
            stats = ratio_bootstrap(sums, n_boot=2000, reference="analytic")
            for name, v in stats["methods"].items():
                scores.setdefault(name, {}).setdefault(split, {})[metric] = {
                    **estimate(v), **({"to_analytic": difference(v)} if "diff" in v else {})}
    return {"test_rows": int(len(yt)), "test_episodes": int(len(eps)), "offset_boxes": args.offset,
            "sensor_box": box.tolist(), "methods": scores}


if __name__ == "__main__":
    main()
