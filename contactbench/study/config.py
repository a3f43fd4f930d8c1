"""A study's configuration (docs/architecture.md §7): what it runs, and where its cells live.

:class:`StudyConfig` is read from a TOML file (its keys are listed in the README) or from the
``config.json`` a study folder records; task files are held as absolute paths and recorded
relative to the file that records them. :func:`study_settings` gives the settings a finished
study's cells ran with. A cell — (task, dataset seed, method, training seed) — leaves its rows and
its record at :func:`cell_file`.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

from contactbench.datasets.conditions import Conditions
from contactbench.datasets.episodes import KIND_WEIGHTS
from contactbench.errors import ContactBenchError
from contactbench.evaluation.methods import DEFAULT_METHODS, Settings, method
from contactbench.files import recorded_path, resolve_recorded
from contactbench.params import Number, OneOf, check_arguments
from contactbench.study.keys import check_keys
from contactbench.study.reading import CONDITION_KEYS, check_log, check_loop, read_config, task_paths
from contactbench.study.transfer import transferable
from contactbench.study.tuning import TuningConfig, with_choices
from contactbench.task import Task

__all__ = ["StudyConfig", "study_settings", "task_label", "cell_name", "cell_file", "ORACLE", "EXECUTION_SEED_BASE"]

# a condition's dataset options that are not simulation Conditions: its episodes are executions of a
# plan (contactbench.execution.collect.PlanEpisodes), or a share of them (a mixed dataset)
_POLICY_KEYS = ("policy", "policy_share", "explore")
ORACLE = "oracle"           # an execution group's upper bound: the true state identifies (no method of the registry)
EXECUTION_SEED_BASE = 1000  # an execution group's episodes are of seed EXECUTION_SEED_BASE + the dataset seed:
                            # not the draws of any dataset's episodes (a policy dataset of seed s executes seed s's)
DEFAULT_EXECUTE_EPISODES = 100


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
        Seeds of the stochastic methods (all on each task's first dataset seed, or on every one).
    training_seeds_on : {"first", "every", "all"}
        Where the stochastic methods run every training seed (elsewhere the first): on the first
        dataset seed under the model's conditions (``"first"``, the default); on every dataset
        seed under the model's conditions (``"every"``), so that the nominal intervals hold the
        spread over training seeds everywhere; or on every dataset seed of every group,
        conditions included (``"all"``). A finished study may go from one to the next: only the
        new cells run.
    methods : tuple of str
        Method names (:data:`~contactbench.evaluation.methods.METHODS`).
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
        The validation search (a ``[tuning]`` table, :class:`~contactbench.study.tuning.TuningConfig`):
        run first, on the first task's first dataset seed; its choices hold for every cell of
        the study (``OUT/tuning/<task>.json``). Empty: the settings as they are.
    tuning_from : str or tuple of str
        A finished search's record of the same ``[tuning]`` table (a file, e.g. the committed
        ``benchmarks/results/tuning-paper.json``): its choices hold for every cell, and no search
        runs (a study that must use another study's choices). Empty: search. A list: that
        record first, then finished searches of other tables (each record names its own), each
        one's choices replacing the earlier ones' for the names it searched — a search rerun on
        some names' widened grids (``benchmarks/tuning-edges.toml``) on top of the committed one.
    conditions : tuple of ConditionKeys
        Each a named departure from the model's assumptions (``{"name": ..., "tasks": [...],
        **Conditions fields}``, :mod:`~contactbench.datasets.conditions`): one more dataset per
        task named (default: the study's first task) and per dataset seed of its first ``seeds``
        (default 1), on which every method is trained and scored (the first training seed) — the
        *matched* protocol; with ``field = true`` every method is trained on the study task's
        nominal dataset of the same seed and scored on the condition's (the *field* protocol: a
        model meets the shift it was not trained on). With ``transfer = TASK`` the
        dataset is of that new task, and every method is trained on the study task's dataset
        (the same seed) and scored on the new one, its analytic parts rebuilt for the new task
        (:mod:`~contactbench.study.transfer`). With ``holdout = KIND`` (a motion family of
        :data:`~contactbench.datasets.episodes.KIND_WEIGHTS`) every method is trained on the
        nominal dataset's episodes of the other families and scored on its test episodes of that
        one (:func:`~contactbench.datasets.store.held_out`). With ``policy = PLAN.json`` the
        condition's datasets are executions of that plan by the oracle, exploring a G-Nom
        neighbour's operator on a share ``explore`` (default 0.2) of its decisions, and with
        ``policy_share = 0.5`` every second episode executed and the others scripted, a mixed
        dataset (:class:`~contactbench.execution.collect.PlanEpisodes`, ``contactbench generate
        --policy``): what execution visits, to train and to score on. With ``execute = PLAN.json``
        the condition is a group of executions (:mod:`~contactbench.study.loop`): every method,
        trained on the study task's nominal rows of the dataset seed (or ``trained_on``'s), runs
        the plan on ``execute_episodes`` (default 100) episodes of seed 1000 + the dataset seed,
        beside the oracle, which identifies the true state; scored by success and by accuracy in
        the loop. With ``train_episodes = N`` (a point
        of the learning curve) every method is trained on ``N`` episodes of the nominal dataset's
        training split — the first ``N`` of a random order fixed by the dataset seed, so that the
        sizes are nested — with its whole validation split, and scored on its whole test split
        (:mod:`~contactbench.study.curve`). With ``trained_on = NAME`` (another
        condition, matched, of the same tasks) every method is trained on that condition's dataset of
        the same seed and scored on this one's: the field protocol the other way round (a condition
        with no generation option, ``trained_on = "mujoco"``, scores MuJoCo-trained models on the
        nominal PyBullet episodes). With ``log = FILE`` (a real cell's labelled log, the robot-log
        schema plus ``state``: :mod:`~contactbench.datasets.labelled`, read with ``log_reading``'s
        options and brought to the study's rate) the group's rows are the log's: every method is
        trained and scored on its trials, split by trial (a permutation fixed by the dataset seed),
        or, with ``field = true``, trained on the nominal dataset of each seed and scored on every
        trial of the log. ``methods = [...]`` runs only those of the
        study's methods under the condition (an expensive one left out; the report shows "–").
        Conditions of the same dataset fields and tasks share their datasets (a field condition
        and its matched twin are scored on the same episodes: their difference is paired row by
        row). A finished study can be given more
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
    training_seeds_on: str = "first"
    methods: tuple = DEFAULT_METHODS
    settings: Settings = field(default_factory=Settings)
    rate: float = 50.0
    deviations: str = "rigid"
    n_boot: int = 1000
    workers: int = 2
    conditions: tuple = ()
    base_only: tuple = ()
    tuning: dict = field(default_factory=dict)
    tuning_from: str | tuple = ""

    @classmethod
    def from_dict(cls, d: dict, root: str | Path | None = None) -> "StudyConfig":
        """A configuration from plain data (a TOML file's tables); unknown keys are errors.

        Task files (``tasks`` entries and a condition's ``transfer`` ending in ``.toml``) that
        are relative paths are read relative to ``root`` — the folder of the file that recorded
        them (a configuration file, a study's ``config.json`` or ``study.json``) — and held as
        absolute paths; without ``root``, relative to the working folder.
        """
        d = task_paths(dict(d), lambda t: str(resolve_recorded(t, root if root is not None else ".")))
        records = check_keys(d).conditions   # every key known, typed and in range (study.keys)
        s = d.pop("settings", {}) or {}
        s = {k: (tuple(v) if isinstance(v, list) else v) for k, v in s.items()}
        d = {k: (tuple(v) if isinstance(v, list) else v) for k, v in d.items()}
        d["conditions"] = tuple(dict(c) for c in d.get("conditions", ()))
        for c in d["conditions"]:
            if not str(c.get("name", "")).strip() or "@" in c["name"] or "/" in c["name"]:
                raise ContactBenchError(f"study configuration: every condition needs a name (no '@' or '/'), got {c}")
            if "tasks" in c:
                c["tasks"] = list(c["tasks"])
            Conditions.from_dict({k: v for k, v in c.items() if k not in (*CONDITION_KEYS, *_POLICY_KEYS)})   # its fields, checked
            check_loop(c, d, cls)
            check_log(c)
            if "transfer" in c:
                Task.load(c["transfer"])
            if "holdout" in c and (c["holdout"] not in KIND_WEIGHTS or c.get("field") or "transfer" in c
                                   or {k for k in c if k not in CONDITION_KEYS}):
                raise ContactBenchError(f"study configuration: condition {c['name']!r}: holdout is a motion kind "
                                        f"({', '.join(KIND_WEIGHTS)}) held out of the nominal training episodes and "
                                        "scored alone, with no generation option, transfer or field")
            if "train_episodes" in c:
                n = c["train_episodes"]
                episodes = int(d.get("episodes", cls.episodes))
                if (n >= episodes     # an integer >= 1: study.keys
                        or any(k in c for k in ("field", "transfer", "holdout", "trained_on"))
                        or {k for k in c if k not in CONDITION_KEYS}):
                    raise ContactBenchError(f"study configuration: condition {c['name']!r}: train_episodes is how many "
                                            f"of the nominal training episodes every method is trained on (1 to fewer "
                                            f"than the {episodes} episodes), with no generation option, field, "
                                            f"transfer, holdout or trained_on; got {n!r}")
            if "trained_on" in c:
                source = next((o for o in d["conditions"] if o.get("name") == c["trained_on"]), None)
                first = list(d.get("tasks", cls.tasks))[:1]
                if (source is None or source is c or c.get("field") or "transfer" in c or "holdout" in c
                        or any(k in source for k in ("field", "transfer", "holdout", "trained_on", "train_episodes", "execute",
                                                     "log"))
                        or not set(c.get("tasks", first)) <= set(source.get("tasks", first))
                        or int(c.get("seeds", 1)) > int(source.get("seeds", 1))):
                    raise ContactBenchError(
                        f"study configuration: condition {c['name']!r}: trained_on names another condition of "
                        f"its tasks and seeds, trained and scored on its own dataset (no field, transfer, holdout "
                        f"or trained_on), and goes with none of those itself; got {c['trained_on']!r}")
            if "methods" in c:
                c["methods"] = list(c["methods"])
                unknown = sorted(set(c["methods"]) - set(d.get("methods", DEFAULT_METHODS)))
                if unknown or not c["methods"]:
                    raise ContactBenchError(f"study configuration: condition {c['name']!r}: methods are some of the "
                                            f"study's methods, got {unknown or 'none'}")
            if "seeds" in c and c["seeds"] > len(d.get("dataset_seeds", cls.dataset_seeds)):   # >= 1: study.keys
                raise ContactBenchError(f"study configuration: condition {c['name']!r}: seeds is how many of the "
                                        f"study's dataset seeds it runs on, 1 to {len(d.get('dataset_seeds', cls.dataset_seeds))}")
        if d.get("tuning"):
            TuningConfig.from_dict(d["tuning"])     # its keys and grids, checked
        if d.get("tuning_from") and not d.get("tuning"):
            raise ContactBenchError("study configuration: tuning_from needs the [tuning] table its search ran")
        d["conditions"] = tuple(records)         # the typed records (study.keys.ConditionKeys), checked above
        config = cls(**d, settings=Settings(**s))
        check_arguments("study", {"episodes": Number(low=7, integer=True), "rate": Number(low=0, open_low=True),
                                  "deviations": OneOf(("rigid", "per-vertex")), "n_boot": Number(low=10, integer=True),
                                  "workers": Number(low=1, integer=True), "training_seeds_on": OneOf(("first", "every", "all"))},
                        episodes=config.episodes, rate=config.rate, deviations=config.deviations,
                        n_boot=config.n_boot, workers=config.workers, training_seeds_on=config.training_seeds_on)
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
        tables are merged key by key, and ``[[conditions]]`` given here follow the base's
        (``base_conditions = false``: the base's are left out, a study of other conditions on
        the same settings).
        """
        try:
            return cls.from_dict(read_config(Path(path)))
        except ContactBenchError as exc:   # the message names the file it is about
            text = str(exc)
            raise ContactBenchError(text.replace("study configuration:", f"study configuration {path}:", 1)
                            if text.startswith("study configuration:") else f"study configuration {path}: {text}") from None

    def to_dict(self, relative_to: str | Path | None = None) -> dict:
        """Plain data (the inverse of :meth:`from_dict`); task files as absolute paths, or
        relative to the folder ``relative_to`` (where the file that records them lives)."""
        d = asdict(self)
        d["settings"] = self.settings.as_params()
        d["conditions"] = [_given(c) for c in self.conditions]
        d["tuning"] = TuningConfig.from_dict(self.tuning).to_dict() if self.tuning else {}
        d = task_paths(d, (lambda t: recorded_path(t, relative_to)) if relative_to is not None else str)
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in d.items()}

    def training_seeds_for(self, method_name: str, dataset_seed: int, condition: str | None = None) -> tuple:
        """The training seeds a method runs with on a dataset seed (``training_seeds_on``: every
        one on the first dataset seed under the model's conditions, on each dataset seed there,
        or on each dataset seed of every group; elsewhere the first)."""
        if method_name != ORACLE and method(method_name).stochastic and (
                self.training_seeds_on == "all" or condition is None and (
                    self.training_seeds_on == "every" or dataset_seed == self.dataset_seeds[0])):
            return tuple(self.training_seeds)
        return (self.training_seeds[0],)

    def groups(self) -> list[tuple[str, str, str | None, tuple]]:
        """``(label, task, condition name, dataset seeds)`` of every group of cells, in the
        order they run: each task under the model's conditions followed by its conditions."""
        out = []
        for t in self.tasks:
            out.append((task_label(t), t, None, tuple(self.dataset_seeds)))
            out += [(f"{task_label(t)}@{c.name}", t, c.name, tuple(self.dataset_seeds[:c.seeds]))
                    for c in self.conditions if t in (c.tasks or self.tasks[:1])]
        return out

    def methods_for(self, condition: str | None) -> list[str]:
        """The methods of a group: all under the model's conditions; under a condition, all but
        ``base_only``, and under a transfer condition only those that can move."""
        if condition is None:
            return list(self.methods)
        c = self._record(condition)
        names = [m for m in self.methods if m not in self.base_only and m in (c.methods or self.methods)]
        if self.execute(condition) is not None:
            return [ORACLE, *names]          # the upper bound beside them, on the same episodes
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
        # the configuration's words, not a record: a condition naming no engine runs in the
        # install's default, as the nominal cells do
        return Conditions(**{k: v for k, v in _given(self._record(name)).items()
                             if k not in (*CONDITION_KEYS, *_POLICY_KEYS)})

    def data_condition(self, name: str | None) -> str | None:
        """The condition whose datasets a condition's are: the first one of the same dataset
        fields, tasks and transfer (itself when none comes before it); None for the nominal
        datasets (a condition with no generation option)."""
        if name is None:
            return None
        if self.log(name) is not None:
            return name                  # a labelled log's rows are its own (nothing is generated)

        def key(c):
            return ({k: v for k, v in _given(c).items() if k not in CONDITION_KEYS}, list(c.tasks or self.tasks[:1]),
                    c.transfer)

        mine = key(self._record(name))
        if not mine[0] and mine[2] is None:
            return None                  # no generation option (a holdout): the nominal datasets
        return next(c.name for c in self.conditions if key(c) == mine)

    def data_label(self, label: str, cond: str | None) -> str:
        """The label of the folder a group's datasets are in (``OUT/data/<label>-s<seed>``): the
        group's own, the nominal one of its task (a holdout) or of the transfer's target (when
        that is a task of the study and the condition has no generation option), or that of the
        first condition it shares them with (:meth:`data_condition`)."""
        if cond is None:
            return label
        target = self.transfer(cond)
        if target is not None and target in self.tasks and not set(_given(self._record(cond))) - set(CONDITION_KEYS):
            return task_label(target)
        shared = self.data_condition(cond)
        return label.split("@", 1)[0] + (f"@{shared}" if shared else "")

    @property
    def tuning_records(self) -> tuple[str, ...]:
        """The finished searches ``tuning_from`` names, in the order their choices apply."""
        if not self.tuning_from:
            return ()
        return (self.tuning_from,) if isinstance(self.tuning_from, str) else tuple(self.tuning_from)

    def holdout(self, name: str | None) -> str | None:
        """The motion kind a condition holds out of training (and scores alone), else None."""
        c = self._record(name)
        return c.holdout if c else None

    def _record(self, name: str | None):
        """The typed record of a condition's name (None for the model's conditions or an unknown name)."""
        return next((c for c in self.conditions if c.name == name), None) if name else None

    def policy(self, name: str | None) -> dict | None:
        """A policy condition's dataset options (``policy``, ``explore``, ``policy_share``), else None."""
        c = self._record(name)
        given = _given(c) if c else {}
        return {k: given[k] for k in _POLICY_KEYS if k in given} if "policy" in given else None

    def execute(self, name: str | None) -> str | None:
        """The plan file an execution group runs, else None."""
        c = self._record(name)
        return c.execute if c else None

    def execute_episodes(self, name: str | None) -> int:
        """The episodes per dataset seed of an execution group."""
        c = self._record(name)
        return int(c.execute_episodes or DEFAULT_EXECUTE_EPISODES) if c else DEFAULT_EXECUTE_EPISODES

    def log(self, name: str | None) -> str | None:
        """The labelled log a condition scores (and, unless ``field``, trains on), else None."""
        c = self._record(name)
        return c.log if c else None

    def log_reading(self, name: str | None) -> dict:
        """A labelled-log condition's reading options, as :func:`~contactbench.datasets.robotlog.read_log`'s
        keywords (``tare`` is its ``bias``)."""
        c = self._record(name)
        given = dict(_given(c).get("log_reading") or {}) if c else {}
        if "tare" in given:
            given["bias"] = given.pop("tare")
        return {k: (tuple(v) if isinstance(v, list) else v) for k, v in given.items()}

    def train_episodes(self, name: str | None) -> int | None:
        """The training episodes of a learning-curve condition (``train_episodes``), else None."""
        c = self._record(name)
        return c.train_episodes if c else None

    def field(self, name: str | None) -> bool:
        """Whether a condition is scored *in the field*: its methods trained on the study task's
        nominal dataset of the same seed and scored on the condition's test rows (else
        *matched*: trained and scored on the condition's dataset)."""
        c = self._record(name)
        return bool(c.field) if c else False

    def trained_on(self, name: str | None) -> str | None:
        """The condition whose dataset a condition's methods are trained on, else None."""
        c = self._record(name)
        return c.trained_on if c else None

    def transfer(self, name: str | None) -> str | None:
        """The new task of a transfer condition (its test rows' task), else None."""
        c = self._record(name)
        return c.transfer if c else None

    def extends(self, old: dict, root: str | Path) -> bool:
        """Whether this configuration is ``old`` (a ``to_dict`` recorded in the folder ``root``)
        or ``old`` with more conditions or more methods appended, conditions on more dataset seeds,
        training seeds on every dataset seed, or fewer ``base_only`` methods:
        every cell of ``old`` is a cell of this one (fields added to the configuration since
        count as their defaults)."""
        new = self.to_dict(relative_to=root)
        default = StudyConfig().to_dict()
        old = {**{k: v for k, v in default.items() if k not in old}, **old}
        # settings added since: their defaults (the training seed is the cell's, not a setting)
        old["settings"] = {**default["settings"], **old["settings"]}
        same = all(old[k] == new[k] for k in new if k not in ("conditions", "methods", "base_only", "training_seeds_on"))
        grown = new["methods"][:len(old["methods"])] == old["methods"]
        # a condition may grow to more dataset seeds (its cells then grow too: checked below)
        unseeded = [[{k: v for k, v in c.items() if k != "seeds"} for c in d["conditions"]] for d in (old, new)]
        grown = grown and unseeded[1][:len(unseeded[0])] == unseeded[0]
        # and every cell of the old study is one of the new (a method may leave base_only, and
        # join it only as it joins the study)
        return same and grown and set(StudyConfig.from_dict(old, root).cells()) <= set(self.cells())


def _given(c) -> dict:
    """The keys a condition's record was given, as plain data (what its configuration says)."""
    return c.model_dump(exclude_unset=True)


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


def task_label(task: str) -> str:
    return Path(task).stem if task.endswith(".toml") else task


def cell_name(method_name: str, training_seed: int) -> str:
    return f"{method_name}-t{training_seed}"


def tuning_files(out: Path, config: StudyConfig) -> list[Path]:
    """A study folder's records of its validation search (on its first group): its own search's
    (or the first ``tuning_from`` record's) ``tuning/<label>.json``, then ``tuning/<label>.<k>.json``
    for each further record ``tuning_from`` lists, whose choices apply in that order."""
    label = config.groups()[0][0]
    return [out / "tuning" / f"{label}.json"] + [out / "tuning" / f"{label}.{k}.json"
                                                 for k in range(1, len(config.tuning_records))]


def cell_file(out: Path, label: str, seed: int, method_name: str, training_seed: int, suffix: str = ".json") -> Path:
    """A cell's file: its record (``.json``, written last: the cell is finished) or its rows."""
    return out / "cells" / label / f"s{seed}" / f"{cell_name(method_name, training_seed)}{suffix}"
