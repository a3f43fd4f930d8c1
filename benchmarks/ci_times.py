"""The times of one fresh-clone CI run, read from its output, for the README's "Times as measured here".

    git clone -q . /tmp/ci && (cd /tmp/ci && bash .ci/run > ci.log 2>&1)
    python benchmarks/ci_times.py /tmp/ci/ci.log --commit "$(git -C /tmp/ci rev-parse --short HEAD)"

writes ``benchmarks/results/ci_times.json``: the commit the run checked out, this machine (in its
provenance record; run it on the machine that ran CI, with nothing else running: the times are that
run's alone), and each stage's
times — set-up (the first ``make test`` before pytest starts: the virtual environment and every
package), the suite (pytest's own count and time), the demo (its phases and its wall time) and the
suite on Python 3.12 (its own set-up included), with the whole run's wall time. Each is read from
the markers ``.ci/run`` prints (``[N s since the start]``) and the lines pytest and the demo print.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

from contactbench.benchmarking import Benchmark, invocation

HERE = Path(__file__).resolve().parent
SINCE = re.compile(r"\[(\d+) s since the start\]")
PYTEST = re.compile(r"=+ (?P<passed>\d+) passed(?:, (?P<skipped>\d+) skipped)?.* in (?P<s>[\d.]+)s")


def read_log(text: str) -> dict:
    """Each stage's times (seconds) and the suites' counts from ``.ci/run``'s output ``text``."""
    lines = text.splitlines()

    def since(prefix: str) -> int:
        line = next((x for x in lines if x.startswith(prefix) and SINCE.search(x)), None)
        if line is None:
            raise SystemExit(f"ci_times: the log has no {prefix!r} line: is it a whole run of .ci/run?")
        return int(SINCE.search(line).group(1))

    suites = [m for m in map(PYTEST.search, lines) if m]
    if len(suites) < 2:
        raise SystemExit("ci_times: the log has fewer than two pytest summaries (the suite and the one on 3.12)")
    tests, py312 = suites[0], suites[-1]
    done, started_312, ended = since("ci: tests done"), since("ci: Python 3.12 test command"), since("ci: Python 3.12 run done")
    demo = {}
    for key, pattern in (("generate_s", r"^\[generate\] .*: ([\d.]+) s$"), ("compare_s", r"^\[compare\] .*: ([\d.]+) s$"),
                         ("total_s", r"^total: ([\d.]+) s$")):
        m = next((m for m in (re.match(pattern, x) for x in lines) if m), None)
        demo[key] = float(m.group(1)) if m else None
    return {"setup_s": round(done - float(tests["s"])),
            "tests": {"passed": int(tests["passed"]), "skipped": int(tests["skipped"] or 0), "pytest_s": float(tests["s"])},
            "demo": {**demo, "wall_s": started_312 - done},
            "python_3_12": {"passed": int(py312["passed"]), "skipped": int(py312["skipped"] or 0),
                            "pytest_s": float(py312["s"]), "wall_s": ended - started_312},
            "total_s": ended}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("log", type=Path, help="the saved output of `bash .ci/run` on a fresh clone")
    p.add_argument("--commit", required=True, help="the commit that run checked out")
    p.add_argument("--out", type=Path, default=HERE / "results" / "ci_times.json")
    args = p.parse_args(argv)
    with Benchmark(args.out, invocation(p, args, placeholders={"log": "ci.log"}), one_thread=False) as bench:
        bench.result = {"commit": args.commit, **read_log(args.log.read_text())}
    print(f"ci_times: {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
