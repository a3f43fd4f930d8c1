"""The results page of a study, ``OUT/RESULTS.md`` and its figures, made from the study's tables
alone (``intervals.parquet``, ``verdicts.parquet``, ``scores.parquet`` and ``provenance.json``;
:mod:`~contactbench.study.tables`): ``contactbench report OUT``.

The page names the metrics as users know them, once, at its top: **ambiguity-resolution
accuracy** is the accuracy on the hard-ambiguity rows (``hard_ambiguity_accuracy``), and its
prior-defeating part the accuracy on those of its rows where the training prior names the wrong
state. Then where the numbers come from (each invocation's provenance), the claims (every
verdict's sentence), and per group a table of every method's value with its interval and its
difference to the best, and a figure. Nothing on it is computed here but its layout: every
number is a cell of a table.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from contactbench.errors import ContactBenchError
from contactbench.files import write_text_atomic
from contactbench.outputs import claim_file, record_file
from contactbench.plotting import save_figure
from contactbench.study.report import METRIC_TEXT
from contactbench.study.curve import ALL
from contactbench.study.tables import INTERVALS, SCORES, VERDICTS
from contactbench.study.verdicts import METRIC_NAMES

__all__ = ["render_page", "write_page", "figure_names", "headline", "METRIC_NAMES", "PAGE"]

PAGE = "RESULTS.md"
FIGURE_METRICS = ("accuracy", "hard_ambiguity_accuracy", "prior_defeating_accuracy",
                  "success", "loop_accuracy", "loop_hard_ambiguity_accuracy")   # an execution group's: the last three


def _n(x: float, sign: bool = False) -> str:
    if x is None or not math.isfinite(x):
        return "–"
    return f"{x:+.3f}" if sign else f"{x:.3f}"


def _tables(out: Path):
    import pandas as pd

    missing = [name for name in (INTERVALS, VERDICTS, SCORES) if not (out / name).exists()]
    if missing:
        raise ContactBenchError(f"{out}: no {', '.join(missing)}; a study writes its tables when it finishes "
                                "(`contactbench study --report-only --out DIR` writes them for a finished study)")
    return pd.read_parquet(out / INTERVALS), pd.read_parquet(out / VERDICTS), pd.read_parquet(out / SCORES)


def _provenance_lines(out: Path) -> list[str]:
    record = out / "provenance.json"
    if not record.exists():
        return ["No provenance record (`provenance.json`): these results do not say where they come from."]
    runs = json.loads(record.read_text("utf-8"))
    lines = ["| invocation | commit | machine | Python | started (UTC) | wall | peak RSS | cells run |",
             "|---|---|---|---|---|---|---|---|"]
    for k, r in enumerate(runs, 1):
        commit = (r.get("commit") or "–")[:10] + (" (dirty)" if r.get("dirty") else "")
        machine = f"{r.get('cpu', '?')}, {r.get('cores', '?')} cores, {r.get('memory_gib', '?')} GiB"
        lines.append(f"| {k} | `{commit}` | {machine} | {r.get('python', '?')} | {r.get('started', '?')} | "
                     f"{r.get('wall_seconds', 0) / 60:.1f} min | {r.get('peak_rss_mib', 0):.0f} MiB | "
                     f"{r.get('cells_run', '?')}{' (stopped before its end)' if r.get('finished') is False else ''} |")
    machines = {(r.get("cpu"), r.get("cores")) for r in runs}
    if len(machines) > 1:
        lines += ["", f"**Made on {len(machines)} machines**: times are not comparable across its invocations."]
    return lines


def headline(out: str | Path) -> list[str]:
    """The study's answer to "which classifier do I deploy, and how sure is that?", from its tables:
    the best method by success in the loop of the first execution group whose models are trained
    on the nominal (scripted) rows, with its interval, the runner-up and their difference, its gap
    to the oracle and its accuracy in the loop. Lines of Markdown (a paragraph); a study without
    such a group says so.

    Parameters
    ----------
    out : str or Path
        A study folder with its tables.

    Returns
    -------
    list of str
    """
    intervals, claims, _ = _tables(Path(out))
    loop = intervals[(intervals["metric"] == "success") & (intervals["trained_on"] == "nominal")] \
        if "trained_on" in intervals else intervals.iloc[:0]
    if not len(loop):
        return ["This study has no execution group trained on the scripted episodes (`execute` in its "
                "configuration): it measures classifiers open loop only, not deployed."]
    group = loop["group"].iloc[0]
    mine = claims[(claims["group"] == group) & (claims["metric"] == "success")].set_index("claim")
    best = intervals[(intervals["group"] == group) & (intervals["comparison"] == "best")]
    value = {m: best[best["metric"] == m].set_index("method") for m in ("success", "loop_accuracy")}
    b = mine.loc["best"]
    w, r = value["success"].loc[b["winner"]], value["success"].loc[b["runner_up"]]
    seeds, episodes = int(w["dataset_seeds"]), int(w["episodes"])
    first = (f"**Deploy `{b['winner']}`.**" if b["holds"] else
             f"**`{b['winner']}` scores highest, not significantly above `{b['runner_up']}`.**")
    text = (f"{first} Trained on scripted episodes and deployed in the plan's executions ({group}: {episodes} "
            f"executions over {seeds} training sets), `{b['winner']}` reaches and holds the goal in "
            f"{_n(w['value'])} [{_n(w['low'])}, {_n(w['high'])}] of them; the runner-up, `{b['runner_up']}`, in "
            f"{_n(r['value'])} [{_n(r['low'])}, {_n(r['high'])}]: {_n(b['difference'], True)} "
            f"[{_n(b['low'], True)}, {_n(b['high'], True)}], "
            f"{'significant' if b['holds'] else 'not significant'} (Holm p = {b['p_holm']:.3g}).")
    if "oracle-gap" in mine.index:
        g = mine.loc["oracle-gap"]
        text += (f" The oracle, which identifies the true state, reaches {_n(g['winner_value'])}: `{b['winner']}` is "
                 f"{_n(g['difference'], True)} [{_n(g['low'], True)}, {_n(g['high'], True)}] from it"
                 f"{', significantly below' if g['holds'] else ', not significantly below'}.")
    if b["winner"] in value["loop_accuracy"].index:
        a = value["loop_accuracy"].loc[b["winner"]]
        text += (f" It identifies the state right in {_n(a['value'])} [{_n(a['low'])}, {_n(a['high'])}] of the "
                 "control periods of its executions.")
    return [text, "", "95 % hierarchical bootstrap intervals (training sets, then executions, then training seeds)."]


def render_page(out: str | Path, figures: dict[str, str] | None = None) -> str:
    """The text of ``OUT/RESULTS.md`` from the study's tables (see the module docstring);
    ``figures`` maps a group to its figure's file name."""
    out = Path(out)
    intervals, claims, scores = _tables(out)
    figures = figures or {}
    lines = [f"# Results: {out.resolve().name}", "",
             "Made by `contactbench report` from this folder's tables alone (`intervals.parquet`, `verdicts.parquet`, "
             "`scores.parquet`: load them with pandas). Intervals are 95 % hierarchical bootstrap intervals over "
             "dataset seeds, test episodes and training seeds; a difference to the best is taken at the level of the "
             "Holm step that decides it, and it is significant exactly when that interval excludes zero.", "",
             "## The answer", "", *headline(out), "", "## The metrics", ""]
    shown = [m for m in METRIC_NAMES if m in set(intervals["metric"])]
    lines += [f"- **{METRIC_NAMES[m]}** (`{m}`): {METRIC_TEXT.get(m, '')}." for m in shown]
    lines += ["", "## Where the numbers come from", "", *_provenance_lines(out),
              "", f"{scores[['group', 'dataset_seed', 'method', 'training_seed']].drop_duplicates().shape[0]} cells, "
              f"{int((scores.drop_duplicates(['group', 'dataset_seed', 'method', 'training_seed'])['fit'] == 'reused').sum())}"
              " of them on a fit made for another cell.", "", "## The claims", ""]
    for metric in shown:
        part = claims[claims["metric"] == metric]
        if len(part):
            lines += [f"**{METRIC_NAMES[metric]}**", ""]
            lines += [f"- {t}" for t in part["text"]]
            lines.append("")
    curves = [k for k in figures if k.startswith("curve:")]
    if curves:
        lines += ["## The learning curve", "",
                  "Every method trained on fewer of the nominal training episodes (the same test rows at every size; "
                  "`all`: every training episode, the nominal group), and compared with `analytic` trained on as many "
                  "(the claims above: the size from which a method stays significantly above it).", ""]
        lines += [f"![{k.split(':', 1)[1]}]({figures[k]})" for k in curves] + [""]
    for group, part in intervals[intervals["comparison"] == "best"].groupby("group", sort=False):
        condition = part["condition"].iloc[0]
        lines += [f"## {group}" + ("" if condition == "nominal" else f" (condition `{condition}`)"), ""]
        if group in figures:
            lines += [f"![{group}]({figures[group]})", ""]
        metrics = [m for m in shown if m in set(part["metric"])]
        lines += ["| method | kind | " + " | ".join(f"{METRIC_NAMES[m]} [95 %] (Δ best [Holm's level])" for m in metrics)
                  + " |", "|---|---|" + "---|" * len(metrics)]
        by = {m: part[part["metric"] == m].set_index("method") for m in metrics}
        first = by[metrics[0]].sort_values("value", ascending=False, kind="stable")
        for name in first.index:
            cells = []
            for m in metrics:
                if name not in by[m].index:
                    cells.append("–")
                    continue
                r = by[m].loc[name]
                text = f"{_n(r['value'])} [{_n(r['low'])}, {_n(r['high'])}]"
                if name != r["reference"]:
                    text += (f" ({_n(r['difference'], True)} [{_n(r['difference_low'], True)}, "
                             f"{_n(r['difference_high'], True)}]{' *' if r['significant'] else ''})")
                else:
                    text += " **best**"
                cells.append(text)
            lines.append(f"| `{name}` | {first.loc[name, 'kind']} | " + " | ".join(cells) + " |")
        # an execution group's bound, on the same executions: its value is each comparison's reference
        bound = intervals[(intervals["group"] == group) & (intervals["comparison"] == "vs-oracle")]
        if len(bound):
            values = []
            for m in metrics:
                of = bound[bound["metric"] == m]
                values.append(of.iloc[0]["value"] - of.iloc[0]["difference"] if len(of) else math.nan)
            lines.append("| `oracle` | bound | " + " | ".join(f"{_n(v)} (the true state)" for v in values) + " |")
        rows, episodes, seeds = (int(part[c].iloc[0]) for c in ("rows", "episodes", "dataset_seeds"))
        lines += ["", f"`*`: significantly below the best. {metrics[0]}: {rows} rows, {episodes} test episodes over "
                      f"{seeds} dataset seeds.", ""]
    return "\n".join(lines).rstrip() + "\n"


