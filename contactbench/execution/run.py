"""``contactbench execute``: every method executes the same plan on the same episodes.

:func:`run_execution` trains each method once on a dataset's train split (a model folder of
:func:`~contactbench.serving.train.train`, or a folder the user gives), runs it over episodes
``0..N-1`` of the seed under the plan (:func:`~contactbench.execution.policy.execute_episodes`,
in worker processes of one thread each), and scores them
(:mod:`~contactbench.execution.scores`).

Folder ``OUT``:

* ``execution-run.json``: the run's arguments; another run with other arguments is refused;
* ``dataset/``: the training dataset, when none is given (generated with ``data_seed``);
* ``models/METHOD/``: the trained model folders (kept: a resumed run does not train again);
* ``episodes/METHOD.parquet``: one row per episode, and ``periods/METHOD.parquet``: one row per
  control period (what the method identified, the truth, the sensed sample), both written
  atomically when the method's last episode is done: an interrupted run loses at most the
  methods in progress;
* ``execution.json``, ``execution.md``, ``execution.png``, ``g-plan.png``: the scores, the report,
  the figures (``--results`` copies them as ``execution-TASK*``).

MLflow: a parent run per execution (the plan, the seed, the episode count; the report and
figure as artifacts) and a nested run per method (its scores; its episodes as a Parquet file).
"""

from __future__ import annotations

import json
import shutil
import time
from concurrent.futures import as_completed
from pathlib import Path

import numpy as np
import pandas as pd

from contactbench.execution.loop import identification_scores
from contactbench.execution.policy import ORACLE, execute_episodes
from contactbench.execution.report import write_report
from contactbench.execution.scores import LOWER, MEAN_FIELDS, UPPER, summarize
from contactbench.serving.train import train
from contactbench.evaluation.methods import Settings, method_names
from contactbench.execution.plan import Plan
from contactbench.evaluation.tracking import open_store
from contactbench.datasets import generate, load
from contactbench.datasets.conditions import Conditions
from contactbench.errors import ContactBenchError
from contactbench.files import atomic_write, file_sha256, recorded_path, resolve_recorded, write_json, write_text_atomic
from contactbench.progress import Progress
from contactbench.outputs import claim_file, claim_folder, write_files
from contactbench.backends import DEFAULT_BACKEND, check_backend, pool
from contactbench.extras import require
from contactbench.workers import default_workers

__all__ = ["run_execution", "DEFAULT_TRAIN_EPISODES", "CHUNK"]

DEFAULT_TRAIN_EPISODES = 200
CHUNK = 10          # episodes per worker job


def _methods(names) -> list[str]:
    """The bounds, then the methods named (:func:`~contactbench.evaluation.methods.method_names`;
    the oracle may be named too): an unknown name fails before any work."""
    if names != "all":
        items = names.split(",") if isinstance(names, str) else list(names)
        names = [n.strip() for n in items if n.strip() and n.strip() != ORACLE]
    return list(dict.fromkeys([UPPER, LOWER, *method_names(names)]))


def _chunk(args) -> list[dict]:
    """A worker's job: one method over a few episodes, in a process limited to one thread by the
    pool's initializer (HGB's per-row OpenMP threads beside a second worker ran 2 threads per
    core, measured)."""
    plan_path, name, model_dir, episodes, seed, test_move, conditions = args
    return execute_episodes(Plan.load(plan_path), name, episodes, seed, model_dir=model_dir, test_move=test_move,
                            conditions=conditions)


