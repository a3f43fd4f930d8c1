"""The study's report (``study.md``) and the README's results section, from its aggregate."""

from __future__ import annotations

import numpy as np

from contactbench.evaluation.report import answer_line, sample_warnings
from contactbench.study.aggregate import HEADLINE_METRICS
from contactbench.study.results import StudyResults, nominal_value

__all__ = ["render_markdown", "METRIC_TEXT"]


def _fmt(v, digits=3) -> str:
    return "–" if v is None or not np.isfinite(v) else f"{v:.{digits}f}"

METRIC_TEXT = {
    "accuracy": "share of test rows whose state is right",
    "balanced_accuracy": "mean over true states of their recall (every state weighs the same)",
    "hard_ambiguity_accuracy": "accuracy on the rows in contact whose analytic candidate set has more than one "
                               "state: where the analysis alone cannot decide",
    "hard_ambiguity_balanced": "the same, as a mean over the true states of those rows",
    "prior_defeating_accuracy": "accuracy on the hard-ambiguity rows where the training prior over the candidates "
                                "(what `analytic` answers) names the wrong state: the rows that separate the "
                                "methods, since the prior alone solves most hard-ambiguity rows (`analytic` scores 0 "
                                "here by construction)",
    "e5_recall": "share of the jam's (E5) rows recognised as E5",
    "e6_recall": "share of E6's rows recognised as E6",
    "two_contact_recall": "share of the rows of any two-contact state recognised as some two-contact state",
    "success": "share of the executions of the plan, with the method identifying the state each control period, "
               "that reach the goal and hold it",
    "loop_accuracy": "share of those executions' control periods whose state (a catalogue state, the pose in the "
                     "workspace) the method identifies right: the rows a deployed classifier meets",
    "loop_hard_ambiguity_accuracy": "the same on the control periods whose analytic candidate set has more than one "
                                    "state",
}


