"""The committed plan executed in each engine: does the ranking survive a change of contact solver?

    python benchmarks/execution_engines.py --work DIR [--methods analytic,mlp,hybrid-gru+hmm]
        [--episodes 200] [--seed 0] [--train-episodes 680] [--workers 2]

Issue 27, requirement 4. Three executions of ``benchmarks/results/plan-paper.json`` on the same
``--episodes`` episodes of execution seed ``--seed`` (the same draws of geometry, errors and start
in both engines, so every comparison is paired by episode), by the oracle and each method trained
with the committed study's settings:

* ``pybullet``: trained on PyBullet's ``--train-episodes`` scripted episodes of seed 1 (the study's
  paper dataset), executed in PyBullet — the committed execution's setting;
* ``mujoco, pybullet-trained``: the same models, executed in MuJoCo (a model meets another
  contact solver in the loop);
* ``mujoco, mujoco-trained``: trained on MuJoCo's scripted episodes of seed 1, executed in MuJoCo.

Per run and method: the success rate with its interval and its paired difference to that run's
oracle; per method, the paired differences between runs (the engine's effect on the same models,
and what training on the new engine's data buys back). Percentile intervals of the episode
bootstrap (:func:`~contactbench.evaluation.statistics.ratio_bootstrap`); one training set and one
training seed, so the spread over training sets is not in them (``benchmarks/execution_seeds.py``
measures it in PyBullet: ±1.3 to ±5 points). Each run is a folder under ``WORK/runs`` (it resumes);
the training datasets are ``WORK/data-<engine>``. Writes ``benchmarks/results/execution_engines.json``
and ``.md``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import pandas as pd

from contactbench.benchmarking import Benchmark, invocation
from contactbench.datasets import generate
from contactbench.datasets.conditions import Conditions
from contactbench.evaluation.intervals import difference, estimate
from contactbench.evaluation.statistics import ratio_bootstrap
from contactbench.execution.plan import Plan
from contactbench.execution.run import run_execution
from contactbench.files import write_text_atomic
from contactbench.study.config import study_settings

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
PLAN = RESULTS / "plan-paper.json"
STUDY = RESULTS / "study" / "study.json"     # the canonical study: its sizes and search choices
N_BOOT = 2000
ORACLE = "oracle"
# (run, the engine it executes in, the engine of its training data)
RUNS = (("pybullet", "pybullet", "pybullet"), ("mujoco, pybullet-trained", "mujoco", "pybullet"),
        ("mujoco, mujoco-trained", "mujoco", "mujoco"))
# the paired comparisons between runs: (label, run, minus run)
BETWEEN = (("the engine, same models", "mujoco, pybullet-trained", "pybullet"),
           ("training on the new engine", "mujoco, mujoco-trained", "mujoco, pybullet-trained"),
           ("both changed", "mujoco, mujoco-trained", "pybullet"))


def _interval(sums: dict, reference: str | None = None) -> dict:
    out = ratio_bootstrap(sums, n_boot=N_BOOT, reference=reference)
    return out["methods"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--work", required=True)
    ap.add_argument("--methods", default="analytic,mlp,hybrid-gru+hmm")
    ap.add_argument("--episodes", type=int, default=200)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--train-episodes", type=int, default=680)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default=str(RESULTS / "execution_engines.json"))
    args = ap.parse_args()
    with Benchmark(args.out, invocation(ap, args, placeholders={"work": "WORK"})) as bench:
        bench.result = measure(args)
    write_text_atomic(Path(args.out).with_suffix(".md"), render(bench.record))
    print(f"wrote {args.out}")


def measure(args: argparse.Namespace) -> dict:
    """The three runs (each resuming from its folder) and their paired differences."""
    work = Path(args.work)
    names = [m.strip() for m in args.methods.split(",") if m.strip()]
    plan = Plan.load(PLAN)
    settings = study_settings(STUDY)
    t0 = time.perf_counter()
    data = {e: generate(work / f"data-{e}", args.train_episodes, 1, task=plan.task, rate=plan.rate, workers=args.workers,
                        conditions=Conditions(engine=e), progress=False) for e in ("pybullet", "mujoco")}
    success: dict = {}
    for run, engine, trained in RUNS:
        out = work / "runs" / run.replace(", ", "-")
        run_execution(PLAN, names, episodes=args.episodes, seed=args.seed, out=out, data=data[trained].path,
                      settings=settings, workers=args.workers, conditions=Conditions(engine=engine),
                      log=lambda s: print(s, flush=True))
        for n in [ORACLE, *names]:
            f = pd.read_parquet(out / "episodes" / f"{n}.parquet").sort_values("episode")
            assert f["episode"].tolist() == list(range(args.episodes))
            success[(run, n)] = f["success"].to_numpy(dtype=float)
        print(f"{run}: done [{(time.perf_counter() - t0) / 60:.0f} min]", flush=True)
    ones = np.ones(args.episodes)
    runs: dict = {}
    for run, engine, trained in RUNS:
        sums = {n: [(success[(run, n)], ones)] for n in [ORACLE, *names]}
        m = _interval(sums, reference=ORACLE)
        runs[run] = {"engine": engine, "trained_on": trained, "methods": {
            n: {**estimate(m[n]), **({} if n == ORACLE else {"to_oracle": difference(m[n])})} for n in [ORACLE, *names]}}
    between: dict = {}
    for label, a, b in BETWEEN:
        between[label] = {"run": a, "less": b, "methods": {}}
        for n in [ORACLE, *names]:
            m = _interval({"a": [(success[(a, n)], ones)], "b": [(success[(b, n)], ones)]}, reference="b")["a"]
            between[label]["methods"][n] = difference(m)
    return {"seconds_this_invocation": time.perf_counter() - t0, "n_boot": N_BOOT,
            "episodes": args.episodes, "seed": args.seed,
            "training_data": {e: {"content_hash": d.content_hash, "episodes": d.meta["episodes"], "seed": d.meta["seed"],
                                  # a dataset made before engines were recorded is PyBullet's
                                  "engine": d.meta.get("engine", {"name": "pybullet"})} for e, d in data.items()},
            "runs": runs, "between": between}


def _iv(d: dict) -> str:
    lo, hi = d["interval"]
    return f"{d['difference']:+.3f} [{lo:+.3f}, {hi:+.3f}]" + ("" if d["significant"] else " (not significant)")


def render(r: dict) -> str:
    """The Markdown report of a result."""
    names = list(next(iter(r["runs"].values()))["methods"])
    lines = ["# The plan in another engine", "",
             f"Command: `{r['command']}` ({r['provenance']['cores']} cores, {r['provenance']['cpu']}). The committed plan on the same {r['episodes']} episodes "
             f"(execution seed {r['seed']}) in every run, so each difference is paired by episode; 95 % percentile "
             f"intervals of the episode bootstrap ({r['n_boot']} draws), unadjusted; \"not significant\" beside a "
             "difference to the oracle: not after Holm's correction over the run's methods (its interval may still "
             "exclude zero); one training set and one training seed, so the spread over training sets is not in "
             "them.", "",
             "| run | " + " | ".join(f"`{n}`" for n in names) + " |", "|---|" + "---|" * len(names)]
    for run, e in r["runs"].items():
        cells = [f"{v['value']:.3f} [{v['interval'][0]:.3f}, {v['interval'][1]:.3f}]"
                 + (f"; to the oracle {_iv(v['to_oracle'])}" if "to_oracle" in v else "") for v in e["methods"].values()]
        lines.append(f"| {run} | " + " | ".join(cells) + " |")
    lines += ["", "Paired differences of the success rate between runs:", "",
              "| change | " + " | ".join(f"`{n}`" for n in names) + " |", "|---|" + "---|" * len(names)]
    for label, e in r["between"].items():
        lines.append(f"| {label} (`{e['run']}` less `{e['less']}`) | "
                     + " | ".join(_iv(v) for v in e["methods"].values()) + " |")
    lines.append("")
    return "\n".join(lines)


if __name__ == "__main__":
    main()
