"""``contactbench study``: the seeded study of every method (see contactbench.study)."""

from __future__ import annotations

import argparse

from contactbench.cli.backend import add_backend_arguments, backend_from

__all__ = ["register"]


def register(sub: argparse._SubParsersAction) -> None:
    s = sub.add_parser("study", help="run (or resume) the seeded study: datasets x seeds x methods, paired statistics",
                       description="Run every method on several datasets and seeds; per-row predictions, one MLflow "
                                   "run per cell, and OUT/study.json + OUT/study.md with paired bootstrap intervals. "
                                   "Rerunning the same command resumes; no finished cell is recomputed.")
    s.add_argument("action", nargs="?", choices=("run", "plan", "keys"), default="run",
                   help="run (the default: run or resume the study), plan (print its cells, distinct fits, "
                        "datasets and estimated hours, and run nothing) or keys (print the reference of the "
                        "configuration's keys: docs/study-keys.md)")
    s.add_argument("config_file", nargs="?", default=None, metavar="CONFIG",
                   help="the study configuration (TOML), as --config")
    s.add_argument("--config", default=None, metavar="FILE",
                   help="a study configuration (TOML; default: the built-in defaults)")
    s.add_argument("--costs", default=None, metavar="STUDY.json",
                   help="plan: the finished study whose recorded fit and prediction times price the plan "
                        "(default: results/study/study.json beside the configuration, when there is one)")
    s.add_argument("--cpus", default="2,8,32", metavar="N,...", help="plan: the CPU counts to estimate for "
                                                                     "(default: 2,8,32)")
    s.add_argument("--out", default="study", metavar="DIR", help="the study folder (default: ./study)")
    s.add_argument("--tasks", default=None, metavar="A,B", help="override the configuration's tasks")
    s.add_argument("--seeds", default=None, type=_seeds, metavar="1,2,...", help="override its dataset seeds")
    s.add_argument("--episodes", type=int, default=None, help="override its episodes per dataset")
    s.add_argument("--methods", default=None, metavar="A,B,...", help="override its methods")
    s.add_argument("--tracking-uri", default=None, metavar="URI",
                   help="MLflow store (default: $MLFLOW_TRACKING_URI, else sqlite:///OUT/mlflow.db)")
    s.add_argument("--results", default=None, metavar="DIR",
                   help="also copy study.json and study.md there (e.g. benchmarks/results)")
    s.add_argument("--overwrite", action="store_true",
                   help="replace the copies in --results that an earlier study wrote (and nobody changed since); "
                        "OUT itself resumes")
    s.add_argument("--report-only", action="store_true",
                   help="run nothing: aggregate the finished cells of OUT (a partial study says so) and write the report")
    s.add_argument("--tune-only", action="store_true",
                   help="run the configuration's validation search ([tuning]) alone, and stop (OUT/tuning/TASK.json)")
    s.add_argument("--quiet", action="store_true", help="no progress bars")
    add_backend_arguments(s)
    s.set_defaults(run=_study)

    r = sub.add_parser("report", help="write a finished study's results page, RESULTS.md and its figures, from its "
                                      "tables alone",
                       description="Read OUT/intervals.parquet, verdicts.parquet, scores.parquet and provenance.json "
                                   "and write OUT/RESULTS.md (the metrics defined, where the numbers come from, the "
                                   "claims, a table and a figure per group).")
    r.add_argument("out", metavar="OUT", help="a study folder (contactbench study --out)")
    r.add_argument("--overwrite", action="store_true", help="replace the page and figures an earlier report wrote")
    r.set_defaults(run=_report)


def _list(text: str | None):
    return None if text is None else [v.strip() for v in text.split(",") if v.strip()]


def _seeds(text: str) -> list[int]:
    """``--seeds 1,2,3``: whole numbers >= 0, at least one."""
    try:
        seeds = [int(v) for v in _list(text)]
    except ValueError:
        seeds = []
    if not seeds or min(seeds) < 0:
        raise argparse.ArgumentTypeError(f"expected comma-separated whole numbers >= 0 (1,2,3), got {text!r}")
    return seeds


