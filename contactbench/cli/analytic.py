"""``contactbench analytic plot``: the paper's figures 4 and 5 for chosen states and a sample."""

from __future__ import annotations

import argparse
import math
import sys

from contactbench.cli.lazy import Choices, Help, library
from contactbench.cli.flags import add_task

__all__ = ["register"]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("analytic", help="figures of the analytic classifier's domains")
    asub = p.add_subparsers(dest="analytic_command", metavar="SUBCOMMAND")
    asub.required = True
    plot = asub.add_parser(
        "plot", help="physical regions, a C-space slice with DC, and the dual force plane (paper, figs 4-5)",
        description="Draw (a) the physical-space uncertainty regions, (b) a C-space slice with the DC of the "
                    "chosen states, (c-f) the dual force plane [fy/tau, -fx/tau] with cc, dc and DGr, the sensed "
                    "wrench and its sensor box.")
    add_task(plot)
    plot.add_argument("--states", default="E1,E2,E6", help="comma-separated state names (default: E1,E2,E6)")
    plot.add_argument("--sample", default=None, metavar="STATE|x,y,phi,fx,fy,tau",
                      help="the sensed sample: a state (its witness, with 5 N along each contact normal) or six "
                           "numbers in m, m, deg, N, N, N·m (default: the last state's witness)")
    plot.add_argument("--phi", type=float, default=None, metavar="DEG", help="override the sample's orientation")
    for flag, name, what, default in (("--contact", "CONTACT_MODES", "where a type-2 contact point can be", "conditioned"),
                                      ("--block", "BLOCK_MODES", "the block's placement model", "per-vertex")):
        modes = library("analytic.forces", name)
        plot.add_argument(flag, choices=Choices(modes), default=default, metavar="MODE",
                          help=Help(lambda modes=modes, what=what: f"{what}: {' or '.join(modes())} (default: %(default)s)"))
    plot.add_argument("--out", required=True, metavar="FILE.png")
    plot.add_argument("--overwrite", action="store_true", help="replace --out when this command wrote it earlier")
    plot.set_defaults(run=_plot)


def _sample(task, spec: str | None, states: list[str]):
    import numpy as np

    from contactbench.analytic.plotting import example_sample
    from contactbench.errors import ContactBenchError

    if spec is None:
        return example_sample(task, states[-1])
    parts = spec.split(",")
    if len(parts) == 1:
        return example_sample(task, parts[0].strip())
    try:
        values = np.array([float(v) for v in parts])
    except ValueError:
        raise ContactBenchError(f"--sample: expected a state name or six numbers, got {spec!r}") from None
    if len(values) != 6:
        raise ContactBenchError(f"--sample: expected six numbers x,y,phi,fx,fy,tau, got {len(values)}")
    values[2] = math.radians(values[2])
    return values


def _plot(args) -> int:
    from contactbench.analytic.plotting import plot_domains
    from contactbench.cli.task import load_task
    from contactbench.outputs import claim_file, record_file

    claim_file(args.out, "analytic plot", overwrite=args.overwrite, inputs=(("--task", args.task),))
    task = load_task(args.task)
    states = [s.strip() for s in args.states.split(",") if s.strip()]
    for s in states:
        task.state(s)
    X = _sample(task, args.sample, states)
    if args.phi is not None:
        X[2] = math.radians(args.phi)
    out = plot_domains(task, X, states, args.out, contact=args.contact, block=args.block)
    record_file(out, "analytic plot")
    print(f"wrote {out}", file=sys.stderr)
    return 0
