"""The sustained rate of ``contactbench stream`` per method, against a 1 kHz force sensor.

    python benchmarks/stream_rate.py [--episodes 40] [--seed 0] [--rows 2000] [--rounds 3]

Trains each method (``contactbench train``, the demo's sizes) on a generated dataset, exports
its test split as a robot log with the sensor at an offset (``contactbench export``), and feeds
the log's rows one at a time to the stream (:func:`contactbench.serving.stream.classify_stream`:
the row's conversion from the sensor frame and the model's online update, as the command runs
them): rows per second sustained, and the median, 99th percentile and maximum latency per row
[µs]; the rate runs from the first answer on (loading the model and warming its stream up,
``start_s``, come before). Each method streams once per round, the rounds interleaved over the
methods, and its figures are the medians over the rounds (the machine is shared: a burst of
another job lands on one round of one method, not on its figures). A method keeps up with a
1 kHz sensor when it sustains 1,000 rows/s and its 99th percentile is at most 1,000 µs; ``analytic`` has a goal of 100 µs at the 99th
percentile, the hybrids of 300 µs median (``goal``). ``yardstick``: one sample's analytic
candidates, timed here as ``benchmarks/analytic_speed.py`` times them, for this machine's speed. The whole command through a pipe (CSV
parsing and printing included) is timed for one method.
On this machine (2 cores, shared: the numbers are upper bounds on the cost); peak resident
memory of the process. Writes ``benchmarks/results/stream_rate.json``.
"""

from __future__ import annotations

import argparse
import io
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from contactbench.analytic import AnalyticClassifier
from contactbench.benchmarking import Benchmark, invocation
from contactbench.evaluation.demo import SETTINGS
from contactbench.evaluation.methods import DEFAULT_METHODS
from contactbench.serving.train import train
from contactbench.serving.stream import classify_stream, stdin_rows
from contactbench.datasets import generate
from contactbench.datasets.robotlog import LiveConverter, export_log

RESULTS = Path(__file__).resolve().parent / "results" / "stream_rate.json"
NAMES = DEFAULT_METHODS        # every default method of the registry
SENSOR = (0.01, 0.12, np.radians(20.0))
RATE_HZ = 1000.0


def _goal(name: str) -> tuple[str, float] | None:
    """Issue 28's goal beyond keeping up, where it sets one: ``analytic`` p99 ≤ 100 µs, the
    hybrids ≤ 300 µs median."""
    if name == "analytic":
        return "latency_p99_us", 100.0
    if name.startswith("hybrid-"):
        return "latency_median_us", 300.0
    return None


def _yardstick(ds) -> dict:
    """This machine's speed today, in the unit of ``benchmarks/analytic_speed.py``: the median
    time of one sample's analytic candidates (the compiled test when numba is there), on the
    test split's samples; rates of runs on other days compare through it."""
    clf = AnalyticClassifier(ds.task).fit(ds.X("train", trainable=True), ds.y("train", trainable=True))
    X = ds.X("test")
    for x in X[:50]:
        clf.candidates(x[None])
    lat = []
    for x in X[:2000]:
        t0 = time.perf_counter()
        clf.candidates(x[None])
        lat.append(time.perf_counter() - t0)
    return {"candidates_one_sample_us_median": float(np.median(lat)) * 1e6, "samples": len(lat)}


def _stream_once(model: Path, rows: list) -> dict:
    """One pass of ``rows`` through the model's stream: its rate from the first answer on, the
    start (loading and warming up), and the latencies per row [µs]."""
    t0 = time.perf_counter()
    lat, first = [], None
    for a in classify_stream(model, rows, LiveConverter(sensor_pose=SENSOR)):
        lat.append(a["latency_us"])
        if first is None:     # loading the model and warming its stream up end here
            first = time.perf_counter()
    wall = time.perf_counter() - first
    lat = np.array(lat)
    return {"rows_per_s": (len(lat) - 1) / wall, "start_s": first - t0, "latency_median_us": float(np.median(lat)),
            "latency_p99_us": float(np.percentile(lat, 99)), "latency_max_us": float(lat.max())}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--episodes", type=int, default=40)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--rows", type=int, default=2000, help="streamed rows per method and round")
    ap.add_argument("--rounds", type=int, default=3, help="interleaved rounds over the methods")
    ap.add_argument("--out", default=str(RESULTS))
    args = ap.parse_args()
    with Benchmark(args.out, invocation(ap, args)) as bench:
        bench.result = measure(args)
    print(f"wrote {args.out}")


