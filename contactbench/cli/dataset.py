"""``contactbench generate`` and ``contactbench dataset info|plot|mix``: contact-episode datasets."""

from __future__ import annotations

import argparse
import sys

from contactbench.cli.backend import add_backend_arguments, backend_from
from contactbench.cli.lazy import Choices, library
from contactbench.cli.flags import add_earlier, add_task, given_once

__all__ = ["register", "info_text", "mix_text", "add_condition_arguments", "conditions_from"]


def register(sub: argparse._SubParsersAction) -> None:
    from contactbench.datasets.generate import DEFAULT_RATE, EPISODES_PER_SHARD

    g = sub.add_parser("generate", help="simulate and label contact episodes into a Parquet dataset",
                       description="Simulate contact episodes in the simulated cell (PyBullet, or MuJoCo with "
                                   "--engine mujoco) and write a labelled dataset "
                                   "(DIR/dataset.json + DIR/data/shard-*.parquet). Rerunning the same command "
                                   "resumes an interrupted run.")
    g.add_argument("--episodes", type=int, required=True, help="number of episodes")
    g.add_argument("--seed", type=int, default=0, help="master seed (default: 0)")
    g.add_argument("--out", required=True, metavar="DIR", help="the dataset folder (created)")
    g.add_argument("--workers", type=int, default=None, help="processes (default: 2 or fewer cores)")
    add_task(g)
    g.add_argument("--rate", type=float, default=None, metavar="HZ",
                   help=f"samples per second of simulated time (default: {DEFAULT_RATE:g}; with --policy, the "
                        "plan's control rate)")
    g.add_argument("--deviations", choices=Choices(library("datasets.deviations", "DEVIATION_MODES")), default="rigid", metavar="MODE",
                   help="block placement: one rigid motion (default) or every vertex on its own")
    g.add_argument("--episodes-per-shard", type=int, default=EPISODES_PER_SHARD, help=argparse.SUPPRESS)
    add_condition_arguments(g)
    add_backend_arguments(g)
    loop = g.add_argument_group("closed-loop data: episodes that execute a plan instead of a script")
    loop.add_argument("--policy", default=None, metavar="PLAN.json",
                      help="run every episode as an execution of this plan (`contactbench plan`), one row per "
                           "control period, labelled as scripted samples; the task is the plan's")
    loop.add_argument("--explore", type=float, default=None, metavar="SHARE",
                      help="with --policy: the share of decisions that run a G-Nom neighbour's operator "
                           "(default: 0.2)")
    loop.add_argument("--policy-share", type=float, default=None, metavar="SHARE",
                      help="with --policy: execute this share of the episodes and script the rest, a mixed "
                           "dataset (default: 1, all executed)")
    loop.add_argument("--policy-model", default=None, metavar="DIR",
                      help="with --policy: a model folder (`contactbench train`) identifies the states "
                           "(default: the true state, the oracle)")
    g.add_argument("--quiet", action="store_true", help="no progress bar")
    g.set_defaults(run=_generate)

    p = sub.add_parser("dataset", help="inspect a dataset")
    dsub = p.add_subparsers(dest="dataset_command", metavar="SUBCOMMAND")
    dsub.required = True
    info = dsub.add_parser("info", help="counts per state and split, transitions")
    info.add_argument("path", metavar="DIR", nargs="?", help="the dataset folder (or --data DIR)")
    info.add_argument("--data", default=None, metavar="DIR", help="the dataset folder, as the other commands take it")
    info.add_argument("--analytic", action="store_true",
                      help="also check the labels against the analytic classifier at the task's bounds")
    info.set_defaults(run=_info)
    plot = dsub.add_parser("plot", help="one episode: the peg's path over the block, its states and wrench")
    plot.add_argument("path", metavar="DIR", nargs="?", help="the dataset folder (or --data DIR)")
    plot.add_argument("--data", default=None, metavar="DIR", help="the dataset folder, as the other commands take it")
    plot.add_argument("--episode", type=int, required=True, metavar="K")
    plot.add_argument("--out", default=None, metavar="FILE.png",
                      help="default: ./NAME-episode-K.png, NAME the dataset folder's name")
    plot.add_argument("--overwrite", action="store_true", help="replace --out when this command wrote it earlier")
    plot.set_defaults(run=_plot)
    mix = dsub.add_parser("mix", help="the contact-state mix of datasets side by side, and their distances",
                          description="The share of each contact state among the contact samples of each "
                                      "dataset (free space left out), of all of them pooled, and the "
                                      "total-variation distance of every pair (0: the same mix, 1: no state in "
                                      "common): how far closed-loop data is from scripted data.")
    mix.add_argument("paths", nargs="+", metavar="DIR")
    mix.add_argument("--top", type=int, default=15, help="states shown, most frequent in the pool first (default: 15)")
    mix.set_defaults(run=_mix)


