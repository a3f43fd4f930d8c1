"""The comparison's report: ``report.md``, its figures, and the terminal table.

Everything is drawn from the :class:`~contactbench.evaluation.results.ComparisonResults` that
:func:`contactbench.evaluation.compare.compare` measured (``results.json``), so the report's
numbers are the logged ones.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from contactbench.evaluation.results import ComparisonResults
from contactbench.evaluation.statistics import MIN_EPISODES, MIN_SUBSET_ROWS
from contactbench.extras import require

__all__ = ["write_report", "terminal_table", "TABLE_METRICS", "sample_warnings", "answer_line"]

TABLE_METRICS = ("accuracy", "hard_ambiguity_accuracy", "contact_accuracy", "macro_f1", "ece",
                 "train_seconds", "latency_us", "latency_single_us")
ANSWER_METRICS = (("accuracy", "accuracy"), ("hard_ambiguity_accuracy", "hard-ambiguity accuracy"),
                  ("prior_defeating_accuracy", "prior-defeating accuracy"))
HARD_TEXT = ("accuracy on the rows in contact whose default analytic candidate set holds more than one state "
             "(where the analysis alone cannot decide; free space left out), the study's definition")


def sample_warnings(test_episodes: int, subset_rows: int, subset_episodes: int, unseen: Sequence[str],
                    subset: str = "hard-ambiguity") -> list[str]:
    """The sentences a report opens with when its test split cannot support what it shows:
    too few test episodes (:data:`MIN_EPISODES`: no difference is then called significant), a
    subset metric on too few rows or episodes, test states never seen in training. Empty when
    none applies. Used by the comparison's report and the study's, so both say the same."""
    out = []
    if test_episodes < MIN_EPISODES:
        out.append(f"**Small test split**: {test_episodes} test episodes (fewer than {MIN_EPISODES}). Intervals from "
                   "so few episodes understate the spread, and no difference is called significant: these numbers "
                   "show that the methods run, not which is best.")
    short = ([f"fewer than {MIN_SUBSET_ROWS} rows"] if subset_rows < MIN_SUBSET_ROWS else []) + \
        ([f"fewer than {MIN_EPISODES} episodes"] if subset_episodes < MIN_EPISODES else [])
    if short:
        out.append(f"**The {subset} subset is small**: {subset_rows} rows from {subset_episodes} episodes "
                   f"({' and '.join(short)}): its figures are not meaningful.")
    if len(unseen):
        out.append(f"**States in the test split never seen in training**: {', '.join(unseen)} (a learned model "
                   "cannot name a state it never saw; the analytic candidates can).")
    return out


def answer_line(label: str, stats: dict) -> str:
    """One line of a report's first screen from a :func:`~contactbench.evaluation.statistics.paired_bootstrap` result with ``rows``:
    the best method, its value and interval, P(best), and what the sample allows one to say of
    the others. The comparison's report and the study's both write it.

    Parameters
    ----------
    label : str
        The metric's name as the report shows it.
    stats : dict
        :func:`~contactbench.evaluation.statistics.paired_bootstrap`'s result, with ``rows`` added.

    Returns
    -------
    str
    """
    best = stats["best"]
    b = stats["methods"][best]
    tied = [n for n, e in stats["methods"].items() if n != best and not e.get("significant", False)]
    n_eps = stats.get("episodes", 0)
    verdict = (f"nothing is called significant on {n_eps} episode{'s' if n_eps != 1 else ''}"
               if stats.get("few_episodes") else
               "no other method is significantly worse" if len(tied) == len(stats["methods"]) - 1 else
               f"not significantly better than {', '.join(f'`{n}`' for n in tied)}" if tied else
               "significantly better than every other method")
    interval = (f"[{b['lo']:.3f}, {b['hi']:.3f}]" if np.isfinite(b["lo"]) else "(no interval: one episode)")
    episodes = f"{n_eps} episode{'s' if n_eps != 1 else ''}"
    return (f"- **{label}** ({stats['rows']} rows, {episodes}): best `{best}` {b['value']:.3f} {interval}"
            f"{' (saturated)' if b['saturated'] else ''}, P(best) {b['p_best']:.2f}; {verdict}.")


def _fmt(v, digits=3) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    return f"{v:.{digits}f}"


def _interval(m: dict, key: str) -> str:
    return f"{_fmt(m.get(key))} [{_fmt(m.get(key + '_lo'))}, {_fmt(m.get(key + '_hi'))}]"


def terminal_table(results: ComparisonResults) -> str:
    """The method × metric table printed at the end of a comparison."""
    w = max([17, *(len(n) + 2 for n in results.methods)])      # a user's classifier's path is long
    head = f"{'method':<{w}}{'accuracy [95% CI]':>26}{'hard-ambiguity [95% CI]':>27}{'contact':>9}{'F1':>7}" \
           f"{'ECE':>7}{'train s':>9}{'µs/sample':>11}"
    if any("ood_accuracy" in e.metrics for e in results.methods.values()):
        head += f"{'ood acc':>9}{'ood hard':>9}"
    lines = [head, "-" * len(head)]
    for name, e in results.methods.items():
        m = e.metrics
        row = (f"{name:<{w}}{_interval(m, 'accuracy'):>26}{_interval(m, 'hard_ambiguity_accuracy'):>27}"
               f"{_fmt(m['contact_accuracy']):>9}{_fmt(m['macro_f1']):>7}{_fmt(m['ece']):>7}"
               f"{_fmt(m['train_seconds'], 1):>9}{_fmt(m['latency_us'], 1):>11}")
        if "ood_accuracy" in m:
            row += f"{_fmt(m['ood_accuracy']):>9}{_fmt(m.get('ood_hard_ambiguity_accuracy')):>9}"
        lines.append(row)
    note = "" if results.hard_ambiguity_meaningful else \
        f"  (fewer than {MIN_SUBSET_ROWS} rows or {MIN_EPISODES} episodes: not meaningful)"
    lines.append(f"hard-ambiguity test rows: {results.hard_ambiguity_count} from {results.hard_ambiguity_episodes} "
                 f"episodes{note}")
    return "\n".join(lines)


def _bars(out: Path, results: ComparisonResults) -> str:
    import matplotlib.pyplot as plt

    names = list(results.methods)
    fig, ax = plt.subplots(figsize=(max(8, 0.7 * len(names) + 3), 4.5))
    x = np.arange(len(names))
    for k, (key, label) in enumerate((("accuracy", "accuracy"),
                                      ("hard_ambiguity_accuracy", "hard-ambiguity accuracy"))):
        vals = np.array([results.methods[n].metrics[key] for n in names], dtype=float)
        lo = np.array([results.methods[n].metrics.get(key + "_lo", np.nan) for n in names], dtype=float)
        hi = np.array([results.methods[n].metrics.get(key + "_hi", np.nan) for n in names], dtype=float)
        err = np.nan_to_num(np.stack([vals - lo, hi - vals]), nan=0.0)
        ax.bar(x + (k - 0.5) * 0.38, vals, 0.38, yerr=err, capsize=2, label=label)
    ax.set_xticks(x, names, rotation=35, ha="right", fontsize=8)
    # the axis starts near the lowest interval, not at 0, so that 0.89 and 0.95 look different
    lows = [results.methods[n].metrics.get(k + "_lo") for n in names for k in ("accuracy", "hard_ambiguity_accuracy")]
    lows = [v for v in lows if v is not None and math.isfinite(v)]
    ax.set_ylim(max(0.0, min(lows, default=0.0) - 0.03), 1.005)
    ax.set_ylabel("share of test samples (axis does not start at 0)")
    ax.set_title("accuracy and hard-ambiguity accuracy (95 % paired bootstrap intervals over episodes)", fontsize=10)
    ax.legend(fontsize=8, loc="lower right")
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "accuracy.png", dpi=110)
    plt.close(fig)
    return "accuracy.png"


def _confusions(out: Path, results: ComparisonResults) -> list[str]:
    """One confusion matrix per method over the states that occur in its test rows (as truth or
    as its answer) — not the whole catalogue, whose rows are mostly empty — coloured by the row's
    share and written with counts."""
    import matplotlib.pyplot as plt

    files = []
    for name, e in results.methods.items():
        labels = list(e.confusion_labels)
        c = np.array(e.confusion, dtype=float).reshape(len(labels), len(labels))
        rows = c.sum(axis=1, keepdims=True)
        share = np.divide(c, rows, out=np.zeros_like(c), where=rows > 0)
        n = len(labels)
        side = 2.8 + 0.42 * n
        fig, ax = plt.subplots(figsize=(side + 1.2, side))
        im = ax.imshow(share, cmap="Blues", vmin=0, vmax=1)
        ax.set_xticks(range(n), labels, rotation=60, ha="right", fontsize=8)
        ax.set_yticks(range(n), [f"{s} ({int(r)})" for s, r in zip(labels, rows[:, 0])], fontsize=8)
        ax.set_xlabel("predicted")
        ax.set_ylabel("true (test rows)")
        for i, j in zip(*np.nonzero(c)):               # the counts, where there are any
            ax.text(j, i, f"{int(c[i, j])}", ha="center", va="center", fontsize=7,
                    color="white" if share[i, j] > 0.5 else "black")
        ax.set_title(f"{name}: confusion over the {n} states that occur\n(colour: share of the true state's rows; "
                     "numbers: rows)", fontsize=9)
        fig.colorbar(im, ax=ax, fraction=0.04)
        fig.tight_layout()
        f = f"confusion-{name}.png"
        fig.savefig(out / f, dpi=100)
        plt.close(fig)
        files.append(f)
    return files


def top_confusions(e, k: int = 5) -> list[tuple[str, str, int]]:
    """A method's ``k`` most frequent errors ``(true, predicted, rows)`` on the test split."""
    labels = list(e.confusion_labels)
    c = np.array(e.confusion, dtype=np.int64).reshape(len(labels), len(labels))
    np.fill_diagonal(c, 0)
    order = np.argsort(-c, axis=None, kind="stable")[:k]
    return [(labels[i], labels[j], int(c[i, j])) for i, j in zip(*np.unravel_index(order, c.shape)) if c[i, j] > 0]