def _figure(part, path: Path) -> str:
    """One group's methods on the figure metrics, each value with its interval, the best marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    metrics = [m for m in FIGURE_METRICS if m in set(part["metric"])]
    order = (part[part["metric"] == metrics[0]].sort_values("value", kind="stable")["method"].tolist())
    fig, axes = plt.subplots(1, len(metrics), figsize=(4.2 * len(metrics), 0.32 * len(order) + 1.4), sharey=True,
                             squeeze=False)
    for ax, metric in zip(axes[0], metrics):
        rows = part[part["metric"] == metric].set_index("method")
        for y, name in enumerate(order):
            if name not in rows.index:
                continue
            r = rows.loc[name]
            best = name == r["reference"]
            filled = best or not r["significant"]
            ax.errorbar(r["value"], y, xerr=[[max(r["value"] - r["low"], 0)], [max(r["high"] - r["value"], 0)]],
                        fmt="o", color="C3" if best else "C0", mfc=("C3" if best else "C0") if filled else "white",
                        ms=5, capsize=2)
        ax.set_title(METRIC_NAMES[metric], fontsize=10)
        ax.set_yticks(range(len(order)), order, fontsize=8)
        ax.grid(axis="x", alpha=0.3)
    fig.suptitle(f"{part['group'].iloc[0]}: value and 95 % interval (red: the best; hollow: significantly below it)",
                 fontsize=10)
    save_figure(fig, path, tight=True)
    return path.name


def _curve_figure(part, path: Path) -> str:
    """One task's learning curve: each method's value and interval against its training episodes
    (the nominal group, every training episode, as ``all`` at the right)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    metrics = [m for m in FIGURE_METRICS if m in set(part["metric"])]
    sizes = sorted({int(v) for v in part["train_episodes"] if v != ALL})
    x = {**{str(v): float(v) for v in sizes}, ALL: 2.0 * sizes[-1]}
    fig, axes = plt.subplots(1, len(metrics), figsize=(4.6 * len(metrics), 3.6), squeeze=False)
    for ax, metric in zip(axes[0], metrics):
        rows = part[part["metric"] == metric]
        for k, (name, line) in enumerate(rows.groupby("method", sort=False)):
            line = line.assign(x=line["train_episodes"].map(x)).sort_values("x")
            shift = 1.0 + 0.02 * (k - 3)        # side by side, not on top of each other
            ax.errorbar(line["x"] * shift, line["value"], yerr=[(line["value"] - line["low"]).clip(lower=0),
                                                                (line["high"] - line["value"]).clip(lower=0)],
                        fmt="o-", ms=3, capsize=2, lw=1, label=name)
        ax.set_xscale("log")
        ax.set_xticks(list(x.values()), list(x), fontsize=8)
        ax.minorticks_off()
        ax.set_xlabel("training episodes")
        ax.set_title(METRIC_NAMES[metric], fontsize=10)
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=7)
    fig.suptitle(f"{part['task'].iloc[0]}: the learning curve, value and 95 % interval", fontsize=10)
    save_figure(fig, path, tight=True)
    return path.name


