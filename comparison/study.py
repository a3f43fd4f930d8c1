"""The study: every method on several datasets, seeds and tasks, with paired statistics.

A comparison (:mod:`~contactbench.comparison.compare`) answers on one dataset; the study asks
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
finished cell is recomputed. Every cell is an MLflow run nested under one parent run of the
study (kept across resumes). Stochastic methods (learned and hybrid) run with every training
seed on the first dataset seed of each task, with the first training seed elsewhere.

:func:`aggregate` reads the cells back (the Parquet files only) and gives, per task and metric,
each method's value over the dataset seeds with its paired, episode-level bootstrap against
the best method (:mod:`~contactbench.comparison.statistics`), written as ``study.json`` and
``study.md``.
"""

from __future__ import annotations

import json
import os
import time
import warnings
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path

import numpy as np

from contactbench.comparison.compare import Setup, fit_method, fitted_facts, predict_rows
from contactbench.comparison.methods import DEFAULT_METHODS, Settings, method
from contactbench.comparison.metrics import (expected_calibration_error, hard_ambiguous, prior_defeating,
                                             reliability_bins, separating_metrics)
from contactbench.comparison.statistics import answer_line, paired_bootstrap, sample_warnings
from contactbench.comparison.study_figures import write_figures
from contactbench.comparison.tracking import environ, open_store, point_mlflow
from contactbench.comparison.transfer import fit_transfer, transferable
from contactbench.comparison.tuning import TuningConfig, finished_choices, tune, with_choices
from contactbench.datasets import generate
from contactbench.datasets.conditions import Conditions
from contactbench.errors import ContactBenchError
from contactbench.files import atomic_write, read_toml, recorded_path, resolve_recorded, write_text_atomic
from contactbench.params import Number, OneOf, check_arguments
from contactbench.progress import Progress
from contactbench.task import Task
from contactbench.threads import limit_worker_threads
from contactbench.extras import require

__all__ = ["copy_results", "StudyConfig", "study_settings", "run_study", "report_study", "aggregate", "cell_rows", "HEADLINE_METRICS", "render_markdown"]

HEADLINE_METRICS = ("prior_defeating_accuracy", "accuracy", "balanced_accuracy", "hard_ambiguity_accuracy",
                    "hard_ambiguity_balanced", "e5_recall", "e6_recall", "two_contact_recall")
PRIOR = "analytic"   # the method that answers the training prior over the candidates (metrics.prior_defeating)
STOCHASTIC_KINDS = ("learned", "hybrid")
_CONDITION_KEYS = ("name", "tasks", "transfer")   # a condition's keys that are not dataset Conditions
TOP = 3   # the most probable states kept per row


