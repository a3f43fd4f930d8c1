"""The Ray backend: the same answers as local processes on generate, study, plan and execute, a
run started on one backend finished on the other, and what a reused Ray worker keeps."""

from __future__ import annotations

import json
import os
import shutil
import signal
import sys
import threading
import time
from pathlib import Path

import pandas as pd
import pytest

from contactbench.backends import RayPool, check_backend, pool
from contactbench.cli.main import main
from contactbench.datasets import generate
from contactbench.errors import ContactBenchError
from contactbench.execution.control import goal_state
from contactbench.execution.operators import OperatorSet
from contactbench.execution.plan import Plan
from contactbench.execution.planner import make_plan
from contactbench.execution.run import run_execution

pytestmark = [pytest.mark.slow, pytest.mark.requires("ray")]   # a Ray instance of 2 CPUs for the module


@pytest.fixture(scope="module")
def ray_cpus():
    """This machine's Ray instance with 2 CPUs, as ``--backend ray`` starts it, for the module.
    Its workers find this module (the pool's tests send its functions) on their ``PYTHONPATH``:
    Ray's processes inherit this one's environment."""
    import os
    from pathlib import Path

    import ray

    before = os.environ.get("PYTHONPATH")
    os.environ["PYTHONPATH"] = os.pathsep.join(filter(None, [str(Path(__file__).parent), before]))
    try:
        with RayPool(2) as jobs:          # starts it (contactbench.backends._connect)
            assert jobs.submit(abs, -1).result() == 1
    finally:
        if before is None:
            del os.environ["PYTHONPATH"]
        else:
            os.environ["PYTHONPATH"] = before
    assert ray.cluster_resources()["CPU"] == 2
    yield 2
    ray.shutdown()


# --------------------------------------------------------------------- the pool
_SEEN: dict = {}


def _remember(value):
    _SEEN["value"] = value


def _seen(_=None):
    import os

    from threadpoolctl import threadpool_info

    return _SEEN.get("value"), max((p["num_threads"] for p in threadpool_info()), default=1), os.getpid()


def test_a_reused_ray_worker_runs_each_pool_s_setup_and_one_thread(ray_cpus):
    # Ray keeps its worker processes between tasks: a second pool's jobs must see its own setup
    # even in a process that ran the first pool's, and then the first pool's again
    first = RayPool(ray_cpus, setup=_remember, setup_args=("first",))
    second = RayPool(ray_cpus, setup=_remember, setup_args=("second",))
    processes = {}
    for _ in range(2):
        for jobs, name in ((first, "first"), (second, "second")):
            got = list(jobs.map(_seen, range(6)))
            assert {value for value, _, _ in got} == {name}
            assert {threads for _, threads, _ in got} == {1}     # threadpoolctl's limit in every worker
            processes.setdefault(name, set()).update(pid for _, _, pid in got)
    assert processes["first"] & processes["second"]             # the same processes served both pools


def test_a_wrong_backend_or_an_address_without_ray_is_refused(monkeypatch):
    with pytest.raises(ContactBenchError, match="not one of local, ray"):
        check_backend("dask")
    with pytest.raises(ContactBenchError, match="--backend ray"):
        check_backend("local", "auto")
    with pytest.raises(ContactBenchError, match="not one of"):
        pool(2, backend="threads")
    monkeypatch.setitem(sys.modules, "ray", None)       # an install without the extra
    with pytest.raises(ContactBenchError, match=r"contactbench\[ray\]"):
        check_backend("ray")


def test_without_ray_the_command_says_which_extra_and_writes_nothing(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "ray", None)
    assert main(["generate", "--episodes", "2", "--out", str(tmp_path / "ds"), "--backend", "ray", "--quiet"]) == 2
    assert "contactbench[ray]" in capsys.readouterr().err and not (tmp_path / "ds").exists()


# --------------------------------------------------------------- the four commands
def test_generate_on_ray_gives_the_local_content_hash_and_resumes_across_backends(ray_cpus, tmp_path):
    kw = {"episodes": 6, "seed": 11, "episodes_per_shard": 2, "progress": False}
    local = generate(tmp_path / "local", workers=2, **kw)
    on_ray = generate(tmp_path / "ray", workers=2, backend="ray", **kw)
    assert on_ray.content_hash == local.content_hash
    # started locally, stopped with one shard left, finished on Ray (and the other way round)
    for start, finish, name in (("local", "ray", "a"), ("ray", "local", "b")):
        folder = tmp_path / name
        shutil.copytree(tmp_path / start, folder)
        (folder / "dataset.json").unlink()
        (folder / "data" / "shard-00001.parquet").unlink()
        kept = (folder / "data" / "shard-00000.parquet").stat().st_mtime_ns
        resumed = generate(folder, workers=2, backend=finish, **kw)
        assert resumed.content_hash == local.content_hash
        assert (folder / "data" / "shard-00000.parquet").stat().st_mtime_ns == kept     # not made again


STUDY = """tasks = ["paper"]
dataset_seeds = [3, 4]
episodes = 10
training_seeds = [0]
methods = ["analytic", "analytic+bayes", "mlp"]
n_boot = 50
workers = 2

[settings]
mlp_hidden = [16]
mlp_epochs = 3
"""


def _untimed(value):
    if isinstance(value, dict):
        return {k: _untimed(v) for k, v in value.items() if k not in ("train_seconds", "latency_us")}
    return [_untimed(v) for v in value] if isinstance(value, list) else value


def _cell_rows(out):
    return {p.relative_to(out).as_posix(): pd.read_parquet(p) for p in sorted((out / "cells").rglob("*.parquet"))}