def figure_names(out: str | Path) -> dict[str, str]:
    """The figures a study's results page shows, from its tables: each group's
    (``results-GROUP.png``) and each task's learning curve (key ``curve:TASK``,
    ``results-TASK-curve.png``), as the page names them.

    Parameters
    ----------
    out : str or Path
        A study folder with its tables.

    Returns
    -------
    dict of str to str
    """
    intervals, _, _ = _tables(Path(out))
    best = intervals[intervals["comparison"] == "best"]
    names = {g: f"results-{g.replace('@', '-')}.png" for g in best["group"].unique()}
    curve = best[best["train_episodes"].fillna("") != ""] if "train_episodes" in best else best.iloc[:0]
    names.update({f"curve:{t}": f"results-{t}-curve.png" for t, part in curve.groupby("task")
                  if part["train_episodes"].nunique() > 1})
    return names


def write_page(out: str | Path, *, overwrite: bool = False) -> Path:
    """Write ``OUT/RESULTS.md`` and its figures (:func:`figure_names`) from the study's tables;
    an earlier page is replaced only with ``overwrite`` (the write rule of
    :mod:`contactbench.outputs`). Returns the page's path."""
    out = Path(out)
    intervals, _, _ = _tables(out)
    best = intervals[intervals["comparison"] == "best"]
    names = figure_names(out)
    for path in [out / PAGE, *(out / n for n in names.values())]:
        claim_file(path, "report", overwrite=overwrite)
    figures = {}
    for key, name in names.items():
        if key.startswith("curve:"):
            task = key.removeprefix("curve:")
            curve = best[(best["task"] == task) & (best["train_episodes"].fillna("") != "")]
            figures[key] = _curve_figure(curve, out / name)
        else:
            figures[key] = _figure(best[best["group"] == key], out / name)
    page = out / PAGE
    write_text_atomic(page, render_page(out, figures))
    for path in [page, *(out / n for n in figures.values())]:
        record_file(path, "report")
    return page
