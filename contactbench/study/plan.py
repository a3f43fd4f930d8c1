"""A study's plan, made before anything runs: its cells, its distinct fits and datasets, its units
of work, and what they will cost (mlr3's ``benchmark_grid``: a design to print and count first).

:func:`plan_study` lists every cell of a :class:`~contactbench.study.config.StudyConfig` with the
fit it needs and the dataset it scores. A fit is named by what it is trained on — the dataset
(its folder's label and seed), the rows taken from it (all, or all but a held-out motion family),
the task the method is built on — and by the method and the training seed; the cells that name
the same fit share it (the runner makes it once and loads it after, :mod:`~contactbench.study.fits`),
so the plan counts the fits that will be made. A transfer's fit is its own (made on one task,
answered on another).

:class:`CostModel` prices a plan from a finished study's records (its ``study.json``: per method
and dataset seed the fit's seconds and the prediction latency per row, for its episodes) and the
seconds per episode of generation on this machine: a fit's seconds scale with the training
episodes, a prediction's with the test rows. :meth:`StudyPlan.estimate` gives the hours on ``C``
CPUs: the units' work (a unit is what one worker runs, :func:`~contactbench.study.run.by_shared_fit`)
over ``C`` workers, at least the longest unit, plus the datasets' generation over ``C`` workers.
Not counted: a unit's set-up (loading its dataset: seconds), the validation search (``[tuning]``
with no ``tuning_from``: said when present), the aggregation and the report.
"""

from __future__ import annotations

import json
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

from contactbench.errors import ContactBenchError
from contactbench.evaluation.methods import METHODS, method
from contactbench.execution.plan import Plan
from contactbench.execution.policy import execute_episodes
from contactbench.study.config import ORACLE, StudyConfig, task_label

__all__ = ["PlannedCell", "StudyPlan", "CostModel", "Estimate", "plan_study", "fit_part", "measure_generation",
           "measure_execution"]

# the share of a dataset's episodes in its train and test splits (contactbench.datasets.store)
TRAIN_SHARE, TEST_SHARE = 0.70, 0.15


def fit_part(name: str) -> str:
    """The part of a unit a method's cells run in (:func:`contactbench.study.run.by_shared_fit`):
    its learner's name for a hybrid built on one, ``"analytic"`` for an analytic method, else its
    own name (the cells of a part share the fits of their learner).

    Parameters
    ----------
    name : str
        A method of the registry.

    Returns
    -------
    str

    Examples
    --------
    >>> fit_part("hybrid-mlp+hmm"), fit_part("analytic+hmm"), fit_part("svm")
    ('mlp', 'analytic', 'svm')
    """
    if name == ORACLE:
        return ORACLE        # an execution group's bound: no fit
    m = method(name)
    return m.learner or ("analytic" if m.kind == "analytic" else m.name)


@dataclass(frozen=True)
class PlannedCell:
    """One cell of a plan: the group (label, task, condition), the dataset seed, the method and
    its training seed; ``data`` the dataset it scores (``(folder label, seed)``) and ``fit`` the
    fit it needs (``(trained on, rows, task, method, training seed)``)."""

    group: str
    task: str
    condition: str | None
    dataset_seed: int
    method: str
    training_seed: int
    data: tuple
    fit: tuple


@dataclass
class Estimate:
    """A plan's cost on ``cpus`` CPUs [s]: the units' work, the longest unit, the datasets'
    generation, and the wall time."""

    cpus: int
    work_seconds: float
    longest_unit_seconds: float
    generation_seconds: float

    @property
    def wall_seconds(self) -> float:
        return max(self.work_seconds / self.cpus, self.longest_unit_seconds) + self.generation_seconds / self.cpus

    @property
    def hours(self) -> float:
        return self.wall_seconds / 3600