def render_markdown(results: StudyResults) -> str:
    """The study's report: the question and the answer first, then one table per metric."""
    c = results["config"]
    on = c.get("training_seeds_on", "first")
    lines = ["# contactbench study", "",
             "**The question**: which classifier resolves ambiguous contact states best, and how sure are we?", "",
             f"Settings: tasks {', '.join(c['tasks'])}; dataset seeds {c['dataset_seeds']} of {c['episodes']} episodes "
             f"each (15 % test); training seeds {c['training_seeds']} for the learned and hybrid methods on "
             + {"every": "every dataset seed (under a condition: the first training seed)",
                "all": "every dataset seed, under every condition too"}.get(on, "the first dataset seed")
             + f"; {c['n_boot']} paired hierarchical bootstrap draws: the dataset seeds resampled, then "
             "each one's test episodes, then the models of its training seeds. "
             "A value's interval is its 95 % percentile interval; \"Δ best\" is the method's value minus the best "
             "method's, with its interval at the level of the Holm step that decides its comparison (so it excludes "
             "zero exactly when its Holm-adjusted p-value over the comparisons with the best is below 0.05: one rule "
             "of significance) and that p-value; P(best) is the share of "
             "draws in which the method scores highest. A metric at 1 on every draw is marked *saturated*. The "
             "intervals hold the spread over dataset seeds and, where a method has several training seeds, over "
             "those; on the dataset seeds with one training seed they leave that spread out (the table "
             "\"Training seeds\" shows it). A headline value pools the models of every training seed of a dataset "
             "seed; the per-seed tables and the means are the first training seed's.", ""]
    tuned = results.get("tuning") or {}
    if tuned:
        lines += [f"Every learned method and every filter ran with the parameters its validation search chose first "
                  f"({', '.join(f'`{n}`' for n in tuned['names'])}; on `{tuned['task']}`, scored by `{tuned['select']}`; "
                  "section \"The validation search\" at the end): the baselines are tuned with one budget.", ""]
    cells = results.get("cells", {})
    if cells and cells["finished"] < cells["total"]:
        lines += [f"**Incomplete**: {cells['finished']} of {cells['total']} cells are finished; a method appears in a "
                  "group only when every dataset seed of that group is finished for it (rerun the same command to "
                  "finish the study).", ""]
    for label, t in results["tasks"].items():
        if t.get("condition"):
            continue
        lines += [f"## Task `{label}`", "",
                  f"Test episodes per dataset seed: {t['test_episodes']} ({t['test_rows']} rows in all). "
                  "Test states never seen in training, per dataset seed: "
                  + ("; ".join(f"{s}: {', '.join(v)}" for s, v in t["unseen_test_states"].items() if v) or "none") + ".",
                  ""]
        hard = t["metrics"].get("hard_ambiguity_accuracy", {})
        caveats = sample_warnings(sum(t["test_episodes"]), hard.get("rows", 0), hard.get("episodes", 0),
                                   sorted({v for vs in t["unseen_test_states"].values() for v in vs}))
        for w in caveats:
            lines += [w, ""]
        lines += ["### The answer", ""]
        for metric in HEADLINE_METRICS:
            s = t["metrics"].get(metric)
            if not s:
                continue
            lines.append(answer_line(metric, s))
        families = {}
        for n, kind in t["methods"].items():
            families.setdefault(kind, []).append(n)
        key = "prior_defeating_accuracy" if "prior_defeating_accuracy" in t["metrics"] else "hard_ambiguity_accuracy"
        acc = t["metrics"].get(key)
        if acc:
            lines += ["", f"Where each family stands on {key.replace('_', ' ')} (its best member): " + "; ".join(
                f"{kind} `{max(ns, key=lambda n: acc['methods'][n]['value'])}` "
                f"{_fmt(max(acc['methods'][n]['value'] for n in ns))}" for kind, ns in families.items()) + "."]
        if f"study-{label}.png" in results.get("figures", []):
            lines += ["", f"![each method's value and interval, task {label}](study-{label}.png)"]
        if f"study-{label}-reliability.png" in results.get("figures", []):
            lines += ["", f"![reliability of each method's top-1 probability, task {label}]"
                          f"(study-{label}-reliability.png)"]
        lines += ["", "### Tables", ""]
        for metric in HEADLINE_METRICS:
            s = t["metrics"].get(metric)
            if not s:
                continue
            lines += [f"**{metric}**: {METRIC_TEXT[metric]}. Rows: {s['rows']} over {s['seeds']} dataset seeds.", "",
                      "| method | value [95 %] | Δ best [Holm's level] | p (Holm) | P(best) |", "|---|---|---|---|---|"]
            for n, e in sorted(s["methods"].items(), key=lambda kv: -kv[1]["value"]):
                sat = " *saturated*" if e["saturated"] else ""
                if n == s["best"]:
                    delta, p = "best", "–"
                else:
                    delta = f"{e['diff']:+.3f} [{e['diff_lo']:+.3f}, {e['diff_hi']:+.3f}]"
                    p = f"{e['p_holm']:.3g}{' *' if e['significant'] else ''}"
                lines.append(f"| `{n}` | {_fmt(e['value'])} [{_fmt(e['lo'])}, {_fmt(e['hi'])}]{sat} | {delta} | {p} | "
                             f"{e['p_best']:.2f} |")
            lines.append("")
        if t.get("confusions"):
            lines += ["**The errors that remain**: each method's most frequent confusions over the test rows of every "
                      "dataset seed (true → predicted, rows).", "", "| method | most frequent errors |", "|---|---|"]
            for n, errors in t["confusions"].items():
                lines.append(f"| `{n}` | " + ("; ".join(f"{a} → {b} ({k})" for a, b, k in errors) or "none") + " |")
            lines.append("")
        lines += ["**Detection delay and jam detection** (mean over dataset seeds): the time from a true state "
                  "change to the first of 3 consecutive right estimates (median and 95th percentile, ms), the share "
                  "of changes never followed before the next one (a state held for fewer than 3 samples cannot be "
                  "followed), F1 of E5 and of any two-contact state, accuracy on the states seen in training, and the "
                  "expected calibration error of the top-1 probability (15 bins; for the analytic methods, of the "
                  "training prior spread over the candidates).", "",
                  "| method | delay median ms | delay p95 ms | missed changes | E5 F1 | two-contact F1 | seen-state accuracy "
                  "| ECE |",
                  "|---|---|---|---|---|---|---|---|"]
        for n, mm in t["means"].items():
            lines.append(f"| `{n}` | {_fmt(mm.get('delay_median_ms'), 0)} | {_fmt(mm.get('delay_p95_ms'), 0)} | "
                         f"{_fmt(mm.get('delay_missed_share'))} | {_fmt(mm.get('e5_f1'))} | "
                         f"{_fmt(mm.get('two_contact_f1'))} | {_fmt(mm.get('seen_accuracy'))} | {_fmt(mm.get('ece'))} |")
        if t["training_spread"]:
            lines += ["", "**Training seeds** (first dataset seed): accuracy and hard-ambiguity accuracy per seed.", "",
                      "| method | seeds | accuracy | hard-ambiguity accuracy |", "|---|---|---|---|"]
            for n, sp in t["training_spread"].items():
                lines.append(f"| `{n}` | {sp['training_seeds']} | {', '.join(_fmt(v) for v in sp['accuracy'])} | "
                             f"{', '.join(_fmt(v) for v in sp['hard_ambiguity_accuracy'])} |")
        lines.append("")
    lines += _conditions_section(results)
    lines += _shift_section(results)
    lines += _tuning_section(results.get("tuning") or {})
    return "\n".join(lines) + "\n"


