"""The validation search of the learned methods and the filters' smoothing (one per study).

A fair comparison tunes every method with the same budget. For each name in the search (a
learner — ``svm``, ``hgb``, ``mlp``, ``gru``, ``gru-episode`` — or a filter method —
``analytic+hmm``, ``analytic+bayes``, ``hybrid-mlp+hmm``, ...), :func:`tune` draws ``trials``
candidates from its grid (all of them when the grid is smaller; scikit-learn's
``ParameterSampler``, seeded), fits each on the training split of one dataset (a seeded
subset of ``episodes`` training episodes, to keep the budget) with early stopping on the
validation split, and scores it on the validation split by ``select``. The best candidate's
parameters become ``Settings.params[name]`` for every cell of the study, the methods built on
that learner included; a filter is searched after its learner, on top of the learner's
choice. Ties keep the earlier candidate, and the grid's first point is the method's
unsearched default when the grid starts with it.

The budget is the number of fits (``trials`` per name), not a time: the choice is the same on
any machine. Every trial's parameters, score, time and epochs are kept
(``OUT/tuning/<task>.json``, written after each trial, so a killed search resumes).

``select`` is ``hard_ambiguity_accuracy`` (accuracy on validation rows in contact whose
reference analytic candidate set has several states: the study's question),
``accuracy`` or ``balanced_accuracy``.
"""

from __future__ import annotations

import json
import time
import warnings
from pathlib import Path

import numpy as np
from sklearn.metrics import balanced_accuracy_score
from sklearn.model_selection import ParameterGrid, ParameterSampler

from contactbench.analytic import AnalyticClassifier
from contactbench.evaluation.scoring import Setup, fit_method, fitted_facts, predict_rows, subset_episodes
from contactbench.evaluation.methods import METHODS, Settings, method
from contactbench.evaluation.metrics import hard_ambiguous
from contactbench.errors import ContactBenchError
from contactbench.files import write_json
from contactbench.params import Number, OneOf, check_arguments

__all__ = ["TuningConfig", "tune", "with_choices", "finished_choices", "SELECT", "NONE"]

SELECT = ("hard_ambiguity_accuracy", "accuracy", "balanced_accuracy")
NONE = "none"     # TOML has no null: "none" in a grid stands for Python's None


class TuningConfig:
    """What the search tries.

    Parameters
    ----------
    grid : dict
        Name → {parameter → list of values} (``"none"`` for None). The names run in this
        order (a filter after the learner it is built on).
    trials : int
        Candidates per name (the budget).
    trials_per_name : dict
        Name → its own number of candidates (a cheap filter can try its whole grid).
    episodes : int
        Training episodes of the search's fits (a seeded subset; all when fewer).
    select : str
        The validation score that chooses (one of :data:`SELECT`).
    seed : int
        Seed of the candidates' draw and of the episode subset.

    Examples
    --------
    >>> c = TuningConfig.from_dict({"trials": 2, "grid": {"svm": {"C": [1, 10], "class_weight": ["none"]}}})
    >>> c.candidates("svm")
    [{'C': 1, 'class_weight': None}, {'C': 10, 'class_weight': None}]
    """

    def __init__(self, grid: dict, trials: int = 8, episodes: int = 160, select: str = "hard_ambiguity_accuracy",
                 seed: int = 0, trials_per_name: dict | None = None):
        self.grid = {k: {p: list(v) for p, v in g.items()} for k, g in grid.items()}
        self.trials = trials
        self.trials_per_name = dict(trials_per_name or {})
        unknown = sorted(set(self.trials_per_name) - set(self.grid))
        if unknown:
            raise ContactBenchError(f"tuning: trials_per_name names {unknown}, which have no grid")
        self.episodes = episodes
        self.select = select
        self.seed = seed
        check_arguments("tuning", {"trials": Number(low=1, integer=True), "episodes": Number(low=1, integer=True),
                                   "select": OneOf(SELECT), "seed": Number(integer=True)},
                        trials=trials, episodes=episodes, select=select, seed=seed)
        for name, g in self.grid.items():
            method(name)                      # an unknown name fails here, with the close match
            if method(name).analytic and not method(name).history:
                raise ContactBenchError(f"tuning: {name!r} has nothing to tune (a single-sample analytic method)")
            empty = [p for p, v in g.items() if not v]
            if empty:
                raise ContactBenchError(f"tuning: the grid of {name!r} has no value for {empty}")

    @classmethod
    def from_dict(cls, d: dict) -> "TuningConfig":
        """From a ``[tuning]`` table (``grid`` a table of tables); unknown keys are errors."""
        known = {"grid", "trials", "episodes", "select", "seed", "trials_per_name"}
        if set(d) - known:
            raise ContactBenchError(f"tuning: unknown keys {sorted(set(d) - known)}; known: {sorted(known)}")
        return cls(**d)

    def to_dict(self) -> dict:
        return {"grid": self.grid, "trials": self.trials, "episodes": self.episodes, "select": self.select,
                "seed": self.seed, "trials_per_name": self.trials_per_name}

    def candidates(self, name: str) -> list[dict]:
        """The candidates of ``name`` in the order they are tried (``"none"`` made None)."""
        grid = self.grid[name]
        trials = int(self.trials_per_name.get(name, self.trials))
        size = int(np.prod([len(v) for v in grid.values()]))
        if size <= trials:
            points = list(ParameterGrid(grid))
        else:
            points = list(ParameterSampler(grid, trials, random_state=self.seed))
            first = {p: v[0] for p, v in grid.items()}
            if first not in points:                 # the grid's first point (the default) always runs
                points = [first] + points[:-1]
        return [{p: (None if v == NONE else v) for p, v in sorted(c.items())} for c in points]