def add_condition_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of :class:`~contactbench.datasets.conditions.Conditions` (generate, execute)."""
    m = parser.add_argument_group("departures from the analytic model's assumptions (default: none)")
    m.add_argument("--noise", choices=Choices(library("datasets.conditions", "NOISE_MODELS")), default="uniform",
                   help="F/T sensor error: uniform in the sensor box, or gaussian")
    m.add_argument("--noise-sigma", type=float, default=0.5, metavar="SHARE",
                   help="gaussian sigma as a share of the box (0.5: the box is 2 sigma)")
    m.add_argument("--offset", dest="bias", type=float, default=0.0, metavar="K",
                   help="a constant sensor offset per episode, up to K times the box")
    add_earlier(m, "--bias", "--offset")
    m.add_argument("--sensed", choices=Choices(library("datasets.conditions", "SENSED_WRENCHES")), default="contact",
                   help="the sensed wrench: the contact wrench, or the wrist reading")
    m.add_argument("--deviation-scale", type=float, default=1.0, metavar="K",
                   help="deviations drawn in K times the bounds (1.5: beyond the model)")
    m.add_argument("--sim-mu", type=float, default=None, metavar="MU", help="the simulation's friction (default: the task's)")
    m.add_argument("--engine", choices=Choices(library("datasets.engines", "ENGINES")), default=None,
                   help="the physics engine that simulates the cell: pybullet (the reference) or mujoco "
                        "(another contact solver; the same scripts, controller and labels); default: "
                        "pybullet where it is installed (Python 3.11), else mujoco")
    h = parser.add_argument_group("a heavier, less ideal cell (default: none)")
    h.add_argument("--peg-mass", type=float, default=0.0, metavar="KG",
                   help="gravity on a peg of about this mass, whose weight the sensor reads (the controller "
                        "compensates this nominal payload at the outline's centroid)")
    h.add_argument("--mass-spread", type=float, default=0.1, metavar="SHARE",
                   help="with --peg-mass: each episode's mass within this share of it (default: 0.1)")
    h.add_argument("--com-spread", type=float, default=0.002, metavar="M",
                   help="with --peg-mass: the centre of mass within this of the outline's centroid per axis "
                        "(default: 0.002)")
    h.add_argument("--drift", type=float, default=0.0, metavar="K",
                   help="a sensor drift per episode, up to K times the box per second")
    h.add_argument("--bandwidth", type=float, default=None, metavar="HZ",
                   help="the sensor's first-order low-pass filter at this cutoff (default: none)")


def conditions_from(args):
    """The :class:`~contactbench.datasets.conditions.Conditions` of :func:`add_condition_arguments`' options."""
    from contactbench.datasets.conditions import OPTIONS, Conditions
    from contactbench.params import ParameterError

    try:
        return Conditions(noise=args.noise, noise_sigma=args.noise_sigma, bias=args.bias, sensed=args.sensed,
                          deviation_scale=args.deviation_scale, mu=args.sim_mu, peg_mass=args.peg_mass,
                          mass_spread=args.mass_spread, com_spread=args.com_spread, drift=args.drift,
                          bandwidth=args.bandwidth, **({} if args.engine is None else {"engine": args.engine}))
    except ParameterError as e:      # in the command's words: the flag, not the field it sets
        if e.parameter not in OPTIONS:
            raise
        rule = e.rule.replace("None or ", "")      # None is the flag left out
        raise ParameterError(f"{OPTIONS[e.parameter]} must be {rule}, got {e.value!r}", parameter=e.parameter,
                             rule=e.rule, value=e.value) from None