def _reliability(out: Path, results: ComparisonResults) -> str | None:
    """Reliability diagrams: per family, each method's accuracy against its confidence (the
    diagonal is perfect calibration); the legend gives each method's ECE."""
    import matplotlib.pyplot as plt

    families = {}
    for name, e in results.methods.items():
        if e.reliability and e.reliability.get("confidence"):
            families.setdefault(e.kind, []).append(name)
    if not families:
        return None
    most = max(len(v) for v in families.values())
    fig, axes = plt.subplots(1, len(families), figsize=(4.8 * len(families), 4.6 + 0.18 * (most + 1) // 2),
                             squeeze=False)
    for ax, (kind, names) in zip(axes[0], families.items()):
        ax.plot([0, 1], [0, 1], color="0.6", lw=0.8, ls=":")
        for i, name in enumerate(names):
            col, (ls, marker) = _style(i)
            r = results.methods[name].reliability
            ax.plot(r["confidence"], r["accuracy"], ls=ls, marker=marker, ms=3, color=col,
                    label=f"{name} (ECE {results.methods[name].metrics.get('ece', float('nan')):.3f})")
        ax.set_xlabel("confidence (highest probability)")
        ax.set_ylabel("accuracy in the bin")
        ax.set_title(f"{kind} methods", fontsize=10)
        ax.set_xlim(0, 1.02)
        ax.set_ylim(0, 1.02)
        ax.grid(alpha=0.3)
        # below the axes, where it covers no curve
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.15), ncol=2, frameon=False)
    fig.tight_layout()
    fig.savefig(out / "reliability.png", dpi=110)
    plt.close(fig)
    return "reliability.png"