@dataclass(frozen=True)
class StudyConfig:
    """What a study runs.

    Attributes
    ----------
    tasks : tuple of str
        Task files or built-in names.
    dataset_seeds : tuple of int
        One dataset per task and seed.
    episodes : int
        Episodes per dataset (70 % train, 15 % val, 15 % test).
    training_seeds : tuple of int
        Seeds of the stochastic methods (all on each task's first dataset seed).
    methods : tuple of str
        Method names (:data:`~contactbench.comparison.methods.METHODS`).
    settings : Settings
        The learned methods' sizes.
    rate : float, [Hz]
        Samples per second of the datasets.
    deviations : str
        The datasets' block placement (``rigid`` or ``per-vertex``).
    n_boot : int
        Bootstrap draws of the aggregate.
    workers : int
        Generation processes; above 1, also the processes the cells run in (each takes one
        group's dataset seed at a time, with one torch thread; the MLflow runs are logged by
        the study's process as they finish).
    base_only : tuple of str
        Methods run under the model's conditions only, not under ``conditions`` (an expensive
        method the study's time cannot afford on every condition; the report shows "–").
    tuning : dict
        The validation search (a ``[tuning]`` table, :class:`~contactbench.comparison.tuning.TuningConfig`):
        run first, on the first task's first dataset seed; its choices hold for every cell of
        the study (``OUT/tuning/<task>.json``). Empty: the settings as they are.
    conditions : tuple of dict
        Each a named departure from the model's assumptions (``{"name": ..., "tasks": [...],
        **Conditions fields}``, :mod:`~contactbench.datasets.conditions`): one more dataset per
        task named (default: the study's first task), with the first dataset seed, on which every
        method is trained and scored (the first training seed). With ``transfer = TASK`` the
        dataset is of that new task, and every method is trained on the study task's dataset
        (the same seed) and scored on the new one, its analytic parts rebuilt for the new task
        (:mod:`~contactbench.comparison.transfer`). A finished study can be given more
        conditions, or more methods (appended): nothing else reruns.

    Examples
    --------
    >>> c = StudyConfig.from_dict({"tasks": ["paper"], "dataset_seeds": [1, 2], "episodes": 20})
    >>> c.dataset_seeds, c.settings.seed
    ((1, 2), 0)
    """

    tasks: tuple = ("paper",)
    dataset_seeds: tuple = (1, 2, 3, 4, 5)
    episodes: int = 700
    training_seeds: tuple = (0, 1, 2)
    methods: tuple = DEFAULT_METHODS
    settings: Settings = field(default_factory=Settings)
    rate: float = 50.0
    deviations: str = "rigid"
    n_boot: int = 1000
    workers: int = 2
    conditions: tuple = ()
    base_only: tuple = ()
    tuning: dict = field(default_factory=dict)

    @classmethod
    def from_dict(cls, d: dict, root: str | Path | None = None) -> "StudyConfig":
        """A configuration from plain data (a TOML file's tables); unknown keys are errors.

        Task files (``tasks`` entries and a condition's ``transfer`` ending in ``.toml``) that
        are relative paths are read relative to ``root`` — the folder of the file that recorded
        them (a configuration file, a study's ``config.json`` or ``study.json``) — and held as
        absolute paths; without ``root``, relative to the working folder.
        """
        d = _task_paths(dict(d), lambda t: str(resolve_recorded(t, root if root is not None else ".")))
        known = {f.name for f in fields(cls)}
        extra = sorted(set(d) - known)
        if extra:
            raise ContactBenchError(f"study configuration: unknown keys {extra}; known: {sorted(known)}")
        s = d.pop("settings", {}) or {}
        s_known = {f.name for f in fields(Settings)}
        if set(s) - s_known:
            raise ContactBenchError(f"study configuration: unknown settings {sorted(set(s) - s_known)}; "
                                    f"known: {sorted(s_known)}")
        s = {k: (tuple(v) if isinstance(v, list) else v) for k, v in s.items()}
        d = {k: (tuple(v) if isinstance(v, list) else v) for k, v in d.items()}
        d["conditions"] = tuple(dict(c) for c in d.get("conditions", ()))
        for c in d["conditions"]:
            if not str(c.get("name", "")).strip() or "@" in c["name"] or "/" in c["name"]:
                raise ContactBenchError(f"study configuration: every condition needs a name (no '@' or '/'), got {c}")
            if "tasks" in c:
                c["tasks"] = list(c["tasks"])
            Conditions.from_dict({k: v for k, v in c.items() if k not in _CONDITION_KEYS})   # its fields, checked
            if "transfer" in c:
                Task.load(c["transfer"])
        if d.get("tuning"):
            TuningConfig.from_dict(d["tuning"])     # its keys and grids, checked
        config = cls(**d, settings=Settings(**s))
        check_arguments("study", {"episodes": Number(low=7, integer=True), "rate": Number(low=0, open_low=True),
                                  "deviations": OneOf(("rigid", "per-vertex")), "n_boot": Number(low=10, integer=True),
                                  "workers": Number(low=1, integer=True)},
                        episodes=config.episodes, rate=config.rate, deviations=config.deviations,
                        n_boot=config.n_boot, workers=config.workers)
        for name in config.methods:
            method(name)             # an unknown name fails here, with the close match
        if set(config.base_only) - set(config.methods):
            raise ContactBenchError(f"study configuration: base_only names methods the study does not run: "
                                    f"{sorted(set(config.base_only) - set(config.methods))}")
        for t in config.tasks:
            Task.load(t)
        if not config.dataset_seeds or not config.training_seeds:
            raise ContactBenchError("study configuration: dataset_seeds and training_seeds need one seed at least")
        return config

    @classmethod
    def from_toml(cls, path: str | Path) -> "StudyConfig":
        """Read a configuration file (its top-level keys and a ``[settings]`` table).

        ``base = "other.toml"`` (a path relative to the file) starts from that file's
        configuration: keys given here replace its keys, the ``[settings]`` and ``[tuning]``
        tables are merged key by key, and ``[[conditions]]`` given here follow the base's.
        """
        return cls.from_dict(_read_config(Path(path)))

    def to_dict(self, relative_to: str | Path | None = None) -> dict:
        """Plain data (the inverse of :meth:`from_dict`); task files as absolute paths, or
        relative to the folder ``relative_to`` (where the file that records them lives)."""
        d = asdict(self)
        d["settings"] = self.settings.as_params()
        d["conditions"] = [dict(c) for c in self.conditions]
        d["tuning"] = TuningConfig.from_dict(self.tuning).to_dict() if self.tuning else {}
        d = _task_paths(d, (lambda t: recorded_path(t, relative_to)) if relative_to is not None else str)
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in d.items()}

    def training_seeds_for(self, method_name: str, dataset_seed: int, condition: str | None = None) -> tuple:
        """The training seeds a method runs with on a dataset seed (under a condition: the first)."""
        if condition is None and method(method_name).kind in STOCHASTIC_KINDS and dataset_seed == self.dataset_seeds[0]:
            return tuple(self.training_seeds)
        return (self.training_seeds[0],)

    def groups(self) -> list[tuple[str, str, str | None, tuple]]:
        """``(label, task, condition name, dataset seeds)`` of every group of cells, in the
        order they run: each task under the model's conditions followed by its conditions."""
        out = []
        for t in self.tasks:
            out.append((_task_label(t), t, None, tuple(self.dataset_seeds)))
            out += [(f"{_task_label(t)}@{c['name']}", t, c["name"], (self.dataset_seeds[0],))
                    for c in self.conditions if t in c.get("tasks", self.tasks[:1])]
        return out

    def methods_for(self, condition: str | None) -> list[str]:
        """The methods of a group: all under the model's conditions; under a condition, all but
        ``base_only``, and under a transfer condition only those that can move."""
        if condition is None:
            return list(self.methods)
        names = [m for m in self.methods if m not in self.base_only]
        if self.transfer(condition) is None:
            return names
        return [m for m in names if transferable(method(m))]

    def cells(self) -> list[tuple[str, int, str, int]]:
        """Every cell ``(group label, dataset seed, method, training seed)``, in run order."""
        return [(label, s, m, ts) for label, _, cond, seeds in self.groups() for s in seeds
                for m in self.methods_for(cond) for ts in self.training_seeds_for(m, s, cond)]

    def condition(self, name: str | None) -> Conditions:
        """The :class:`~contactbench.datasets.conditions.Conditions` of a condition's name."""
        if name is None:
            return Conditions()
        c = next(c for c in self.conditions if c["name"] == name)
        return Conditions.from_dict({k: v for k, v in c.items() if k not in _CONDITION_KEYS})

    def transfer(self, name: str | None) -> str | None:
        """The new task of a transfer condition (its test rows' task), else None."""
        c = next((c for c in self.conditions if c["name"] == name), {}) if name else {}
        return c.get("transfer")

    def extends(self, old: dict, root: str | Path) -> bool:
        """Whether this configuration is ``old`` (a ``to_dict`` recorded in the folder ``root``)
        or ``old`` with more conditions or more methods appended, or fewer ``base_only`` methods:
        every cell of ``old`` is a cell of this one (fields added to the configuration since
        count as their defaults)."""
        new = self.to_dict(relative_to=root)
        default = StudyConfig().to_dict()
        old = {**{k: v for k, v in default.items() if k not in old}, **old}
        # settings added since: their defaults (the training seed is the cell's, not a setting)
        old["settings"] = {**default["settings"], **old["settings"]}
        same = all(old[k] == new[k] for k in new if k not in ("conditions", "methods", "base_only"))
        grown = all(new[k][:len(old[k])] == old[k] for k in ("conditions", "methods"))
        # and every cell of the old study is one of the new (a method may leave base_only, and
        # join it only as it joins the study)
        return same and grown and set(StudyConfig.from_dict(old, root).cells()) <= set(self.cells())


def _is_task_file(task: str) -> bool:
    return str(task).endswith(".toml")


def _task_paths(d: dict, convert) -> dict:
    """``d`` (a configuration's data) with ``convert`` applied to every task file it names:
    the ``tasks`` entries and the conditions' ``transfer`` that end in ``.toml``."""
    d = dict(d)
    if "tasks" in d:
        d["tasks"] = [convert(t) if _is_task_file(t) else t for t in d["tasks"]]
    if "conditions" in d:
        d["conditions"] = [{**c, **({"transfer": convert(c["transfer"])} if _is_task_file(c.get("transfer", "")) else {})}
                           for c in d["conditions"]]
    return d


def _read_config(path: Path, seen: tuple = ()) -> dict:
    """A configuration file's data, its ``base`` chain merged in (see ``StudyConfig.from_toml``);
    task files named relative to the file that names them (as ``base`` is), held absolute."""
    if path.resolve() in seen:
        raise ContactBenchError(f"study configuration {path}: its 'base' chain returns to itself")
    data = read_toml(path, "study configuration")
    data = data.get("study", data) if "study" in data and len(data) == 1 else data
    data = _task_paths(data, lambda t: str(resolve_recorded(t, path.parent)))
    if "base" not in data:
        return data
    base = _read_config(path.parent / str(data.pop("base")), seen + (path.resolve(),))
    merged = {**base, **data}
    for table in ("settings", "tuning"):
        if table in base and table in data:
            merged[table] = {**base[table], **data[table]}
    merged["conditions"] = list(base.get("conditions", [])) + list(data.get("conditions", []))
    return merged


