"""Figures of planning and execution: G-Plan with its operators, and the scores per method."""

from __future__ import annotations

from collections import deque
from pathlib import Path

import numpy as np

from contactbench.plotting import save_figure

from contactbench.execution.plan import Plan
from contactbench.extras import require

__all__ = ["plot_g_plan", "plot_execution", "MIN_ARC"]

MIN_ARC = 0.05     # arcs taken by fewer than this share of a state's departures are not drawn


def _layers(plan: Plan, start: str = "E0", per_row: int = 6) -> dict[str, int]:
    """A row per state: its depth from ``start`` over G-Plan's arcs, rows of at most ``per_row``
    boxes (the busiest first), the states no arc reaches in one row, the goal in the last."""
    depth = {start: 0}
    todo = deque([start])
    while todo:
        s = todo.popleft()
        for n, p in sorted(plan.states.get(s, {}).get("next", {}).items(), key=lambda kv: -kv[1]):
            if n not in depth and n in plan.states:
                depth[n] = depth[s] + 1
                todo.append(n)
    last = max(depth.values()) + 1
    for s in plan.states:
        depth.setdefault(s, last)
    rows, out = {}, {}
    for s in sorted(depth, key=lambda s: (depth[s], -plan.states.get(s, {}).get("visits", 0), s)):
        rows.setdefault(depth[s], []).append(s)
    r = 0
    for d in sorted(rows):
        for i in range(0, len(rows[d]), per_row):
            for s in rows[d][i:i + per_row]:
                out[s] = r
            r += 1
    out[plan.goal] = r
    return out


def plot_g_plan(plan: Plan, out: str | Path) -> Path:
    """G-Plan: a box per state reached (its operators, each stall's after the arrow, and its
    estimated success probability), the
    goal the terminal node at the bottom, arcs as wide as their share of departures."""
    matplotlib = require("matplotlib")

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    depth = _layers(plan)
    rows: dict[int, list[str]] = {}
    for s, d in depth.items():
        rows.setdefault(d, []).append(s)
    pos = {}
    width = max(len(v) for v in rows.values())
    for d, names in rows.items():
        for i, s in enumerate(names):
            pos[s] = ((i + 0.5) * width / len(names), -d)
    fig, ax = plt.subplots(figsize=(max(8.0, 2.6 * width), 1.3 * (len(rows) + 1)))
    for s, info in plan.states.items():
        for n, p in info.get("next", {}).items():
            if p < MIN_ARC or n not in pos or n == s:
                continue
            ax.annotate("", xy=pos[n], xytext=pos[s],
                        arrowprops={"arrowstyle": "->", "lw": 0.5 + 3 * p, "color": "0.45", "alpha": 0.7,
                                    "shrinkA": 18, "shrinkB": 18, "connectionstyle": "arc3,rad=0.12"})
    for s, (x, y) in pos.items():
        info = plan.states.get(s, {})
        if s == plan.goal:
            text, color = f"{s}\n(goal)", "#b7e1b0"
        else:
            op = " → ".join(plan.policy.get(s, [plan.operators.safe.operator + " (safe)"]))
            text = f"{s}\n{op}\nP={info.get('success', float('nan')):.2f}  n={info.get('visits', 0)}"
            color = "#dde8f7" if s in plan.policy else "#f4d6d6"
        ax.text(x, y, text, ha="center", va="center", fontsize=7,
                bbox={"boxstyle": "round,pad=0.3", "fc": color, "ec": "0.4"})
    ax.set_xlim(-0.2, width + 0.2)
    ax.set_ylim(-max(rows) - 0.7, 0.7)
    ax.axis("off")
    m = plan.meta
    ax.set_title(f"G-Plan of task {plan.task.name!r}: operators per state (after →: at a stall) and estimated "
                 "success probability P "
                 f"(share of {m.get('evaluate', '?')} evaluation episodes reaching the state that then held the goal)",
                 fontsize=9)
    return save_figure(fig, out, tight=True)


def plot_execution(scores: dict, out: str | Path) -> Path:
    """Success rate and time to goal per method, with their 95 % intervals over episodes."""
    matplotlib = require("matplotlib")

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    methods = list(scores["methods"])
    rows = [scores["methods"][m] for m in methods]
    y = np.arange(len(methods))[::-1]
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 0.35 * len(methods) + 1.6), sharey=True)
    for ax, key, interval, label in ((a, "success_rate", "success_interval", "success rate"),
                                     (b, "time_to_goal", "time_interval", "time to goal [s] (successful episodes)")):
        v = np.array([r[key] for r in rows], dtype=float)
        lo = np.array([r[interval][0] for r in rows], dtype=float)
        hi = np.array([r[interval][1] for r in rows], dtype=float)
        colors = ["#2a7a2a" if m == "oracle" else "#a33" if m == "analytic-config" else "#3465a4" for m in methods]
        ax.barh(y, v, color=colors, alpha=0.75)
        ax.errorbar(v, y, xerr=[np.nan_to_num(v - lo), np.nan_to_num(hi - v)], fmt="none", ecolor="k", capsize=2,
                    lw=0.8)
        ax.set_xlabel(label)
        ax.grid(axis="x", alpha=0.3)
    a.set_yticks(y, methods, fontsize=8)
    a.set_xlim(0, 1)
    fig.suptitle(f"Plan execution, task {scores['task']!r}: {scores['episodes']} episodes per method "
                 f"(seed {scores['seed']}{', test moves' if scores.get('test_move') else ''}); "
                 "bars: 95 % bootstrap intervals over episodes", fontsize=9)
    return save_figure(fig, out, tight=True)
