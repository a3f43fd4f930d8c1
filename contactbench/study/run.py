"""The study: every method on several datasets, seeds and tasks, with paired statistics.

A comparison (:mod:`~contactbench.evaluation.compare`) answers on one dataset; the study asks
whether the answer survives more data and other seeds. Its configuration
(:class:`StudyConfig`, a TOML file) names the tasks, the dataset seeds and sizes, the methods
and the training seeds. The work is split into *cells* — one (task, dataset seed, method,
training seed) — and each finished cell leaves two files in ``OUT/cells/<task>/s<seed>/``:

* ``<method>-t<training seed>.parquet``: the per-row predictions on the test split (episode,
  step, true state, prediction, the three most probable states and their probabilities, the
  reference analytic candidate set), so that anyone can rescore the study without rerunning;
* ``<method>-t<training seed>.json``: the cell's metrics and timings (written last: a cell
  is finished when its JSON exists).

A killed study rerun with the same command resumes: datasets resume their generation, and no
finished cell is recomputed. A fit is made once (:mod:`~contactbench.study.fits`, keyed by the
training rows, the task, the method and the settings): a cell that asks for the same fit again,
such as a field condition scored with the nominal model, loads it and predicts only, and its
record says ``"fit": "reused"`` (else ``"fitted"``). Every cell is an MLflow run nested under one parent run of the
study (kept across resumes). Stochastic methods (learned and hybrid) run with every training
seed on the first dataset seed of each task, with the first training seed elsewhere.

:func:`aggregate` reads the cells back (the Parquet files only) and gives, per task and metric,
each method's value over the dataset seeds with its paired, episode-level bootstrap against
the best method (:mod:`~contactbench.evaluation.statistics`), written as ``study.json`` and
``study.md``.
"""

from __future__ import annotations

import json
import os
import time
import warnings
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np

from contactbench.datasets import generate
from contactbench.datasets.labelled import labelled_log
from contactbench.datasets.store import held_out
from contactbench.errors import ContactBenchError
from contactbench.backends import DEFAULT_BACKEND, check_backend, pool
from contactbench.evaluation.scoring import Setup, fit_method, fitted_facts, predict_rows
from contactbench.evaluation.methods import METHODS, Settings, method
from contactbench.learned.user import is_spec, trusted_for
from contactbench.evaluation.tracking import open_store, point_mlflow
from contactbench.extras import require
from contactbench.files import atomic_write, write_json, write_text_atomic
from contactbench.outputs import claim_folder
from contactbench.progress import Progress
from contactbench.provenance import Measured
from contactbench.study.aggregate import aggregate, score_rows, tuning_summary
from contactbench.study.config import ORACLE, StudyConfig, cell_file, task_label, tuning_files
from contactbench.study.curve import first_episodes
from contactbench.study.loop import execute_cell
from contactbench.execution.collect import DEFAULT_EXPLORE, PlanEpisodes
from contactbench.execution.plan import Plan
from contactbench.study.fits import fit_key, load_fit, rows_hash, save_fit
from contactbench.study.plan import fit_part
from contactbench.learned.transfer import OnTask
from contactbench.study.transfer import fit_transfer
from contactbench.study.tuning import TuningConfig, finished_choices, tune, with_choices
from contactbench.task import Task
from contactbench.study.outputs import RunLedger, write_outputs
from contactbench.study.tracking import log_cell, log_unlogged

__all__ = ["run_study", "cell_rows", "TOP"]

TOP = 3   # the most probable states kept per row


def cell_rows(setup: Setup, pred: np.ndarray, proba: np.ndarray, classes) -> "object":
    """The per-row record of a cell's test predictions (a pandas frame, see the module docstring)."""
    import pandas as pd

    classes = np.asarray(classes, dtype=object)
    order = np.argsort(-proba, axis=1, kind="stable")[:, :TOP]
    rows = {"episode": setup.test.episode, "step": setup.test.step, "true": setup.test.y.astype(str),
            "pred": np.asarray(pred, dtype=object).astype(str)}
    for k in range(TOP):
        rows[f"top{k + 1}"] = classes[order[:, k]].astype(str)
        rows[f"p{k + 1}"] = proba[np.arange(len(proba)), order[:, k]]
    names = np.asarray(setup.task.state_order, dtype=object)
    rows["candidates"] = np.array(["|".join(names[c]) for c in setup.candidates], dtype=object)
    return pd.DataFrame(rows)


