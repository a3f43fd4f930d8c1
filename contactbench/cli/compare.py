"""``contactbench compare`` and ``contactbench demo``."""

from __future__ import annotations

import argparse

from contactbench.cli.lazy import Help, library
from contactbench.cli.robot import _triple
from contactbench.outputs import OVERWRITE_HELP
from contactbench.cli.flags import add_tare, add_task

__all__ = ["register"]


def _methods_help() -> str:
    default, known = library("evaluation.methods", "DEFAULT_METHODS")(), library("evaluation.methods", "METHODS")()
    return f"comma-separated (default: {','.join(default)}); known: {', '.join(known)}"


def register(sub: argparse._SubParsersAction) -> None:
    c = sub.add_parser("compare", help="train and compare the classifiers on a dataset, with MLflow tracking",
                       description="Train on the train split, tune on val, score on test: every method on the same "
                                   "rows. Writes OUT/report.md (+ figures, results.json, models) and logs to MLflow.")
    c.add_argument("--data", required=True, metavar="DIR|LOG",
                   help="a dataset folder (contactbench generate), or a labelled robot log (CSV or Parquet with a "
                        "state column; split by trial) with --task")
    c.add_argument("--ood", default=None, metavar="DIR|LOG",
                   help="a second dataset, or a labelled robot log (every trial a test trial), scored with the same "
                        "models (ood_)")
    add_task(c, "the task of a labelled log given as --data")
    c.add_argument("--sensor-pose", type=_triple, default=(0.0, 0.0, 0.0), metavar="DX,DY,DPHI_DEG",
                   help="a labelled log's sensor frame in the gripper frame (as classify reads a log)")
    add_tare(c, "a labelled log: subtract each trial's mean wrench over its first K samples")
    c.add_argument("--angles", choices=("rad", "deg"), default="rad", help="a labelled log's unit of phi")
    c.add_argument("--methods", default=None, metavar="A,B,...",
                   help=Help(_methods_help))
    c.add_argument("--out", default="comparison", metavar="DIR",
                   help="where the report goes, a new or empty folder (default: ./comparison)")
    c.add_argument("--overwrite", action="store_true", help=OVERWRITE_HELP)
    c.add_argument("--tracking-uri", default=None, metavar="URI",
                   help="MLflow store (default: $MLFLOW_TRACKING_URI, else sqlite:///./mlflow.db)")
    c.add_argument("--experiment", default="contactbench", metavar="NAME", help="MLflow experiment")
    c.add_argument("--no-efficiency", action="store_true", help="skip the data-efficiency curve")
    c.add_argument("--settings", default=None, metavar="FILE",
                   help="the learned methods' sizes, a TOML file of Settings fields (e.g. svm_max_train = 3000, "
                        "gru_epochs = 15); default: the comparison's defaults")
    c.set_defaults(run=_compare)

    d = sub.add_parser("demo", help="generate a small dataset, compare every method, report (about 2.5 minutes on 2 cores)",
                       description="The README's main job: two small datasets, the whole comparison, the report "
                                   "and the MLflow store, all in --out.")
    d.add_argument("--out", default="contactbench-demo", metavar="DIR",
                   help="a new or empty folder, or an earlier demo's (default: ./contactbench-demo)")
    d.add_argument("--overwrite", action="store_true",
                   help="replace an earlier demo's report (its datasets are reused; nothing else is touched)")
    d.add_argument("--workers", type=int, default=None, help="generation processes (default: up to 2)")
    d.set_defaults(run=_demo)


def _log(msg: str) -> None:
    print(msg, flush=True)


def _compare(args) -> int:
    from contactbench.evaluation.compare import EFFICIENCY_POINTS, compare
    from contactbench.evaluation.methods import Settings, resolve_methods
    from contactbench.evaluation.report import terminal_table

    resolve_methods(args.methods)  # unknown names fail before any work
    settings = Settings.from_toml(args.settings) if args.settings else None
    reading = {"sensor_pose": args.sensor_pose, "bias": args.bias, "angles": args.angles}
    c = compare(args.data, ood=args.ood, methods=args.methods, out=args.out, tracking_uri=args.tracking_uri,
                task=args.task, reading=reading,
                experiment=args.experiment, efficiency=None if args.no_efficiency else EFFICIENCY_POINTS,
                settings=settings, overwrite=args.overwrite, log=_log)
    print()
    print(terminal_table(c.results))
    print(f"\nreport: {c.report.resolve()}")
    print(f"MLflow: mlflow ui --backend-store-uri {c.tracking_uri}")
    return 0


def _demo(args) -> int:
    from contactbench.evaluation.demo import run_demo

    run_demo(args.out, workers=args.workers, overwrite=args.overwrite, log=_log)
    return 0

