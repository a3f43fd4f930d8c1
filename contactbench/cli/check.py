"""``contactbench check-method``: does a classifier fit the framework?"""

from __future__ import annotations

import argparse
from contactbench.cli.flags import add_task

__all__ = ["register"]


def register(sub: argparse._SubParsersAction) -> None:
    c = sub.add_parser("check-method", help="run the framework's contract on a method (yours, by its import path)",
                       description="Fit the method on a small generated dataset (or --data) and check what a "
                                   "comparison, a study, a model file and a stream rely on: each check PASS or "
                                   "FAIL, with what to change. Exit code 0 when every check passes, 1 otherwise.")
    c.add_argument("spec", metavar="SPEC",
                   help="a built-in method, a classifier's import path (package.module:Name, e.g. "
                        "sklearn.neighbors:KNeighborsClassifier), a name a package publishes (entry points "
                        "'contactbench.methods'), or either behind hybrid:")
    c.add_argument("--data", default=None, metavar="DIR", help="a dataset folder (default: 12 episodes generated "
                                                               "in a temporary folder)")
    add_task(c, "the task of the generated dataset")
    c.add_argument("--trust", default="", metavar="PKG,...",
                   help="modules whose types the method's model file may hold (your package)")
    c.set_defaults(run=_check)


def _check(args) -> int:
    import tempfile

    from contactbench.evaluation.conformance import check_dataset, check_method
    from contactbench.evaluation.methods import method
    from contactbench.task import Task

    method(args.spec)                      # an unknown or unimportable spec fails before any work
    trusted = tuple(t.strip() for t in args.trust.split(",") if t.strip())
    with tempfile.TemporaryDirectory() as tmp:
        if args.data is None:
            from contactbench.datasets import generate

            print("check-method: generating 12 episodes...", flush=True)
            ds = generate(f"{tmp}/data", 12, seed=0, task=Task.load(args.task), progress=False)
            path, task = ds.path, ds.task
        else:
            from contactbench.datasets import load

            path = args.data
            task = load(path).task
        train, val, test = check_dataset(path, task)
        checks = check_method(args.spec, train, val, test, task, trusted=trusted)
    for c in checks:
        print(c.line())
    failed = sum(not c.passed for c in checks)
    print(f"{args.spec}: {len(checks) - failed} of {len(checks)} checks passed"
          + ("" if failed else "; it runs in a comparison as any built-in method does"))
    return 1 if failed else 0