def _write_parquet(frame, path: Path) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    atomic_write(path, lambda tmp: pq.write_table(pa.Table.from_pandas(frame, preserve_index=False), tmp))


def run_study(config: StudyConfig, out: str | Path, *, tracking_uri: str | None = None,
              experiment: str = "contactbench-study", log=print, progress: bool = True,
              tune_only: bool = False, backend: str = DEFAULT_BACKEND, address: str | None = None) -> dict:
    """Run (or resume) a study in folder ``out``; returns :func:`aggregate`'s results
    (``tune_only``: run the validation search alone and return ``{"tuning": its summary}``).

    ``out/config.json`` records the configuration: a folder of another configuration is
    refused (choose another folder), the same one resumes. ``backend`` and ``address``: where
    the units of cells and the datasets' episodes run (:func:`contactbench.backends.pool`); not
    part of the configuration, so a study resumes on either backend. With Ray, the units write
    their cells into ``out`` themselves: on a cluster, ``out`` must be a folder every node sees
    at the same path.
    """
    mlflow = require("mlflow")

    check_backend(backend, address)
    where = {"backend": backend, "address": address}

    run = Measured()
    out = Path(out)
    # the write rule (contactbench.outputs): a new or empty folder, or a study's, which resumes
    folder = claim_folder(out, "study", resume=True, legacy=("config.json",),
                          inputs=_inputs(config))
    marker = out / "config.json"
    if marker.exists():
        old = json.loads(marker.read_text("utf-8"))
        if not config.extends(old, out):
            new = config.to_dict(relative_to=out)
            diff = sorted(k for k in new if old.get(k) != new[k])
            raise ContactBenchError(f"{out} holds a study of another configuration ({', '.join(diff)} differ); "
                                    "choose another output folder (a study may only be given more conditions "
                                    "or methods)")
    with folder:
        write_json(marker, config.to_dict(relative_to=out))
    store = open_store(experiment, tracking_uri, out)
    point_mlflow(store.tracking_uri)
    mlflow.set_experiment(experiment_id=store.experiment_id)
    parent_file = out / "mlflow-parent-run"
    parent_id = parent_file.read_text().strip() if parent_file.exists() else None
    cells = config.cells()
    done = sum(cell_file(out, *c).exists() for c in cells)
    log(f"study: {len(cells)} cells ({done} finished before), {len(config.tasks)} task(s) × "
        f"{len(config.dataset_seeds)} dataset seeds × {len(config.methods)} methods, "
        f"{len(config.conditions)} condition(s)")
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        parent = mlflow.start_run(run_id=parent_id) if parent_id else mlflow.start_run(run_name=f"study {out.name}")
    ledger = RunLedger(out, run)       # this invocation's provenance, kept as it goes (a killed run keeps it)
    with parent, Progress(len(cells), "cells", enabled=progress, initial=done) as shown:
        bar = ledger.counting(shown)
        if not parent_id:
            write_text_atomic(parent_file, parent.info.run_id)
            mlflow.log_params({f"study.{k}": (json.dumps(v) if isinstance(v, (list, dict)) else v)
                               for k, v in config.to_dict(relative_to=out).items()})
        settings = _tuned_settings(config, out, progress, log, where)
        if tune_only:
            ledger.note(finished=True)
            return {"tuning": tuning_summary(out, config)}
        log_unlogged(out, config)        # cells finished by a worker of a killed run
        units = [(label, task_name, cond, seed, todo) for label, task_name, cond, seeds in config.groups()
                 for seed in seeds
                 if (todo := [(m, ts) for m in config.methods_for(cond) for ts in config.training_seeds_for(m, seed, cond)
                              if not cell_file(out, label, seed, m, ts).exists()])]
        if backend != "local" or (config.workers > 1 and len(units) > 1):
            _run_parallel(config, settings, by_shared_fit(units), out, bar, progress, where)
        else:
            for unit in units:
                for record_file in _run_unit(config, settings, out, *unit, progress=progress):
                    log_cell(out, record_file)
                    bar.update()
    log(f"study: cells done [{time.perf_counter() - t0:.0f} s]")
    return write_outputs(out, aggregate(out, config), ledger)


