"""Train on what execution visits: scripted, executed and mixed training sets, scored in the loop.

    python benchmarks/closed_loop_training.py --work DIR [--methods analytic,mlp,gru,hybrid-gru+hmm]
        [--train-episodes 680] [--episodes 200] [--seed 0] [--data-seed 1]

Issue 26, requirement 3. In one run, on this machine:

1. three training sets of ``--train-episodes`` episodes, seed ``--data-seed``, at the plan's rate
   (``contactbench generate``): **scripted** (the four kinds of scripted motion), **executed**
   (every episode an execution of the committed plan by the oracle, 20 % of decisions exploring a
   G-Nom neighbour's operator: ``--policy``) and **mixed** (every second episode executed, the
   rest scripted: ``--policy-share 0.5``), and the contact-state mix of each
   (:func:`~contactbench.evaluation.metrics.total_variation` to the scripted one);
2. each method trained on each set with the committed study's settings, and executed on the same
   ``--episodes`` episodes of seed ``--seed`` under the committed plan
   (:func:`~contactbench.execution.run.run_execution`, one folder per set under ``--work``; a
   rerun resumes). The scripted arm is the committed execution's own run (``contactbench execute
   ... --train-episodes 680 --data-seed 1``): a copy of its folder as ``WORK/run-scripted`` is
   resumed, not run again;
3. per method and training set: the success rate, its paired difference to the oracle, the
   identification accuracy inside the loop, and the open-loop accuracy on the **scripted** test
   split (the same rows for every set); per method, the paired differences executed − scripted
   and mixed − scripted of success and of loop accuracy (every set runs the same execution
   episodes, so the draws are shared: :func:`~contactbench.evaluation.statistics.ratio_bootstrap`).

Writes ``benchmarks/results/closed_loop_training.json`` and ``.md``. The intervals are over
execution episodes of one training set per kind and one training seed: they leave out the spread
over training data and seeds.
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from contactbench.datasets import generate  # noqa: E402
from contactbench.evaluation.compare import Setup, predict_rows, scored_rows  # noqa: E402
from contactbench.evaluation.methods import method  # noqa: E402
from contactbench.evaluation.metrics import state_mix, total_variation  # noqa: E402
from contactbench.evaluation.statistics import episode_sums, ratio_bootstrap  # noqa: E402
from contactbench.execution.collect import DEFAULT_EXPLORE, PlanEpisodes  # noqa: E402
from contactbench.execution.plan import Plan  # noqa: E402
from contactbench.execution.run import run_execution  # noqa: E402
from contactbench.execution.scores import UPPER  # noqa: E402
from contactbench.files import write_json, write_text_atomic  # noqa: E402
from contactbench.serving.train import load_trained  # noqa: E402
from contactbench.study.config import study_settings  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
PLAN = RESULTS / "plan-paper.json"
STUDY = RESULTS / "study.json"
ARMS = ("scripted", "executed", "mixed")
N_BOOT = 2000


def _dataset(work: Path, arm: str, episodes: int, seed: int, rate: float):
    """The arm's training set; the scripted one is where ``contactbench execute --train-episodes N
    --data-seed S`` makes it (``run-scripted/dataset``), so that the committed execution's
    folder, copied there, is resumed rather than run again."""
    if arm == "scripted":
        return generate(work / "run-scripted" / "dataset", episodes, seed, rate=rate, workers=2)
    runner = {"executed": PlanEpisodes(str(PLAN), DEFAULT_EXPLORE),
              "mixed": PlanEpisodes(str(PLAN), DEFAULT_EXPLORE, share=0.5)}[arm]
    return generate(work / f"data-{arm}", episodes, seed, runner=runner, rate=rate, workers=2)


def _loop_sums(run: Path, name: str, task, episodes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per execution episode, the right and scored control periods of one method's run."""
    rows = pd.read_parquet(run / "periods" / f"{name}.parquet")
    kept = scored_rows(rows, task)
    right = rows["identified"].to_numpy(object)[kept.kept] == kept.y
    return episode_sums(right, kept.episode, episodes=episodes)