def run_execution(plan: str | Path, methods, *, episodes: int, seed: int, out: str | Path,
                  data: str | Path | None = None, models: dict[str, str] | None = None,
                  settings: Settings | None = None, test_move: bool = False, workers: int | None = None,
                  train_episodes: int = DEFAULT_TRAIN_EPISODES, data_seed: int = 1,
                  tracking_uri: str | None = None, results: str | Path | None = None, progress: bool = True,
                  settings_source: str | None = None, conditions: Conditions | None = None,
                  backend: str = DEFAULT_BACKEND, address: str | None = None, overwrite: bool = False,
                  log=print) -> dict:
    """Run the execution comparison (see the module docstring); returns the scores.

    ``methods``: names of the registry (``oracle`` and ``analytic-config``, the bounds, are
    always added); ``models``: a model folder per method instead of training it; ``data``: the
    training dataset (default: ``train_episodes`` episodes generated into ``OUT/dataset``);
    ``results``: a folder that also receives the scores, the report and the figure (an earlier
    copy there replaced only with ``overwrite``; the write rule of :mod:`contactbench.outputs`);
    ``settings_source``: the file ``settings`` came from, for the recorded command;
    ``conditions``: the cell's departures from the model, for the executions and the generated
    training dataset alike (default: none); ``backend`` and ``address``: where the episode chunks
    (and the generated training dataset's episodes) run (:func:`contactbench.backends.pool`).
    """
    out = Path(out)
    inputs = (("--plan", plan), ("--data", data), *((f"--model {n}=", f) for n, f in (models or {}).items()))
    folder = claim_folder(out, "execute", resume=True, legacy=("execution-run.json",), inputs=inputs)
    plan_path = Path(plan).resolve()
    the_plan = Plan.load(plan_path)
    names = _methods(methods)
    models = dict(models or {})
    if episodes < 1:
        raise ContactBenchError(f"--episodes must be at least 1, got {episodes}")
    workers = workers or default_workers()
    check_backend(backend, address)
    args = {"plan_digest": the_plan.task.digest + ":" + str(hash_file(plan_path)), "episodes": episodes,
            "seed": seed, "test_move": bool(test_move), "data": str(data) if data else None,
            "train_episodes": train_episodes if data is None else None, "data_seed": data_seed if data is None else None}
    conditions = conditions or Conditions()
    if not conditions.is_default():   # absent for the model's conditions: older runs still resume
        args["conditions"] = conditions.to_dict()
    if results is not None:   # refused before any work, not after it
        _copy_results(out, Path(results), the_plan.task.name, overwrite, inputs + (("--out", out),), check=True)
    run_file = out / "execution-run.json"
    if run_file.exists():
        before = json.loads(run_file.read_text("utf-8"))
        changed = sorted(k for k in args if before.get(k) != args[k])
        if changed:
            raise ContactBenchError(f"{out} holds an execution with other arguments ({', '.join(changed)}); "
                                    "give another --out")
    else:
        with folder:
            write_json(run_file, args)
    t0 = time.perf_counter()
    needs_model = [n for n in names if n != ORACLE and n not in models]
    if needs_model:
        if data is None:
            data = out / "dataset"
            log(f"execute: training dataset of {train_episodes} episodes (seed {data_seed}) in {data}")
            generate(data, train_episodes, data_seed, task=the_plan.task, workers=workers, rate=the_plan.rate,
                     conditions=conditions, progress=progress, backend=backend, address=address)
        ds = load(data)
        if ds.task.digest != the_plan.task.digest:
            raise ContactBenchError(f"dataset {data} is of task {ds.task.name!r}, the plan of {the_plan.task.name!r}")
        if abs(float(ds.meta["rate"]) - the_plan.rate) > 1e-9:
            raise ContactBenchError(f"dataset {data} was sampled at {ds.meta['rate']:g} Hz, the plan controls at "
                                    f"{the_plan.rate:g} Hz: a history method would see another time step")
        for n in needs_model:
            folder = out / "models" / n
            if not (folder / "manifest.json").exists():
                t1 = time.perf_counter()
                train(data, n, folder, settings=settings)
                log(f"execute: trained {n} [{time.perf_counter() - t1:.0f} s]")
            models[n] = str(folder)
    frames, periods = _run_episodes(out, plan_path, names, models, episodes, seed, test_move, workers, progress,
                                    args.get("conditions"), backend, address)
    records = pd.concat([frames[n] for n in names], ignore_index=True)
    scores = summarize(records)
    if data is not None and set(names) - {ORACLE}:
        # in the methods' order, not the order their chunks finished in (which the load decides):
        # the bootstrap's best and its ties follow the order of the methods
        scores["closed_loop"] = identification_scores({n: periods[n] for n in names}, models, load(data), log=log)
    else:
        log("execute: no training dataset given with the models: the closed loop's identification is not "
            "scored against open-loop rows (give --data)")
    scores.update({"task": the_plan.task.name, "plan": recorded_path(plan_path, out), "seed": seed, "test_move": bool(test_move),
                   "rate": the_plan.rate, **({"conditions": args["conditions"]} if "conditions" in args else {}),
                   "invocation_seconds": time.perf_counter() - t0,   # a resumed run counts only its own work
                   "command": "contactbench execute " + _command(plan, names, episodes, seed, test_move)
                   + (f" --data {data}" if args["data"] else f" --train-episodes {train_episodes} --data-seed {data_seed}")
                   + (f" --study-settings {settings_source}" if settings_source else "")
                   + "".join(f" {w}" for w in conditions.options())})
    write_json(out / "execution.json", scores)
    report = write_report(out, scores, the_plan)
    _track(out, scores, records, plan_path, tracking_uri, log)
    if results is not None:
        _copy_results(out, Path(results), the_plan.task.name, overwrite, inputs + (("--out", out),))
    log(f"execute: {len(names)} methods × {episodes} episodes [{time.perf_counter() - t0:.0f} s]; report {report}")
    return scores


def hash_file(path: Path) -> str:
    return file_sha256(path)[:16]


def _command(plan, names, episodes, seed, test_move) -> str:
    chosen = [n for n in names if n not in (UPPER, LOWER)]
    return (f"--plan {plan} --method {','.join(chosen) or LOWER} --episodes {episodes} --seed {seed}"
            + (" --test-move" if test_move else ""))


