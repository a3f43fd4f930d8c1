"""The study's results as typed data: what ``study.json`` holds (docs/architecture.md §8).

:func:`~contactbench.study.aggregate.aggregate` builds a :class:`StudyResults`;
:mod:`~contactbench.study.report`, :mod:`~contactbench.study.figures`, the README generator
(``tools/readme_results.py``) and the tests read it. They are :class:`~typing.TypedDict`\\ s: the
JSON file is the data (pandas, ``jq`` and other languages read it without contactbench), and
these classes name and document its keys for readers and type checkers. Every path in it is
relative to the file's folder (:func:`~contactbench.files.write_json`).
"""

from __future__ import annotations

from typing import TypedDict

from contactbench.evaluation.intervals import BootstrapResult

__all__ = ["StudyResults", "TaskResults", "MetricResults", "TrainingSpread", "Reliability", "CellCount", "nominal_value"]


class MetricResults(BootstrapResult, total=False):
    """One headline metric of one task: the paired bootstrap over the dataset seeds' test
    episodes (the first training seed of each method), with the rows it scored."""

    rows: int                     # the metric's rows, all dataset seeds (a subset metric: its subset's)
    seeds: int                    # dataset seeds
    # {"best": family → its best method, "differences": "learned-analytic" | "hybrid-analytic" |
    # "hybrid-learned" → {of, less, diff, diff_lo, diff_hi, p, significant}} (paired)
    families: dict
    # on the learning curve and in an execution group: the bootstrap of every method against one
    # reference (``analytic``; the oracle), its "reference" named (study.curve, study.loop)
    vs_reference: dict


class TrainingSpread(TypedDict, total=False):
    """A method's values over its training seeds on the first dataset seed."""

    training_seeds: list[int]
    accuracy: list[float]
    hard_ambiguity_accuracy: list[float]


class Reliability(TypedDict):
    """The reliability diagram of a method's top-1 probability, per equal-width bin that has rows."""

    confidence: list[float]
    accuracy: list[float]
    count: list[int]


class TaskResults(TypedDict, total=False):
    """One task (or task under a condition, ``TASK@CONDITION``) of the study."""

    task: str                                     # the task's name
    methods: dict[str, str]                       # method → kind (analytic, learned, hybrid)
    dataset_seeds: list[int]
    condition: str | None                         # the condition's name, None for the nominal cell
    conditions: dict                              # the condition's settings (``transfer``: the task
                                                  # trained on, for a transfer condition)
    datasets: dict[str, dict[str, str]]           # dataset seed → {content_hash: of the rows scored,
                                                  # trained_on_dataset: of the rows trained on}
    test_episodes: list[int]                      # per dataset seed
    test_rows: int                                # all seeds
    unseen_test_states: dict[str, list[str]]      # dataset seed → test states never seen in training
    metrics: dict[str, MetricResults]             # headline metric → its bootstrap
    means: dict[str, dict[str, float]]            # method → metric → mean over dataset seeds
    by_seed: dict[str, dict[str, dict[str, float]]]   # method → dataset seed → metric → value
    training_spread: dict[str, TrainingSpread]    # method → its values over training seeds
    reliability: dict[str, Reliability]           # method → its reliability diagram
    confusions: dict[str, list[list]]             # method → [true, predicted, rows], most frequent first
    train_episodes: int | str | None              # a learning-curve point's size, "all" for its last, else None
    loop: bool                                    # an execution group (study.loop): its metrics are the loop's


class CellCount(TypedDict):
    finished: int
    total: int


class StudyResults(TypedDict, total=False):
    """``study.json``."""

    config: dict                                  # the study's configuration (StudyConfig.to_dict)
    tasks: dict[str, TaskResults]                 # label → results
    cells: CellCount
    tuning: dict                                  # the validation search (tuning_summary)
    # condition label → {"against": {"vs_nominal": label, "vs_matched": label}, "seeds": [...],
    # "methods": method → "vs_nominal" | "vs_matched" → metric → {diff, diff_lo, diff_hi, p,
    # significant}} (aggregate.shift_differences: paired differences)
    shifts: dict[str, dict]
    figures: list[str]                            # the figures beside the file
    # every invocation that ran cells or aggregated them, in order: contactbench.provenance's
    # record (commit, machine, versions, start, wall seconds, peak RSS) with "cells_run" and "finished"
    # (false: stopped before its end; the record is kept up to date as its cells finish)
    provenance: list[dict]
    tables: list[str]                             # the tidy tables beside the file (study.tables)


def nominal_value(base: TaskResults, name: str, metric: str, seeds) -> float:
    """A method's ``metric`` under the model's conditions, the mean over dataset ``seeds`` (those of
    a condition it is compared with: a condition on 3 seeds is compared with the same 3)."""
    return float(sum(base["by_seed"][name][str(s)][metric] for s in seeds) / len(seeds))