def study_settings(results: str | Path | dict) -> Settings:
    """The settings a finished study's cells ran with: its configuration's sizes and its
    validation search's choices, from its ``study.json`` (a path, from any working folder, or
    its data) — what ``contactbench train --study-settings`` fits a model with."""
    root = None
    if not isinstance(results, dict):
        path = Path(results)
        if not path.exists():
            raise ContactBenchError(f"no study results at {path}")
        results, root = json.loads(path.read_text("utf-8")), path.parent
    if "config" not in results:
        raise ContactBenchError("not a study's results (no 'config'): give its study.json")
    return with_choices(StudyConfig.from_dict(results["config"], root).settings,
                        {n: e["best"] for n, e in (results.get("tuning") or {}).get("names", {}).items()})


def _task_label(task: str) -> str:
    return Path(task).stem if task.endswith(".toml") else task


def _cell_name(method_name: str, training_seed: int) -> str:
    return f"{method_name}-t{training_seed}"


def _cell_file(out: Path, label: str, seed: int, method_name: str, training_seed: int, suffix: str = ".json") -> Path:
    """A cell's file: its record (``.json``, written last: the cell is finished) or its rows."""
    return out / "cells" / label / f"s{seed}" / f"{_cell_name(method_name, training_seed)}{suffix}"


def _hard_rows(frame) -> np.ndarray:
    """``(N,)`` bool: a cell record's :func:`~contactbench.comparison.metrics.hard_ambiguous` rows."""
    c = frame["candidates"]
    n_cand = c.str.count(r"\|").to_numpy() + (c.str.len().to_numpy() > 0)
    return hard_ambiguous(n_cand, frame["true"].to_numpy(object))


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
              tune_only: bool = False) -> dict:
    """Run (or resume) a study in folder ``out``; returns :func:`aggregate`'s results
    (``tune_only``: run the validation search alone and return ``{"tuning": its summary}``).

    ``out/config.json`` records the configuration: a folder of another configuration is
    refused (choose another folder), the same one resumes.
    """
    mlflow = require("mlflow")

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    marker = out / "config.json"
    if marker.exists():
        old = json.loads(marker.read_text("utf-8"))
        if not config.extends(old, out):
            new = config.to_dict(relative_to=out)
            diff = sorted(k for k in new if old.get(k) != new[k])
            raise ContactBenchError(f"{out} holds a study of another configuration ({', '.join(diff)} differ); "
                                    "choose another output folder or delete this one (a study may only be "
                                    "given more conditions or methods)")
    write_text_atomic(marker, json.dumps(config.to_dict(relative_to=out), indent=1))
    store = open_store(experiment, tracking_uri, out)
    point_mlflow(store.tracking_uri)
    mlflow.set_experiment(experiment_id=store.experiment_id)
    parent_file = out / "mlflow-parent-run"
    parent_id = parent_file.read_text().strip() if parent_file.exists() else None
    cells = config.cells()
    done = sum(_cell_file(out, *c).exists() for c in cells)
    log(f"study: {len(cells)} cells ({done} finished before), {len(config.tasks)} task(s) × "
        f"{len(config.dataset_seeds)} dataset seeds × {len(config.methods)} methods, "
        f"{len(config.conditions)} condition(s)")
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        parent = mlflow.start_run(run_id=parent_id) if parent_id else mlflow.start_run(run_name=f"study {out.name}")
    with parent, Progress(len(cells), "cells", enabled=progress, initial=done) as bar:
        if not parent_id:
            write_text_atomic(parent_file, parent.info.run_id)
            mlflow.log_params({f"study.{k}": (json.dumps(v) if isinstance(v, (list, dict)) else v)
                               for k, v in config.to_dict(relative_to=out).items()})
        settings = _tuned_settings(config, out, progress, log)
        if tune_only:
            return {"tuning": _tuning_summary(out, config)}
        _log_unlogged(out, config)        # cells finished by a worker of a killed run
        units = [(label, task_name, cond, seed, todo) for label, task_name, cond, seeds in config.groups()
                 for seed in seeds
                 if (todo := [(m, ts) for m in config.methods_for(cond) for ts in config.training_seeds_for(m, seed, cond)
                              if not _cell_file(out, label, seed, m, ts).exists()])]
        if config.workers > 1 and len(units) > 1:
            _run_parallel(config, settings, units, out, bar, progress)
        else:
            for unit in units:
                for record_file in _run_unit(config, settings, out, *unit, progress=progress):
                    _log_cell(out, record_file)
                    bar.update()
    log(f"study: cells done [{time.perf_counter() - t0:.0f} s]")
    return _write_outputs(out, aggregate(out, config))


def _run_unit(config: StudyConfig, settings: Settings, out: Path, label: str, task_name: str, cond: str | None,
              seed: int, todo: list, progress: bool = False):
    """The cells ``todo`` of one group's dataset seed, one after the other; yields each finished
    cell's record file (its rows and record written)."""
    target = config.transfer(cond)
    ds, setup = _dataset(config, out, label, target or task_name, cond, seed, progress)
    source = None
    if target is not None:
        # trained on the study task's rows (its dataset of this seed), scored on the new task's
        _, trained = _dataset(config, out, _task_label(task_name), task_name, None, seed, progress)
        setup = replace(setup, train=trained.train, val=trained.val)
        source = trained.task
    shared: dict = {}    # per training seed: learners fitted once for the hybrids on them
    for method_name, training_seed in todo:
        yield _run_cell(settings, setup, ds, label, seed, method_name, training_seed, out,
                        shared.setdefault(training_seed, {}), source)


def _unit_in_worker(config: StudyConfig, settings: Settings, out: Path, unit: tuple) -> list[str]:
    """A worker process's job: one unit's cells (see :func:`_run_parallel`)."""
    return [str(p) for p in _run_unit(config, settings, out, *unit)]


def _run_parallel(config: StudyConfig, settings: Settings, units: list, out: Path, bar, progress: bool) -> None:
    """Run the units (one group's dataset seed each) in ``config.workers`` processes, a unit at a
    time per process. Datasets are generated here first (a unit's generation uses the
    configuration's generation workers); the MLflow runs are logged here as units finish."""
    import multiprocessing as mp
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    with environ(OMP_NUM_THREADS="1", MKL_NUM_THREADS="1"):   # inherited by the workers only
        with ProcessPoolExecutor(config.workers, mp_context=mp.get_context("spawn"), initializer=limit_worker_threads) as pool:
            pending, queue = set(), list(units)
            while queue or pending:
                while queue and len(pending) < config.workers:
                    label, task_name, cond, seed, _ = unit = queue.pop(0)
                    target = config.transfer(cond)
                    _dataset(config, out, label, target or task_name, cond, seed, progress)
                    pending.add(pool.submit(_unit_in_worker, config, settings, out, unit))
                finished, pending = wait(pending, return_when=FIRST_COMPLETED)
                for f in finished:
                    for record_file in f.result():
                        _log_cell(out, Path(record_file))
                        bar.update()


