"""The report of plan execution: ``execution.md`` with its figures (see
:mod:`~contactbench.execution.scores` for what each number means)."""

from __future__ import annotations

import math
from pathlib import Path

from contactbench.files import write_text_atomic

from contactbench.execution.figures import plot_execution, plot_g_plan
from contactbench.execution.scores import LOWER, UPPER
from contactbench.execution.plan import Plan

__all__ = ["write_report", "DEMO_EPISODES"]

DEMO_EPISODES = 50    # fewer episodes per method: the report says it is a demonstration
ORACLE_GOAL = 0.95    # below it the report says the planner, not the classifiers, is the bottleneck


def _f(v, digits: int = 3) -> str:
    return "–" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{v:.{digits}f}"


def _iv(pair, digits: int = 3) -> str:
    return f"[{_f(pair[0], digits)}, {_f(pair[1], digits)}]"


def write_report(out: str | Path, scores: dict, plan: Plan) -> Path:
    """Write ``OUT/execution.md``, ``OUT/execution.png`` and ``OUT/g-plan.png``; returns the report."""
    out = Path(out)
    plot_execution(scores, out / "execution.png")
    plot_g_plan(plan, out / "g-plan.png")
    n = scores["episodes"]
    lines = [f"# Plan execution: task `{scores['task']}`", ""]
    if n < DEMO_EPISODES:
        lines += [f"**A demonstration, not a result**: {n} episodes per method; the intervals are wide and "
                  "no ranking should be read from it.", ""]
    lines += [f"{n} episodes per method, seed {scores['seed']}: the same deviations, start and sensor noise for "
              f"every method (paired). Plan `{Path(scores['plan']).name}`; control at {_f(scores['rate'], 0)} Hz"
              + ("; test movements on" if scores.get("test_move") else "") + ".", "",
              f"Command: `{scores['command']}`", "",
              "![success rate and time to goal](execution.png)", "",
              "| method | success [95 %] | Δ to oracle [95 %] | gap closed | time to goal [s] | wrong periods "
              "| wrong-operator periods | peak force [N] | jams (recovered) | test moves |",
              "|---|---|---|---|---|---|---|---|---|---|"]
    for m, r in scores["methods"].items():
        d = r.get("to_oracle")
        delta = "–" if d is None else f"{d['difference']:+.3f} {_iv(d['interval'])}{' *' if d['significant'] else ''}"
        lines.append(f"| `{m}` | {_f(r['success_rate'])} {_iv(r['success_interval'])} | {delta} "
                     f"| {_f(r.get('gap_closed'), 2)} | {_f(r['time_to_goal'], 2)} {_iv(r['time_interval'], 2)} "
                     f"| {_f(r['wrong_periods'], 1)} | {_f(r['wrong_operator_periods'], 1)} | {_f(r['peak_force'], 1)} "
                     f"| {_f(r['jams_entered'], 2)} ({_f(r['jams_recovered'], 2)}) | {_f(r['test_moves'], 2)} |")
    lines += ["", f"`*`: the difference to `{UPPER}` is significant after Holm's correction (paired bootstrap "
              f"over episodes, {scores['n_boot']} draws). **Gap closed**: the share of the success-rate gap between "
              f"`{LOWER}` (configuration only, the lower bound) and `{UPPER}` (the true state, the upper bound) "
              "that the method closes. Wrong periods: control periods acted on a wrongly identified state (per "
              "episode); wrong-operator periods: those whose operator differs from the plan's for the true state (the "
              "oracle's own come from the wait before a new state is confirmed, `confirm` in the operator file). "
              "Peak force: the largest control-period mean of the block's force on the peg. A jam: two or more "
              "contacts outside the goal, the peg still (≤ 1 mm, 1°) for the goal's hold time.", ""]
    gap = scores.get("gap")
    if gap is not None:
        lines += [f"The oracle succeeds in {_f(scores['methods'][UPPER]['success_rate'])} of the episodes, "
                  f"`{LOWER}` in {_f(scores['methods'][LOWER]['success_rate'])}: a gap of {_f(gap)}. A gap closed "
                  "above 1 is a method that succeeds more often than the oracle: the plan is not the best one for "
                  "the true state, so the plan, not the classifier, limits those methods.", ""]
        if scores["methods"][UPPER]["success_rate"] < ORACLE_GOAL:
            lines += [f"**The oracle is below {ORACLE_GOAL:.0%}**: the planner is the bottleneck of this "
                      "comparison, not the classifiers.", ""]
    lines += ["## Outcomes and start situations", "",
              "| method | success | timeout | force limit | tilted | jam-prone | miss | straight |", "|---|---|---|---|---|---|---|---|"]
    for m, r in scores["methods"].items():
        o, k = r["outcomes"], r["by_start"]
        lines.append(f"| `{m}` | {o.get('success', 0)} | {o.get('timeout', 0)} | {o.get('force', 0)} | "
                     + " | ".join(_f(k.get(x)) for x in ("tilted", "jam", "miss", "straight")) + " |")
    meta = plan.meta
    lines += ["", "## The plan", "",
              f"Made by `contactbench plan` ({meta.get('batch')} search episodes, {meta.get('sweeps')} sweeps, "
              f"{meta.get('evaluate')} evaluation episodes of seed {meta.get('seed')}, executed by the oracle): "
              f"the oracle held the goal in {_f(meta.get('evaluation_success'))} of the evaluation episodes.", "",
              "![G-Plan](g-plan.png)", "",
              "| state | operators (the first; after each stall) | evaluation episodes reaching it | success from it |",
              "|---|---|---|---|"]
    for state, info in sorted(plan.states.items(), key=lambda kv: -kv[1].get("visits", 0)):
        ranked = plan.policy.get(state)
        ops = " → ".join(f"`{o}`" for o in ranked) if ranked else f"`{plan.operators.safe.operator}` (safe)"
        lines.append(f"| `{state}` | {ops} | {info.get('visits', 0)} | {_f(info.get('success'), 2)} |")
    lines.append("")
    return write_text_atomic(out / "execution.md", "\n".join(lines) + "\n")


