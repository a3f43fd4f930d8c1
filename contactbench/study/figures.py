"""The study's figures, drawn from its aggregate (``study.json``): what a reader looks at first.

* ``study-<task>.png`` — per task, each method's value and 95 % paired-bootstrap interval for
  the headline metrics, best first, coloured by family, with the best method's interval shaded
  (a method whose interval overlaps it is not necessarily tied: the paired test in the table
  decides);
* ``study-<task>-reliability.png`` — per task, the reliability diagram of each method's top-1
  probability over the test rows of every dataset seed (accuracy against mean probability per
  bin; the diagonal is calibration; a set-valued analytic method's probability is its
  training prior spread over its candidates);
* ``study-<task>-conditions.png`` — per task with conditions, each method's accuracy change from the
  model's conditions on the same dataset seed, one column per condition.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from contactbench.evaluation.methods import FAMILIES
from contactbench.plotting import save_figure
from contactbench.extras import require
from contactbench.study.results import MetricResults, StudyResults, TaskResults, nominal_value

__all__ = ["write_figures", "FIGURE_METRICS"]

FIGURE_METRICS = ("prior_defeating_accuracy", "hard_ambiguity_accuracy", "accuracy", "e5_recall")
OFF_AXIS = 0.2   # methods further below the best than this are drawn at the axis' edge
# ... except where the metric's spread is wide by nature: on the prior-defeating rows analytic
# scores 0 by construction and the methods spread over half the unit interval
OFF_AXIS_BY_METRIC = {"prior_defeating_accuracy": 0.45}
FAMILY_COLOURS = dict(zip(FAMILIES, ("tab:blue", "tab:orange", "tab:green")))


def _forest(ax, stats: MetricResults, kinds: dict, title: str, off_axis: float = OFF_AXIS) -> None:
    from matplotlib.ticker import MaxNLocator

    order = sorted(stats["methods"], key=lambda n: stats["methods"][n]["value"])
    y = np.arange(len(order))
    vals = np.array([stats["methods"][n]["value"] for n in order])
    lo = np.array([stats["methods"][n]["lo"] for n in order])
    hi = np.array([stats["methods"][n]["hi"] for n in order])
    best = stats["methods"][stats["best"]]
    if np.isfinite(best["lo"]):
        ax.axvspan(best["lo"], best["hi"], color="0.9", zorder=0)
    # the axis shows the methods within OFF_AXIS of the best; one far below (a uniform
    # tie-break at 0.3) is drawn at the left edge with its value, so the close ones stay apart
    near = vals >= best["value"] - off_axis
    for k, n in enumerate(order):
        if not near[k]:
            continue
        colour = FAMILY_COLOURS.get(kinds.get(n, ""), "0.4")
        marker = "D" if n == stats["best"] else "o"
        significant = stats["methods"][n].get("significant", False)
        # no interval (its rows in one episode): the marker alone
        err = [[vals[k] - lo[k]], [hi[k] - vals[k]]] if np.isfinite(lo[k]) else None
        ax.errorbar(vals[k], y[k], xerr=err, fmt=marker, color=colour,
                    ms=5, capsize=2, mfc=colour if (significant or n == stats["best"]) else "white")
    ax.set_yticks(y, order, fontsize=7)
    # The axis' span covers the near values and their intervals, at least 0.02 wide, and never passes
    # 1 by more than the margin (a saturated metric at 1 on every draw).
    ends = np.r_[vals[near], lo[near], hi[near]]
    ends = ends[np.isfinite(ends)]
    left, right = (float(ends.min()), float(ends.max())) if len(ends) else (0.0, 1.0)
    if right - left < 0.02:
        left, right = min(left, right - 0.02), right
    margin = 0.06 * (right - left)
    ax.set_xlim(left - margin, min(1.0, right) + margin / 2)
    for k in np.flatnonzero(~near):
        ax.plot(left - margin * 0.6, y[k], marker="<", color=FAMILY_COLOURS.get(kinds.get(order[k], ""), "0.4"), ms=6)
        ax.annotate(f"{vals[k]:.3f}", (left - margin * 0.6, y[k]), xytext=(6, 0), textcoords="offset points",
                    va="center", fontsize=6)
    if not np.isfinite(lo).any():
        title += "\nno interval: its rows lie in one episode"
    ax.set_title(title, fontsize=9)
    ax.xaxis.set_major_locator(MaxNLocator(5))
    ax.grid(axis="x", alpha=0.3)
    ax.tick_params(axis="x", labelsize=7)


def write_figures(results: StudyResults, out: str | Path) -> list[str]:
    """Draw the figures of the module docstring into ``out``; returns their file names."""
    matplotlib = require("matplotlib")

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    out = Path(out)
    names = []
    for label, t in results.get("tasks", {}).items():
        if t.get("condition"):
            continue
        metrics = [m for m in FIGURE_METRICS if t["metrics"].get(m)]
        if not metrics:
            continue
        fig, axes = plt.subplots(1, len(metrics), figsize=(4.2 * len(metrics), 0.28 * len(t["methods"]) + 1.8))
        for ax, metric in zip(np.atleast_1d(axes), metrics):
            s = t["metrics"][metric]
            _forest(ax, s, t["methods"], f"{metric} ({s['rows']} rows, {s['seeds']} seed{'s' * (s['seeds'] != 1)})",
                    OFF_AXIS_BY_METRIC.get(metric, OFF_AXIS))
        present = set(t["methods"].values())
        handles = [Line2D([], [], marker="o", ls="", color=c, label=k) for k, c in FAMILY_COLOURS.items()
                   if k in present]
        handles += [Line2D([], [], marker="o", ls="", color="0.3", mfc="white",
                           label="not significantly below the best (Holm)")]
        fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=7, frameon=False)
        fig.suptitle(f"task {label}: value and 95 % paired hierarchical bootstrap interval (axes do not start at 0; "
                     f"'<': more than {OFF_AXIS} below the best, {OFF_AXIS_BY_METRIC['prior_defeating_accuracy']} on the "
                     "prior-defeating rows, its value written); the shade is the best "
                     "method's interval", fontsize=9)
        fig.tight_layout(rect=(0, 0.05, 1, 0.95))
        name = f"study-{label}.png"
        save_figure(fig, out / name)
        names.append(name)
        if t.get("reliability"):
            names.append(_reliability_figure(label, t, out, plt))
    names += _conditions_figure(results, out, plt)
    return names


def _reliability_figure(label: str, t: TaskResults, out: Path, plt) -> str:
    kinds = list(dict.fromkeys(t["methods"].values()))
    most = max(sum(k == kind for k in t["methods"].values()) for kind in kinds)
    fig, axes = plt.subplots(1, len(kinds), figsize=(4.4 * len(kinds), 4.4 + 0.16 * (most + 1) // 2), squeeze=False)
    for ax, kind in zip(axes[0], kinds):
        names = [n for n, k in t["methods"].items() if k == kind]
        for i, n in enumerate(names):
            r = t["reliability"][n]
            ece = t["means"].get(n, {}).get("ece", float("nan"))
            ax.plot(r["confidence"], r["accuracy"], marker="o", ms=3, lw=1, color=plt.cm.tab10(i % 10),
                    ls=("-", "--", ":")[i // 10 % 3], label=f"{n} (ECE {ece:.3f})")
        ax.plot([0, 1], [0, 1], color="0.6", lw=0.8)
        ax.set_xlabel("mean top-1 probability in the bin")
        ax.set_ylabel("accuracy in the bin")
        ax.set_title(f"{kind} methods", fontsize=9)
        # below the axes, where it covers no curve
        ax.legend(fontsize=6, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2, frameon=False)
        ax.set_xlim(0, 1.02)
        ax.set_ylim(0, 1.02)
        ax.grid(alpha=0.3)
    fig.suptitle(f"task {label}: reliability of the top-1 probability (15 bins, every dataset seed's test rows)",
                 fontsize=9)
    name = f"study-{label}-reliability.png"
    save_figure(fig, out / name, tight=True)
    return name


def _conditions_figure(results: StudyResults, out: Path, plt) -> list[str]:
    groups = results.get("tasks", {})
    names = []
    for base_label, base in groups.items():
        if base.get("condition"):
            continue
        mine = {label: t for label, t in groups.items() if t.get("condition") and label.split("@", 1)[0] == base_label}
        if not mine:
            continue
        methods = list(base["methods"])
        delta = np.full((len(methods), len(mine)), np.nan)
        for j, t in enumerate(mine.values()):
            for i, n in enumerate(methods):
                if n in t["methods"]:
                    delta[i, j] = (t["metrics"]["accuracy"]["methods"][n]["value"]
                                   - nominal_value(base, n, "accuracy", t["dataset_seeds"]))
        fig, ax = plt.subplots(figsize=(1.1 * len(mine) + 3.5, 0.3 * len(methods) + 1.6))
        bound = max(0.05, float(np.nanmax(np.abs(delta)))) if np.isfinite(delta).any() else 0.05
        im = ax.imshow(delta, cmap="RdBu", vmin=-bound, vmax=bound, aspect="auto")
        for i in range(len(methods)):
            for j in range(len(mine)):
                text = "–" if not np.isfinite(delta[i, j]) else f"{delta[i, j]:+.3f}"
                dark = np.isfinite(delta[i, j]) and abs(delta[i, j]) > 0.6 * bound
                ax.text(j, i, text, ha="center", va="center", fontsize=6, color="white" if dark else "black")
        ax.set_xticks(range(len(mine)), [label.split("@", 1)[1] for label in mine], rotation=30, ha="right", fontsize=7)
        ax.set_yticks(range(len(methods)), methods, fontsize=7)
        fig.colorbar(im, ax=ax, fraction=0.04, label="accuracy change")
        ax.set_title(f"task {base_label}: accuracy under each condition minus under the model's on the same seeds",
                     fontsize=8)
        name = f"study-{base_label}-conditions.png"
        save_figure(fig, out / name, tight=True)
        names.append(name)
    return names