def _logged_file(out: Path) -> Path:
    return out / "mlflow-logged-cells"


def _log_cell(out: Path, record_file: Path) -> None:
    """The MLflow run of a finished cell (nested under the study's run), from its files; the
    cell is then listed in ``OUT/mlflow-logged-cells``."""
    mlflow = require("mlflow")

    r = json.loads(record_file.read_text("utf-8"))
    with mlflow.start_run(run_name=f"{r['group']} s{r['dataset_seed']} {_cell_name(r['method'], r['training_seed'])}",
                          nested=True), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        mlflow.log_params({"task": r["task"], "group": r["group"], "dataset_seed": r["dataset_seed"],
                           "method": r["method"], "training_seed": r["training_seed"],
                           "content_hash": r["content_hash"], "conditions": json.dumps(r.get("conditions", {})),
                           "trained_on": r.get("trained_on", r["task"])})
        mlflow.log_metrics({k: float(v) for k, v in r["metrics"].items() if np.isfinite(v)})
        mlflow.log_artifact(str(record_file.with_suffix(".parquet")), artifact_path="predictions")
    with open(_logged_file(out), "a", encoding="utf-8") as f:
        f.write(str(record_file.relative_to(out)) + "\n")


def _log_unlogged(out: Path, config: StudyConfig) -> None:
    """Log the finished cells that no MLflow run holds yet (a run killed between a worker's
    cell and its logging; studies from before the list are taken as logged)."""
    listed = _logged_file(out)
    finished = [_cell_file(out, *c) for c in config.cells() if _cell_file(out, *c).exists()]
    if not listed.exists():
        listed.write_text("".join(str(p.relative_to(out)) + "\n" for p in finished), encoding="utf-8")
        return
    logged = set(listed.read_text("utf-8").split())
    for p in finished:
        if str(p.relative_to(out)) not in logged:
            _log_cell(out, p)


def _dataset(config: StudyConfig, out: Path, label: str, task_name: str, cond: str | None, seed: int,
             progress: bool):
    """A group's dataset of one seed (generated, or resumed, under ``out/data``) and its rows."""
    ds = generate(out / "data" / f"{label}-s{seed}", config.episodes, seed, task=task_name, rate=config.rate,
                  deviations=config.deviations, conditions=config.condition(cond), workers=config.workers,
                  progress=progress)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return ds, Setup.of(ds, None, lambda *_: None)


def _tuned_settings(config: StudyConfig, out: Path, progress: bool, log) -> Settings:
    """The settings of every cell: the configuration's, with the validation search's choices
    (run here, or read back when finished) when the study has a ``[tuning]`` table."""
    mlflow = require("mlflow")

    if not config.tuning:
        return config.settings
    label, task_name, cond, seeds = config.groups()[0]
    record = out / "tuning" / f"{label}.json"
    record.parent.mkdir(parents=True, exist_ok=True)
    tuning = TuningConfig.from_dict(config.tuning)
    chosen = finished_choices(tuning, record)
    if chosen is not None:        # read back: no dataset to load, nothing to log again
        log("study: tuning read back")
        return with_choices(config.settings, chosen)
    _, setup = _dataset(config, out, label, task_name, cond, seeds[0], progress)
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


def report_study(out: str | Path) -> dict:
    """Aggregate the finished cells of a study folder (running nothing) and write
    ``study.json`` and ``study.md``; returns the results."""
    out = Path(out)
    if not (out / "config.json").exists():
        raise ContactBenchError(f"no study at {out} (no config.json)")
    return _write_outputs(out, aggregate(out))


def copy_results(out: str | Path, dest: str | Path, *, tune_only: bool = False) -> Path:
    """Copy a study's results to ``dest`` (e.g. ``benchmarks/results``): ``study.json`` (its
    task files recorded relative to ``dest``), ``study.md``, the figures and every validation
    search record (``tuning-TASK.json``; with ``tune_only``, those alone). Returns ``dest``."""
    import shutil

    out, dest = Path(out), Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    if not tune_only:
        if (out / "study.json").exists():
            results = json.loads((out / "study.json").read_text("utf-8"))
            results["config"] = StudyConfig.from_dict(results["config"], out).to_dict(relative_to=dest)
            write_text_atomic(dest / "study.json", json.dumps(results, indent=1))
        for f in [out / "study.md", *sorted(out.glob("study-*.png"))]:
            if f.exists():
                shutil.copyfile(f, dest / f.name)
    for record in sorted((out / "tuning").glob("*.json")):   # the validation search, every trial
        shutil.copyfile(record, dest / f"tuning-{record.name}")
    return dest


def _write_outputs(out: Path, results: dict) -> dict:
    """``study.json``, the figures and ``study.md`` (which shows them) from the aggregate."""
    results["figures"] = write_figures(results, out)
    write_text_atomic(out / "study.json", json.dumps(results, indent=1))
    write_text_atomic(out / "study.md", render_markdown(results))
    return results


def _run_cell(base: Settings, setup: Setup, ds, label: str, seed: int, method_name: str,
              training_seed: int, out: Path, shared: dict, source: Task | None = None) -> Path:
    """Fit one method with one training seed on one dataset; write its rows and its record
    (last: the cell is finished); returns the record's file. The MLflow run is :func:`_log_cell`'s."""
    m = method(method_name)
    settings = Settings(**{**asdict(base), "seed": int(training_seed)})
    record_file = _cell_file(out, label, seed, method_name, training_seed)
    rows_file = record_file.with_suffix(".parquet")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if source is None:
            model, train_seconds = fit_method(m, setup.task, settings, setup.train, setup.val, shared)
        else:   # trained on the source task, used on this one
            model, train_seconds = fit_transfer(m, source, setup.task, settings, setup.train, setup.val, shared)
    pred, proba, predict_seconds = predict_rows(model, m, setup.test)
    frame = cell_rows(setup, pred, proba, model.classes_)
    _write_parquet(frame, rows_file)
    metrics = score_rows(frame, setup.task, set(setup.train.y), 1000.0 / float(ds.meta["rate"]))
    metrics.update(train_seconds=train_seconds, latency_us=predict_seconds / max(len(frame), 1) * 1e6)
    record = {"task": setup.task.name, "group": label, "conditions": ds.meta.get("conditions", {}), "dataset_seed": seed, "method": method_name, "kind": m.kind,
              "training_seed": training_seed, "content_hash": ds.content_hash, "rows": len(frame),
              "rate": float(ds.meta["rate"]), "seen_states": sorted(set(setup.train.y)),
              "pid": os.getpid(), "params": base.params,
              "trained_on": (source or setup.task).name, "fitted": {k.removeprefix("fitted."): v for k, v in fitted_facts(model).items()},
              "metrics": metrics}
    write_text_atomic(record_file, json.dumps(record, indent=1))
    return record_file


