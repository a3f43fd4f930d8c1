"""Calibration from the log: how far the free/contact answer of the analytic classifier comes back
on a log whose sensor is noisier than the task's box, with and without ``classify --calibrate``.

    python benchmarks/log_calibration.py [--episodes 200] [--seed 11] [--samples 3,5,10]

A scripted dataset of the paper's task (``--episodes``, ``--seed``) is generated; its test split,
exported as a robot log, is given a real-sized sensor error (uniform noise of ±0.5 N per force
axis and ±10 mN·m, ten times the task's box, and an offset of 0.3 N on both force axes), and the
``analytic`` model trained on its clean training split classifies it: as it is, tared on each
trial's first 5 samples, and calibrated on each trial's first ``--samples``. Scored per row inside
the workspace: the free/contact agreement with the true state (E0 or not), the accuracy, and the
share of rows some state is consistent with; 95 % intervals over test episodes (2000 draws).
Writes ``benchmarks/results/log_calibration.json``.
"""

from __future__ import annotations

import argparse
import tempfile
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

from contactbench.benchmarking import Benchmark, invocation
from contactbench.cli.main import main as cli
from contactbench.datasets import generate
from contactbench.datasets.robotlog import export_log
from contactbench.evaluation.intervals import estimate
from contactbench.evaluation.statistics import episode_sums, ratio_bootstrap
from contactbench.serving.classify import classify_log

RESULTS = Path(__file__).resolve().parents[1] / "benchmarks" / "results" / "log_calibration.json"
NOISE = {"force": 0.5, "torque": 0.01, "offset": 0.3}


def noisy(log: pd.DataFrame, seed: int) -> pd.DataFrame:
    f = log.copy()
    rng = np.random.default_rng(seed)
    f[["fx", "fy"]] += rng.uniform(-NOISE["force"], NOISE["force"], (len(f), 2)) + NOISE["offset"]
    f["tau"] += rng.uniform(-NOISE["torque"], NOISE["torque"], len(f))
    return f


def scores(frame: pd.DataFrame, episode: np.ndarray) -> dict:
    inside = (frame["state"] != "outside").to_numpy()
    free_ok = ((frame["state"] == "E0") == (frame["true_state"] == "E0")).to_numpy()
    right = (frame["state"] == frame["true_state"]).to_numpy()
    out = {}
    for name, hits in (("free_contact_agreement", free_ok), ("accuracy", right),
                       ("consistent", frame["consistent"].to_numpy(bool))):
        r = ratio_bootstrap({"m": [episode_sums(hits[inside], episode[inside])]}, n_boot=2000, seed=0)["methods"]["m"]
        out[name] = estimate(r)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--episodes", type=int, default=200)
    ap.add_argument("--seed", type=int, default=11)
    ap.add_argument("--samples", default="3,5,10")
    ap.add_argument("--out", default=str(RESULTS))
    args = ap.parse_args()
    samples = [int(s) for s in args.samples.split(",")]
    with Benchmark(args.out, invocation(ap, args)) as bench, tempfile.TemporaryDirectory() as tmp:
        ds = generate(Path(tmp) / "ds", args.episodes, seed=args.seed, workers=2, progress=False)
        export_log(ds, Path(tmp) / "log.csv", split="test")
        log = pd.read_csv(Path(tmp) / "log.csv").rename(columns={"state": "true_state"})
        assert cli(["train", "--data", str(ds.path), "--method", "analytic", "--out", str(Path(tmp) / "model")]) == 0
        f = noisy(log, args.seed)
        episode = pd.factorize(f["trial"])[0]
        arms = {"clean log": ({}, log), "plain": ({}, f), "tared on 5": ({"bias": 5}, f),
                **{f"calibrated on {k}": ({"calibrate": k}, f) for k in samples}}
        bench.result = result = {"noise": NOISE, "test_episodes": int(episode.max() + 1), "rows": int(len(f)), "arms": {}}
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            for name, (kw, frame) in arms.items():
                answered, _ = classify_log(Path(tmp) / "model", frame, fallback=True, **kw)
                result["arms"][name] = {**scores(answered, pd.factorize(frame["trial"])[0]),
                                        **({"calibration": answered.attrs["calibration"]}
                                           if "calibration" in answered.attrs else {})}
                print(name, {k: round(v["value"], 4) for k, v in result["arms"][name].items() if "value" in v})
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
