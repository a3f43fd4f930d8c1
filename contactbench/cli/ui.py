"""``contactbench ui start|stop``: the MLflow UI as one process group (see contactbench.serving.ui)."""

from __future__ import annotations

import argparse

__all__ = ["register"]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("ui", help="start or stop the MLflow UI in the background, all of its processes at once",
                       description="Start `mlflow ui` on a store in a process group of its own (its id in a pid "
                                   "file), or stop every process of that group: works the same from any shell.")
    usub = p.add_subparsers(dest="ui_command", metavar="SUBCOMMAND")
    usub.required = True
    start = usub.add_parser("start", help="start the UI and return once it answers")
    start.add_argument("--store", default=None, metavar="DIR|FILE|URI",
                       help="a folder holding mlflow.db (a demo's, study's or execution's --out), an mlflow.db "
                            "file or a tracking URI (default: $MLFLOW_TRACKING_URI, else ./mlflow.db)")
    start.add_argument("--port", type=int, default=5000, help="the port on 127.0.0.1 (default: 5000)")
    start.add_argument("--pidfile", default="mlflow-ui.pid", metavar="FILE",
                       help="where the process group's id goes, its output beside it as FILE.log "
                            "(default: ./mlflow-ui.pid)")
    start.set_defaults(run=_start)
    stop = usub.add_parser("stop", help="stop every process the UI started")
    stop.add_argument("--pidfile", default="mlflow-ui.pid", metavar="FILE", help="as given to start")
    stop.set_defaults(run=_stop)


def _start(args) -> int:
    from contactbench.serving.ui import start_ui

    start_ui(args.store, port=args.port, pidfile=args.pidfile)
    return 0


def _stop(args) -> int:
    from contactbench.serving.ui import stop_ui

    stop_ui(args.pidfile)
    return 0