def _generate(args) -> int:
    from contactbench.datasets import generate
    from contactbench.datasets.generate import DEFAULT_RATE
    from contactbench.errors import ContactBenchError
    from contactbench.outputs import check_inputs
    from contactbench.workers import default_workers

    check_inputs(args.out, (("--task", args.task), ("--policy", args.policy), ("--policy-model", args.policy_model)))
    conditions = conditions_from(args)
    runner, task, rate = None, args.task, args.rate
    if args.policy is None:
        if args.explore is not None or args.policy_model is not None or args.policy_share is not None:
            raise ContactBenchError("--explore, --policy-share and --policy-model need --policy PLAN.json")
    else:
        from contactbench.execution.collect import DEFAULT_EXPLORE, PlanEpisodes

        runner = PlanEpisodes(args.policy, DEFAULT_EXPLORE if args.explore is None else args.explore,
                              args.policy_model, 1.0 if args.policy_share is None else args.policy_share)
        if args.task is not None:
            raise ContactBenchError("--task and --policy: the plan names its task; leave --task out")
        task = runner.task
        if rate is not None and abs(rate - runner.rate) > 1e-9:
            raise ContactBenchError(f"--rate {rate:g}: the plan controls at {runner.rate:g} Hz, one sample per "
                                    "control period; leave --rate out")
        rate = runner.rate
    ds = generate(args.out, args.episodes, args.seed, workers=args.workers or default_workers(), task=task,
                  rate=DEFAULT_RATE if rate is None else rate, deviations=args.deviations,
                  episodes_per_shard=args.episodes_per_shard, conditions=conditions, runner=runner,
                  progress=not args.quiet, **backend_from(args))
    print(info_text(ds))
    return 0


def mix_text(datasets, top: int = 15) -> str:
    """The text that ``contactbench dataset mix`` prints (see its help)."""
    import numpy as np

    from contactbench.evaluation.metrics import state_mix, total_variation

    names = [f"[{i + 1}]" for i in range(len(datasets))]
    mixes = [state_mix(ds.y()) for ds in datasets]
    pooled = state_mix(np.concatenate([ds.y() for ds in datasets]))
    lines = [f"{n} {ds.path}: {_kind(ds)}, {ds.meta['episodes']} episodes, "
             f"{int(np.sum(ds.y() != 'E0'))} contact samples" for n, ds in zip(names, datasets)]
    lines += ["", "share of the contact samples:", f"{'state':<40} " + " ".join(f"{n:>7}" for n in names)
              + f" {'pooled':>7}"]
    for s in list(pooled)[:top]:
        lines.append(f"{s:<40} " + " ".join(f"{100 * m.get(s, 0.0):>6.1f}%" for m in mixes) + f" {100 * pooled[s]:>6.1f}%")
    lines += ["", "total-variation distance (0: the same mix, 1: no state in common):"]
    for i in range(len(datasets)):
        for j in range(i + 1, len(datasets)):
            lines.append(f"  {names[i]} – {names[j]}: {total_variation(mixes[i], mixes[j]):.3f}")
        lines.append(f"  {names[i]} – pooled: {total_variation(mixes[i], pooled):.3f}")
    return "\n".join(lines)


def _kind(ds) -> str:
    p = ds.meta.get("policy")
    if not p:
        return "scripted episodes"
    share = p.get("share", 1.0)
    return ((f"{share:.0%} of the episodes " if share < 1 else "") + f"executions of a plan ({p['explore']:.0%} "
            f"of decisions exploring, identified by {p['identified_by'][:12]})" + (", the rest scripted" if share < 1 else ""))


