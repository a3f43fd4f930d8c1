"""``contactbench task show|plot|keys``: a task's features, basic contacts, states and G-Nom, and
the reference of a task file's keys."""

from __future__ import annotations

import argparse
import math
import sys
from contactbench.cli.flags import add_task

__all__ = ["register", "show_text"]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("task", help="show or plot a task and its contact-state catalogue")
    tsub = p.add_subparsers(dest="task_command", metavar="SUBCOMMAND")
    tsub.required = True
    show = tsub.add_parser("show", help="features, basic contacts, states and their neighbours")
    add_task(show)
    show.set_defaults(run=_show)
    plot = tsub.add_parser("plot", help="the nominal geometry with feature names, and G-Nom")
    add_task(plot)
    plot.add_argument("--out", required=True, metavar="FILE.png", help="where to write the figure")
    plot.add_argument("--overwrite", action="store_true", help="replace --out when this command wrote it earlier")
    plot.set_defaults(run=_plot)
    keys = tsub.add_parser("keys", help="print the reference of a task file's keys (docs/task-keys.md)")
    keys.set_defaults(run=_keys)


def load_task(spec):
    """The task named by a ``--task`` argument, its catalogue ready (saying so when it must
    be computed: the first run on a task takes a while)."""
    from contactbench.catalogue import is_cached
    from contactbench.task import Task

    task = Task.load(spec)
    if not is_cached(task):
        print(f"computing the state catalogue of {task.name!r} (cached after the first run) ...",
              file=sys.stderr, flush=True)
    task.states  # noqa: B018 - computed once, cached on disk
    return task


def show_text(task) -> str:
    """The text that ``contactbench task show`` prints."""
    lines = [f"task {task.name!r} ({task.source}): {task.description}", ""]
    for body, frame in ((task.block, "world"), (task.peg, "peg frame")):
        lines.append(f"{body.name} ({frame}, m): {len(body.vertex_names)} vertices, "
                     f"{len(body.edge_names)} edges")
        n = len(body.vertex_names)
        for i, v in enumerate(body.vertex_names):
            x, y = body.vertices[i]
            tags = ["convex" if body.convex[i] else "concave"] + (["passive"] if v in body.passive else [])
            e = body.edge_names[i]
            etag = " passive" if e in body.passive else ""
            lines.append(f"  {v:<6} ({x:+.4f}, {y:+.4f})  {', '.join(tags):<16} "
                         f"{e} = {v}–{body.vertex_names[(i + 1) % n]}{etag}")
    g = task.grasp
    b = task.bounds
    lines += [
        f"grasp: P_g = ({g[0]:.4f}, {g[1]:.4f}) m in gripper coordinates, phi_g = {math.degrees(g[2]):.1f}°",
        f"friction: mu = {task.mu:g}",
        f"uncertainty: shape {b.shape:g} m, block position {b.block_position:g} m, "
        f"robot {b.robot_position:g} m / ±{math.degrees(b.robot_angle):g}°, "
        f"grasp {b.grasp_position:g} m / ±{math.degrees(b.grasp_angle):g}°, "
        f"sensor ±{b.sensor_force:g} N / ±{b.sensor_torque:g} N·m",
        "workspace (sensed gripper pose): x [{:.3f}, {:.3f}] m, y [{:.3f}, {:.3f}] m, "
        "phi [{:.1f}°, {:.1f}°]".format(task.workspace.low[0], task.workspace.high[0],
                                        task.workspace.low[1], task.workspace.high[1],
                                        math.degrees(task.workspace.low[2]),
                                        math.degrees(task.workspace.high[2])),
    ]
    if task.goal:
        lines.append(f"insertion: walls {', '.join(task.walls)}; goal {{{', '.join(sorted(task.goal))}}}")
    lines.append("")
    for kind, what in ((1, "peg vertex on block edge"), (2, "block vertex on peg edge")):
        names = [c.name for c in task.contacts if c.kind == kind]
        lines.append(f"basic contacts, type {kind} ({what}), {len(names)}: {', '.join(names)}")
    lines.append(f"({sum(c.passive for c in task.all_contacts)} more touch a passive feature)")
    lines.append("")
    lines.append(f"states ({len(task.states)}), G-Nom ({len(task.graph.edges)} arcs):")
    for s in task.states:
        contacts = ", ".join(sorted(s.contacts)) or "free space"
        nb = task.graph.neighbours(s.name)
        witness = "nominal" if s.witness is not None and _nominal(task, s) else "deviated"
        head = s.name if s.name == s.key else f"{s.name} = {{{contacts}}}"
        lines.append(f"  {head}  [{witness} witness]")
        lines.append(f"      neighbours ({len(nb)}): {', '.join(nb)}")
    return "\n".join(lines)


def _nominal(task, state) -> bool:
    import numpy as np

    g = state.witness.geometry
    return bool(np.array_equal(g.block, task.block.vertices) and np.array_equal(g.peg, task.peg.vertices))


def _keys(args) -> int:
    from contactbench.taskfile import reference

    print(reference(), end="")
    return 0


def _show(args) -> int:
    print(show_text(load_task(args.task)))
    return 0


def _plot(args) -> int:
    from contactbench.outputs import output_file
    from contactbench.plotting import plot_task

    with output_file(args.out, "task plot", overwrite=args.overwrite, inputs=(("--task", args.task),)) as out:
        out = plot_task(load_task(args.task), out)
    print(f"wrote {out}")
    return 0