def _run_unit(config: StudyConfig, settings: Settings, out: Path, label: str, task_name: str, cond: str | None,
              seed: int, todo: list, progress: bool = False):
    """The cells ``todo`` of one group's dataset seed, one after the other; yields each finished
    cell's record file (its rows and record written)."""
    target = config.transfer(cond)
    ds, setup = _dataset(config, out, label, target or task_name, cond, seed, progress)
    source, train_hash = None, ds.content_hash
    if target is not None or config.field(cond):
        # trained on the study task's nominal rows (its dataset of this seed), scored on this group's
        nominal, trained = _dataset(config, out, task_label(task_name), task_name, None, seed, progress)
        if config.log(cond) is not None:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                setup = trained.scored_on(ds)
        else:
            setup = replace(setup, train=trained.train, val=trained.val)
        source = trained.task if target is not None else None
        train_hash = nominal.content_hash
    elif config.trained_on(cond) is not None:
        # trained on another condition's rows (its dataset of this seed), scored on this group's
        other, trained = _training_dataset(config, out, task_name, cond, seed, progress)
        setup = replace(setup, train=trained.train, val=trained.val)
        train_hash = other.content_hash
    if config.train_episodes(cond):
        # a point of the learning curve: fewer training episodes of the nominal rows, the same test rows
        setup = replace(setup, train=first_episodes(setup.train, config.train_episodes(cond), seed))
    shared: dict = {}    # per training seed: learners fitted once for the hybrids on them
    plan = Plan.load(config.execute(cond)) if config.execute(cond) else None
    for method_name, training_seed in todo:
        if plan is not None:     # an execution group: the fit deployed in the loop (study.loop)
            yield _run_execution_cell(settings, setup, ds, label, seed, method_name, training_seed, out,
                                      shared.setdefault(training_seed, {}), train_hash, plan,
                                      config.execute_episodes(cond))
            continue
        yield _run_cell(settings, setup, ds, label, seed, method_name, training_seed, out,
                        shared.setdefault(training_seed, {}), source, train_hash)


def by_shared_fit(units: list) -> list:
    """Each unit's cells split into parts that share no fit, for the parallel runs: per training
    seed, a learner with the hybrids built on it (they reuse its fitted model), each other learned
    or hybrid method alone, and the analytic methods together (they fit counts at most: their
    cells cost their predictions); see :func:`fit_part`. A cluster's wall time is at least its
    longest unit's, and what a unit shares between its cells is within a part, so the split
    changes no cell."""
    out = []
    for label, task_name, cond, seed, todo in units:
        parts: dict[tuple, list] = {}
        for cell in todo:
            parts.setdefault((cell[1], fit_part(cell[0])), []).append(cell)
        out += [(label, task_name, cond, seed, cells) for cells in parts.values()]
    return out


def _unit_in_worker(config: StudyConfig, settings: Settings, out: Path, unit: tuple) -> list[str]:
    """A worker process's job: one unit's cells (see :func:`_run_parallel`)."""
    return [str(p) for p in _run_unit(config, settings, out, *unit)]