def _read_record(config: TuningConfig, record: Path) -> dict:
    """The search record of ``config`` at ``record`` (empty when there is none yet); a record of
    another configuration is refused."""
    done = json.loads(record.read_text("utf-8")) if record.exists() else {}
    if done.get("config", config.to_dict()) != config.to_dict():
        raise ContactBenchError(f"{record} holds a search of another tuning configuration; delete it to search again")
    return done


def finished_choices(config: TuningConfig, record: Path) -> dict | None:
    """The choices (name → best parameters) of a finished search of ``config``, or None when
    the record is missing or unfinished (a record of another configuration is refused)."""
    names = _read_record(config, record).get("names", {})
    if set(names) != set(config.grid) or not all("best" in e for e in names.values()):
        return None
    return {n: e["best"] for n, e in names.items()}


def with_choices(settings: Settings, choices: dict) -> Settings:
    """``settings`` with a search's choices (name → its best parameters) on top of each
    name's own parameters."""
    for name, best in choices.items():
        settings = settings.with_params(name, {**settings.params.get(name, {}), **best})
    return settings


def _score(select: str, y: np.ndarray, pred: np.ndarray, hard: np.ndarray) -> float:
    if select == "accuracy":
        return float(np.mean(pred == y))
    if select == "balanced_accuracy":
        return float(balanced_accuracy_score(y, pred))
    return float(np.mean(pred[hard] == y[hard])) if hard.any() else float(np.mean(pred == y))


def tune(config: TuningConfig, setup: Setup, settings: Settings, record: Path, log=print) -> tuple[Settings, dict]:
    """Run (or resume) the search on one dataset's splits; returns the settings with the chosen
    parameters and the record (name → ``trials`` list, ``best`` parameters, ``best_score``,
    ``default_score`` — the first candidate's — and ``seconds``), also written to ``record``."""
    done = _read_record(config, record)
    results = {"config": config.to_dict(), "names": done.get("names", {})}
    share = min(1.0, config.episodes / max(len(np.unique(setup.train.episode)), 1))
    train = subset_episodes(setup.train, share, config.seed) if share < 1 else setup.train
    val = setup.val
    if not len(val):
        raise ContactBenchError("tuning needs a validation split with rows")
    reference = AnalyticClassifier(setup.task).fit(train.X, train.y)
    hard = hard_ambiguous(reference.candidates(val.X).sum(axis=1), val.y)
    results["rows"] = {"train": len(train), "train_episodes": int(len(np.unique(train.episode))),
                       "val": len(val), "val_hard": int(hard.sum())}
    for name in config.grid:
        m = method(name)
        entry = results["names"].setdefault(name, {"trials": []})
        candidates = config.candidates(name)
        shared: dict = {}        # the learner under a filter, fitted once with its chosen parameters
        for k, params in enumerate(candidates):
            if k < len(entry["trials"]):
                continue
            trial_settings = settings.with_params(name, {**settings.params.get(name, {}), **params})
            t0 = time.perf_counter()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                model, _ = fit_method(m, setup.task, trial_settings, train, val, shared)
                pred, _, _ = predict_rows(model, m, val)
            score = _score(config.select, val.y, pred, hard)
            facts = {f.removeprefix("fitted."): v for f, v in fitted_facts(model).items()}
            entry["trials"].append({"params": params, "score": score, "seconds": time.perf_counter() - t0,
                                    "fitted": facts})
            log(f"tuning {name:<16} {k + 1}/{len(candidates)} {config.select} {score:.4f} "
                f"[{time.perf_counter() - t0:.1f} s] {params}")
            write_json(record, results)
        scores = [t["score"] for t in entry["trials"]]
        best = int(np.argmax(scores))           # the first of equal scores
        entry.update(best=entry["trials"][best]["params"], best_score=scores[best], default_score=scores[0],
                     seconds=float(sum(t["seconds"] for t in entry["trials"])))
        settings = with_choices(settings, {name: entry["best"]})
        write_json(record, results)
    results["seconds"] = float(sum(e.get("seconds", 0.0) for e in results["names"].values()))
    return settings, results