def _pair(stats: dict, name: str) -> dict:
    e = stats["methods"][name]
    return {"difference": e["diff"], "interval": [e["diff_lo"], e["diff_hi"]], "p": e["p"], "p_holm": e["p_holm"],
            "significant": e["significant"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--work", required=True, help="the folder of the datasets and the executions (kept: a rerun resumes)")
    ap.add_argument("--methods", default="analytic,mlp,gru,hybrid-gru+hmm")
    ap.add_argument("--train-episodes", type=int, default=680)
    ap.add_argument("--episodes", type=int, default=200)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--data-seed", type=int, default=1)
    ap.add_argument("--out", default=str(RESULTS / "closed_loop_training.json"))
    args = ap.parse_args()
    work = Path(args.work)
    names = [m.strip() for m in args.methods.split(",") if m.strip()]
    plan = Plan.load(PLAN)
    settings = study_settings(STUDY)
    t0 = time.perf_counter()
    data, runs, arms = {}, {}, {}
    for arm in ARMS:
        data[arm] = _dataset(work, arm, args.train_episodes, args.data_seed, plan.rate)
        print(f"{arm}: dataset {data[arm].content_hash[:12]} ({len(data[arm].frame)} rows)", flush=True)
    scripted_mix = state_mix(data["scripted"].y())
    for arm in (*ARMS[1:], ARMS[0]):     # the scripted arm last: its folder may be a copy still being made
        out = work / f"run-{arm}"
        # the scripted arm as the committed execution runs it (its training set made by execute)
        given = {} if arm == "scripted" else {"data": data[arm].path}
        runs[arm] = run_execution(PLAN, names, episodes=args.episodes, seed=args.seed, out=out, settings=settings,
                                  train_episodes=args.train_episodes, data_seed=args.data_seed,
                                  settings_source=str(STUDY.relative_to(ROOT)), log=print, **given)
        mix = state_mix(data[arm].y())
        arms[arm] = {"content_hash": data[arm].content_hash, "rows": len(data[arm].frame),
                     "policy": data[arm].meta.get("policy"), "state_mix_top": dict(list(mix.items())[:8]),
                     "total_variation_to_scripted": total_variation(mix, scripted_mix),
                     "total_variation_to_oracle_execution": runs[arm]["closed_loop"]["state_mix"]["total_variation"]}
    # the scripted test split: one set of open-loop rows for every training set
    setup = Setup.of(data["scripted"], None, lambda *_: None)
    task = setup.task
    episodes = np.arange(args.episodes)
    outcome = {}
    for arm in ARMS:
        frame = pd.read_parquet(work / f"run-{arm}" / "episodes" / f"{UPPER}.parquet")
        outcome[f"{UPPER}@{arm}"] = frame.sort_values("episode")["success"].to_numpy(float)
        for m in names:
            f = pd.read_parquet(work / f"run-{arm}" / "episodes" / f"{m}.parquet").sort_values("episode")
            outcome[f"{m}@{arm}"] = f["success"].to_numpy(float)
    ones = np.ones(args.episodes)
    success = {k: [(v, ones)] for k, v in outcome.items()}
    loop = {f"{m}@{arm}": [_loop_sums(work / f"run-{arm}", m, task, episodes)] for m in names for arm in ARMS}
    table: dict = {}
    for m in names:
        keys = [f"{m}@{arm}" for arm in ARMS]
        to_scripted = ratio_bootstrap({k: success[k] for k in keys}, n_boot=N_BOOT, reference=keys[0])
        to_oracle = ratio_bootstrap({k: success[k] for k in [f"{UPPER}@scripted", *keys]}, n_boot=N_BOOT,
                                    reference=f"{UPPER}@scripted")
        loop_stats = ratio_bootstrap({k: loop[k] for k in keys}, n_boot=N_BOOT, reference=keys[0])
        row = {}
        for arm, k in zip(ARMS, keys):
            model, _ = load_trained(work / f"run-{arm}" / "models" / m)
            pred, _, _ = predict_rows(model, method(m), setup.test)
            s, acc = to_scripted["methods"][k], loop_stats["methods"][k]
            row[arm] = {"success": s["value"], "success_interval": [s["lo"], s["hi"]],
                        "to_oracle": _pair(to_oracle, k), "loop_accuracy": acc["value"],
                        "loop_interval": [acc["lo"], acc["hi"]],
                        "scripted_accuracy": float(np.mean(pred == setup.test.y))}
            if arm != "scripted":
                row[arm]["success_vs_scripted"] = _pair(to_scripted, k)
                row[arm]["loop_accuracy_vs_scripted"] = _pair(loop_stats, k)
        table[m] = row
    oracle = {arm: float(outcome[f"{UPPER}@{arm}"].mean()) for arm in ARMS}
    seconds = time.perf_counter() - t0
    peak = max(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)
    result = {"command": "python benchmarks/closed_loop_training.py --work WORK --methods " + ",".join(names)
              + f" --train-episodes {args.train_episodes} --episodes {args.episodes} --seed {args.seed} "
              f"--data-seed {args.data_seed}",
              "machine": f"{platform.machine()}, {os.cpu_count()} cores, {platform.python_version()}",
              "seconds": seconds, "peak_rss_mb": peak / 1024, "episodes": args.episodes, "n_boot": N_BOOT,
              "scripted_test_rows": len(setup.test), "scripted_test_episodes": int(len(np.unique(setup.test.episode))),
              "oracle_success": oracle, "arms": arms, "methods": table}
    write_json(args.out, result)
    write_text_atomic(Path(args.out).with_suffix(".md"), render(result))
    print(f"wrote {args.out} [{seconds:.0f} s]")


def _iv(pair) -> str:
    return f"[{pair[0]:.3f}, {pair[1]:.3f}]"


def _d(p: dict) -> str:
    return f"{p['difference']:+.3f} {_iv(p['interval'])}" + (" *" if p["significant"] else "")


def render(r: dict) -> str:
    """The Markdown report of a result."""
    lines = ["# Train on what execution visits: scripted, executed and mixed training sets", "",
             f"Command: `{r['command']}` ({r['machine']}; {r['seconds'] / 60:.0f} min, peak RSS "
             f"{r['peak_rss_mb']:.0f} MB). {r['episodes']} execution episodes per method and training set, the same "
             "for all (paired); 95 % bootstrap intervals over those episodes; `*`: significant after Holm's "
             "correction over one method's comparisons (p_holm < 0.05); otherwise not significant. One training set per kind and one training seed: the intervals leave out the spread over "
             "training data and seeds.", "",
             "| training set | rows | contact-state mix: distance to scripted | to the oracle's executions |",
             "|---|---|---|---|"]
    for arm, a in r["arms"].items():
        lines.append(f"| {arm} | {a['rows']} | {a['total_variation_to_scripted']:.2f} | "
                     f"{a['total_variation_to_oracle_execution']:.2f} |")
    lines += ["", f"The oracle succeeds in {', '.join(f'{v:.3f} ({k} run)' for k, v in r['oracle_success'].items())} "
              "of the episodes (it does not depend on the training set).", "",
              "| method | training set | success [95 %] | Δ oracle | Δ success vs scripted | loop accuracy [95 %] "
              "| Δ loop accuracy vs scripted | scripted test accuracy |", "|---|---|---|---|---|---|---|---|"]
    for m, row in r["methods"].items():
        for arm, v in row.items():
            lines.append(f"| `{m}` | {arm} | {v['success']:.3f} {_iv(v['success_interval'])} | {_d(v['to_oracle'])} "
                         f"| {_d(v['success_vs_scripted']) if 'success_vs_scripted' in v else '–'} "
                         f"| {v['loop_accuracy']:.3f} {_iv(v['loop_interval'])} "
                         f"| {_d(v['loop_accuracy_vs_scripted']) if 'loop_accuracy_vs_scripted' in v else '–'} "
                         f"| {v['scripted_accuracy']:.3f} |")
    lines += ["", f"Scripted test accuracy: each model on the scripted set's test split ({r['scripted_test_rows']} rows, "
              f"{r['scripted_test_episodes']} episodes), the same rows for every training set.", ""]
    return "\n".join(lines)


if __name__ == "__main__":
    main()