def _run_parallel(config: StudyConfig, settings: Settings, units: list, out: Path, bar, progress: bool,
                  where: dict) -> None:
    """Run the units (a part of one group's dataset seed and training seed each: :func:`by_shared_fit`)
    on ``config.workers`` workers, local processes or Ray tasks (``where``), a unit at a time per
    worker. Datasets are generated here first (a unit's generation uses the configuration's
    generation workers); the MLflow runs are logged here as units finish."""
    from concurrent.futures import FIRST_COMPLETED, wait

    # every local worker ends with this process (a killed study leaves none running) and runs one
    # thread for good (contactbench.backends.pool)
    made: set[Path] = set()

    def generated(label: str, task_name: str, cond: str | None, seed: int) -> None:
        # once per dataset and run, and neither loaded for its rows nor set up: the units do that
        folder = _data_folder(config, out, label, cond, seed)
        if folder not in made:
            _dataset(config, out, label, task_name, cond, seed, progress, where, rows=False)
            made.add(folder)

    with pool(config.workers, **where) as units_pool:
        pending, queue = set(), list(units)
        while queue or pending:
            while queue and len(pending) < config.workers:
                label, task_name, cond, seed, _ = unit = queue.pop(0)
                target = config.transfer(cond)
                generated(label, target or task_name, cond, seed)
                if config.field(cond) or target is not None:   # the nominal rows it trains on, likewise
                    generated(task_label(task_name), task_name, None, seed)
                if config.trained_on(cond) is not None:      # generated here, not by two workers at once
                    group, source = _training_group(config, task_name, cond)
                    generated(group, task_name, source, seed)
                pending.add(units_pool.submit(_unit_in_worker, config, settings, out, unit))
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
            for f in finished:
                for record_file in f.result():
                    log_cell(out, Path(record_file))
                    bar.update()


def _training_dataset(config: StudyConfig, out: Path, task_name: str, cond: str, seed: int, progress: bool,
                      where: dict | None = None):
    """The dataset of seed ``seed`` and its rows that a ``trained_on`` condition's methods train on."""
    group, source = _training_group(config, task_name, cond)
    return _dataset(config, out, group, task_name, source, seed, progress, where)


def _training_group(config: StudyConfig, task_name: str, cond: str) -> tuple[str, str]:
    """The group label and the condition whose datasets a ``trained_on`` condition's methods train on."""
    source = config.trained_on(cond)
    return f"{task_label(task_name)}@{source}", source


def _data_folder(config: StudyConfig, out: Path, label: str, cond: str | None, seed: int) -> Path:
    """Where a group's dataset of one seed lives (:meth:`StudyConfig.data_label`: groups that
    share their episodes share a folder)."""
    return out / "data" / f"{config.data_label(label, cond)}-s{seed}"


def _dataset(config: StudyConfig, out: Path, label: str, task_name: str, cond: str | None, seed: int,
             progress: bool, where: dict | None = None, rows: bool = True):
    """A group's dataset of one seed (generated, or resumed, in :func:`_data_folder`; ``where``:
    the backend that generates it, local processes by default) and its rows (``rows=False``:
    None, and no held-out part: the dataset is only made)."""
    if config.log(cond) is not None:
        # a real cell's labelled log: its rows, at the study's rate (nothing is generated); scored
        # whole by the nominal models (field), else split by trial with the dataset seed
        if not rows:
            return None, None
        ds = labelled_log(config.log(cond), Task.load(task_name), split="test" if config.field(cond) else None,
                          seed=seed, reading=config.log_reading(cond), rate=config.rate)
        if config.field(cond):
            return ds, None       # its set-up is the nominal one's, scored on it (_run_unit)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return ds, Setup.of(ds, None, lambda *_: None)
    policy = config.policy(config.data_condition(cond))
    runner = (PlanEpisodes(policy["policy"], policy.get("explore", DEFAULT_EXPLORE), None, policy.get("policy_share", 1.0))
              if policy else None)   # executions of a plan (contactbench.execution.collect), not scripts
    ds = generate(_data_folder(config, out, label, cond, seed), config.episodes, seed, task=task_name, rate=config.rate,
                  deviations=config.deviations, conditions=config.condition(cond), workers=config.workers,
                  progress=progress, runner=runner, **(where or {}))
    if not rows:
        return ds, None
    if config.holdout(cond):
        ds = held_out(ds, config.holdout(cond))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return ds, Setup.of(ds, None, lambda *_: None)


