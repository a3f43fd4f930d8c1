"""Figure of one episode: the peg's path over the actual block, its states and its wrench."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from contactbench.datasets.store import DatasetError
from contactbench.geometry import Geometry, peg_vertices_world
from contactbench.plotting import save_figure
from contactbench.extras import require

__all__ = ["plot_episode"]


def _state_label(task, name: str) -> str:
    """A state's name and, for a generated name or a named one, its contacts."""
    if name not in task.state_order:
        return name
    contacts = sorted(task.state(name).contacts)
    if not contacts:
        return f"{name}: free space"
    joined = " + ".join(contacts)
    return name if joined.replace(" + ", "+") == name else f"{name}: {joined}"


def plot_episode(ds, episode: int, out: str | Path, *, outlines: int = 8) -> Path:
    """Write a PNG of episode ``episode`` of dataset ``ds``: (a) the actual (deviated) block and
    peg outlines along the path of P_r coloured by state, (b) the labelled state over time,
    (c) the sensed wrench over time (forces [N] left axis, torque [N·m] right axis)."""
    matplotlib = require("matplotlib")

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt


    rows = ds.frame[ds.frame["episode"].to_numpy() == episode]
    if rows.empty:
        raise DatasetError(f"dataset {ds.path} has no episode {episode} (episodes 0..{ds.meta['episodes'] - 1})")
    meta = next(m for m in ds.meta["episodes_meta"] if m["episode"] == episode)
    geom = Geometry.from_dict(meta["deviations"])
    t = rows["time"].to_numpy()
    q = rows[["true_x", "true_y", "true_phi"]].to_numpy()
    states = rows["state"].tolist()
    order = [s for s in ds.task.state_order if s in set(states)] + sorted({s for s in states} - set(ds.task.state_order))
    index = {s: i for i, s in enumerate(order)}
    cmap = plt.get_cmap("tab20")
    colour = {s: cmap(i % 20) for s, i in index.items()}

    fig = plt.figure(figsize=(13, 7.5))
    gs = fig.add_gridspec(3, 2, width_ratios=[1.1, 1.4])
    ax = fig.add_subplot(gs[:, 0])
    ax.fill(*geom.block.T, color="0.85", ec="0.3", lw=1)
    ax.fill(*ds.task.block.vertices.T, fill=False, ec="0.3", lw=0.6, ls=":")
    picks = np.linspace(0, len(rows) - 1, min(outlines, len(rows))).astype(int)
    for i in picks:
        pv = peg_vertices_world(q[i], geom.peg, geom.grasp)
        ax.fill(*pv.T, fill=False, ec=colour[states[i]], lw=1.2)
    ax.scatter(q[:, 0], q[:, 1], c=[colour[s] for s in states], s=6, zorder=3)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"episode {episode} ({meta['script']['kind']}, {meta['split']}): P_r path and peg outlines\n"
                 "actual block filled, nominal dotted", fontsize=10)
    handles = [plt.Line2D([], [], marker="o", ls="", color=colour[s], label=_state_label(ds.task, s)) for s in order]
    ax.legend(handles=handles, fontsize=7, loc="upper left", ncol=1, framealpha=0.8,
              title="state: its basic contacts\n(vertex-edge; names: contactbench task plot)", title_fontsize=7)

    ax2 = fig.add_subplot(gs[0, 1])
    ax2.scatter(t, [index[s] for s in states], c=[colour[s] for s in states], s=8)
    ax2.set_yticks(range(len(order)), order, fontsize=7)
    ax2.set_xlabel("time [s]")
    ax2.set_title("labelled state", fontsize=10)
    ax2.grid(alpha=0.3)

    # force and torque in panels of their own: one zero line each, no twin axis to misread
    ax3 = fig.add_subplot(gs[1, 1], sharex=ax2)
    ax3.plot(t, rows["fx"], label="fx", lw=1)
    ax3.plot(t, rows["fy"], label="fy", lw=1)
    ax3.axhline(0.0, color="0.4", lw=0.6)
    ax3.set_ylabel("force [N]")
    ax3.legend(fontsize=8, loc="upper left")
    ax3.set_title("sensed wrench (gripper frame)", fontsize=10)
    ax3.grid(alpha=0.3)
    ax4 = fig.add_subplot(gs[2, 1], sharex=ax2)
    ax4.plot(t, rows["tau"], color="C3", label="tau", lw=1)
    ax4.axhline(0.0, color="0.4", lw=0.6)
    ax4.set_ylabel("torque about P_r [N·m]")
    ax4.set_xlabel("time [s]")
    ax4.legend(fontsize=8, loc="upper left")
    ax4.grid(alpha=0.3)
    return save_figure(fig, out, tight=True)
