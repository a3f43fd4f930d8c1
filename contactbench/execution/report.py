"""The report of plan execution: ``execution.md`` with its figures (see
:mod:`~contactbench.execution.scores` for what each number means)."""

from __future__ import annotations

import math
from pathlib import Path

from contactbench.evaluation.methods import METHODS, method as find_method
from contactbench.learned.user import is_spec
from contactbench.files import write_text_atomic

from contactbench.execution.figures import plot_execution, plot_g_plan
from contactbench.execution.plan import Plan
from contactbench.execution.scores import LOOP_METRICS, LOWER, UPPER, ClosedLoop, ExecutionScores

__all__ = ["write_report", "DEMO_EPISODES"]

DEMO_EPISODES = 50    # fewer episodes per method: the report says it is a demonstration
ORACLE_GOAL = 0.95    # below it the report says the planner, not the classifiers, is the bottleneck


def _f(v, digits: int = 3) -> str:
    return "–" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{v:.{digits}f}"


def _iv(pair, digits: int = 3) -> str:
    return f"[{_f(pair[0], digits)}, {_f(pair[1], digits)}]"


LOOP_TEXT = {"accuracy": "accuracy", "hard_ambiguity_accuracy": "hard-ambiguity accuracy",
             "prior_defeating_accuracy": "prior-defeating accuracy"}


def _kind(method: str) -> str:
    return METHODS[method].kind if method in METHODS else find_method(method).kind if is_spec(method) else "bound"


def family_losses(loop: ClosedLoop, metric: str = "accuracy") -> list[str]:
    """Per family (the registry's ``kind``), its best member in the closed loop on ``metric``,
    with that member's open-loop value and the change: one sentence each."""
    by_kind: dict[str, list[str]] = {}
    for m in loop["methods"]:
        by_kind.setdefault(_kind(m), []).append(m)
    out = []
    for kind, names in by_kind.items():
        best = max(names, key=lambda n: (math.isfinite(loop["methods"][n][metric]["closed"]),
                                         loop["methods"][n][metric]["closed"]))
        v = loop["methods"][best][metric]
        lo, hi = v["change_interval"]
        verdict = "" if lo > 0 or hi < 0 else " (not significant)"
        out.append(f"{kind} (best in the loop: `{best}`) {_f(v['open'])} scripted → {_f(v['closed'])} in the loop, "
                   f"{_signed(v['change'])} {_iv(v['change_interval'])}{verdict}")
    return out


def _signed(v) -> str:
    return "–" if v is None or not math.isfinite(v) else f"{v:+.3f}"


def loop_section(scores: ExecutionScores) -> list[str]:
    """The report's lines on identification inside the loop (``closed_loop`` of the scores)."""
    loop = scores.get("closed_loop")
    if not loop:
        return []
    mix = loop.get("state_mix", {})
    lines = ["## Identification in the loop", "",
             f"Every control period is a sample the method identified inside the loop it steers: {loop['periods']} "
             f"periods of the executions above (a catalogue state, the sensed pose in the workspace), beside the same "
             f"model on the scripted test split of its training dataset ({loop['open_test_episodes']} episodes). "
             "Hard-ambiguity and prior-defeating rows as the study defines them (the reference analytic classifier "
             "fitted on the training rows). 95 % intervals over episodes; the change's interval combines the two "
             "independent bootstraps. The oracle, right by definition, is left out.", ""]
    if mix:
        top = list(mix["executed"])[:3]
        lines += [f"The loop visits other states than the scripts: the total-variation distance between the contact-"
                  f"state mix of the scripted test split and of the oracle's executions is "
                  f"{_f(mix['total_variation'], 2)} (0: the same mix, 1: no state in common). The oracle spends most "
                  "of its contact periods in " + ", ".join(
                      f"`{s}` ({mix['executed'][s]:.0%} of them; {mix['scripted'].get(s, 0.0):.0%} of scripted "
                      "contact rows)" for s in top) + ".", ""]
    lines += ["What each family loses from scripted episodes to the loop (accuracy): "
              + "; ".join(family_losses(loop)) + ".", "",
              "| method | " + " | ".join(f"{LOOP_TEXT[k]}: loop [95 %] | scripted | change [95 %]" for k in LOOP_METRICS)
              + " | state-mix distance |", "|---|" + "---|---|---|" * len(LOOP_METRICS) + "---|"]
    rows = sorted(loop["methods"].items(), key=lambda kv: -kv[1]["accuracy"]["closed"])
    for m, r in rows:
        cells = [f"{_f(r[k]['closed'])} {_iv(r[k]['closed_interval'])} | {_f(r[k]['open'])} | {_signed(r[k]['change'])} "
                 f"{_iv(r[k]['change_interval'])}" for k in LOOP_METRICS]
        lines.append(f"| `{m}` | " + " | ".join(cells) + f" | {_f(mix.get('by_method', {}).get(m), 2)} |")
    spans = []
    for k in LOOP_METRICS:
        n = [r[k]["closed_periods"] for _, r in rows]
        spans.append(f"{LOOP_TEXT[k]} {min(n)}–{max(n)}")
    lines += ["", "Periods scored per method in the loop (each method's executions visit their own states): "
              + ", ".join(spans) + ".", "", "The confusions that remain in the loop (true → identified: periods):", ""]
    for m, _ in rows:
        conf = loop["confusions"].get(m, [])
        lines.append(f"- `{m}`: " + (", ".join(f"{a} → {b}: {n}" for a, b, n in conf) or "none"))
    return lines + [""]


def write_report(out: str | Path, scores: ExecutionScores, plan: Plan) -> Path:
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
    lines += [""] + loop_section(scores)
    meta = plan.meta
    lines += ["## The plan", "",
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