def _tuned_settings(config: StudyConfig, out: Path, progress: bool, log, where: dict | None = None) -> Settings:
    """The settings of every cell: the configuration's, with the validation search's choices
    (run here, or read back when finished) when the study has a ``[tuning]`` table."""
    mlflow = require("mlflow")

    if not config.tuning:
        return config.settings
    label, task_name, cond, seeds = config.groups()[0]
    record, *further = tuning_files(out, config)
    record.parent.mkdir(parents=True, exist_ok=True)
    tuning = TuningConfig.from_dict(config.tuning)
    # another study's finished searches: the first of the same [tuning] table, any further one of
    # its own table (its record names it); each record kept here as this study's own, so that the
    # folder holds everything its cells ran with
    for source, kept, table in zip(map(Path, config.tuning_records), [record, *further],
                                   [tuning] + [None] * len(further)):
        if kept.exists():
            continue
        try:
            own = table or TuningConfig.from_dict(json.loads(source.read_text("utf-8"))["config"])
            finished = finished_choices(own, source) is not None
        except (OSError, KeyError, ValueError, ContactBenchError):   # missing, or a search of another table
            finished = False
        if not finished:
            raise ContactBenchError(f"tuning_from: {source} is not a finished search"
                                    + (" of this study's [tuning] table" if table else ""))
        write_text_atomic(kept, source.read_text("utf-8"))
    chosen = finished_choices(tuning, record)
    if chosen is not None:        # read back: no dataset to load, nothing to log again
        settings = with_choices(config.settings, chosen)
        for kept in further:      # a later search's choices on top of the earlier ones, parameter by parameter
            own = TuningConfig.from_dict(json.loads(kept.read_text("utf-8"))["config"])
            settings = with_choices(settings, finished_choices(own, kept))
        log("study: tuning read back")
        return settings
    _, setup = _dataset(config, out, label, task_name, cond, seeds[0], progress, where)
    settings, results = tune(tuning, setup, config.settings, record, log)
    with mlflow.start_run(run_name=f"tuning {label} s{seeds[0]}", nested=True), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        key = {name: name.replace("+", "_") for name in results["names"]}   # MLflow keys refuse '+'
        mlflow.log_params({f"{key[name]}.{k}": v for name, e in results["names"].items() for k, v in e["best"].items()})
        mlflow.log_metrics({f"{key[name]}.{k}": e[k] for name, e in results["names"].items()
                            for k in ("best_score", "default_score", "seconds")})
        mlflow.log_artifact(str(record), artifact_path="tuning")
    log(f"study: tuning done [{results['seconds']:.0f} s of fits]")
    return settings


def _inputs(config: StudyConfig) -> list[tuple[str, str]]:
    """The files a configuration reads (its task files, the search records it takes choices from)."""
    return ([("tasks", str(t)) for t in config.tasks if str(t).endswith(".toml")]
            + [("tuning_from", t) for t in config.tuning_records])


def _fitted(out: Path, setup: Setup, method_name: str, settings: Settings, shared: dict) -> tuple[object, float, str]:
    """A method's model on ``setup``'s training rows: a fit made before (these rows, the task,
    the method and the settings: :mod:`~contactbench.study.fits`) loaded, else made and kept;
    with its training seconds and ``"reused"`` or ``"fitted"``."""
    # keyed by the rows themselves: a held-out family of the same dataset is another fit
    rows = rows_hash(setup.train, setup.val)
    key = fit_key(rows, setup.task.digest, method_name, settings)
    loaded = load_fit(out, key, trusted_for(method_name))
    learner = method(method_name).learner
    if loaded is None and learner is not None and learner not in shared:
        # a hybrid whose learner another unit fitted (a method appended to a finished study): its fit, loaded
        made = load_fit(out, fit_key(rows, setup.task.digest, learner, settings), trusted_for(learner))
        if made is not None:
            shared[learner] = made
    if loaded is None:
        model, train_seconds = fit_method(method(method_name), setup.task, settings, setup.train, setup.val, shared)
        save_fit(out, key, model, train_seconds, method_name)
        return model, train_seconds, "fitted"
    if is_spec(method_name) or any(other.learner == method_name for other in METHODS.values()):
        shared.setdefault(method_name, loaded)   # the hybrids on it use it, as a fitted one
    return loaded[0], loaded[1], "reused"


