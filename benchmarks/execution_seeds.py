"""Executions that separate: the committed plan executed by models of several training sets and
training seeds, with hierarchical intervals to the oracle.

    python benchmarks/execution_seeds.py --work DIR [--methods analytic,mlp,hybrid-gru+hmm]
        [--data-seeds 1,2,3] [--training-seeds 0,1,2] [--episodes 300] [--batches 1] [--seed 0]
        [--train-episodes 680] [--workers 2]

Issue 26, requirement 4. For each dataset seed ``d`` (a training set of ``--train-episodes``
scripted episodes at the plan's rate) and each training seed ``t``, every method is trained with
the committed study's settings and that seed (a deterministic method — the analytic family — once
per set), and the committed plan is executed on ``--episodes`` episodes of execution seed
``--seed + i`` for the ``i``-th dataset seed (batch ``b`` of ``--batches``: ``--seed + i + b × sets``):
the episodes are nested in the training sets, each
set meeting its own episodes, so that resampling the sets resamples the episodes with them
(:func:`~contactbench.evaluation.statistics.hierarchical_bootstrap`: dataset seeds, then episodes,
then training seeds). One folder per (set, seed) under ``WORK/runs``, run by
:func:`~contactbench.execution.run.run_execution`; the oracle and the deterministic methods run
once per set; the bounds' episode files are copied to the set's other folders (the same episodes,
the same answers: nothing is recomputed; a deterministic method is read from the set's first
folder). Everything resumes: a killed run picks up at the
method it was executing, so the work may span several sittings.

Per method: the success rate and the identification accuracy in the loop, each with its
hierarchical interval and its paired difference to the oracle (success) — the verdict — and the
spread of its models' own success rates. Writes ``benchmarks/results/execution_seeds.json`` and
``.md`` once every run is done.
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import shutil
import time
from dataclasses import asdict
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from contactbench.datasets import generate  # noqa: E402
from contactbench.evaluation.compare import scored_rows  # noqa: E402
from contactbench.evaluation.methods import Settings, method  # noqa: E402
from contactbench.evaluation.statistics import episode_sums, hierarchical_bootstrap  # noqa: E402
from contactbench.execution.plan import Plan  # noqa: E402
from contactbench.execution.run import run_execution  # noqa: E402
from contactbench.execution.scores import LOWER, UPPER  # noqa: E402
from contactbench.files import write_json, write_text_atomic  # noqa: E402
from contactbench.serving.train import train  # noqa: E402
from contactbench.study.config import STOCHASTIC_KINDS, study_settings  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
PLAN = RESULTS / "plan-paper.json"
STUDY = RESULTS / "study.json"
N_BOOT = 2000


def _stochastic(name: str) -> bool:
    return method(name).kind in STOCHASTIC_KINDS


def _copy_method(source: Path, target: Path, name: str) -> None:
    """A deterministic method's finished episode files into another folder of the same episodes."""
    for sub in ("periods", "episodes"):          # the periods first, as run_execution writes them
        (target / sub).mkdir(parents=True, exist_ok=True)
        if not (target / sub / f"{name}.parquet").exists():
            shutil.copy2(source / sub / f"{name}.parquet", target / sub / f"{name}.parquet")


