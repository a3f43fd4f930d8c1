"""Identification inside the loop, beside the same model on scripted episodes.

The frames that :func:`~contactbench.execution.scores.closed_loop_scores` scores, for every
method but the oracle:

* **closed loop**: the control periods of the method's own executions
  (:data:`~contactbench.execution.policy.PERIOD_FIELDS`), the rows a deployed classifier meets;
* **open loop**: the same trained model on the scripted test split of the dataset it was
  trained on (the rows the study scores).

How far apart the two are is the **state mix** (``state_mix``): the share of each contact state
among the contact rows of the scripted test split and of the oracle's executions (the plan as
intended), their total-variation distance, and each method's own distance.

Both are scored alike (:func:`~contactbench.evaluation.scoring.scored_rows`: a catalogue state
and a sensed pose in the workspace), with the hard-ambiguity and prior-defeating subsets of one
reference analytic classifier fitted on the training rows
(:func:`~contactbench.evaluation.scoring.reference_subsets`).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from contactbench.evaluation.scoring import ScoredRows, Setup, predict_rows, reference_subsets, scored_rows
from contactbench.evaluation.metrics import state_mix, total_variation
from contactbench.evaluation.methods import method as registry_method
from contactbench.execution.policy import ORACLE
from contactbench.execution.scores import ClosedLoop, closed_loop_scores
from contactbench.learned.user import trusted_for
from contactbench.serving.models import load_trained

__all__ = ["identification_scores", "scored_frame"]


def scored_frame(rows: ScoredRows, identified: np.ndarray, setup: Setup, subsets=None) -> pd.DataFrame:
    """The columns :func:`~contactbench.execution.scores.closed_loop_scores` reads, for rows
    ``rows`` whose identified states are ``identified`` (one per row); ``subsets``: their
    ``(hard, defeating)`` rows when already known."""
    hard, defeating = subsets or reference_subsets(setup.reference, rows.X, rows.y)[1:]
    identified = np.asarray(identified, dtype=object)
    return pd.DataFrame({"episode": rows.episode, "state": rows.y, "identified": identified,
                         "right": identified == rows.y, "hard": hard, "defeating": defeating})


def identification_scores(periods: dict[str, pd.DataFrame], models: dict[str, str], dataset,
                          *, n_boot: int = 2000, log=print) -> ClosedLoop:
    """Closed- and open-loop identification scores of the executed methods.

    Parameters
    ----------
    periods : dict
        Method → its executions' control periods (:data:`~contactbench.execution.policy.PERIOD_FIELDS`).
    models : dict
        Method → its model folder (trained on ``dataset``'s train split).
    dataset : Dataset
        The training dataset: its train rows fit the reference, its test split is the open loop.
    """
    setup = Setup.of(dataset, None, lambda *_: None)
    task = setup.task
    closed, open_, visited = {}, {}, {}
    for name, frame in periods.items():
        rows = scored_rows(frame, task)
        visited[name] = state_mix(rows.y)
        if name == ORACLE:
            continue
        closed[name] = scored_frame(rows, frame["identified"].to_numpy(object)[rows.kept], setup)
        model, _ = load_trained(models[name], trusted_for(name))
        pred, _, _ = predict_rows(model, registry_method(name), setup.test)
        open_[name] = scored_frame(setup.test, pred, setup, (setup.hard, setup.defeating))
    log(f"execute: identification scored on {sum(len(f) for f in closed.values())} control periods and "
        f"{len(setup.test)} scripted test rows per method")
    scores = closed_loop_scores(closed, open_, n_boot=n_boot)
    scripted = state_mix(setup.test.y)
    executed = visited.get(ORACLE) or state_mix(np.concatenate([f["state"].to_numpy(object) for f in closed.values()]))
    scores["state_mix"] = {"scripted": scripted, "executed": executed,
                           "total_variation": total_variation(scripted, executed),
                           "by_method": {m: total_variation(scripted, v) for m, v in visited.items()}}
    return scores