def score_rows(frame, task: Task, seen, step_ms: float) -> dict[str, float]:
    """Every metric of one cell from its per-row record (what :func:`aggregate` recomputes)."""
    y = frame["true"].to_numpy(object)
    pred = frame["pred"].to_numpy(object)
    hard = _hard_rows(frame)
    multi = [s.name for s in task.states if len(s.contacts) == 2]
    out = {"accuracy": float(np.mean(y == pred)) if len(y) else float("nan")}
    cand = frame["candidates"].to_numpy(object)
    # the reference analytic classifier's soundness on these rows: its candidates hold the truth
    out["analytic_soundness"] = float(np.mean([t in c.split("|") for t, c in zip(y, cand)])) if len(y) else float("nan")
    out.update(separating_metrics(y, pred, frame["episode"].to_numpy(), hard, seen, multi, step_ms))
    # ECE of the top-1 probability (the record keeps it as p1): calibration, from the rows alone
    out["ece"] = expected_calibration_error(frame["p1"].to_numpy(dtype=float), y == pred)
    return out


def _reliability(frames: list, bins: int = 15) -> dict:
    """The reliability diagram of the top-1 probability over a group's test rows (all dataset
    seeds pooled): per equal-width bin, its mean probability, its accuracy and its rows (``count``)."""
    import pandas as pd

    f = pd.concat(frames, ignore_index=True)
    return reliability_bins(f["p1"].to_numpy(dtype=float), f["true"].to_numpy(object) == f["pred"].to_numpy(object), bins)


def _confusions(frames: list, top: int = 5) -> list[list]:
    """A method's most frequent errors over a group's test rows (every dataset seed pooled):
    ``[true, predicted, rows]``, most frequent first — the confusions that remain."""
    import pandas as pd

    f = pd.concat(frames, ignore_index=True)
    wrong = f[f["true"] != f["pred"]]
    counts = wrong.groupby(["true", "pred"]).size().sort_values(ascending=False, kind="stable")
    return [[t, p, int(n)] for (t, p), n in counts.head(top).items()]


def _cells(out: Path, label: str) -> list[dict]:
    """The finished cells' records of one task (its folder)."""
    return [json.loads(p.read_text("utf-8")) for p in sorted((out / "cells" / label).glob("s*/*.json"))]


def aggregate(out: str | Path, config: StudyConfig | None = None) -> dict:
    """The study's results from its cells' files: per task and headline metric, the paired
    bootstrap over the dataset seeds (the first training seed of each method), the mean of
    every metric over dataset seeds, and the spread over training seeds.

    Returns
    -------
    dict
        ``tasks``: task → ``methods`` (name → kind), ``dataset_seeds``, ``test_episodes``
        (per seed), ``test_rows``, ``metrics`` (metric → :func:`paired_bootstrap`'s result),
        ``means`` (name → metric → mean over seeds), ``training_spread`` (name → accuracy
        values over training seeds); and ``config``.
    """
    import pandas as pd

    out = Path(out)
    config = config or StudyConfig.from_dict(json.loads((out / "config.json").read_text("utf-8")), out)
    finished = [c for c in config.cells() if _cell_file(out, *c).exists()]
    results: dict = {"config": config.to_dict(relative_to=out), "tasks": {},
                     "cells": {"finished": len(finished), "total": len(config.cells())}}
    for label, task_name, cond, dataset_seeds in config.groups():
        dataset_seeds = list(dataset_seeds)
        task = Task.load(config.transfer(cond) or task_name)
        mine = _cells(out, label)
        first = config.training_seeds[0]
        methods = [m for m in config.methods
                   if all(any(r["method"] == m and r["dataset_seed"] == s and r["training_seed"] == first for r in mine)
                          for s in dataset_seeds)]
        if not methods:
            continue
        frames = {(m, s): pd.read_parquet(_cell_file(out, label, s, m, first, ".parquet"))
                  for m in methods for s in dataset_seeds}
        ref = {s: frames[(methods[0], s)] for s in dataset_seeds}
        episodes = [ref[s]["episode"].to_numpy() for s in dataset_seeds]
        y = {s: ref[s]["true"].to_numpy(object) for s in dataset_seeds}
        hard = {s: _hard_rows(ref[s]) for s in dataset_seeds}
        multi = [st.name for st in task.states if len(st.contacts) == 2]
        # the training prior's answer over the candidates is the `analytic` method's (its rows)
        prior = {s: frames[(PRIOR, s)]["pred"].to_numpy(object) for s in dataset_seeds} if PRIOR in methods else None
        subsets = {"accuracy": {s: np.ones(len(y[s]), bool) for s in dataset_seeds},
                   "balanced_accuracy": {s: np.ones(len(y[s]), bool) for s in dataset_seeds},
                   "hard_ambiguity_accuracy": hard, "hard_ambiguity_balanced": hard,
                   "e5_recall": {s: y[s] == "E5" for s in dataset_seeds},
                   "e6_recall": {s: y[s] == "E6" for s in dataset_seeds},
                   "two_contact_recall": {s: np.isin(y[s], multi) for s in dataset_seeds}}
        if prior is not None:
            subsets["prior_defeating_accuracy"] = {s: prior_defeating(hard[s], prior[s], y[s]) for s in dataset_seeds}
        index = {st: i for i, st in enumerate(task.state_order)}
        stats = {}
        for metric, rows in subsets.items():
            seeds = [s for s in dataset_seeds if rows[s].any()]
            if not seeds:
                continue
            balanced = metric.endswith("balanced") or metric == "balanced_accuracy"
            correct = {}
            for m in methods:
                per = []
                for s in seeds:
                    p = frames[(m, s)]["pred"].to_numpy(object)
                    # any two-contact state is detected by any two-contact estimate; elsewhere the state itself
                    ok = np.isin(p, multi) if metric == "two_contact_recall" else p == y[s]
                    per.append(ok[rows[s]])
                correct[m] = per
            groups = [np.array([index[v] for v in y[s][rows[s]]]) for s in seeds] if balanced else None
            stats[metric] = paired_bootstrap(correct, [episodes[dataset_seeds.index(s)][rows[s]] for s in seeds],
                                             groups=groups, n_boot=config.n_boot, seed=0)
            stats[metric]["rows"] = int(sum(rows[s].sum() for s in seeds))
            stats[metric]["seeds"] = len(seeds)
        means, by_seed = {}, {}
        for m in methods:
            # every metric recomputed from the per-row files (the cells' JSON keep the timings)
            per_seed = []
            for s in dataset_seeds:
                rec = next(r for r in mine if r["method"] == m and r["dataset_seed"] == s and r["training_seed"] == first)
                per_seed.append({**score_rows(frames[(m, s)], task, rec["seen_states"], 1000.0 / rec["rate"]),
                                 "train_seconds": rec["metrics"]["train_seconds"],
                                 "latency_us": rec["metrics"]["latency_us"]})
                if "prior_defeating_accuracy" in subsets:
                    d = subsets["prior_defeating_accuracy"][s]
                    right = frames[(m, s)]["pred"].to_numpy(object) == y[s]
                    per_seed[-1]["prior_defeating_accuracy"] = float(right[d].mean()) if d.any() else float("nan")
                    per_seed[-1]["prior_defeating_count"] = float(d.sum())
            by_seed[m] = {str(s): p for s, p in zip(dataset_seeds, per_seed)}
            means[m] = {k: float(np.nanmean([p[k] for p in per_seed])) if any(np.isfinite(p[k]) for p in per_seed)
                        else float("nan") for k in per_seed[0]}
        spread = {}
        for m in methods:
            vals = sorted((r["training_seed"], r["metrics"]["accuracy"], r["metrics"]["hard_ambiguity_accuracy"])
                          for r in mine if r["method"] == m and r["dataset_seed"] == dataset_seeds[0])
            if len(vals) > 1:
                spread[m] = {"training_seeds": [v[0] for v in vals], "accuracy": [v[1] for v in vals],
                             "hard_ambiguity_accuracy": [v[2] for v in vals]}
        results["tasks"][label] = {
            "task": task.name, "methods": {m: method(m).kind for m in methods},
            "dataset_seeds": dataset_seeds, "condition": cond,
            "conditions": {**config.condition(cond).to_dict(),
                           **({"transfer": task.name} if config.transfer(cond) else {})},
            "test_episodes": [int(len(np.unique(e))) for e in episodes],
            "test_rows": int(sum(len(v) for v in y.values())),
            "unseen_test_states": {str(s): sorted(set(y[s]) - set(next(
                r for r in mine if r["method"] == methods[0] and r["dataset_seed"] == s)["seen_states"]))
                for s in dataset_seeds},
            "metrics": stats, "means": means, "by_seed": by_seed, "training_spread": spread,
            "reliability": {m: _reliability([frames[(m, s)] for s in dataset_seeds]) for m in methods},
            "confusions": {m: _confusions([frames[(m, s)] for s in dataset_seeds]) for m in methods}}
    results["tuning"] = _tuning_summary(out, config)
    return results


