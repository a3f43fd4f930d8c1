"""The one harness of the benchmarks in ``benchmarks/``: what every measurement needs besides itself.

asv's and pytest-benchmark's habits, kept once here so that each script reads as its measurement
alone:

* **threads**: the compute runs on one thread unless the benchmark measures parallelism
  (:func:`~contactbench.threads.limit_worker_threads`: the environment variables for the libraries
  not loaded yet and their child processes, threadpoolctl and torch for those already loaded);
* **timings**: a call timed over repeats is reported as its min, median and max (:func:`timings`,
  :func:`spread`): a shared machine's noise is in the spread, and speeds are compared as ratios
  measured in one run;
* **the record**: the command that makes the result (:func:`invocation`, every option with its
  value, defaults included), the machine's load average at the start and the end, and
  :mod:`contactbench.provenance`'s record (commit, machine, versions, wall time, and the peak
  resident memory under its one key, ``peak_rss_mib``);
* **writing**: the result is written whole (:func:`~contactbench.files.write_json`) when the block
  ends without an error, and only then;
* **resume**: a long benchmark computes its parts through :meth:`Benchmark.part`; each finished part
  is kept in ``NAME.partial.json`` beside the result, and a run stopped midway (an error, Ctrl-C, a
  killed job) takes its parts back when it is run again with the same command from the same source
  tree (same commit, same dirtiness), so no answer of one code is mixed into a result of another.

A script is its measurement::

    parser = argparse.ArgumentParser(...)
    args = parser.parse_args()
    with Benchmark(args.out, invocation(parser, args)) as bench:
        for engine in ENGINES:
            bench.result.setdefault("engines", {})[engine] = bench.part(engine, lambda: measure(engine))
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from contactbench.files import write_json
from contactbench.provenance import Measured
from contactbench.threads import limit_worker_threads

__all__ = ["Benchmark", "invocation", "timings", "spread", "load_average"]


def load_average() -> list[float] | None:
    """The machine's 1-, 5- and 15-minute load averages (None where the system has none).

    Returns
    -------
    list of float or None
    """
    return [round(v, 2) for v in os.getloadavg()] if hasattr(os, "getloadavg") else None


def spread(seconds: list[float]) -> dict:
    """Min, median and max of repeated timings [s], and how many there were.

    Parameters
    ----------
    seconds : list of float
        One duration per repeat, in seconds (at least one).

    Returns
    -------
    dict
        ``{"min_s", "median_s", "max_s", "runs"}``.

    Examples
    --------
    >>> spread([0.3, 0.1, 0.2])
    {'min_s': 0.1, 'median_s': 0.2, 'max_s': 0.3, 'runs': 3}
    """
    if not seconds:
        raise ValueError("spread of no timings")
    return {"min_s": min(seconds), "median_s": statistics.median(seconds), "max_s": max(seconds),
            "runs": len(seconds)}


def timings(call: Callable[[], Any], repeats: int = 5, *, warmup: int = 0) -> dict:
    """The wall time of ``call()`` over ``repeats`` runs after ``warmup`` untimed ones (:func:`spread`).

    Parameters
    ----------
    call : callable
        Called with no arguments; its answer is discarded.
    repeats : int
        Timed runs (at least 1).
    warmup : int
        Untimed runs before them (a first call that compiles or fills a cache).

    Returns
    -------
    dict
        The runs' :func:`spread`.

    Examples
    --------
    >>> t = timings(lambda: sum(range(1000)), repeats=3, warmup=1)
    >>> t["runs"], t["min_s"] <= t["median_s"] <= t["max_s"]
    (3, True)
    """
    if repeats < 1:
        raise ValueError(f"repeats must be >= 1, got {repeats}")
    for _ in range(warmup):
        call()
    seconds = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        call()
        seconds.append(time.perf_counter() - t0)
    return spread(seconds)


def invocation(parser: argparse.ArgumentParser, args: argparse.Namespace, *, leave_out: tuple[str, ...] = ("out",),
               placeholders: dict[str, str] | None = None) -> str:
    """The command that makes a benchmark's result: ``python benchmarks/SCRIPT`` and every option
    with the value it had, defaults included (so the record says what ran, not what was typed).

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The script's parser (its ``prog`` is the script's file name).
    args : argparse.Namespace
        What it parsed.
    leave_out : tuple of str
        Destinations not written (the output file: where a result goes is not how it is made).
    placeholders : dict, optional
        Destination to the word written instead of its value (a machine's own folder, ``WORK``).

    Returns
    -------
    str

    Examples
    --------
    >>> ap = argparse.ArgumentParser(prog="speed.py")
    >>> _ = ap.add_argument("--episodes", type=int, default=100)
    >>> _ = ap.add_argument("--work")
    >>> _ = ap.add_argument("--quick", action="store_true")
    >>> _ = ap.add_argument("--out", default="r.json")
    >>> invocation(ap, ap.parse_args(["--work", "/tmp/w"]), placeholders={"work": "WORK"})
    'python benchmarks/speed.py --episodes 100 --work WORK'
    """
    placeholders = placeholders or {}
    words = ["python", f"benchmarks/{parser.prog}"]
    for action in parser._actions:   # argparse's one public-enough list of what a parser takes
        if not action.option_strings or action.dest in leave_out or action.dest == "help":
            continue
        value = getattr(args, action.dest, None)
        flag = max(action.option_strings, key=len)
        if isinstance(action, argparse._StoreTrueAction):
            words += [flag] if value else []
        elif value is not None:
            words += [flag, placeholders.get(action.dest, value if isinstance(value, str) else _word(value))]
    for action in parser._actions:
        if not action.option_strings and action.dest not in leave_out:
            words.append(placeholders.get(action.dest, str(getattr(args, action.dest))))
    return " ".join(words)


def _word(value) -> str:
    if isinstance(value, (list, tuple)):
        return ",".join(map(str, value))
    return f"{value:g}" if isinstance(value, float) else str(value)


class Benchmark:
    """One run of a benchmark: its thread limit, its resumable parts and its record.

    Parameters
    ----------
    out : str or Path
        The result file (JSON), written when the ``with`` block ends without an error.
    command : str
        The command that makes it (:func:`invocation`).
    one_thread : bool
        Limit the compute to one thread (default); False for a benchmark of parallelism.

    Attributes
    ----------
    result : dict
        What the script measured; written after ``command`` and before ``load_average``,
        ``resumed_parts`` and ``provenance``.
    resumed : list of str
        The parts read back from an earlier, stopped run.
    record : dict or None
        The whole record as written (after the block).

    Examples
    --------
    >>> import tempfile
    >>> out = Path(tempfile.mkdtemp()) / "sum.json"
    >>> with Benchmark(out, "python benchmarks/sum.py") as bench:
    ...     bench.result["total"] = bench.part("total", lambda: sum(range(10)))
    >>> record = json.loads(out.read_text())
    >>> record["command"], record["total"], sorted(record["provenance"])[:3]
    ('python benchmarks/sum.py', 45, ['commit', 'cores', 'cpu'])
    """

    def __init__(self, out: str | Path, command: str, *, one_thread: bool = True):
        self.out = Path(out)
        self.command = command
        self.one_thread = one_thread
        self.result: dict = {}
        self.resumed: list[str] = []
        self.record: dict | None = None
        self._parts: dict = {}
        self._run: Measured | None = None
        self._load_start: list[float] | None = None

    @property
    def partial(self) -> Path:
        """The file that keeps the finished parts of a run until its result is written."""
        return self.out.with_name(self.out.stem + ".partial.json")

    def __enter__(self) -> "Benchmark":
        if self.one_thread:
            limit_worker_threads()
        self._run = Measured().__enter__()
        self._load_start = load_average()
        self._parts = self._earlier_parts()
        return self

    def _earlier_parts(self) -> dict:
        if not self.partial.exists():
            return {}
        try:
            kept = json.loads(self.partial.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return {}
        same = kept.get("command") == self.command and kept.get("source") == list(self._run.source)
        return kept.get("parts", {}) if same else {}

    def part(self, key: str, compute: Callable[[], Any]) -> Any:
        """The value of one part: read back from a stopped run of the same command and code, or
        computed now and kept (as JSON, so a part reads the same either way).

        Parameters
        ----------
        key : str
            The part's name, unique within the benchmark.
        compute : callable
            Called with no arguments; returns plain data (:func:`~contactbench.files.write_json`'s).

        Returns
        -------
        object
        """
        if key in self._parts:
            self.resumed.append(key)
            return self._parts[key]
        write_json(self.partial, {"command": self.command, "source": list(self._run.source),
                                  "parts": {**self._parts, key: compute()}})
        self._parts = json.loads(self.partial.read_text(encoding="utf-8"))["parts"]
        return self._parts[key]

    def __exit__(self, kind, error, trace) -> None:
        self._run.__exit__(kind, error, trace)
        if kind is not None:
            return    # the parts stay for the next run; no result of half a run is written
        record = {"command": self.command, **self.result, "load_average": {"start": self._load_start,
                                                                             "end": load_average()}}
        if self.resumed:
            record["resumed_parts"] = self.resumed
        record["provenance"] = self._run.provenance()
        write_json(self.out, record)
        self.record = json.loads(self.out.read_text(encoding="utf-8"))
        self.partial.unlink(missing_ok=True)