def _run_episodes(out: Path, plan_path: Path, names, models, episodes, seed, test_move, workers,
                  progress, conditions=None, backend: str = DEFAULT_BACKEND, address: str | None = None) -> tuple[dict[str, pd.DataFrame], dict[str, pd.DataFrame]]:
    """Each method's episode records and control periods, from its files or run now in the pool."""
    folder, period_folder = out / "episodes", out / "periods"
    frames, periods, todo = {}, {}, []
    for n in names:
        f, g = folder / f"{n}.parquet", period_folder / f"{n}.parquet"
        if f.exists() and g.exists():
            frames[n], periods[n] = pd.read_parquet(f), pd.read_parquet(g)
        else:
            todo.append(n)
    if not todo:
        return frames, periods
    jobs = [(str(plan_path), n, models.get(n), list(range(a, min(a + CHUNK, episodes))), seed, test_move, conditions)
            for n in todo for a in range(0, episodes, CHUNK)]
    got: dict[str, list] = {n: [] for n in todo}
    got_periods: dict[str, list] = {n: [] for n in todo}
    left = {n: sum(1 for j in jobs if j[1] == n) for n in todo}
    with Progress(len(todo) * episodes, "episodes", enabled=progress) as bar, \
            pool(workers, backend=backend, address=address) as chunks:
        futures = {chunks.submit(_chunk, j): j[1] for j in jobs}
        for fut in as_completed(futures):
            n = futures[fut]
            rows, period_rows = fut.result()
            got[n] += rows
            got_periods[n].append(period_rows)
            bar.update(len(rows))
            left[n] -= 1
            if not left[n]:
                frame = pd.DataFrame(got[n]).sort_values("episode", ignore_index=True)
                per = pd.concat(got_periods[n], ignore_index=True).sort_values(["episode", "period"], ignore_index=True)
                # the periods first: a method counts as done only when its episodes' file exists too
                atomic_write(period_folder / f"{n}.parquet", lambda tmp, fr=per: fr.to_parquet(tmp, index=False))
                atomic_write(folder / f"{n}.parquet", lambda tmp, fr=frame: fr.to_parquet(tmp, index=False))
                frames[n], periods[n] = frame, per
    return frames, periods


def _track(out: Path, scores: dict, records: pd.DataFrame, plan_path: Path, tracking_uri, log) -> None:
    import warnings

    mlflow = require("mlflow")

    open_store("contactbench-execution", tracking_uri, out)
    flat = ("success_rate", "time_to_goal", *MEAN_FIELDS)
    loop = scores.get("closed_loop", {}).get("methods", {})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with mlflow.start_run(run_name=f"execute {scores['task']} seed {scores['seed']}"):
            mlflow.log_params({"task": scores["task"], "seed": scores["seed"], "episodes": scores["episodes"],
                               "test_move": scores["test_move"], "plan": str(plan_path),
                               "methods": ",".join(scores["methods"])})
            mlflow.log_artifact(str(plan_path), artifact_path="plan")
            for f in ("execution.json", "execution.md", "execution.png"):
                if (out / f).exists():
                    mlflow.log_artifact(str(out / f))
            for m, row in scores["methods"].items():
                with mlflow.start_run(run_name=m, nested=True):
                    mlflow.log_param("method", m)
                    metrics = {k: float(row[k]) for k in flat if k in row and np.isfinite(row[k])}
                    if "to_oracle" in row:
                        metrics["success_to_oracle"] = row["to_oracle"]["difference"]
                    if np.isfinite(row.get("gap_closed", np.nan)):
                        metrics["gap_closed"] = row["gap_closed"]
                    for metric, v in loop.get(m, {}).items():     # identification in the loop and on scripts
                        for side in ("closed", "open"):
                            if np.isfinite(v[side]):
                                metrics[f"{side}_loop_{metric}"] = v[side]
                    mlflow.log_metrics(metrics)
                    mlflow.log_artifact(str(out / "episodes" / f"{m}.parquet"), artifact_path="episodes")
                    mlflow.log_artifact(str(out / "periods" / f"{m}.parquet"), artifact_path="periods")
    log(f"execute: tracked in {mlflow.get_tracking_uri()}")


def _copy_results(out: Path, results: Path, task: str, overwrite: bool, inputs, check: bool = False) -> None:
    """Copy the scores, report and figures to ``results`` under the task's names (the report's
    figure links renamed with them), under the file rule (:func:`contactbench.outputs.write_files`);
    ``check``: only claim the files, write nothing."""
    names = {"execution.json": f"execution-{task}.json", "execution.png": f"execution-{task}.png",
             "g-plan.png": f"execution-{task}-g-plan.png"}

    def scores(path: Path) -> None:   # its plan recorded from its new folder
        values = json.loads((out / "execution.json").read_text("utf-8"))
        values["plan"] = recorded_path(resolve_recorded(values["plan"], out), results)
        write_json(path, values)

    def report(path: Path) -> None:
        text = (out / "execution.md").read_text(encoding="utf-8")
        for f, name in names.items():
            text = text.replace(f"]({f})", f"]({name})")
        write_text_atomic(path, text)

    writers = {name: (scores if f == "execution.json" else lambda path, f=f: shutil.copyfile(out / f, path))
               for f, name in names.items() if check or (out / f).exists()}
    if check or (out / "execution.md").exists():
        writers[f"execution-{task}.md"] = report
    if check:
        for name in writers:
            claim_file(results / name, "execute", overwrite=overwrite, inputs=inputs, option="--results")
        return
    write_files(results, writers, "execute", overwrite=overwrite, inputs=inputs)