def _tuning_summary(out: Path, config: StudyConfig) -> dict:
    """The validation search's choices (name → ``best``, ``best_score``, ``default_score``,
    ``trials``, ``seconds``) with its rows and its configuration; empty without one."""
    if not config.tuning:
        return {}
    label = config.groups()[0][0]
    record = out / "tuning" / f"{label}.json"
    if not record.exists():
        return {}
    r = json.loads(record.read_text("utf-8"))
    names = {n: {"best": e["best"], "best_score": e["best_score"], "default_score": e["default_score"],
                 "default": e["trials"][0]["params"], "trials": len(e["trials"]), "seconds": e["seconds"],
                 "fitted": e["trials"][int(np.argmax([t["score"] for t in e["trials"]]))]["fitted"]}
             for n, e in r["names"].items() if "best" in e}
    return {"task": label, "dataset_seed": config.dataset_seeds[0], "rows": r.get("rows", {}),
            "select": r["config"]["select"], "trials": r["config"]["trials"], "episodes": r["config"]["episodes"],
            "names": names, "seconds": float(sum(e["seconds"] for e in names.values()))}


def _fmt(v, digits=3) -> str:
    return "–" if v is None or not np.isfinite(v) else f"{v:.{digits}f}"


METRIC_TEXT = {
    "accuracy": "share of test rows whose state is right",
    "balanced_accuracy": "mean over true states of their recall (every state weighs the same)",
    "hard_ambiguity_accuracy": "accuracy on the rows in contact whose analytic candidate set has more than one "
                               "state: where the analysis alone cannot decide",
    "hard_ambiguity_balanced": "the same, as a mean over the true states of those rows",
    "prior_defeating_accuracy": "accuracy on the hard-ambiguity rows where the training prior over the candidates "
                                "(what `analytic` answers) names the wrong state: the rows that separate the "
                                "methods, since the prior alone solves most hard-ambiguity rows (`analytic` scores 0 "
                                "here by construction)",
    "e5_recall": "share of the jam's (E5) rows recognised as E5",
    "e6_recall": "share of E6's rows recognised as E6",
    "two_contact_recall": "share of the rows of any two-contact state recognised as some two-contact state",
}