def _study(args) -> int:
    import resource
    import sys
    import time
    from pathlib import Path

    from contactbench.evaluation.methods import method_names
    from contactbench.outputs import check_inputs
    from contactbench.study import StudyConfig, copy_results, report_study, run_study

    if args.config_file and args.config and args.config_file != args.config:
        print("contactbench: error: give the configuration once (CONFIG or --config)", file=sys.stderr)
        return 2
    args.config = args.config or args.config_file
    if args.action == "plan":
        return _plan(args)
    if args.action == "keys":
        from contactbench.study.keys import reference

        print(reference(), end="")
        return 0
    check_inputs(args.out, (("--config", args.config),))
    if args.results:   # a copy that would be refused is refused before the study runs
        copy_results(args.out, args.results, tune_only=args.tune_only, overwrite=args.overwrite, check=True)
    if args.report_only:
        results = report_study(args.out)
        cells = results["cells"]
        print(f"study: {Path(args.out) / 'study.md'} ({cells['finished']} of {cells['total']} cells finished)")
        _copy(args)
        return 0
    base = StudyConfig.from_toml(args.config).to_dict() if args.config else StudyConfig().to_dict()
    for key, value in (("tasks", _list(args.tasks)), ("dataset_seeds", args.seeds),
                       ("episodes", args.episodes),
                       ("methods", None if args.methods is None else method_names(args.methods))):
        if value is not None:
            base[key] = value
    config = StudyConfig.from_dict(base)
    if args.tune_only and not config.tuning:
        print("contactbench: error: --tune-only needs a configuration with a [tuning] table", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    run_study(config, args.out, tracking_uri=args.tracking_uri, log=lambda m: print(m, flush=True),
              progress=not args.quiet, tune_only=args.tune_only, **backend_from(args))
    # peak resident memory [KiB on Linux] of this process and of its finished children (workers)
    own = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    children = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    out = Path(args.out)
    what = out / "tuning" if args.tune_only else out / "study.md"
    print(f"study: {what} [{time.perf_counter() - t0:.0f} s this run; peak resident memory "
          f"{own / 1024:.0f} MiB (largest worker {children / 1024:.0f} MiB)]")
    _copy(args)
    return 0


def _report(args) -> int:
    from contactbench.study.page import write_page

    print(f"report: {write_page(args.out, overwrite=args.overwrite)}")
    return 0


def _plan(args) -> int:
    import sys
    from pathlib import Path

    from contactbench.study import StudyConfig
    from contactbench.study.plan import CostModel, measure_execution, measure_generation, plan_study

    config = StudyConfig.from_toml(args.config) if args.config else StudyConfig()
    try:
        cpus = [int(c) for c in args.cpus.split(",") if c.strip()]
    except ValueError:
        cpus = []
    if not cpus or min(cpus) < 1:
        print(f"contactbench: error: --cpus: expected comma-separated whole numbers >= 1, got {args.cpus!r}",
              file=sys.stderr)
        return 2
    plan = plan_study(config)
    costs = Path(args.costs) if args.costs else (Path(args.config).parent / "results" / "study" / "study.json"
                                                 if args.config else None)
    model = None
    if costs is not None and costs.exists():
        print("study plan: timing this machine's generation (4 episodes)...", file=sys.stderr, flush=True)
        model = CostModel.from_study(costs, measure_generation(task=config.tasks[0]))
        plans = [config.execute(c.name) or (config.policy(c.name) or {}).get("policy") for c in config.conditions]
        if any(plans):
            print("study plan: timing this machine's executions (2 episodes)...", file=sys.stderr, flush=True)
            model.execution_seconds = measure_execution(next(p for p in plans if p))
    elif args.costs:
        print(f"contactbench: error: --costs {args.costs}: no such file", file=sys.stderr)
        return 2
    print(plan.text(model, cpus))
    return 0


def _copy(args) -> None:
    if args.results:
        from contactbench.study import copy_results

        print(f"study: copied to {copy_results(args.out, args.results, tune_only=args.tune_only, overwrite=args.overwrite)}")