def _tuning_section(t: dict) -> list[str]:
    """The validation search: what each name tried and chose, on which rows, at what cost."""
    if not t:
        return []
    rows = t.get("rows", {})
    lines = ["## The validation search", "",
             f"Before the cells, on task `{t['task']}`, dataset seed {t['dataset_seed']}: up to {t['trials']} candidates "
             f"per method drawn from its grid (`[tuning]` in the configuration), each fitted on "
             f"{rows.get('train_episodes', '?')} training episodes ({rows.get('train', '?')} rows) with early stopping on "
             f"the validation split, and scored there by `{t['select']}` ({rows.get('val_hard', '?')} hard-ambiguity "
             f"rows of {rows.get('val', '?')}). The best candidate holds for every cell, on every task and condition "
             f"(a learner's choice in the hybrids built on it). {t['seconds']:.0f} s of fits in all.", "",
             "| method | first candidate | its score | chosen | score | trials | seconds | epochs (converged) of the chosen |",
             "|---|---|---|---|---|---|---|---|"]
    for n, e in t["names"].items():
        f = e.get("fitted", {})
        if "converged" in f:          # the neural models: stopped on the validation loss, or at the cap
            epochs = f"{f['n_iter']} ({'yes' if f['converged'] else 'no: the cap'})"
        else:                         # boosting: its iterations (its own early stopping), or nothing
            epochs = f"{f['n_iter']} iterations" if "n_iter" in f else "–"
        lines.append(f"| `{n}` | {_params(e['default'])} | {_fmt(e['default_score'], 4)} | {_params(e['best'])} | "
                     f"{_fmt(e['best_score'], 4)} | {e['trials']} | {e['seconds']:.0f} | {epochs} |")
    further = sorted({e["search"] for e in t["names"].values() if "search" in e})
    for search in further:       # tuning_from's further searches (another study's, on their own grids)
        chosen = ", ".join(f"`{n}`" for n, e in t["names"].items() if e.get("search") == search)
        lines += ["", f"{chosen}: chosen by a further search on its own grids (`tuning/{search}`), "
                      "its choices replacing the first search's."]
    return lines + [""]


def _params(p: dict) -> str:
    return ", ".join(f"{k}={v}" for k, v in p.items()) or "–"