def render_markdown(results: dict) -> str:
    """The study's report: the question and the answer first, then one table per metric."""
    c = results["config"]
    lines = ["# contactbench study", "",
             "**The question**: which classifier resolves ambiguous contact states best, and how sure are we?", "",
             f"Settings: tasks {', '.join(c['tasks'])}; dataset seeds {c['dataset_seeds']} of {c['episodes']} episodes "
             f"each (15 % test); training seeds {c['training_seeds']} for the learned and hybrid methods on the first "
             f"dataset seed; {c['n_boot']} paired bootstrap draws of test episodes (stratified by dataset seed). "
             "Intervals are 95 % percentile intervals; \"Δ best\" is the method's value minus the best method's, with "
             "its interval and its Holm-adjusted p-value over the comparisons with the best; P(best) is the share of "
             "draws in which the method scores highest. A metric at 1 on every draw is marked *saturated*.", ""]
    tuned = results.get("tuning") or {}
    if tuned:
        lines += [f"Every learned method and every filter ran with the parameters its validation search chose first "
                  f"({', '.join(f'`{n}`' for n in tuned['names'])}; on `{tuned['task']}`, scored by `{tuned['select']}`; "
                  "section \"The validation search\" at the end): the baselines are tuned with one budget.", ""]
    cells = results.get("cells", {})
    if cells and cells["finished"] < cells["total"]:
        lines += [f"**Incomplete**: {cells['finished']} of {cells['total']} cells are finished; a method appears in a "
                  "group only when every dataset seed of that group is finished for it (rerun the same command to "
                  "finish the study).", ""]
    for label, t in results["tasks"].items():
        if t.get("condition"):
            continue
        lines += [f"## Task `{label}`", "",
                  f"Test episodes per dataset seed: {t['test_episodes']} ({t['test_rows']} rows in all). "
                  "Test states never seen in training, per dataset seed: "
                  + ("; ".join(f"{s}: {', '.join(v)}" for s, v in t["unseen_test_states"].items() if v) or "none") + ".",
                  ""]
        hard = t["metrics"].get("hard_ambiguity_accuracy", {})
        warnings = sample_warnings(sum(t["test_episodes"]), hard.get("rows", 0), hard.get("episodes", 0),
                                   sorted({v for vs in t["unseen_test_states"].values() for v in vs}))
        for w in warnings:
            lines += [w, ""]
        lines += ["### The answer", ""]
        for metric in HEADLINE_METRICS:
            s = t["metrics"].get(metric)
            if not s:
                continue
            lines.append(answer_line(metric, s))
        families = {}
        for n, kind in t["methods"].items():
            families.setdefault(kind, []).append(n)
        key = "prior_defeating_accuracy" if "prior_defeating_accuracy" in t["metrics"] else "hard_ambiguity_accuracy"
        acc = t["metrics"].get(key)
        if acc:
            lines += ["", f"Where each family stands on {key.replace('_', ' ')} (its best member): " + "; ".join(
                f"{kind} `{max(ns, key=lambda n: acc['methods'][n]['value'])}` "
                f"{_fmt(max(acc['methods'][n]['value'] for n in ns))}" for kind, ns in families.items()) + "."]
        if f"study-{label}.png" in results.get("figures", []):
            lines += ["", f"![each method's value and interval, task {label}](study-{label}.png)"]
        if f"study-{label}-reliability.png" in results.get("figures", []):
            lines += ["", f"![reliability of each method's top-1 probability, task {label}]"
                          f"(study-{label}-reliability.png)"]
        lines += ["", "### Tables", ""]
        for metric in HEADLINE_METRICS:
            s = t["metrics"].get(metric)
            if not s:
                continue
            lines += [f"**{metric}**: {METRIC_TEXT[metric]}. Rows: {s['rows']} over {s['seeds']} dataset seeds.", "",
                      "| method | value [95 %] | Δ best [95 %] | p (Holm) | P(best) |", "|---|---|---|---|---|"]
            for n, e in sorted(s["methods"].items(), key=lambda kv: -kv[1]["value"]):
                sat = " *saturated*" if e["saturated"] else ""
                if n == s["best"]:
                    delta, p = "best", "–"
                else:
                    delta = f"{e['diff']:+.3f} [{e['diff_lo']:+.3f}, {e['diff_hi']:+.3f}]"
                    p = f"{e['p_holm']:.3g}{' *' if e['significant'] else ''}"
                lines.append(f"| `{n}` | {_fmt(e['value'])} [{_fmt(e['lo'])}, {_fmt(e['hi'])}]{sat} | {delta} | {p} | "
                             f"{e['p_best']:.2f} |")
            lines.append("")
        if t.get("confusions"):
            lines += ["**The errors that remain**: each method's most frequent confusions over the test rows of every "
                      "dataset seed (true → predicted, rows).", "", "| method | most frequent errors |", "|---|---|"]
            for n, errors in t["confusions"].items():
                lines.append(f"| `{n}` | " + ("; ".join(f"{a} → {b} ({k})" for a, b, k in errors) or "none") + " |")
            lines.append("")
        lines += ["**Detection delay and jam detection** (mean over dataset seeds): the time from a true state "
                  "change to the first of 3 consecutive right estimates (median and 95th percentile, ms), the share "
                  "of changes never followed before the next one (a state held for fewer than 3 samples cannot be "
                  "followed), F1 of E5 and of any two-contact state, accuracy on the states seen in training, and the "
                  "expected calibration error of the top-1 probability (15 bins; for the analytic methods, of the "
                  "training prior spread over the candidates).", "",
                  "| method | delay median ms | delay p95 ms | missed changes | E5 F1 | two-contact F1 | seen-state accuracy "
                  "| ECE |",
                  "|---|---|---|---|---|---|---|---|"]
        for n, mm in t["means"].items():
            lines.append(f"| `{n}` | {_fmt(mm.get('delay_median_ms'), 0)} | {_fmt(mm.get('delay_p95_ms'), 0)} | "
                         f"{_fmt(mm.get('delay_missed_share'))} | {_fmt(mm.get('e5_f1'))} | "
                         f"{_fmt(mm.get('two_contact_f1'))} | {_fmt(mm.get('seen_accuracy'))} | {_fmt(mm.get('ece'))} |")
        if t["training_spread"]:
            lines += ["", "**Training seeds** (first dataset seed): accuracy and hard-ambiguity accuracy per seed.", "",
                      "| method | seeds | accuracy | hard-ambiguity accuracy |", "|---|---|---|---|"]
            for n, sp in t["training_spread"].items():
                lines.append(f"| `{n}` | {sp['training_seeds']} | {', '.join(_fmt(v) for v in sp['accuracy'])} | "
                             f"{', '.join(_fmt(v) for v in sp['hard_ambiguity_accuracy'])} |")
        lines.append("")
    lines += _conditions_section(results)
    lines += _tuning_section(results.get("tuning") or {})
    return "\n".join(lines) + "\n"


def _tuning_section(t: dict) -> list[str]:
    """The validation search: what each name tried and chose, on which rows, at what cost."""
    if not t:
        return []
    rows = t.get("rows", {})
    lines = ["## The validation search", "",
             f"Before the cells, on task `{t['task']}`, dataset seed {t['dataset_seed']}: up to {t['trials']} candidates "
             f"per method drawn from its grid (`[tuning]` in the configuration), each fitted on "
             f"{rows.get('train_episodes', '?')} training episodes ({rows.get('train', '?')} rows) with early stopping on "
             f"the validation split, and scored there by `{t['select']}` ({rows.get('val_hard', '?')} hard-ambiguity "
             f"rows of {rows.get('val', '?')}). The best candidate holds for every cell, on every task and condition "
             f"(a learner's choice in the hybrids built on it). {t['seconds']:.0f} s of fits in all.", "",
             "| method | first candidate | its score | chosen | score | trials | seconds | epochs (converged) of the chosen |",
             "|---|---|---|---|---|---|---|---|"]
    for n, e in t["names"].items():
        f = e.get("fitted", {})
        if "converged" in f:          # the neural models: stopped on the validation loss, or at the cap
            epochs = f"{f['n_iter']} ({'yes' if f['converged'] else 'no: the cap'})"
        else:                         # boosting: its iterations (its own early stopping), or nothing
            epochs = f"{f['n_iter']} iterations" if "n_iter" in f else "–"
        lines.append(f"| `{n}` | {_params(e['default'])} | {_fmt(e['default_score'], 4)} | {_params(e['best'])} | "
                     f"{_fmt(e['best_score'], 4)} | {e['trials']} | {e['seconds']:.0f} | {epochs} |")
    return lines + [""]


def _params(p: dict) -> str:
    return ", ".join(f"{k}={v}" for k, v in p.items()) or "–"