def _style(i: int) -> tuple[str, tuple[str, str]]:
    """A distinct colour (tab10, saturated enough to read as text) and a line style and marker
    for the ``i``-th line; the style changes every ten lines."""
    matplotlib = require("matplotlib")

    colours = matplotlib.colormaps["tab10"].colors
    styles = (("-", "o"), ("--", "s"), ("-.", "^"), (":", "D"))
    return colours[i % len(colours)], styles[(i // len(colours)) % len(styles)]


def _efficiency(out: Path, results: ComparisonResults) -> str | None:
    """The data-efficiency curves as small multiples: one column per family (analytic, learned,
    hybrid, ...), one row per metric, so each panel holds a few lines that can be told apart,
    each labelled at its end."""
    import matplotlib.pyplot as plt

    curve = results.efficiency
    if not curve:
        return None
    pts = curve.points
    families: dict = {}
    for name in curve.methods:
        families.setdefault(results.methods[name].kind if name in results.methods else "other", []).append(name)
    metrics = (("accuracy", "accuracy"), ("hard_ambiguity_accuracy", "hard-ambiguity accuracy"))
    finite = {key: [v for c in curve.methods.values() for v in np.atleast_1d(c.get(key, np.nan)) if np.isfinite(v)]
              for key, _ in metrics}
    fig, axes = plt.subplots(len(metrics), len(families), figsize=(4.3 * len(families), 3.4 * len(metrics)),
                             sharex=True, squeeze=False)
    for col, (kind, names) in enumerate(families.items()):
        for row, (key, title) in enumerate(metrics):
            ax = axes[row, col]
            low = max(0.0, min(finite[key], default=0.0) - 0.03)
            ends = []
            for i, name in enumerate(names):
                c = curve.methods[name]
                colour, style = _style(i)
                values = [c[key]] * len(pts) if c["flat"] else c[key]
                ax.plot(pts, values, marker=None if c["flat"] else style[1], ls=":" if c["flat"] else style[0],
                        color=colour, lw=1.2)
                if np.isfinite(values[-1]):
                    ends.append((values[-1], name + (" (not refitted)" if c["flat"] else ""), colour))
            # direct labels at the lines' ends, spread apart where the lines end close together
            for (v, text, colour), at in zip(ends, _spread([e[0] for e in ends], 0.055 * (1.005 - low), low, 1.005)):
                ax.annotate(text, (pts[-1], v), xytext=(pts[-1] * 1.15, at), textcoords="data", va="center",
                            fontsize=6, color=colour, arrowprops={"arrowstyle": "-", "color": colour, "lw": 0.5})
            ax.set_xscale("log")
            ax.set_xticks(pts, [str(p) for p in pts])
            ax.minorticks_off()
            ax.set_xlim(pts[0] * 0.8, pts[-1] * 4.0)      # room for the labels at the right
            ax.set_ylim(low, 1.005)
            ax.grid(alpha=0.3)
            ax.set_title(f"{kind}: {title}", fontsize=9)
            if row == len(metrics) - 1:
                ax.set_xlabel("training episodes")
            if col == 0:
                ax.set_ylabel(f"{title} (test split)")
    fig.suptitle("data efficiency: every method refitted on the same training subsets (one test split, no interval: "
                 "a demo of the trend)", fontsize=9)
    fig.tight_layout()
    fig.savefig(out / "efficiency.png", dpi=110)
    plt.close(fig)
    return "efficiency.png"


def _answer(results: ComparisonResults) -> list[str]:
    """The report's first screen: for accuracy and hard-ambiguity accuracy, the best method with
    its interval and P(best), every other method's paired difference to it, and what the sample
    size allows one to say."""
    lines = ["## The answer", "",
             "**The question**: which method names the contact state best on these test episodes, and how sure "
             "can we be?", ""]
    for w in sample_warnings(results.test_episodes, results.hard_ambiguity_count, results.hard_ambiguity_episodes,
                             results.unseen_test_states):
        lines += [w, ""]
    for metric, label in ANSWER_METRICS:
        s = results.paired.get(metric)
        if not s:
            continue
        lines.append(answer_line(label, s))
    first = results.paired.get("accuracy")
    if first:
        shown = [(m, label) for m, label in ANSWER_METRICS if m in results.paired]
        lines += ["", "Each method's value and its paired difference to the best of each metric (method − best, over "
                      "the same resampled test episodes, with its interval at the level of the Holm step that decides "
                      "it; `*` where that interval excludes zero: below the best after Holm's correction). "
                      "*Prior-defeating*: the hard-ambiguity rows where the training prior over the "
                      f"candidates is wrong ({results.prior_defeating_count} rows; `analytic`, which answers that prior, "
                      "scores 0 there by construction).", "",
                  "| method | " + " | ".join(label for _, label in shown) + " |", "|---|" + "---|" * len(shown)]

        def cell(s: dict, n: str) -> str:
            e = s["methods"].get(n)
            if e is None:
                return "–"
            if n == s["best"]:
                return f"{_fmt(e['value'])} (best)"
            return (f"{_fmt(e['value'])} ({e['diff']:+.3f} [{_fmt(e['diff_lo'])}, {_fmt(e['diff_hi'])}]"
                    f"{' *' if e['significant'] else ''})")

        for n in sorted(first["methods"], key=lambda n: -first["methods"][n]["value"]):
            lines.append(f"| `{n}` | " + " | ".join(cell(results.paired[m], n) for m, _ in shown) + " |")
    return lines + [""]


def _spread(values: list[float], gap: float, low: float, high: float) -> list[float]:
    """Label heights for lines ending at ``values``: each as near its line's end as it can be
    while no two labels are closer than ``gap``, kept within ``[low, high]`` where room allows."""
    order = np.argsort(values, kind="stable")
    at = np.array(values, dtype=float)[order]
    for k in range(1, len(at)):                      # push up from the lowest
        at[k] = max(at[k], at[k - 1] + gap)
    if len(at):                                      # then down from the highest, under the top
        at[-1] = min(at[-1], high)
        for k in range(len(at) - 2, -1, -1):
            at[k] = min(at[k], at[k + 1] - gap)
    out = np.empty(len(at))
    out[order] = at
    return out.tolist()


def write_report(out: Path, results: ComparisonResults) -> Path:
    """Write ``out/report.md`` and its PNGs from ``results``; returns the report's path."""
    matplotlib = require("matplotlib")

    matplotlib.use("Agg")
    out = Path(out)
    bars = _bars(out, results)
    confusions = _confusions(out, results)
    eff = _efficiency(out, results)
    calib = _reliability(out, results)
    methods = results.methods
    lines = [f"# contactbench comparison: {results.task}", ""]
    if results.note:
        lines += [f"> **{results.note}**", ""]
    lines += _answer(results)
    lines += ["## The data", "",
              f"Dataset `{results.dataset}` (content_hash `{results.content_hash[:16]}…`), "
              f"contactbench {results.version}. Rows: train {results.rows['train']}, "
              f"val {results.rows['val']}, test {results.rows['test']} from {results.test_episodes} episodes (other "
              "and outside rows neither train nor score)."]
    if results.ood:
        o = results.ood
        lines.append(f"Out-of-distribution: `{o['dataset']}` ({o['rows']} rows, deviations {o['deviations']}), "
                     "scored with the same fitted models (`ood_` metrics).")
    lines += [f"Hard-ambiguity test rows (in contact, with more than one default analytic candidate): "
              f"{results.hard_ambiguity_count} from {results.hard_ambiguity_episodes} episodes."]
    lines += ["", "## Methods and metrics (test split, 95 % paired bootstrap intervals over episodes)", ""]
    cols = ["method", "accuracy", "hard-ambiguity accuracy", "contact accuracy", "macro F1", "ECE",
            "other", "outside", "train s", "µs/sample", "µs single"]
    if any("ood_accuracy" in e.metrics for e in methods.values()):
        cols += ["ood accuracy", "ood hard-ambiguity"]
    lines += ["Columns: *accuracy* — share of test rows whose state is right; *hard-ambiguity accuracy* — "
              f"{HARD_TEXT}; *contact accuracy* — accuracy on the rows in contact (true state not E0); "
              "*macro F1* — mean F1 over the states present; *ECE* — expected calibration error of the highest "
              "probability over 15 bins (for the analytic methods, of their prior spread over the candidates: "
              "how well the training frequencies calibrate a set-valued answer); *other* / *outside* — shares of the "
              "test split left out (label `other`; sensed pose outside the workspace); *train s* — fitting time; "
              "*µs/sample* — batch prediction time per row; *µs single* — one row alone (median of 20).", "",
              f"Settings of the learned methods: {results.settings}.", ""]
    lines += ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for name, e in methods.items():
        m = e.metrics
        row = [f"`{name}`", _interval(m, "accuracy"), _interval(m, "hard_ambiguity_accuracy"),
               _fmt(m["contact_accuracy"]), _fmt(m["macro_f1"]), _fmt(m["ece"]), _fmt(m["other_fraction"], 4),
               _fmt(m["outside_fraction"], 4), _fmt(m["train_seconds"], 1), _fmt(m["latency_us"], 1),
               _fmt(m["latency_single_us"], 0)]
        if "ood accuracy" in cols:
            row += [_interval(m, "ood_accuracy") if "ood_accuracy" in m else "–",
                    _interval(m, "ood_hard_ambiguity_accuracy") if "ood_accuracy" in m else "–"]
        lines.append("| " + " | ".join(row) + " |")
    analytic = {n: e for n, e in methods.items() if e.kind == "analytic"}
    if analytic:
        lines += ["", "## The analytic methods' candidate sets (test split)", "",
                  "| method | soundness | unique rate | mean candidates | empty rate |", "|---|---|---|---|---|"]
        for n, e in analytic.items():
            m = e.metrics
            lines.append(f"| `{n}` | {_fmt(m.get('soundness'), 4)} | {_fmt(m.get('unique_rate'))} | "
                         f"{_fmt(m.get('mean_candidates'), 2)} | {_fmt(m.get('empty_rate'), 4)} |")
    lines += ["", f"![accuracy]({bars})", ""]
    if calib:
        lines += ["## Calibration", "",
                  "Reliability diagrams (15 equal-width confidence bins). For the analytic methods the probability "
                  "is the training prior spread over the candidates, so their curve says how well training "
                  "frequencies calibrate a set-valued answer.", "", f"![reliability]({calib})", ""]
    first = next(iter(methods.values()))
    if first.pair_accuracy:
        lines += ["## Where the ambiguity lies", "",
                  "The most frequent candidate sets of the default analytic classifier on the hard-ambiguity test "
                  "rows, and each method's accuracy on them:", ""]
        sets = list(first.pair_accuracy)
        lines += ["| candidate set | samples | best | " + " | ".join(f"`{n}`" for n in methods) + " |",
                  "|---|---|---|" + "---|" * len(methods)]
        for s in sets:
            count = first.pair_accuracy[s]["count"]
            accs = [_fmt(methods[n].pair_accuracy.get(s, {}).get("accuracy")) for n in methods]
            scores = {n: methods[n].pair_accuracy.get(s, {}).get("accuracy", -1.0) for n in methods}
            top = max(scores.values())
            tied = [n for n, v in scores.items() if v >= top - 1e-12]
            best = f"`{tied[0]}`" if len(tied) == 1 else f"{len(tied)} tied"
            lines.append(f"| {s.replace('|', ', ')} | {count} | {best} | " + " | ".join(accs) + " |")
        lines.append("")
    if eff:
        lines += ["## Data efficiency", "", f"Training episodes: {results.efficiency.points}; "
                  "every method is refitted on the same training subsets (the analytic ones learn their tie-break "
                  "prior, the filters their transitions, from the training rows).", "", f"![efficiency]({eff})", ""]
    lines += ["## Per-state recall (test split)", "",
              "Each state's recall, and (second column) its test rows and the training rows it was learned from.",
              ""]
    test_rows = results.state_rows.get("test", {})
    train_rows = results.state_rows.get("train", {})
    states = [s for s in (results.states or first.confusion_labels) if s in test_rows] or list(first.recall)
    lines += ["| state | test / train rows | " + " | ".join(f"`{n}`" for n in methods) + " |",
              "|---|---|" + "---|" * len(methods)]
    for s in states:
        lines.append(f"| {s} | {test_rows.get(s, '–')} / {train_rows.get(s, 0)} | "
                     + " | ".join(_fmt(methods[n].recall.get(s)) for n in methods) + " |")
    lines += ["", "## The errors that remain", "",
              "Each method's most frequent confusions on the test split (true → predicted, rows):", "",
              "| method | most frequent errors |", "|---|---|"]
    for n, e in methods.items():
        errors = top_confusions(e)
        lines.append(f"| `{n}` | " + ("; ".join(f"{t} → {p} ({k})" for t, p, k in errors) or "none") + " |")
    lines += ["", "## Confusion matrices", ""] + [f"![{f}]({f})" for f in confusions] + [""]
    path = out / "report.md"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path