@dataclass
class CostModel:
    """Seconds per training episode of each method's fit, per test row of its prediction, and per
    episode of generation, from a finished study's ``study.json`` (:meth:`from_study`). A hybrid's
    fit is its own part alone: its learner's fit is priced as the learner's, once.

    Examples
    --------
    >>> costs = CostModel({"analytic": 0.001}, {"analytic": 2e-5}, generation_seconds=0.2, rows_per_episode=170)
    >>> round(costs.cell_seconds("analytic", train_episodes=490, test_rows=17850, fits=True), 2)
    0.85
    """

    fit_per_episode: dict[str, float]
    predict_per_row: dict[str, float]
    generation_seconds: float
    rows_per_episode: float
    source: str = ""
    missing: set = field(default_factory=set)
    execution_seconds: float = 0.0     # per executed episode (an execution group's, a policy dataset's)

    @classmethod
    def from_study(cls, path: str | Path, generation_seconds: float) -> "CostModel":
        """The costs a finished study recorded (``study.json``, or a study folder holding it):
        per method the mean over its nominal groups' dataset seeds.

        Parameters
        ----------
        path : str or Path
            The study's ``study.json`` or its folder.
        generation_seconds : float
            Seconds to generate one episode on this machine (:func:`measure_generation`).

        Returns
        -------
        CostModel
        """
        path = Path(path)
        path = path / "study.json" if path.is_dir() else path
        try:
            study = json.loads(path.read_text("utf-8"))
        except (OSError, ValueError) as exc:
            raise ContactBenchError(f"--costs {path}: not a readable study.json ({exc})") from None
        episodes = float(study["config"]["episodes"])
        fit, predict, rows = defaultdict(list), defaultdict(list), []
        for label, task in study["tasks"].items():
            if task.get("condition") is not None:
                continue      # the nominal groups: fitted on their own rows
            seeds = task["dataset_seeds"]
            rows.append(task["test_rows"] / (len(seeds) * episodes * TEST_SHARE))
            for name, by_seed in task["by_seed"].items():
                learner = method(name).learner if name in METHODS else None
                for s in map(str, seeds):
                    seconds = by_seed[s]["train_seconds"]
                    if learner in task["by_seed"]:   # a hybrid's time holds its learner's fit: its own part
                        seconds = max(seconds - task["by_seed"][learner][s]["train_seconds"], 0.0)
                    fit[name].append(seconds / (episodes * TRAIN_SHARE))
                    predict[name].append(by_seed[s]["latency_us"] * 1e-6)
        if not rows:
            raise ContactBenchError(f"--costs {path}: the study has no nominal group to take costs from")
        return cls({n: sum(v) / len(v) for n, v in fit.items()}, {n: sum(v) / len(v) for n, v in predict.items()},
                   float(generation_seconds), sum(rows) / len(rows), source=str(path))

    def cell_seconds(self, name: str, *, train_episodes: float, test_rows: float, fits: bool) -> float:
        """A cell's seconds: its fit (when it makes one) and its prediction."""
        if name not in self.fit_per_episode:
            self.missing.add(name)
            return 0.0
        return (self.fit_per_episode[name] * train_episodes if fits else 0.0) + self.predict_per_row[name] * test_rows


@dataclass
class StudyPlan:
    """Every cell of a configuration, with the fits and datasets it needs (see the module docstring)."""

    config: StudyConfig
    cells: list[PlannedCell]

    @property
    def fits(self) -> dict[tuple, PlannedCell]:
        """The distinct fits, each with the first cell that makes it (the oracle makes none)."""
        out: dict[tuple, PlannedCell] = {}
        for c in self.cells:
            if c.method != ORACLE:
                out.setdefault(c.fit, c)
        return out

    @property
    def datasets(self) -> set[tuple]:
        """The distinct datasets ``(folder label, seed)`` scored or trained on."""
        return {c.data for c in self.cells} | {c.fit[0] for c in self.cells if c.method != ORACLE}

    @property
    def generated(self) -> set[tuple]:
        """The datasets the study generates: all but its labelled logs' rows (read, not made)."""
        logs = {(c.group, c.dataset_seed) for c in self.cells if self.config.log(c.condition) is not None}
        return self.datasets - logs

    def executed_share(self, data: tuple) -> float:
        """The share of a dataset's episodes that are executions of a plan (a policy condition's)."""
        label = data[0]
        cond = label.split("@", 1)[1] if "@" in label else None
        policy = self.config.policy(cond) if cond in {c.name for c in self.config.conditions} else None
        return float(policy.get("policy_share", 1.0)) if policy else 0.0

    def units(self) -> dict[tuple, list[PlannedCell]]:
        """The cells by unit of work ``(group, dataset seed, training seed, part)``."""
        out: dict[tuple, list[PlannedCell]] = defaultdict(list)
        for c in self.cells:
            out[(c.group, c.dataset_seed, c.training_seed, fit_part(c.method))].append(c)
        return dict(out)

    def estimate(self, costs: CostModel, cpus: int) -> Estimate:
        """The cost on ``cpus`` CPUs (see :class:`Estimate` and the module docstring)."""
        episodes = self.config.episodes
        rate_share = self.config.rate / 50.0       # the costs' rows are at the study's 50 Hz
        test_rows = costs.rows_per_episode * rate_share * episodes * TEST_SHARE
        made, unit_seconds = set(), []
        for cells in self.units().values():
            seconds = 0.0
            for c in cells:
                if self.config.execute(c.condition) is not None:
                    # an execution cell: its episodes, and its fit when no cell before made it
                    seconds += self.config.execute_episodes(c.condition) * costs.execution_seconds
                    if c.method == ORACLE:
                        continue
                trained = self.config.train_episodes(c.condition) or episodes * TRAIN_SHARE   # a curve's point: fewer
                learner = method(c.method).learner
                if learner is not None:   # a hybrid fits its learner first, unless that fit is made
                    learner_fit = (c.fit[0], "all" if c.fit[1] == "transfer" else c.fit[1], c.fit[2], learner, c.fit[4])
                    if learner_fit not in made:
                        seconds += costs.cell_seconds(learner, train_episodes=trained, test_rows=0,
                                                      fits=True)
                        made.add(learner_fit)
                seconds += costs.cell_seconds(c.method, train_episodes=trained,
                                              test_rows=0 if self.config.execute(c.condition) else test_rows,
                                              fits=c.fit not in made)
                made.add(c.fit)
            unit_seconds.append(seconds)
        # a policy dataset's executed episodes cost an execution each, the others a script
        generation = sum(episodes * (costs.generation_seconds + self.executed_share(d)
                                     * (costs.execution_seconds - costs.generation_seconds)) for d in self.generated)
        return Estimate(int(cpus), sum(unit_seconds), max(unit_seconds, default=0.0), generation)

    def text(self, costs: CostModel | None = None, cpus=(2,)) -> str:
        """What ``contactbench study plan`` prints: the counts, then the hours on each of ``cpus``."""
        fits, units = self.fits, self.units()
        by_group = defaultdict(int)
        for c in self.cells:
            by_group[c.group] += 1
        lines = [f"study plan: {len(self.cells)} cells in {len(by_group)} groups, {len(fits)} distinct fits "
                 f"({len(self.cells) - len(fits)} cells reuse one), {len(self.generated)} datasets of "
                 f"{self.config.episodes} episodes, {len(units)} units of work"]
        lines += [f"  {group:<32} {n:>5} cells" for group, n in by_group.items()]
        if costs is None:
            lines.append("no cost reference (--costs STUDY.json): no estimate")
            return "\n".join(lines)
        lines.append(f"estimate from {costs.source} and {costs.generation_seconds:.3f} s per generated episode "
                     + (f"and {costs.execution_seconds:.3f} s per executed one " if costs.execution_seconds else "")
                     + "on this machine:")
        for c in cpus:
            e = self.estimate(costs, c)
            lines.append(f"  {c:>4} CPUs: {e.hours:6.2f} h (fits and predictions {e.work_seconds / 3600:.2f} CPU-h, "
                         f"the longest unit {e.longest_unit_seconds / 60:.0f} min, generation "
                         f"{e.generation_seconds / 3600:.2f} CPU-h)")
        if costs.missing:
            lines.append(f"  not priced (the reference never ran them): {', '.join(sorted(costs.missing))}")
        if self.config.tuning and not self.config.tuning_from:
            lines.append("  not counted: the validation search ([tuning]) that runs first")
        return "\n".join(lines)