def _loop_sums(runs: list[Path], name: str, task, episodes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per execution episode (the batches' one after the other), the right and the scored control
    periods of a method's runs."""
    sums = []
    for run in runs:
        rows = pd.read_parquet(run / "periods" / f"{name}.parquet")
        kept = scored_rows(rows, task)
        right = rows["identified"].to_numpy(object)[kept.kept] == kept.y
        sums.append(episode_sums(right, kept.episode, episodes=episodes))
    return np.concatenate([a for a, _ in sums]), np.concatenate([b for _, b in sums])


def _success_sums(runs: list[Path], name: str, episodes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per execution episode (the batches' one after the other), success and 1."""
    success = np.concatenate([pd.read_parquet(run / "episodes" / f"{name}.parquet").set_index("episode")
                              .loc[episodes, "success"].to_numpy(float) for run in runs])
    return success, np.ones(len(success))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--work", required=True, help="the folder of the datasets, models and executions (a rerun resumes)")
    ap.add_argument("--methods", default="analytic,mlp,hybrid-gru+hmm")
    ap.add_argument("--data-seeds", default="1,2,3")
    ap.add_argument("--training-seeds", default="0,1,2")
    ap.add_argument("--episodes", type=int, default=300)
    ap.add_argument("--seed", type=int, default=0, help="the first dataset seed's execution seed (then +1, +2, ...)")
    ap.add_argument("--batches", type=int, default=1,
                    help="batches of --episodes execution episodes per set, each with its own execution seed: more "
                         "episodes without rerunning the first batch")
    ap.add_argument("--train-episodes", type=int, default=680)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default=str(RESULTS / "execution_seeds.json"))
    args = ap.parse_args()
    work = Path(args.work)
    names = [m.strip() for m in args.methods.split(",") if m.strip()]
    data_seeds = [int(s) for s in args.data_seeds.split(",")]
    training_seeds = [int(s) for s in args.training_seeds.split(",")]
    plan = Plan.load(PLAN)
    base = study_settings(STUDY)
    t0 = time.perf_counter()
    folders: dict[tuple[int, int], list[Path]] = {}
    for i, d in enumerate(data_seeds):
        ds = generate(work / f"data-{d}", args.train_episodes, d, rate=plan.rate, workers=args.workers)
        firsts: dict[int, Path] = {}       # per batch, the set's first folder (its bounds are copied)
        for t in training_seeds:
            chosen = [m for m in names if t == training_seeds[0] or _stochastic(m)]
            settings = Settings(**{**asdict(base), "seed": t})
            models = {}
            for m in chosen + [LOWER]:
                folder = work / "models" / f"d{d}-t{t}" / m
                if m in chosen or t == training_seeds[0]:
                    if not (folder / "manifest.json").exists():
                        t1 = time.perf_counter()
                        train(ds.path, m, folder, settings=settings)
                        print(f"trained {m} on set {d} with seed {t} [{time.perf_counter() - t1:.0f} s]", flush=True)
                    models[m] = str(folder)
            if t != training_seeds[0]:
                models[LOWER] = str(work / "models" / f"d{d}-t{training_seeds[0]}" / LOWER)
            for b in range(args.batches):
                run = work / "runs" / (f"d{d}-t{t}" + (f"-b{b}" if b else ""))
                if b in firsts:             # the same episodes: the bounds' answers copied, not rerun
                    for m in (UPPER, LOWER):
                        _copy_method(firsts[b], run, m)
                run_execution(PLAN, chosen, episodes=args.episodes, seed=args.seed + i + b * len(data_seeds), out=run,
                              data=ds.path, models=models, workers=args.workers, log=lambda s: print(s, flush=True))
                folders.setdefault((d, t), []).append(run)
                firsts.setdefault(b, run)
                print(f"set {d}, training seed {t}, batch {b}: done [{(time.perf_counter() - t0) / 60:.0f} min]",
                      flush=True)

    task = plan.task
    episodes = np.arange(args.episodes)
    success: dict = {n: [] for n in [UPPER, *names]}
    loop: dict = {n: [] for n in names}
    for d in data_seeds:
        success[UPPER].append([_success_sums(folders[(d, training_seeds[0])], UPPER, episodes)])
        for m in names:
            seeds = training_seeds if _stochastic(m) else training_seeds[:1]
            success[m].append([_success_sums(folders[(d, t)], m, episodes) for t in seeds])
            loop[m].append([_loop_sums(folders[(d, t)], m, task, episodes) for t in seeds])
    to_oracle = hierarchical_bootstrap(success, n_boot=N_BOOT, reference=UPPER)
    in_loop = hierarchical_bootstrap(loop, n_boot=N_BOOT)
    table = {}
    for m in [UPPER, *names]:
        s = to_oracle["methods"][m]
        row = {"success": s["value"], "success_interval": [s["lo"], s["hi"]], "models": s["models"],
               "success_spread": s["spread"],
               "per_model": [float(num.sum() / den.sum()) for per_seed in success[m] for num, den in per_seed]}
        if m != UPPER:
            row["to_oracle"] = {"difference": s["diff"], "interval": [s["diff_lo"], s["diff_hi"]], "p": s["p"],
                                "p_holm": s["p_holm"], "significant": s["significant"],
                                "half_width": (s["diff_hi"] - s["diff_lo"]) / 2}
            a = in_loop["methods"][m]
            row["loop_accuracy"] = a["value"]
            row["loop_interval"] = [a["lo"], a["hi"]]
        table[m] = row
    seconds = time.perf_counter() - t0
    peak = max(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)
    result = {"command": f"python benchmarks/execution_seeds.py --work WORK --methods {','.join(names)} "
                         f"--data-seeds {args.data_seeds} --training-seeds {args.training_seeds} "
                         f"--episodes {args.episodes} --batches {args.batches} --seed {args.seed} "
                         f"--train-episodes {args.train_episodes} "
                         f"--workers {args.workers}",
              "machine": f"{platform.machine()}, {os.cpu_count()} cores, {platform.python_version()}",
              "seconds_this_invocation": seconds, "peak_rss_mb": peak / 1024, "n_boot": N_BOOT,
              "episodes_per_set": args.episodes * args.batches, "data_seeds": data_seeds, "training_seeds": training_seeds,
              "methods": table}
    write_json(args.out, result)
    write_text_atomic(Path(args.out).with_suffix(".md"), render(result))
    print(f"wrote {args.out} [{seconds:.0f} s]")


def render(r: dict) -> str:
    """The Markdown report of a result."""
    sets, seeds = len(r["data_seeds"]), len(r["training_seeds"])
    lines = ["# Executions over training sets and training seeds", "",
             f"Command: `{r['command']}` ({r['machine']}). {sets} training sets (dataset seeds "
             f"{', '.join(map(str, r['data_seeds']))}) × {seeds} training seeds for the learned and hybrid methods "
             f"(the analytic ones are deterministic: one model per set); {r['episodes_per_set']} execution episodes "
             "per set, the set's own. 95 % hierarchical bootstrap intervals (training sets, then episodes, then "
             "training seeds); `*`: significantly below the oracle after Holm's correction, otherwise not "
             "significant.", "",
             "| method | models | success [95 %] | Δ oracle [95 %] | ± | models' success (range) | loop accuracy [95 %] |",
             "|---|---|---|---|---|---|---|"]
    for m, v in r["methods"].items():
        lo, hi = v["success_interval"]
        if "to_oracle" in v:
            o = v["to_oracle"]
            delta = (f"{o['difference']:+.3f} [{o['interval'][0]:+.3f}, {o['interval'][1]:+.3f}]"
                     + (" *" if o["significant"] else ""))
            loop = f"{v['loop_accuracy']:.3f} [{v['loop_interval'][0]:.3f}, {v['loop_interval'][1]:.3f}]"
            half = f"{o['half_width']:.3f}"
        else:
            delta, loop, half = "–", "–", "–"
        lines.append(f"| `{m}` | {v['models']} | {v['success']:.3f} [{lo:.3f}, {hi:.3f}] | {delta} | {half} | "
                     f"{min(v['per_model']):.3f}–{max(v['per_model']):.3f} | {loop} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    main()