def _conditions_section(results: StudyResults) -> list[str]:
    """The model's assumptions broken: per task, each condition's dataset (the first dataset
    seed) beside the same seed under the model's conditions."""
    groups = results["tasks"]
    broken = {label: t for label, t in groups.items() if t.get("condition")}
    if not broken:
        return []
    lines = ["## The model's assumptions broken on purpose", "",
             "Each condition is a dataset of the first dataset seed (or of the first `seeds` of them) simulated away "
             "from what the analytic model assumes (the conditions are listed with their fields); every method is "
             "trained and scored on it (*matched*), or, under a `field` condition, trained on the nominal dataset "
             "of the same seed and scored on it (*field*: the shift meets a model not trained on it), or, under a "
             "`trained_on` condition, trained on that condition's dataset of the same seed and scored on this one's "
             "(the field protocol the other way round: with no generation option, on the nominal rows). "
             "The `model` column is the nominal value over the same dataset seeds. "
             "`analytic soundness` is the share of test rows whose true state is among the default analytic "
             "classifier's candidates (1 by construction under the model's conditions). A `transfer` condition is "
             "another task: every method is trained on this task's dataset and scored on the new task's, the "
             "analytic models (and the hybrids' gates) rebuilt on its geometry, the learned models answering "
             "over its catalogue by state name (the candidate-bit hybrids cannot move and are left out). "
             "Cells: accuracy / "
             "hard-ambiguity accuracy, with the accuracy's 95 % paired bootstrap interval.", ""]
    if results.get("config", {}).get("base_only"):
        lines[-1:] = ["Run under the model's conditions only (the study's `base_only`, for its cost; \"–\" below): "
                      + ", ".join(f"`{n}`" for n in results["config"]["base_only"]) + ".", ""]
    for base_label, base in groups.items():
        if base.get("condition"):
            continue
        mine = {label: t for label, t in broken.items() if label.split("@", 1)[0] == base_label}
        if not mine:
            continue
        seeds = max((t["dataset_seeds"] for t in mine.values()), key=len)      # the model column's
        cols = ["model"] + [label.split("@", 1)[1] + (f" ({len(t['dataset_seeds'])} seeds)" if len(t["dataset_seeds"]) > 1
                                                      else "") for label, t in mine.items()]
        lines += [f"**Task `{base_label}`**, dataset seed{'s' if len(seeds) > 1 else ''} "
                  f"{', '.join(map(str, seeds))}. Conditions: " + "; ".join(
                      f"`{label.split('@', 1)[1]}` = {t['conditions']}" for label, t in mine.items()) + ".", "",
                  "| | " + " | ".join(f"`{c}`" for c in cols) + " |", "|---|" + "---|" * len(cols)]
        first = next(iter(base["methods"]))
        row = [_fmt(nominal_value(base, first, "analytic_soundness", seeds), 4)]
        row += [_fmt(t["means"][next(iter(t["methods"]))]["analytic_soundness"], 4) for t in mine.values()]
        lines.append("| analytic soundness | " + " | ".join(row) + " |")
        for n in base["methods"]:
            cells = [f"{_fmt(nominal_value(base, n, 'accuracy', seeds))} / "
                     f"{_fmt(nominal_value(base, n, 'hard_ambiguity_accuracy', seeds))}"]
            for t in mine.values():
                if n not in t["methods"]:
                    cells.append("–")
                    continue
                e = t["metrics"]["accuracy"]["methods"][n]
                cells.append(f"{_fmt(e['value'])} [{_fmt(e['lo'])}, {_fmt(e['hi'])}] / "
                             f"{_fmt(t['means'][n]['hard_ambiguity_accuracy'])}")
            lines.append(f"| `{n}` | " + " | ".join(cells) + " |")
        if f"study-{base_label}-conditions.png" in results.get("figures", []):
            lines += ["", f"![accuracy change per method and condition, task {base_label}]"
                          f"(study-{base_label}-conditions.png)"]
        lines += ["", "What each family keeps (the best member's accuracy under the condition, and its change from the "
                  "model's conditions on the same seeds):", ""]
        for label, t in mine.items():
            parts = []
            for kind in dict.fromkeys(base["methods"].values()):
                names = [n for n, k in base["methods"].items() if k == kind and n in t["methods"]]
                if not names:
                    continue
                best = max(names, key=lambda n: t["metrics"]["accuracy"]["methods"][n]["value"])
                now = t["metrics"]["accuracy"]["methods"][best]["value"]
                before = nominal_value(base, best, "accuracy", t["dataset_seeds"])
                parts.append(f"{kind} `{best}` {_fmt(now)} ({now - before:+.3f})")
            soundness = t["means"][next(iter(t["methods"]))]["analytic_soundness"]
            lines.append(f"- `{label.split('@', 1)[1]}` (analytic soundness {_fmt(soundness, 4)}): " + "; ".join(parts) + ".")
        lines.append("")
    return lines

