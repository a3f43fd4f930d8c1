"""Figures of a task: its named geometry and its G-Nom graph (matplotlib, imported lazily)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from contactbench.geometry import peg_frame, rotate
from contactbench.extras import require

if TYPE_CHECKING:  # pragma: no cover
    from contactbench.task import Task

__all__ = ["plot_task", "save_figure"]


def _label_polygon(ax, xy: np.ndarray, vnames, enames, passive, color: str, off: float) -> None:
    """Name every vertex (outside its corner) and every side (outside its middle)."""
    n = len(xy)
    normals = np.stack([np.roll(xy, -1, 0)[:, 1] - xy[:, 1], xy[:, 0] - np.roll(xy, -1, 0)[:, 0]], 1)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    for i in range(n):
        bis = normals[i] + normals[i - 1]
        bis = bis / (np.linalg.norm(bis) or 1.0)
        style = dict(color="0.55" if vnames[i] in passive else color, fontsize=8, ha="center", va="center")
        ax.plot(*xy[i], "o", ms=3, color=style["color"])
        ax.text(*(xy[i] + off * bis), vnames[i], **style)
        mid = (xy[i] + xy[(i + 1) % n]) / 2
        style = dict(color="0.55" if enames[i] in passive else color, fontsize=8, ha="center",
                     va="center", style="italic")
        ax.text(*(mid + off * normals[i]), enames[i], **style)


def plot_task(task: "Task", out: str | Path, *, pose: np.ndarray | None = None) -> Path:
    """Draw the nominal geometry with every feature named, and G-Nom; write a PNG.

    Parameters
    ----------
    task : Task
        The task drawn.
    out : str or Path
        The PNG file to write.
    pose : ndarray of shape (3,), [m, m, rad], optional
        The gripper pose of the drawn peg (world frame); by default E0's witness.

    Returns
    -------
    Path
        ``out``.
    """
    matplotlib = require("matplotlib")

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    states = task.states
    graph = task.graph
    if pose is None:
        pose = states[0].witness.pose
    layers: dict[int, list[str]] = {}
    for s in states:
        layers.setdefault(len(s.contacts), []).append(s.name)
    tallest = max(len(v) for v in layers.values())
    fig = plt.figure(figsize=(18, max(8.0, 0.3 * tallest + 2)), constrained_layout=True)
    gs = fig.add_gridspec(1, 2, width_ratios=[1, 1.5])
    ax = fig.add_subplot(gs[0])

    # (a) the geometry
    b = task.block
    ax.fill(*b.vertices.T, color="#d9d9d9", ec="k", lw=1)
    off = 0.012
    _label_polygon(ax, b.vertices, b.vertex_names, b.edge_names, b.passive, "k", off)
    peg_w = task.nominal_geometry().peg_world(pose)
    ax.fill(*peg_w.T, color="#9ecae1", ec="#08519c", lw=1, alpha=0.9)
    _label_polygon(ax, peg_w, task.peg.vertex_names, task.peg.edge_names, task.peg.passive, "#08519c", off)
    origin, theta = peg_frame(pose, task.grasp)
    for p, th, name in ((pose[:2], pose[2], "P_r"), (origin, theta, "P_g")):
        ax.plot(*p, "+", color="#a50f15", ms=9)
        for ang, lab in ((0.0, "x"), (np.pi / 2, "y")):
            d = rotate(th + ang, np.array([0.02, 0.0]))
            ax.annotate("", xy=p + d, xytext=p, arrowprops=dict(arrowstyle="->", color="#a50f15", lw=1))
            ax.text(*(p + 1.25 * d), f"{lab}_{'s' if name == 'P_r' else 'p'}", color="#a50f15", fontsize=7)
        ax.text(*(p + rotate(th, np.array([-0.012, -0.012]))), name, color="#a50f15", fontsize=8,
                ha="center", va="center")
    lo, hi = task.workspace.low, task.workspace.high
    ax.add_patch(plt.Rectangle(lo[:2], *(hi[:2] - lo[:2]), fill=False, ls="--", ec="#31a354", lw=1))
    ax.text(lo[0], hi[1] + 0.004, "workspace (P_r)", color="#31a354", fontsize=8)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"(a) task {task.name!r}: nominal geometry (grey names: passive)", fontsize=10)

    # (b) G-Nom, states in columns by their number of contacts
    ax = fig.add_subplot(gs[1])
    pos = {}
    for k, names in sorted(layers.items()):
        for j, name in enumerate(names):
            pos[name] = (k, (len(names) - 1) / 2 - j)
    for e in graph.edges:
        a, c = sorted(e)
        (x0, y0), (x1, y1) = pos[a], pos[c]
        ax.plot([x0, x1], [y0, y1], color="0.8", lw=0.5, zorder=1)
    named = set(task.state_names) | {"E0"}
    for name, (x, y) in pos.items():
        color = "#a50f15" if name in named else "#08519c"
        ax.plot(x, y, "o", ms=4, color=color, zorder=2)
        ax.text(x + 0.06, y, name, fontsize=7 if len(states) <= 60 else 5, va="center",
                color=color, zorder=3,
                bbox=dict(fc="white", ec="none", alpha=0.8, pad=0.5))
    ax.set_xticks(sorted(layers))
    ax.set_xlabel("number of basic contacts")
    ax.set_yticks([])
    ax.set_xlim(-0.3, max(layers) + 1.2)
    for sp in ("left", "right", "top"):
        ax.spines[sp].set_visible(False)
    ax.set_title(f"(b) G-Nom: {len(states)} states, {len(graph.edges)} arcs "
                 "(red: named states)", fontsize=10)
    return save_figure(fig, out, dpi=130)


def save_figure(fig, out: str | Path, *, dpi: int = 110, tight: bool = False) -> Path:
    """Write a matplotlib figure as a PNG and close it.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.
    out : str or Path
        The PNG file (its folder is created when missing).
    dpi : int
        Resolution [dots per inch].
    tight : bool
        Apply ``tight_layout`` first.

    Returns
    -------
    Path
        ``out``.
    """
    import matplotlib.pyplot as plt

    if tight:
        fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi)
    plt.close(fig)
    return out
