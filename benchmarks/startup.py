"""Start-up: how long ``contactbench classify`` and ``contactbench stream`` take to answer a
10-row log, for an analytic and a learned model, and what each imports.

    python benchmarks/startup.py [--repeats 5]

A small dataset of the paper's task is generated (12 episodes, seed 0) and three models are
trained on it: ``analytic`` (served as its saved state, without scikit-learn), ``mlp`` (torch)
and ``svm`` (scikit-learn, saved with skops). Ten rows of its test split, exported as a robot
log, are classified by each model ``--repeats`` times, each a new process as a user starts it
(``python -m contactbench.cli.main classify ...``, and ``stream`` reading the same rows from
standard input); the wall time of each run is reported as min, median and max. Beside them: the
import time of each heavy dependency alone (a new interpreter importing it, less one importing
nothing; min over the repeats) and which of them each command imported (``-X importtime``).
Training the models builds the task's domains, whose swept-support table the disk cache then holds
(``contactbench/analytic/domains.py``): every timed run reads it, as a user's every run after the
first on a machine does. The goals (issue 46): 1 s for an analytic model and 2 s for a learned one
on a 2-core machine.
The machine's load average at the start and the end is recorded: a time is this machine's, under it.
Writes ``benchmarks/results/startup.json``.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import pandas as pd

from contactbench.benchmarking import Benchmark, invocation, timings
from contactbench.cli.main import main as cli
from contactbench.datasets import generate
from contactbench.datasets.robotlog import LOG_COLUMNS, export_log
from contactbench.extras import installed

RESULTS = Path(__file__).resolve().parents[1] / "benchmarks" / "results" / "startup.json"
HEAVY = ("numpy", "pandas", "pyarrow", "shapely", "numba", "scipy", "sklearn", "skops", "torch", "mlflow")
GOALS = {"analytic": 1.0, "mlp": 2.0, "svm": 2.0}


def run(command: list[str], stdin: Path | None = None) -> None:
    """Run ``command`` in a new process, its output discarded."""
    with open(stdin or os.devnull, "rb") as rows:
        subprocess.run(command, stdin=rows, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=True)


def imported(command: list[str], stdin: Path | None = None) -> list[str]:
    """The heavy dependencies a command imports (``python -X importtime``)."""
    with open(stdin or os.devnull, "rb") as rows:
        done = subprocess.run([sys.executable, "-X", "importtime", *command[1:]], stdin=rows,
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, check=True)
    # by their top package: a package whose import another started may be listed by its parts only
    tops = {line.rsplit("|", 1)[-1].strip().split(".")[0] for line in done.stderr.splitlines()
            if line.startswith("import time:")}
    return [m for m in HEAVY if m in tops]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--out", default=str(RESULTS))
    args = ap.parse_args()
    python = [sys.executable]
    with Benchmark(args.out, invocation(ap, args)) as bench, tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        bench.result = result = {"goals_s": GOALS, "imports_s": {}, "models": {}}
        base = timings(lambda: run([*python, "-c", "pass"]), args.repeats)["min_s"]
        result["interpreter_s"] = base
        for module in HEAVY:
            if installed(module):
                name = {"sklearn": "sklearn.base", "skops": "skops.io"}.get(module, module)
                result["imports_s"][name] = timings(lambda: run([*python, "-c", f"import {name}"]), args.repeats)["min_s"] - base
        ds = generate(tmp / "ds", 12, seed=0, workers=1, progress=False)
        export_log(ds, tmp / "full.csv", split="test")
        log = tmp / "log.csv"
        pd.read_csv(tmp / "full.csv")[["trial", *LOG_COLUMNS]].head(10).to_csv(log, index=False)
        for method in GOALS:
            needs = {"mlp": "torch", "svm": "skops"}.get(method)
            if needs and not installed(needs):
                continue
            model = tmp / method
            assert cli(["train", "--data", str(ds.path), "--method", method, "--out", str(model)]) == 0
            classify = [*python, "-m", "contactbench.cli.main", "classify", "--model", str(model), "--log", str(log),
                        "--out", str(tmp / f"{method}.csv"), "--overwrite"]
            stream = [*python, "-m", "contactbench.cli.main", "stream", "--model", str(model)]
            # the first runs write the interpreter's caches
            c = timings(lambda: run(classify), args.repeats, warmup=1)
            s = timings(lambda: run(stream, log), args.repeats, warmup=1)
            result["models"][method] = {
                "classify": {**c, "imports": imported(classify), "goal_met": c["median_s"] <= GOALS[method]},
                "stream": {**s, "imports": imported(stream, log), "goal_met": s["median_s"] <= GOALS[method]}}
            print(method, f"classify median {c['median_s']:.2f} s, stream median {s['median_s']:.2f} s")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