def _fit_of(config: StudyConfig, label: str, task: str, cond: str | None, seed: int, name: str, ts: int) -> tuple:
    """What a cell's fit is trained on (see the module docstring); an execution cell's is the
    open-loop fit of its training rows (the nominal ones, or ``trained_on``'s)."""
    if name == ORACLE:
        return ((label, seed), "none", task, name, ts)
    if config.transfer(cond) is not None:
        # on the study task's nominal rows: a learned model's fit is the nominal one (wrapped for the
        # new task); anything analytic is rebuilt on the new task, so another fit's (its learner the nominal one)
        m = method(name)
        return ((task_label(task), seed), "all" if m.kind == "learned" else "transfer", task, name, ts)
    if config.log(cond) is not None and not config.field(cond):
        return ((label, seed), "log", task, name, ts)               # the log's own training trials
    if config.field(cond) or (config.execute(cond) is not None and config.trained_on(cond) is None):
        return ((task_label(task), seed), "all", task, name, ts)     # the study task's nominal rows
    if config.trained_on(cond) is not None:
        other = config.trained_on(cond)
        return ((config.data_label(f"{task_label(task)}@{other}", other), seed), "all", task, name, ts)
    rows = (f"without {config.holdout(cond)}" if config.holdout(cond)
            else f"first {config.train_episodes(cond)}" if config.train_episodes(cond) else "all")
    return ((config.data_label(label, cond), seed), rows, task, name, ts)


def plan_study(config: StudyConfig) -> StudyPlan:
    """The plan of ``config``: every cell, in run order, with its dataset and its fit.

    Parameters
    ----------
    config : StudyConfig

    Returns
    -------
    StudyPlan
    """
    cells = []
    for label, task, cond, seeds in config.groups():
        for seed in seeds:
            for name in config.methods_for(cond):
                for ts in config.training_seeds_for(name, seed, cond):
                    cells.append(PlannedCell(label, task, cond, seed, name, ts, (config.data_label(label, cond), seed),
                                             _fit_of(config, label, task, cond, seed, name, ts)))
    return StudyPlan(config, cells)


def measure_execution(plan: str | Path, episodes: int = 2) -> float:
    """Seconds per executed episode of plan file ``plan`` on this machine (the oracle's, run here)."""
    import time

    loaded = Plan.load(plan)
    t0 = time.perf_counter()
    execute_episodes(loaded, ORACLE, range(episodes), 0)
    return (time.perf_counter() - t0) / episodes


def measure_generation(episodes: int = 4, task: str = "paper") -> float:
    """Seconds per generated episode on this machine, from ``episodes`` episodes of ``task``
    generated with one worker in a temporary folder (removed after)."""
    import tempfile
    import time

    from contactbench.datasets import generate

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        generate(Path(tmp) / "d", episodes, 0, task=task, progress=False)
        return (time.perf_counter() - t0) / episodes