def _diff(e: dict | None) -> str:
    """A paired difference with its interval, ``*`` when the interval excludes zero."""
    if not e:
        return "–"
    return (f"{e['diff']:+.3f} [{e['diff_lo']:+.3f}, {e['diff_hi']:+.3f}]" + (" *" if e["significant"] else ""))


def _holdout_lines(results: StudyResults) -> list[str]:
    """Each motion family held out of training in turn: every method's accuracy on that family's
    test episodes, and its change from the model trained on every family, on the same episodes."""
    shifts = results.get("shifts") or {}
    held = {label: e for label, e in shifts.items() if results["tasks"][label]["conditions"].get("holdout")}
    if not held:
        return []
    lines = ["## Motion families held out of training", "",
             "Each column: every method trained on the nominal training episodes of the other motion families and "
             "scored on the test episodes of this one; in brackets, the change from the same method trained on "
             "every family, on the same episodes (paired, 95 % interval, `*` where it excludes zero).", "",
             "| method | " + " | ".join(f"`{results['tasks'][label]['conditions']['holdout']}` held out ({len(e['seeds'])} "
                                         f"seeds)" for label, e in held.items()) + " |",
             "|---|" + "---|" * len(held)]
    names = list(dict.fromkeys(m for e in held.values() for m in e["methods"]))
    for m in names:
        cells = []
        for label, e in held.items():
            d = e["methods"].get(m, {}).get("vs_nominal", {}).get("accuracy")
            cells.append(f"{_fmt(results['tasks'][label]['means'][m]['accuracy'])} ({_diff(d)})" if d else "–")
        lines.append(f"| `{m}` | " + " | ".join(cells) + " |")
    return lines + [""]


def _shift_section(results: StudyResults) -> list[str]:
    """The shift protocol: per field condition, each method's accuracy under the model's
    conditions, matched (trained and scored on the shift) and field (trained on the nominal
    data, scored on the shift), with the paired differences (aggregate.shift_differences)."""
    shifts = results.get("shifts") or {}
    pairs = {label: e for label, e in shifts.items() if "vs_matched" in e["against"]}
    lines = _holdout_lines(results)
    if not pairs:
        return lines
    lines += ["## The shift protocol: matched and field", "",
             "Each shift run two ways on the same dataset seeds and the same shifted test rows: *matched* (every "
             "method trained and scored on shifted episodes) and *field* (trained on the nominal episodes of the "
             "same seed, scored on the shifted ones: a model meets a shift it was not trained on). Accuracy, the "
             "mean over the seeds; the differences are paired (the hierarchical bootstrap over the seeds and "
             "their episodes, first training seed), 95 % intervals, `*` where the interval excludes zero.", ""]
    for label, e in pairs.items():
        tasks = results["tasks"]
        base, twin = tasks[e["against"]["vs_nominal"]], tasks[e["against"]["vs_matched"]]
        field, seeds = tasks[label], e["seeds"]
        lines += [f"**`{label.split('@', 1)[1]}`** against `{e['against']['vs_matched'].split('@', 1)[1]}` "
                  f"({field['conditions']}), dataset seeds {', '.join(map(str, seeds))}.", "",
                  "| method | model | matched | field | matched − model | field − model | field − matched |",
                  "|---|---|---|---|---|---|---|"]
        for m, d in e["methods"].items():
            if m not in twin["methods"] or m not in base["methods"]:
                continue
            acc = {k: d.get(k, {}).get("accuracy") for k in ("vs_nominal", "vs_matched")}
            matched = results["shifts"].get(e["against"]["vs_matched"], {}).get("methods", {}).get(m, {})
            lines.append(f"| `{m}` | {_fmt(nominal_value(base, m, 'accuracy', seeds))} | "
                         f"{_fmt(twin['means'][m]['accuracy'])} | {_fmt(field['means'][m]['accuracy'])} | "
                         f"{_diff(matched.get('vs_nominal', {}).get('accuracy'))} | {_diff(acc['vs_nominal'])} | "
                         f"{_diff(acc['vs_matched'])} |")
        lines.append("")
    return lines
