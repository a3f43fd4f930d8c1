"""Data efficiency: accuracy and prior-defeating accuracy against the number of training episodes.

    python benchmarks/learning_curve.py --work DIR [--data DATASET,...] [--dataset-seeds 1,2,3]
        [--sizes 10,20,50,100,200,all] [--seeds 0,1,2]
        [--methods analytic-uniform,analytic,analytic+hmm,mlp,gru,hybrid-gru+hmm]

Issue 25, requirement 6. On each dataset (``--data``, comma-separated, or 680 episodes — the
study's size — of each of ``--dataset-seeds`` generated into ``WORK/data-s<seed>``: the study's
nominal datasets of those seeds), every method is trained with the committed study's settings on
the first ``N`` episodes of a random order of the training split (the order and the training
seed are the seed's, so the subsets of one seed are nested), with the whole validation split for
early stopping, and scored on the whole test split: the same rows for every size, method and
seed. The prior-defeating rows are fixed once per dataset, by the reference analytic classifier
fitted on its whole training split. ``analytic-uniform`` uses no data at all (the analysis alone: a flat line);
``analytic`` learns only the frequency prior over its candidates, ``analytic+hmm`` that and the
transition counts.

Intervals: :func:`~contactbench.evaluation.statistics.hierarchical_bootstrap` over datasets, their
test episodes and the seeds (the seed draws the training subset and the training seed), paired with ``analytic``
and shared by every size, so that each draw has a crossing point: the smallest size from which a
method stays above ``analytic``. The crossing point's interval is the percentile interval of the
draws' (``never`` where a draw has none). Each cell (dataset, method, size, seed) is kept in
``WORK/cells/<content hash>`` as it finishes: a rerun resumes. Writes ``benchmarks/results/learning_curve.json``,
``.md`` and ``.png``.
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import time
from dataclasses import asdict, replace
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from contactbench.datasets import generate, load  # noqa: E402
from contactbench.evaluation.compare import Setup, fit_method, predict_rows  # noqa: E402
from contactbench.evaluation.methods import Settings, method  # noqa: E402
from contactbench.evaluation.statistics import episode_sums, hierarchical_bootstrap  # noqa: E402
from contactbench.files import write_json, write_text_atomic  # noqa: E402
from contactbench.plotting import save_figure  # noqa: E402
from contactbench.study.config import study_settings  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
STUDY = RESULTS / "study.json"
REFERENCE = "analytic"
METRICS = ("accuracy", "prior_defeating_accuracy")
OFF_AXIS = 0.6      # an accuracy curve wholly below this is written in the title, not drawn
N_BOOT = 2000


def _subset(rows, episodes: np.ndarray):
    keep = np.isin(rows.episode, episodes)
    return replace(rows, X=rows.X[keep], y=rows.y[keep], episode=rows.episode[keep],
                   step=None if rows.step is None else rows.step[keep], kept=None)


def _cell(work: Path, setup: Setup, base: Settings, name: str, size: int, seed: int, order: np.ndarray,
          digest: str) -> np.ndarray:
    """The test rows' correctness ``(n_test,)`` of ``name`` trained on the seed's first ``size``
    episodes of the dataset of content hash ``digest``."""
    path = work / "cells" / digest[:16] / f"{name}-n{size}-s{seed}.npy"
    if path.exists():
        return np.load(path)
    m = method(name)
    settings = Settings(**{**asdict(base), "seed": int(seed)})
    train = _subset(setup.train, order[:size])
    t0 = time.perf_counter()
    model, _ = fit_method(m, setup.task, settings, train, setup.val)
    pred, _, _ = predict_rows(model, m, setup.test)
    right = pred == setup.test.y
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.npy")
    np.save(tmp, right)
    tmp.replace(path)
    print(f"{digest[:8]} {name} n={size} seed {seed}: accuracy {right.mean():.4f} [{time.perf_counter() - t0:.0f} s]", flush=True)
    return right


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--work", required=True, help="the folder of the datasets and the cells (a rerun resumes)")
    ap.add_argument("--data", default=None, help="the datasets, comma-separated (default: 680 episodes of each of "
                                                 "--dataset-seeds made into WORK/data-s<seed>)")
    ap.add_argument("--dataset-seeds", default="1,2,3", help="the datasets' seeds, when --data is not given")
    ap.add_argument("--sizes", default="10,20,50,100,200,all")
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--methods", default="analytic-uniform,analytic,analytic+hmm,mlp,gru,hybrid-gru+hmm")
    ap.add_argument("--out", default=str(RESULTS / "learning_curve.json"))
    args = ap.parse_args()
    work = Path(args.work)
    names = [m.strip() for m in args.methods.split(",") if m.strip()]
    if REFERENCE not in names:
        names.insert(0, REFERENCE)
    seeds = [int(s) for s in args.seeds.split(",")]
    t0 = time.perf_counter()
    datasets = ([load(d.strip()) for d in args.data.split(",") if d.strip()] if args.data else
                [generate(work / f"data-s{s}", 680, int(s), workers=2) for s in args.dataset_seeds.split(",")])
    setups = [Setup.of(ds, None, print) for ds in datasets]
    counts = {len(np.unique(st.train.episode)) for st in setups}
    if len(counts) > 1:
        raise SystemExit(f"--data: the datasets' training splits differ in size ({sorted(counts)} episodes); "
                         "a curve's sizes must mean the same on each")
    n_train = counts.pop()
    sizes = [n_train if s == "all" else int(s) for s in args.sizes.split(",")]
    if max(sizes) > n_train:
        raise SystemExit(f"--sizes: the training split has {n_train} episodes")
    base = study_settings(STUDY)
    right = {}
    for ds, setup in zip(datasets, setups):
        train_episodes = np.unique(setup.train.episode)
        orders = {s: np.random.default_rng(s).permutation(train_episodes) for s in seeds}
        right[ds.content_hash] = {(n, size, s): _cell(work, setup, base, n, size, s, orders[s], ds.content_hash)
                                  for size in sizes for s in seeds for n in names}
    tests = [(ds.content_hash, st, np.unique(st.test.episode)) for ds, st in zip(datasets, setups)]
    subsets = {"accuracy": [np.ones(len(st.test), bool) for st in setups],
               "prior_defeating_accuracy": [st.defeating for st in setups]}
    curves: dict = {n: {} for n in names}
    crossing: dict = {}
    for metric, rows_of in subsets.items():
        draws = {}
        for size in sizes:
            sums = {n: [[episode_sums(right[h][(n, size, s)][rows], st.test.episode[rows], episodes=eps)
                         for s in seeds] for (h, st, eps), rows in zip(tests, rows_of)] for n in names}
            out = hierarchical_bootstrap(sums, n_boot=N_BOOT, reference=REFERENCE, keep_draws=True)
            for n in names:
                v = out["methods"][n]
                entry = {"value": v["value"], "interval": [v["lo"], v["hi"]], "spread": v["spread"]}
                if n != REFERENCE:
                    entry["to_analytic"] = {"difference": v["diff"], "interval": [v["diff_lo"], v["diff_hi"]],
                                            "significant": v["significant"]}
                curves[n].setdefault(str(size), {})[metric] = entry
            draws[size] = out["draws"]
        for n in names:
            if n == REFERENCE:
                continue
            above = np.stack([draws[size][n] - draws[size][REFERENCE] > 0 for size in sizes], axis=1)  # (B, K)
            # the smallest size from which the method stays above: every larger size above too
            stays = np.flip(np.cumprod(np.flip(above, axis=1), axis=1), axis=1).astype(bool)
            first = np.where(stays.any(axis=1), np.argmax(stays, axis=1), len(sizes))
            grid = np.array(sizes + [np.inf])
            lo, hi = np.quantile(first, [0.025, 0.975], method="inverted_cdf")
            point = next((size for k, size in enumerate(sizes)
                          if all(curves[n][str(z)][metric]["value"] > curves[REFERENCE][str(z)][metric]["value"]
                                 for z in sizes[k:])), None)
            crossing.setdefault(n, {})[metric] = {
                "episodes": point, "interval": [None if not np.isfinite(grid[int(lo)]) else int(grid[int(lo)]),
                                                None if not np.isfinite(grid[int(hi)]) else int(grid[int(hi)])],
                "never_share": float(np.mean(first == len(sizes)))}
    seconds = time.perf_counter() - t0
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    result = {"command": "python benchmarks/learning_curve.py --work WORK"
                         + (f" --data {','.join(f'DATA{k + 1}' for k in range(len(datasets)))}" if args.data else
                            f" --dataset-seeds {args.dataset_seeds}")
                         + f" --sizes {args.sizes} --seeds {args.seeds} --methods {','.join(names)}",
              "machine": f"{platform.machine()}, {os.cpu_count()} cores, {platform.python_version()}",
              "seconds_this_invocation": seconds, "peak_rss_mb": peak, "n_boot": N_BOOT,
              # DATAk: a dataset of this content hash (without --data, the command makes them)
              "datasets": [{"content_hash": ds.content_hash, "episodes": ds.meta["episodes"], "seed": ds.meta["seed"],
                            "rate": ds.meta["rate"]} for ds in datasets],
              "sizes": sizes, "seeds": seeds, "test_rows": int(sum(len(st.test) for st in setups)),
              "test_episodes": int(sum(len(eps) for _, _, eps in tests)),
              "prior_defeating_rows": int(sum(st.defeating.sum() for st in setups)), "reference": REFERENCE,
              "curves": curves, "crossing": crossing}
    out = Path(args.out)
    write_json(out, result)
    write_text_atomic(out.with_suffix(".md"), render(result))
    plot(result, out.with_suffix(".png"))
    print(f"wrote {out} [{seconds:.0f} s]")


def render(r: dict) -> str:
    """The Markdown report of a result."""
    lines = ["# Data efficiency: the learning curve", "",
             f"Command: `{r['command']}` ({r['machine']}). {len(r['datasets'])} datasets (seeds "
             f"{', '.join(str(d['seed']) for d in r['datasets'])}); their test splits: {r['test_rows']} rows in "
             f"{r['test_episodes']} episodes, {r['prior_defeating_rows']} of them prior-defeating; {len(r['seeds'])} seeds "
             "per size and dataset (each a training subset and a training seed); 95 % intervals over datasets, test "
             "episodes and seeds; `*`: the difference "
             f"to `{r['reference']}` is significant after Holm's correction over the methods, otherwise not.", ""]
    for metric in METRICS:
        lines += [f"## {metric.replace('_', ' ')}", "",
                  "| method | " + " | ".join(f"{s} episodes" for s in r["sizes"]) + " | crossing (episodes) |",
                  "|---|" + "---|" * (len(r["sizes"]) + 1)]
        for n, by_size in r["curves"].items():
            cells = []
            for s in r["sizes"]:
                v = by_size[str(s)][metric]
                star = " *" if v.get("to_analytic", {}).get("significant") else ""
                cells.append(f"{v['value']:.3f} [{v['interval'][0]:.3f}, {v['interval'][1]:.3f}]{star}")
            c = r["crossing"].get(n, {}).get(metric)
            cross = "–" if c is None else (f"{c['episodes'] if c['episodes'] is not None else 'never'} "
                                           f"[{c['interval'][0] or 'never'}, {c['interval'][1] or 'never'}]")
            lines.append(f"| `{n}` | " + " | ".join(cells) + f" | {cross} |")
        lines.append("")
    return "\n".join(lines)


def plot(r: dict, out: Path) -> Path:
    """Each metric against the training episodes (log axis), one line per method with its interval."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(METRICS), figsize=(11, 4.2))
    sizes = r["sizes"]
    colour = {n: f"C{i}" for i, n in enumerate(r["curves"])}     # one colour per method in both panels
    for ax, metric in zip(axes, METRICS):
        off = []
        for n, by_size in r["curves"].items():
            v = np.array([by_size[str(s)][metric]["value"] for s in sizes])
            if metric == "accuracy" and v.max() < OFF_AXIS:     # drawn, it would squash the others
                off.append(f"{n}: {v.min():.3f}–{v.max():.3f}" if np.ptp(v) else f"{n}: {v[0]:.3f} at every size")
                continue
            lo = np.array([by_size[str(s)][metric]["interval"][0] for s in sizes])
            hi = np.array([by_size[str(s)][metric]["interval"][1] for s in sizes])
            ax.plot(sizes, v, marker="o", ms=3, label=n, color=colour[n], ls="--" if n.startswith("analytic") else "-")
            ax.fill_between(sizes, lo, hi, color=colour[n], alpha=0.15, lw=0)
        ax.set_xscale("log")
        ax.set_xticks(sizes, [str(z) for z in sizes])
        ax.minorticks_off()
        ax.set_xlabel("training episodes")
        ax.set_title(metric.replace("_", " ") + (f"\n(off the axis: {'; '.join(off)})" if off else ""), fontsize=9)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("test split")
    axes[-1].legend(loc="lower right", fontsize=8)
    fig.suptitle(f"Learning curve ({len(r['datasets'])} datasets × {len(r['seeds'])} seeds per size; 95 % intervals "
                 "over datasets, test episodes and seeds)",
                 fontsize=10)
    return save_figure(fig, out, tight=True)


if __name__ == "__main__":
    main()