def _conditions_section(results: dict) -> list[str]:
    """The model's assumptions broken: per task, each condition's dataset (the first dataset
    seed) beside the same seed under the model's conditions."""
    groups = results["tasks"]
    broken = {label: t for label, t in groups.items() if t.get("condition")}
    if not broken:
        return []
    lines = ["## The model's assumptions broken on purpose", "",
             "Each condition is a dataset of the first dataset seed simulated away from what the analytic model "
             "assumes (the conditions are listed with their fields); every method is trained and scored on it. "
             "`analytic soundness` is the share of test rows whose true state is among the default analytic "
             "classifier's candidates (1 by construction under the model's conditions). A `transfer` condition is "
             "another task: every method is trained on this task's dataset and scored on the new task's, the "
             "analytic models (and the hybrids' gates) rebuilt on its geometry, the learned models answering "
             "over its catalogue by state name (the candidate-bit hybrids cannot move and are left out). "
             "Cells: accuracy / "
             "hard-ambiguity accuracy, with the accuracy's 95 % paired bootstrap interval.", ""]
    if results.get("config", {}).get("base_only"):
        lines[-1:] = ["Run under the model's conditions only (the study's `base_only`, for its cost; \"–\" below): "
                      + ", ".join(f"`{n}`" for n in results["config"]["base_only"]) + ".", ""]
    for base_label, base in groups.items():
        if base.get("condition"):
            continue
        mine = {label: t for label, t in broken.items() if label.split("@", 1)[0] == base_label}
        if not mine:
            continue
        s0 = str(base["dataset_seeds"][0])
        cols = ["model"] + [label.split("@", 1)[1] for label in mine]
        lines += [f"**Task `{base_label}`**, dataset seed {s0}. Conditions: " + "; ".join(
            f"`{label.split('@', 1)[1]}` = {t['conditions']}" for label, t in mine.items()) + ".", "",
            "| | " + " | ".join(f"`{c}`" for c in cols) + " |", "|---|" + "---|" * len(cols)]
        first = next(iter(base["methods"]))
        row = [_fmt(base["by_seed"][first][s0]["analytic_soundness"], 4)]
        row += [_fmt(t["means"][next(iter(t["methods"]))]["analytic_soundness"], 4) for t in mine.values()]
        lines.append("| analytic soundness | " + " | ".join(row) + " |")
        for n in base["methods"]:
            cells = [f"{_fmt(base['by_seed'][n][s0]['accuracy'])} / {_fmt(base['by_seed'][n][s0]['hard_ambiguity_accuracy'])}"]
            for t in mine.values():
                if n not in t["methods"]:
                    cells.append("–")
                    continue
                e = t["metrics"]["accuracy"]["methods"][n]
                cells.append(f"{_fmt(e['value'])} [{_fmt(e['lo'])}, {_fmt(e['hi'])}] / "
                             f"{_fmt(t['means'][n]['hard_ambiguity_accuracy'])}")
            lines.append(f"| `{n}` | " + " | ".join(cells) + " |")
        if f"study-{base_label}-conditions.png" in results.get("figures", []):
            lines += ["", f"![accuracy change per method and condition, task {base_label}]"
                          f"(study-{base_label}-conditions.png)"]
        lines += ["", "What each family keeps (the best member's accuracy under the condition, and its change from the "
                  "model's conditions on the same seed):", ""]
        for label, t in mine.items():
            parts = []
            for kind in dict.fromkeys(base["methods"].values()):
                names = [n for n, k in base["methods"].items() if k == kind and n in t["methods"]]
                if not names:
                    continue
                best = max(names, key=lambda n: t["metrics"]["accuracy"]["methods"][n]["value"])
                now = t["metrics"]["accuracy"]["methods"][best]["value"]
                before = base["by_seed"][best][s0]["accuracy"]
                parts.append(f"{kind} `{best}` {_fmt(now)} ({now - before:+.3f})")
            soundness = t["means"][next(iter(t["methods"]))]["analytic_soundness"]
            lines.append(f"- `{label.split('@', 1)[1]}` (analytic soundness {_fmt(soundness, 4)}): " + "; ".join(parts) + ".")
        lines.append("")
    return lines


README_BEGIN = "<!-- study results: generated by `python tools/readme_results.py` from benchmarks/results/study.json -->"
README_END = "<!-- study results: end -->"
README_METRICS = ("prior_defeating_accuracy", "accuracy", "hard_ambiguity_accuracy", "e5_recall")


def _committed_config(c: dict) -> str:
    """The committed configuration file a study's configuration comes from: the one with the
    validation search (``benchmarks/study-tuned.toml``) or the one without (``study.toml``)."""
    return "benchmarks/study-tuned.toml" if c.get("tuning") else "benchmarks/study.toml"


def readme_section(results: dict | None) -> str:
    """The README's results section (between :data:`README_BEGIN` and :data:`README_END`),
    made from a committed ``study.json``; without one it says that the study has not run."""
    if not results:
        return ("The seeded study (`contactbench study --config benchmarks/study.toml`) has not been run to the end "
                "on this revision: there are no committed results to quote yet.\n")
    c = results["config"]
    lines = [f"From `benchmarks/results/study.json` ({len(c['dataset_seeds'])} dataset seeds × {c['episodes']} "
             "episodes per task, 15 % test; 95 % paired episode-bootstrap intervals; `*`: significantly below the "
             "best after Holm's correction; the full tables, the delays and the training-seed spread are in "
             f"`benchmarks/results/study.md`). Made by `contactbench study --config {_committed_config(c)} --out study "
             "--results benchmarks/results`.", ""]
    cells = results.get("cells", {})
    if cells and cells["finished"] < cells["total"]:
        lines += [f"**Incomplete**: {cells['finished']} of {cells['total']} cells finished; a task or method missing "
                  "below has not finished every dataset seed.", ""]
    for label, t in results["tasks"].items():
        if t.get("condition"):
            continue
        shown = [m for m in README_METRICS if m in t["metrics"]]
        lines += [f"**Task `{label}`** ({t['test_rows']} test rows):", "",
                  "| method | " + " | ".join(shown) + " |", "|---|" + "---|" * len(shown)]
        order = sorted(t["methods"], key=lambda n: -t["metrics"]["accuracy"]["methods"][n]["value"])
        for n in order:
            row = []
            for m in shown:
                e = t["metrics"][m]["methods"][n]
                star = " *" if e.get("significant") else ""
                best = " **best**" if t["metrics"][m]["best"] == n else ""
                row.append(f"{_fmt(e['value'])} [{_fmt(e['lo'])}, {_fmt(e['hi'])}]{star}{best}")
            lines.append(f"| `{n}` | " + " | ".join(row) + " |")
        lines.append("")
    broken = [label for label, t in results["tasks"].items() if t.get("condition")]
    if broken:
        lines += ["Under broken assumptions (" + ", ".join(f"`{b}`" for b in broken) + "), analytic soundness and every "
                  "method's accuracy are in `benchmarks/results/study.md`, section \"The model's assumptions broken on "
                  "purpose\".", ""]
    return "\n".join(lines)