README_BEGIN = ("<!-- execution results: generated by `python tools/readme_results.py` from "
                "benchmarks/results/execution-paper.json -->")
README_END = "<!-- execution results: end -->"


def readme_section(scores: dict | None) -> str:
    """The README's execution results (between :data:`README_BEGIN` and :data:`README_END`),
    made from a committed ``execution-paper.json``; without one it says so."""
    if not scores:
        return "The committed execution (`benchmarks/results/execution-paper.json`) has not been run yet.\n"
    lines = [f"From `benchmarks/results/execution-paper.json` ({scores['episodes']} episodes per method, seed "
             f"{scores['seed']}, the same episodes for every method; 95 % bootstrap intervals over episodes; `*`: "
             f"significantly below the oracle after Holm's correction; the full table is in "
             f"`benchmarks/results/execution-paper.md`). Made by `{scores['command']}`.", "",
             "| method | success [95 %] | Δ to oracle | gap closed | time to goal [s] | wrong periods | peak force [N] |",
             "|---|---|---|---|---|---|---|"]
    oracle = scores["methods"].get(UPPER)
    if oracle is not None:
        lines[0] += (f" The oracle succeeds in {_f(oracle['success_rate'])} {_iv(oracle['success_interval'])} of the "
                     f"episodes, {'meeting' if oracle['success_rate'] >= ORACLE_GOAL else 'short of'} the goal of "
                     f"{ORACLE_GOAL:.0%} (below it the plan, not the classifier, limits the comparison).")
    compared = {m: r["to_oracle"] for m, r in scores["methods"].items() if r.get("to_oracle") is not None}
    same = [m for m, d in compared.items() if not d["significant"]]
    below = [m for m, d in compared.items() if d["significant"]]
    lines[0] += (f" Not significantly different from the oracle: {', '.join(f'`{m}`' for m in same) or 'none'}; "
                 f"significantly below it: {', '.join(f'`{m}`' for m in below) or 'none'}. The intervals are over "
                 "episodes of one training set and one training seed: they leave out the spread over training data "
                 "and seeds.")
    rows = sorted(scores["methods"].items(), key=lambda kv: -kv[1]["success_rate"])
    for m, r in rows:
        d = r.get("to_oracle")
        delta = "–" if d is None else f"{d['difference']:+.3f}{' *' if d['significant'] else ''}"
        lines.append(f"| `{m}` | {_f(r['success_rate'])} {_iv(r['success_interval'])} | {delta} "
                     f"| {_f(r.get('gap_closed'), 2)} | {_f(r['time_to_goal'], 2)} | {_f(r['wrong_periods'], 1)} "
                     f"| {_f(r['peak_force'], 1)} |")
    return "\n".join(lines) + "\n"
