"""``contactbench plan`` and ``contactbench execute``: the paper's planner and its execution loop
(see contactbench.execution.planner and contactbench.execution.run)."""

from __future__ import annotations

import argparse

from contactbench.cli.backend import add_backend_arguments, backend_from
from contactbench.cli.dataset import add_condition_arguments, conditions_from
from contactbench.cli.lazy import Choices, library
from contactbench.cli.flags import add_earlier, add_task

__all__ = ["register"]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("plan", help="make a plan (an operator per state, G-Plan) by rollouts in the cell",
                       description="Choose ranked operators per contact state by rollouts in the simulated cell "
                                   "(the oracle executing, deviations drawn from the task's model) and write the plan "
                                   "(JSON) and its G-Plan figure (PLAN.png). The search is saved after each sweep "
                                   "(PLAN.search.json): rerunning a stopped command resumes it.")
    add_task(p)
    p.add_argument("--out", required=True, metavar="PLAN.json",
                   help="the plan file to write (and PLAN.png beside it)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace PLAN.json and PLAN.png when plan wrote them earlier (and nobody changed them since)")
    p.add_argument("--operators", default=None, metavar="FILE", help="an operator file (default: the shipped set)")
    p.add_argument("--batch", type=int, default=200, help="search episodes (default 200)")
    p.add_argument("--sweeps", type=int, default=3, help="search sweeps (default 3)")
    p.add_argument("--entries", type=int, default=None,
                   help="slots (state, rank) searched per sweep (default: all that failed episodes ran)")
    p.add_argument("--start", default=None, metavar="PLAN.json", help="start the search from this plan's operators")
    p.add_argument("--evaluate", type=int, default=200, help="evaluation episodes for G-Plan's estimates (default 200)")
    p.add_argument("--seed", type=int, default=None, help="the rollouts' seed (default: the planner's, 1000000)")
    p.add_argument("--workers", type=int, default=None, help="worker processes (default: 2 or fewer cores)")
    p.add_argument("--engine", choices=Choices(library("datasets.engines", "ENGINES")), default=None,
                   help="the physics engine the rollouts run in (default: pybullet where it is installed, "
                        "else mujoco)")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    add_backend_arguments(p)
    p.set_defaults(run=_plan)

    e = sub.add_parser("execute", help="execute a plan in the cell with each method identifying the state",
                       description="Every control period, each method's stream identifies the state and the plan's "
                                   "operator for it is applied. The oracle (true state) and analytic-config are always "
                                   "run as the bounds. Writes OUT/execution.json, OUT/execution.md and figures; one "
                                   "MLflow run with a nested run per method. Rerunning resumes.")
    e.add_argument("--plan", required=True, metavar="PLAN.json")
    e.add_argument("--methods", dest="method", default="analytic", metavar="A,B,...|all",
                   help="methods of the registry (comma-separated, or 'all' for the default methods)")
    add_earlier(e, "--method", "--methods")
    e.add_argument("--model", action="append", default=[], metavar="[METHOD=]DIR",
                   help="a trained model folder (contactbench train) instead of training; repeatable")
    e.add_argument("--episodes", type=int, default=20, help="episodes per method (default 20)")
    e.add_argument("--seed", type=int, default=0, help="the episodes' seed (default 0)")
    e.add_argument("--test-move", action="store_true",
                   help="a short test movement when the two most probable states' operators differ")
    e.add_argument("--out", default="execution", metavar="DIR", help="the run's folder (default: ./execution)")
    e.add_argument("--data", default=None, metavar="DIR",
                   help="the training dataset (default: --train-episodes generated into OUT/dataset)")
    e.add_argument("--train-episodes", type=int, default=200, help="episodes of the generated training dataset")
    e.add_argument("--data-seed", type=int, default=1, help="seed of the generated training dataset (default 1)")
    e.add_argument("--study-settings", default=None, metavar="STUDY.json",
                   help="train with a study's sizes and search choices (e.g. benchmarks/results/study/study.json)")
    e.add_argument("--workers", type=int, default=None, help="worker processes (default: 2 or fewer cores)")
    e.add_argument("--tracking-uri", default=None, metavar="URI",
                   help="MLflow store (default: $MLFLOW_TRACKING_URI, else sqlite:///OUT/mlflow.db)")
    e.add_argument("--results", default=None, metavar="DIR", help="also copy the scores, report and figures there")
    e.add_argument("--overwrite", action="store_true",
                   help="replace the copies in --results that an earlier execute wrote (and nobody changed since)")
    e.add_argument("--quiet", action="store_true", help="no progress bars")
    add_condition_arguments(e)
    add_backend_arguments(e)
    e.set_defaults(run=_execute)


def _plan(args) -> int:
    import time
    from pathlib import Path

    from contactbench.execution.figures import plot_g_plan
    from contactbench.execution.plan import Plan
    from contactbench.execution.planner import PLAN_SEED, make_plan

    from contactbench.outputs import claim_file, record_file

    inputs = (("--task", args.task), ("--operators", args.operators), ("--start", args.start))
    figure = Path(args.out).with_suffix(".png")
    for path in (args.out, figure):
        claim_file(path, "plan", overwrite=args.overwrite, inputs=inputs)
    t0 = time.perf_counter()
    checkpoint = claim_file(Path(args.out).with_suffix(".search.json"), "plan", resume=True,   # a stopped search
                            inputs=inputs)                                                     # resumes from it
    plan = make_plan(args.task, operators=args.operators, batch=args.batch, sweeps=args.sweeps,
                     entries=args.entries, evaluate=args.evaluate, seed=PLAN_SEED if args.seed is None else args.seed,
                     start=Plan.load(args.start) if args.start else None, checkpoint=checkpoint,
                     workers=args.workers, progress=not args.quiet, **backend_from(args),
                     **({} if args.engine is None else {"engine": args.engine}))
    out = plan.save(args.out)
    checkpoint.unlink(missing_ok=True)   # the search's own checkpoint, written by make_plan
    figure = plot_g_plan(plan, figure)
    for path in (out, figure):
        record_file(path, "plan")
    print(f"plan: {out} and {figure}: {len(plan.policy)} states planned; the oracle held the goal in "
          f"{plan.meta['evaluation_success']:.3f} of {args.evaluate} evaluation episodes "
          f"[{time.perf_counter() - t0:.0f} s]")
    return 0


def _models(values: list[str], methods: list[str]) -> dict[str, str]:
    from contactbench.errors import ContactBenchError

    out = {}
    for v in values:
        name, _, folder = v.rpartition("=")
        if not name:
            if len(methods) != 1:
                raise ContactBenchError("--model DIR without METHOD= needs exactly one --method")
            name = methods[0]
        out[name] = folder
    return out


def _execute(args) -> int:
    from contactbench.execution.run import run_execution
    from contactbench.evaluation.methods import method_names

    methods = method_names(args.method)     # "all": every default method
    settings = None
    if args.study_settings:
        from contactbench.study import study_settings

        settings = study_settings(args.study_settings)
    run_execution(args.plan, methods, episodes=args.episodes, seed=args.seed, out=args.out, data=args.data,
                  models=_models(args.model, methods), settings=settings, test_move=args.test_move,
                  workers=args.workers, train_episodes=args.train_episodes, data_seed=args.data_seed,
                  tracking_uri=args.tracking_uri, results=args.results, progress=not args.quiet,
                  settings_source=args.study_settings, conditions=conditions_from(args), overwrite=args.overwrite,
                  **backend_from(args))
    return 0
