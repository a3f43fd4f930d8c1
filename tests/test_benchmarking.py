"""The benchmarks' one harness (contactbench/benchmarking.py): its record, its resume, its command,
and that every script in benchmarks/ goes through it rather than timing and recording on its own."""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path

import pytest

from contactbench.benchmarking import Benchmark, invocation, spread, timings

SCRIPTS = sorted((Path(__file__).resolve().parents[1] / "benchmarks").glob("*.py"))


def test_a_benchmark_writes_its_result_with_the_command_the_load_and_the_provenance(tmp_path):
    out = tmp_path / "r.json"
    with Benchmark(out, "python benchmarks/r.py --n 3") as bench:
        bench.result = {"n": 3, "path": tmp_path / "sub" / "f.csv"}
    record = json.loads(out.read_text())
    assert list(record) == ["command", "n", "path", "load_average", "provenance"]
    assert record["command"] == "python benchmarks/r.py --n 3" and record["path"] == "sub/f.csv"
    assert record["provenance"]["peak_rss_mib"] > 0 and record["provenance"]["wall_seconds"] >= 0
    assert set(record["load_average"]) == {"start", "end"}
    assert bench.record == record and not bench.partial.exists()


def test_a_stopped_benchmark_writes_nothing_and_its_rerun_takes_back_its_finished_parts(tmp_path):
    out, calls = tmp_path / "r.json", []

    def part(name):
        calls.append(name)
        return {"value": len(calls)}

    with pytest.raises(KeyboardInterrupt):
        with Benchmark(out, "python benchmarks/r.py") as bench:
            bench.part("a", lambda: part("a"))
            raise KeyboardInterrupt
    assert not out.exists() and bench.partial.exists()
    with Benchmark(out, "python benchmarks/r.py") as bench:
        bench.result = {"a": bench.part("a", lambda: part("a")), "b": bench.part("b", lambda: part("b"))}
    assert calls == ["a", "b"]                      # "a" was not computed again
    record = json.loads(out.read_text())
    assert record["a"] == {"value": 1} and record["b"] == {"value": 2} and record["resumed_parts"] == ["a"]
    assert not bench.partial.exists()


def test_parts_of_another_command_or_another_source_tree_are_not_taken_back(tmp_path):
    out = tmp_path / "r.json"
    with pytest.raises(RuntimeError):
        with Benchmark(out, "python benchmarks/r.py --n 1") as bench:
            bench.part("a", lambda: 1)
            raise RuntimeError
    with Benchmark(out, "python benchmarks/r.py --n 2") as bench:   # another command: computed anew
        bench.result["a"] = bench.part("a", lambda: 2)
    assert json.loads(out.read_text())["a"] == 2 and bench.resumed == []
    partial = bench.partial
    partial.write_text(json.dumps({"command": "python benchmarks/r.py --n 2", "source": ["0" * 40, False],
                                   "parts": {"a": 99}}))
    with Benchmark(out, "python benchmarks/r.py --n 2") as bench:   # another commit's part: not mixed in
        bench.result["a"] = bench.part("a", lambda: 3)
    assert json.loads(out.read_text())["a"] == 3


def test_the_command_names_every_option_with_its_value_defaults_included():
    ap = argparse.ArgumentParser(prog="speed.py")
    ap.add_argument("log")
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--bound", type=float, default=0.5)
    ap.add_argument("--work", required=True)
    ap.add_argument("--fast", action="store_true")
    ap.add_argument("--label")
    ap.add_argument("--out", default="r.json")
    args = ap.parse_args(["ci.log", "--work", "/home/me/w", "--fast", "--out", "x.json"])
    assert invocation(ap, args, placeholders={"work": "WORK"}) == \
        "python benchmarks/speed.py --episodes 100 --bound 0.5 --work WORK --fast ci.log"


def test_timings_are_min_median_and_max_of_the_repeats():
    calls = []
    t = timings(lambda: calls.append(1), repeats=4, warmup=2)
    assert len(calls) == 6 and t["runs"] == 4 and t["min_s"] <= t["median_s"] <= t["max_s"]
    assert spread([3.0, 1.0, 2.0, 10.0]) == {"min_s": 1.0, "median_s": 2.5, "max_s": 10.0, "runs": 4}
    with pytest.raises(ValueError):
        timings(lambda: None, repeats=0)


@pytest.mark.parametrize("script", SCRIPTS, ids=[p.stem for p in SCRIPTS])
def test_every_benchmark_script_runs_through_the_harness(script):
    """No script limits threads, reads its peak memory, names its machine or writes its JSON on
    its own: the harness does, so every record has the same keys."""
    text = script.read_text()
    assert "from contactbench.benchmarking import" in text and "Benchmark(" in text
    for own in ("OMP_NUM_THREADS", "import resource", "getrusage(", "Measured", "write_json", "platform.machine",
                '"peak_rss_mb"', '"machine"', "getloadavg()[0] if"):
        assert own not in text, f"{script.name} does {own!r} itself"
    assert not re.search(r'"command": f?"python benchmarks/', text), f"{script.name} writes its command by hand"


def test_a_re_made_result_is_no_change_of_the_code_but_an_edited_script_is(tmp_path):
    """provenance.source_commit's ``dirty``: the files of benchmarks/results/ apart."""
    import subprocess

    from contactbench.provenance import source_commit

    def git(*args):
        subprocess.run(["git", "-C", str(tmp_path), *args], check=True, capture_output=True)

    (tmp_path / "benchmarks" / "results").mkdir(parents=True)
    (tmp_path / "benchmarks" / "speed.py").write_text("print(1)\n")
    (tmp_path / "benchmarks" / "results" / "speed.json").write_text("{}\n")
    git("init", "-q")
    git("add", "-A")
    git("-c", "user.name=t", "-c", "user.email=t@t", "commit", "-q", "-m", "one")
    assert source_commit(tmp_path / "benchmarks")[1] is False
    (tmp_path / "benchmarks" / "results" / "speed.json").write_text('{"rate": 1}\n')
    assert source_commit(tmp_path / "benchmarks")[1] is False
    (tmp_path / "benchmarks" / "speed.py").write_text("print(2)\n")
    assert source_commit(tmp_path / "benchmarks")[1] is True