def _mix(args) -> int:
    from contactbench.datasets import load

    print(mix_text([load(p) for p in args.paths], args.top))
    return 0


def info_text(ds) -> str:
    """The text that ``contactbench dataset info`` prints."""
    m = ds.meta
    c = m["counts"]
    lines = [f"dataset {ds.path}: task {m['task']['name']!r}, {m['episodes']} episodes, {m['rows']} samples "
             f"at {m['rate']:g} Hz, deviations {m['deviations']}, seed {m['seed']}"
             + (f", conditions {','.join(f'{k}={v}' for k, v in m['conditions'].items())}" if m.get("conditions") else ""),
             f"{_kind(ds)}; content_hash {m['content_hash']}", ""]
    order = [s for s in ds.task.state_order if s in c["per_state"]] + \
        [s for s in c["per_state"] if s not in ds.task.state_order]
    splits = ("train", "val", "test")
    lines.append(f"{'state':<40} {'all':>7} " + " ".join(f"{s:>7}" for s in splits))
    for s in order:
        lines.append(f"{s:<40} {c['per_state'][s]:>7} "
                     + " ".join(f"{c['per_state_split'][sp].get(s, 0):>7}" for sp in splits))
    lines.append(f"{'(all)':<40} {m['rows']:>7} " + " ".join(f"{c['per_split'].get(sp, 0):>7}" for sp in splits))
    lines.append(f"other: {100 * c['other_share_of_contact_samples']:.2f} % of contact samples")
    lines += ["", "transitions (from -> to: count), most frequent first:"]
    for k, n in sorted(c["transitions"].items(), key=lambda kv: -kv[1])[:25]:
        lines.append(f"  {k:<60} {n}")
    return "\n".join(lines)


def _dataset_path(args) -> str:
    """The dataset folder, given as DIR or --data DIR (one of them)."""
    return given_once(args.path, args.data, "dataset folder", "--data DIR")


def _info(args) -> int:
    from contactbench.datasets import load

    ds = load(_dataset_path(args))
    print(info_text(ds))
    if args.analytic:
        print()
        print(analytic_text(ds))
    return 0


def analytic_text(ds) -> str:
    """How the dataset's labels agree with the default analytic classifier (paper bounds)."""
    from collections import Counter

    import numpy as np

    from contactbench.analytic import AnalyticClassifier
    from contactbench.evaluation.metrics import candidate_summary, label_columns

    y = ds.y()
    keep = np.isin(y, ds.task.state_order)
    clf = AnalyticClassifier(ds.task)
    cand = clf.candidates(ds.X()[keep])
    s = candidate_summary(cand, y[keep], clf.states)
    hit = cand[np.arange(keep.sum()), label_columns(y[keep], clf.states)]
    misses = Counter(y[keep][~hit].tolist()).most_common(8)
    lines = [f"analytic classifier (contact=conditioned, block=per-vertex) at the task's bounds, "
             f"{int(keep.sum())} labelled samples:",
             f"  labelled state among the candidates: {100 * s['soundness']:.3f} %"
             + (f"  (misses: {', '.join(f'{k} {n}' for k, n in misses)})" if misses else ""),
             f"  mean candidates {s['mean_candidates']:.2f}, unique {100 * s['unique_rate']:.1f} %, "
             f"empty {100 * s['empty_rate']:.2f} %"]
    return "\n".join(lines)


def _plot(args) -> int:
    from pathlib import Path

    from contactbench.datasets import load
    from contactbench.datasets.plotting import plot_episode

    from contactbench.outputs import output_file

    path = Path(_dataset_path(args))
    out = args.out or f"{path.resolve().name}-episode-{args.episode}.png"
    with output_file(out, "dataset plot", overwrite=args.overwrite, inputs=(("DIR", path),)) as out:
        plot_episode(load(path), args.episode, out)
    print(f"wrote {out}", file=sys.stderr)
    return 0
