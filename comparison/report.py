"""The comparison's report: ``report.md``, its figures, and the terminal table.

Everything is drawn from the :class:`~contactbench.comparison.results.ComparisonResults` that
:func:`contactbench.comparison.compare.compare` measured (``results.json``), so the report's
numbers are the logged ones.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from contactbench.comparison.results import ComparisonResults

__all__ = ["write_report", "terminal_table", "TABLE_METRICS"]

TABLE_METRICS = ("accuracy", "ambiguity_resolution_accuracy", "contact_accuracy", "macro_f1", "ece",
                 "train_seconds", "latency_us", "latency_single_us")


def _fmt(v, digits=3) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    return f"{v:.{digits}f}"


def _interval(m: dict, key: str) -> str:
    return f"{_fmt(m.get(key))} [{_fmt(m.get(key + '_lo'))}, {_fmt(m.get(key + '_hi'))}]"


def terminal_table(results: ComparisonResults) -> str:
    """The method × metric table printed at the end of a comparison."""
    head = f"{'method':<17}{'accuracy [95% CI]':>26}{'ambiguity-res. [95% CI]':>27}{'contact':>9}{'F1':>7}" \
           f"{'ECE':>7}{'train s':>9}{'µs/sample':>11}"
    if any("ood_accuracy" in e.metrics for e in results.methods.values()):
        head += f"{'ood acc':>9}{'ood amb':>9}"
    lines = [head, "-" * len(head)]
    for name, e in results.methods.items():
        m = e.metrics
        row = (f"{name:<17}{_interval(m, 'accuracy'):>26}{_interval(m, 'ambiguity_resolution_accuracy'):>27}"
               f"{_fmt(m['contact_accuracy']):>9}{_fmt(m['macro_f1']):>7}{_fmt(m['ece']):>7}"
               f"{_fmt(m['train_seconds'], 1):>9}{_fmt(m['latency_us'], 1):>11}")
        if "ood_accuracy" in m:
            row += f"{_fmt(m['ood_accuracy']):>9}{_fmt(m['ood_ambiguity_resolution_accuracy']):>9}"
        lines.append(row)
    note = "" if results.ambiguity_meaningful else "  (fewer than 500 ambiguous samples from 10 episodes: not meaningful)"
    lines.append(f"ambiguous test samples: {results.ambiguous_count} from {results.ambiguous_episodes} episodes{note}")
    return "\n".join(lines)


def _bars(out: Path, results: ComparisonResults) -> str:
    import matplotlib.pyplot as plt

    names = list(results.methods)
    fig, ax = plt.subplots(figsize=(max(8, 0.7 * len(names) + 3), 4.5))
    x = np.arange(len(names))
    for k, (key, label) in enumerate((("accuracy", "accuracy"),
                                      ("ambiguity_resolution_accuracy", "ambiguity-resolution accuracy"))):
        vals = np.array([results.methods[n].metrics[key] for n in names], dtype=float)
        lo = np.array([results.methods[n].metrics[key + "_lo"] for n in names], dtype=float)
        hi = np.array([results.methods[n].metrics[key + "_hi"] for n in names], dtype=float)
        err = np.nan_to_num(np.stack([vals - lo, hi - vals]), nan=0.0)
        ax.bar(x + (k - 0.5) * 0.38, vals, 0.38, yerr=err, capsize=2, label=label)
    ax.set_xticks(x, names, rotation=35, ha="right", fontsize=8)
    # the axis starts near the lowest interval, not at 0, so that 0.89 and 0.95 look different
    lows = [results.methods[n].metrics[k + "_lo"] for n in names for k in ("accuracy", "ambiguity_resolution_accuracy")]
    lows = [v for v in lows if v is not None and math.isfinite(v)]
    ax.set_ylim(max(0.0, min(lows, default=0.0) - 0.03), 1.005)
    ax.set_ylabel("share of test samples (axis does not start at 0)")
    ax.set_title("accuracy and ambiguity-resolution accuracy (95 % bootstrap intervals over episodes)", fontsize=10)
    ax.legend(fontsize=8, loc="lower right")
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "accuracy.png", dpi=110)
    plt.close(fig)
    return "accuracy.png"


def _confusions(out: Path, results: ComparisonResults) -> list[str]:
    import matplotlib.pyplot as plt

    files = []
    used = {s for e in results.methods.values() for s in e.confusion_labels}
    order = results.states or sorted(used)
    labels = [s for s in order if s in used]           # one label set for every method
    for name, e in results.methods.items():
        c = np.zeros((len(labels), len(labels)))
        at = [labels.index(s) for s in e.confusion_labels]
        c[np.ix_(at, at)] = np.array(e.confusion, dtype=float)
        rows = c.sum(axis=1, keepdims=True)
        share = np.divide(c, rows, out=np.zeros_like(c), where=rows > 0)
        n = len(labels)
        fig, ax = plt.subplots(figsize=(2.5 + 0.28 * n, 2 + 0.28 * n))
        im = ax.imshow(share, cmap="Blues", vmin=0, vmax=1)
        ax.set_xticks(range(n), labels, rotation=90, fontsize=6)
        ax.set_yticks(range(n), labels, fontsize=6)
        ax.set_xlabel("predicted")
        ax.set_ylabel("true")
        for i, j in zip(*np.nonzero(c)):               # the counts, where there are any
            ax.text(j, i, f"{int(c[i, j])}", ha="center", va="center", fontsize=4,
                    color="white" if share[i, j] > 0.5 else "black")
        ax.set_title(f"{name}: confusion (colour: row share; numbers: rows)", fontsize=9)
        fig.colorbar(im, ax=ax, fraction=0.04)
        fig.tight_layout()
        f = f"confusion-{name}.png"
        fig.savefig(out / f, dpi=100)
        plt.close(fig)
        files.append(f)
    return files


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
    fig, axes = plt.subplots(1, len(families), figsize=(4.6 * len(families), 4.3), squeeze=False)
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
        ax.grid(alpha=0.3)
        ax.legend(fontsize=6, loc="upper left")
    fig.tight_layout()
    fig.savefig(out / "reliability.png", dpi=110)
    plt.close(fig)
    return "reliability.png"


def _style(i: int) -> tuple[str, tuple[str, str]]:
    """A distinct colour (tab20) and a line style and marker for the ``i``-th line."""
    import matplotlib

    colours = matplotlib.colormaps["tab20"].colors
    styles = (("-", "o"), ("--", "s"), ("-.", "^"), (":", "D"))
    return colours[i % len(colours)], styles[(i // len(colours) + i) % len(styles)]


def _efficiency(out: Path, results: ComparisonResults) -> str | None:
    import matplotlib.pyplot as plt

    curve = results.efficiency
    if not curve:
        return None
    pts = curve.points
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5), sharex=True)
    for ax, key, title in ((axes[0], "accuracy", "accuracy"),
                           (axes[1], "ambiguity_resolution_accuracy", "ambiguity-resolution accuracy")):
        for i, (name, c) in enumerate(curve.methods.items()):
            col, style = _style(i)
            if c["flat"]:
                ax.axhline(c[key], color=col, ls=":", lw=1, label=f"{name} (not refitted)")
            else:
                ax.plot(pts, c[key], marker=style[1], ls=style[0], color=col, label=name)
        ax.set_xscale("log")
        ax.set_xticks(pts, [str(p) for p in pts])
        ax.minorticks_off()
        ax.set_xlabel("training episodes")
        ax.set_ylabel(title)
        finite = [v for c in curve.methods.values() for v in np.atleast_1d(c[key]) if np.isfinite(v)]
        ax.set_ylim(max(0.0, min(finite, default=0.0) - 0.03), 1.005)
        ax.grid(alpha=0.3)
        ax.set_title(f"{title} against training episodes (test split)", fontsize=10)
    axes[1].legend(fontsize=7, loc="lower right", ncol=2)
    fig.tight_layout()
    fig.savefig(out / "efficiency.png", dpi=110)
    plt.close(fig)
    return "efficiency.png"


def write_report(out: Path, results: ComparisonResults) -> Path:
    """Write ``out/report.md`` and its PNGs from ``results``; returns the report's path."""
    import matplotlib

    matplotlib.use("Agg")
    out = Path(out)
    bars = _bars(out, results)
    confusions = _confusions(out, results)
    eff = _efficiency(out, results)
    calib = _reliability(out, results)
    methods = results.methods
    lines = [f"# contactbench comparison: {results.task}", "",
             f"Dataset `{results.dataset}` (content_hash `{results.content_hash[:16]}…`), "
             f"contactbench {results.version}. Rows: train {results.rows['train']}, "
             f"val {results.rows['val']}, test {results.rows['test']} (other and outside rows neither train "
             "nor score)."]
    if results.note:
        lines[2:2] = [f"> **{results.note}**", ""]
    if results.ood:
        o = results.ood
        lines.append(f"Out-of-distribution: `{o['dataset']}` ({o['rows']} rows, deviations {o['deviations']}), "
                     "scored with the same fitted models (`ood_` metrics).")
    note = "" if results.ambiguity_meaningful else \
        " **Fewer than 500 ambiguous samples from 10 episodes: the ambiguity-resolution figures are not meaningful.**"
    lines += [f"Ambiguous test samples (the default analytic classifier has more than one candidate): "
              f"{results.ambiguous_count} from {results.ambiguous_episodes} episodes.{note}"]
    if results.unseen_test_states:
        lines.append(f"States in the test split never seen in training: {', '.join(results.unseen_test_states)}.")
    lines += ["", "## Methods and metrics (test split, 95 % bootstrap intervals over episodes)", ""]
    cols = ["method", "accuracy", "ambiguity-resolution accuracy", "contact accuracy", "macro F1", "ECE",
            "other", "outside", "train s", "µs/sample", "µs single"]
    if any("ood_accuracy" in e.metrics for e in methods.values()):
        cols += ["ood accuracy", "ood ambiguity-res."]
    lines += ["Columns: *accuracy* — share of test rows whose state is right; *ambiguity-resolution accuracy* — "
              "accuracy on the ambiguous rows (the default analytic classifier has more than one candidate; free "
              "space included); *contact accuracy* — accuracy on the rows in contact (true state not E0); "
              "*macro F1* — mean F1 over the states present; *ECE* — expected calibration error of the highest "
              "probability over 15 bins (for the analytic methods, of their prior spread over the candidates: "
              "how well the training frequencies calibrate a set-valued answer); *other* / *outside* — shares of the "
              "test split left out (label `other`; sensed pose outside the workspace); *train s* — fitting time; "
              "*µs/sample* — batch prediction time per row; *µs single* — one row alone (median of 20).", "",
              f"Settings of the learned methods: {results.settings}.", ""]
    lines += ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for name, e in methods.items():
        m = e.metrics
        row = [f"`{name}`", _interval(m, "accuracy"), _interval(m, "ambiguity_resolution_accuracy"),
               _fmt(m["contact_accuracy"]), _fmt(m["macro_f1"]), _fmt(m["ece"]), _fmt(m["other_fraction"], 4),
               _fmt(m["outside_fraction"], 4), _fmt(m["train_seconds"], 1), _fmt(m["latency_us"], 1),
               _fmt(m["latency_single_us"], 0)]
        if "ood accuracy" in cols:
            row += [_interval(m, "ood_accuracy") if "ood_accuracy" in m else "–",
                    _interval(m, "ood_ambiguity_resolution_accuracy") if "ood_accuracy" in m else "–"]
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
                  "The most frequent candidate sets of the default analytic classifier on the ambiguous test "
                  "samples, and each method's accuracy on them:", ""]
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
    lines += ["", "## Confusion matrices", ""] + [f"![{f}]({f})" for f in confusions] + [""]
    path = out / "report.md"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path