def _transferred(out: Path, setup: Setup, source: Task, method_name: str, settings: Settings,
                 shared: dict) -> tuple[object, float, str]:
    """A method trained on ``source``'s nominal rows (``setup``'s training rows) and used on
    ``setup``'s task (:mod:`~contactbench.study.transfer`). What is learned is the source task's
    own fit — a learned model, a hybrid's learner — loaded from the study's fits when a nominal
    cell made it; what is analytic is rebuilt on the new task."""
    m = method(method_name)
    rows = rows_hash(setup.train, setup.val)
    learned = method_name if m.kind == "learned" else m.learner
    made = load_fit(out, fit_key(rows, source.digest, learned, settings), trusted_for(learned)) if learned else None
    if made is not None and m.kind == "learned":
        return OnTask(made[0], setup.task).fit(), made[1], "reused"
    if made is not None and learned not in shared:
        shared[learned] = made
    model, seconds = fit_transfer(m, source, setup.task, settings, setup.train, setup.val, shared)
    return model, seconds, "fitted"


def _run_execution_cell(base: Settings, setup: Setup, ds, label: str, seed: int, method_name: str,
                        training_seed: int, out: Path, shared: dict, train_hash: str, plan, episodes: int) -> Path:
    """One cell of an execution group (:func:`contactbench.study.loop.execute_cell`): the method's
    fit on ``setup``'s training rows (the oracle: none) deployed in the plan's executions."""
    model, train_seconds, fit = None, 0.0, "none"
    if method_name != ORACLE:
        settings = Settings(**{**asdict(base), "seed": int(training_seed)})
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            model, train_seconds, fit = _fitted(out, setup, method_name, settings, shared)
    record = {"task": setup.task.name, "group": label, "conditions": {}, "dataset_seed": seed,
              "content_hash": ds.content_hash, "trained_on_dataset": train_hash, "rate": float(ds.meta["rate"]),
              "seen_states": sorted(set(setup.train.y)), "pid": os.getpid(), "params": base.params,
              "trained_on": setup.task.name}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return execute_cell(plan, setup, label, seed, method_name, training_seed, out, model, train_seconds, fit,
                            episodes, record)


def _run_cell(base: Settings, setup: Setup, ds, label: str, seed: int, method_name: str,
              training_seed: int, out: Path, shared: dict, source: Task | None = None,
              train_hash: str | None = None) -> Path:
    """Fit one method with one training seed on one dataset; write its rows and its record
    (last: the cell is finished); returns the record's file. The MLflow run is :func:`_log_cell`'s.
    ``train_hash``: the content hash of the dataset the model is trained on (default ``ds``'s)."""
    m = method(method_name)
    settings = Settings(**{**asdict(base), "seed": int(training_seed)})
    record_file = cell_file(out, label, seed, method_name, training_seed)
    rows_file = record_file.with_suffix(".parquet")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if source is None:
            model, train_seconds, fit = _fitted(out, setup, method_name, settings, shared)
        else:   # trained on the source task, used on this one
            model, train_seconds, fit = _transferred(out, setup, source, method_name, settings, shared)
    pred, proba, predict_seconds = predict_rows(model, m, setup.test)
    frame = cell_rows(setup, pred, proba, model.classes_)
    _write_parquet(frame, rows_file)
    metrics = score_rows(frame, setup.task, set(setup.train.y), 1000.0 / float(ds.meta["rate"]))
    metrics.update(train_seconds=train_seconds, latency_us=predict_seconds / max(len(frame), 1) * 1e6)
    record = {"task": setup.task.name, "group": label, "conditions": ds.meta.get("conditions", {}), "dataset_seed": seed, "method": method_name, "kind": m.kind,
              "training_seed": training_seed, "content_hash": ds.content_hash,
              "trained_on_dataset": train_hash or ds.content_hash, "fit": fit, "rows": len(frame),
              "episodes": int(frame["episode"].nunique()),
              "rate": float(ds.meta["rate"]), "seen_states": sorted(set(setup.train.y)),
              "pid": os.getpid(), "params": base.params,
              "trained_on": (source or setup.task).name, "fitted": {k.removeprefix("fitted."): v for k, v in fitted_facts(model).items()},
              "metrics": metrics}
    write_json(record_file, record)
    return record_file