def test_a_study_on_ray_has_the_local_cells_and_one_started_locally_finishes_on_ray(ray_cpus, learned_extra,
                                                                                   tmp_path):
    config = tmp_path / "study.toml"
    config.write_text(STUDY)
    runs = {}
    for backend in ("local", "ray"):
        out = tmp_path / backend
        assert main(["study", "--config", str(config), "--out", str(out), "--quiet", "--backend", backend]) == 0
        runs[backend] = _cell_rows(out)
    assert len(runs["local"]) == 6 and runs["ray"].keys() == runs["local"].keys()
    for name, rows in runs["local"].items():
        pd.testing.assert_frame_equal(runs["ray"][name], rows)     # torch's training included
    def results(out):
        """Every value, interval and paired difference, the times (latency, training) left out."""
        got = json.loads((out / "study.json").read_text(), parse_constant=str)     # NaN equals NaN
        return _untimed({k: got[k] for k in ("tasks", "shifts")})

    assert results(tmp_path / "ray") == results(tmp_path / "local")
    # a local study stopped with two cells left, finished on Ray
    resumed = tmp_path / "resumed"
    shutil.copytree(tmp_path / "local", resumed)
    for cell in ("mlp-t0", "analytic+bayes-t0"):
        for suffix in (".json", ".parquet"):
            (resumed / "cells" / "paper" / "s4" / (cell + suffix)).unlink()
    assert main(["study", "--config", str(config), "--out", str(resumed), "--quiet", "--backend", "ray"]) == 0
    assert _cell_rows(resumed).keys() == runs["local"].keys()
    for name, rows in _cell_rows(resumed).items():
        pd.testing.assert_frame_equal(rows, runs["local"][name])
    assert results(resumed) == results(tmp_path / "local")


def _ray_jobs() -> list[int]:
    """The processes of Ray's workers running a pool's job now (Ray names them ``ray::_ray_job``)."""
    found = []
    for d in Path("/proc").iterdir():
        try:
            if d.name.isdigit() and (d / "cmdline").read_bytes().startswith(b"ray::_ray_job"):
                found.append(int(d.name))
        except OSError:          # a process that ended while it was read
            continue
    return found


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="finds Ray's worker processes in /proc (Linux)")
def test_a_ray_worker_killed_in_the_middle_of_a_study_is_retried_and_the_answers_are_the_same(ray_cpus, learned_extra,
                                                                                             tmp_path):
    """kill -9 of the worker running one of a study's jobs (an out-of-memory kill, a lost node): Ray
    runs the job again elsewhere, the study finishes, and its cells and results are a local run's."""
    config = tmp_path / "study.toml"
    config.write_text(STUDY)
    assert main(["study", "--config", str(config), "--out", str(tmp_path / "local"), "--quiet"]) == 0
    out, answer = tmp_path / "ray", {}
    study = threading.Thread(target=lambda: answer.setdefault(
        "code", main(["study", "--config", str(config), "--out", str(out), "--quiet", "--backend", "ray"])))
    study.start()
    killed, deadline = None, time.monotonic() + 600
    while killed is None and study.is_alive() and time.monotonic() < deadline:
        running = _ray_jobs()
        if running and (out / "data").exists():     # the study under way: its datasets begun
            os.kill(running[0], signal.SIGKILL)
            killed = running[0]
        time.sleep(0.02)
    study.join(900)
    assert killed is not None, "no job of the study was seen running on a Ray worker"
    assert not study.is_alive() and answer["code"] == 0
    local = _cell_rows(tmp_path / "local")
    assert _cell_rows(out).keys() == local.keys()
    for name, rows in local.items():
        pd.testing.assert_frame_equal(_cell_rows(out)[name], rows)

    def results(folder):
        got = json.loads((folder / "study.json").read_text(), parse_constant=str)
        return _untimed({k: got[k] for k in ("tasks", "shifts")})

    assert results(out) == results(tmp_path / "local")


def test_a_plan_on_ray_is_the_local_plan(ray_cpus, paper):
    ops = OperatorSet.load()
    kw = {"operators": ops, "batch": 4, "sweeps": 1, "entries": 1, "evaluate": 4, "workers": 2, "progress": False,
          "log": lambda *_: None}
    local = make_plan(paper, **kw)
    on_ray = make_plan(paper, backend="ray", **kw)
    assert on_ray.to_dict() == local.to_dict()


def test_an_execution_on_ray_scores_as_the_local_one_and_resumes_across_backends(ray_cpus, paper, tiny_dataset,
                                                                                tmp_path):
    plan = Plan(paper, OperatorSet.load(), {s.name: "down" for s in paper.states}, goal_state(paper), 50.0, {}, {})
    path = plan.save(tmp_path / "plan.json")
    kw = {"methods": ["analytic"], "episodes": 5, "seed": 2, "data": tiny_dataset.path, "workers": 2,
          "progress": False, "log": lambda *_: None}

    def scores(out):
        got = json.loads((out / "execution.json").read_text())
        return {k: got[k] for k in ("methods", "closed_loop")}

    run_execution(path, out=tmp_path / "local", **kw)
    run_execution(path, out=tmp_path / "ray", backend="ray", **kw)
    assert scores(tmp_path / "ray") == scores(tmp_path / "local")
    for name in ("oracle", "analytic"):
        pd.testing.assert_frame_equal(pd.read_parquet(tmp_path / "ray" / "periods" / f"{name}.parquet"),
                                      pd.read_parquet(tmp_path / "local" / "periods" / f"{name}.parquet"))
    # a local execution stopped before its analytic episodes were written, finished on Ray
    resumed = tmp_path / "resumed"
    shutil.copytree(tmp_path / "local", resumed)
    (resumed / "episodes" / "analytic.parquet").unlink()
    (resumed / "execution.json").unlink()
    run_execution(path, out=resumed, backend="ray", **kw)
    assert scores(resumed) == scores(tmp_path / "local")