def measure(args: argparse.Namespace) -> dict:
    """Every default method's stream, in interleaved rounds, and the command through a pipe."""
    out = {"sensor_hz": RATE_HZ, "rounds": args.rounds, "methods": {}}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        ds = generate(tmp / "ds", args.episodes, args.seed, workers=2, progress=False)
        log = export_log(ds, tmp / "log.csv", sensor_pose=SENSOR, split="test")
        text = log.read_text()
        rows = list(stdin_rows(io.StringIO(text)))
        rows = (rows * (args.rows // max(len(rows), 1) + 1))[:args.rows]
        # repeated trials must keep time increasing: give each repetition its own trial
        n_log = len(list(stdin_rows(io.StringIO(text))))
        rows = [{**r, "trial": f"{k // n_log}-{r.get('trial', 0)}"} for k, r in enumerate(rows)]
        out["rows"] = len(rows)
        models = {name: train(ds.path, name, tmp / name, settings=SETTINGS) for name in NAMES}
        # the machine is shared: another job's burst would land on whichever method streams then,
        # so each method streams in every round, the rounds interleaved, and its figures are the
        # median over the rounds (each round's kept beside them); the yardstick likewise
        rounds: dict = {name: [] for name in NAMES}
        sticks = []
        for r in range(args.rounds):
            sticks.append(_yardstick(ds))
            for name in NAMES:
                rounds[name].append(_stream_once(models[name], rows))
        out["yardstick"] = {"candidates_one_sample_us_median": float(np.median(
            [y["candidates_one_sample_us_median"] for y in sticks])), "samples": sticks[0]["samples"],
            "rounds_us": [y["candidates_one_sample_us_median"] for y in sticks]}
        print(f"yardstick: one sample's analytic candidates {out['yardstick']['candidates_one_sample_us_median']:.0f} µs "
              "median over the rounds (benchmarks/results/analytic_speed.json has the same quantity of its run)",
              flush=True)
        for name in NAMES:
            per = rounds[name]
            m = {k: float(np.median([x[k] for x in per]))
                 for k in ("rows_per_s", "start_s", "latency_median_us", "latency_p99_us")}
            m["latency_max_us"] = float(max(x["latency_max_us"] for x in per))
            m["keeps_up_with_1khz"] = bool(m["latency_p99_us"] <= 1e6 / RATE_HZ and m["rows_per_s"] >= RATE_HZ)
            m["rounds"] = per
            goal = _goal(name)
            if goal is not None:
                m["goal"] = {"statistic": goal[0], "us": goal[1], "met": bool(m[goal[0]] <= goal[1])}
            out["methods"][name] = m
            print(f"{name:<20} {m['rows_per_s']:8.0f} rows/s  start {m['start_s']:5.1f} s  median "
                  f"{m['latency_median_us']:7.0f} µs  p99 {m['latency_p99_us']:7.0f} µs  "
                  f"{'keeps up' if m['keeps_up_with_1khz'] else 'too slow'} at 1 kHz (medians of {len(per)} rounds)",
                  flush=True)
        # the command end to end, through a pipe, for the cheapest history method
        t0 = time.perf_counter()
        done = subprocess.run([sys.executable, "-m", "contactbench.cli.main", "stream", "--model",
                               str(tmp / "analytic+hmm"), "--sensor-pose", "0.01,0.12,20"],
                              input=text, capture_output=True, text=True, check=True)
        wall = time.perf_counter() - t0
        lines = len(done.stdout.strip().splitlines()) - 1
        out["command_pipe"] = {"method": "analytic+hmm", "rows": lines, "seconds": wall,
                               "rows_per_s_with_startup": lines / wall, "summary": done.stderr.strip().splitlines()[-1]}
    return out


if __name__ == "__main__":
    main()
