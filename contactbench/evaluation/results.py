"""What a comparison measured, as typed records: written to ``results.json`` and read back.

:class:`ComparisonResults` holds the run's facts (dataset, task, rows, ambiguity) and one
:class:`MethodResult` per method; the report, the terminal table and the MLflow logging read
these attributes, never string keys of a loose dict. ``to_dict()`` is the JSON form (plain
types only) and ``from_dict()`` its inverse, so ``results.json`` can be rescored or redrawn
without rerunning anything.

Examples
--------
>>> m = MethodResult("analytic", "analytic", "the paper's classifier", metrics={"accuracy": 0.9})
>>> MethodResult.from_dict(m.to_dict(), "analytic") == m   # the name is the key it is stored under
True
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

import numpy as np

from contactbench.files import write_json

__all__ = ["MethodResult", "EfficiencyCurve", "ComparisonResults"]


def _plain(o):
    """JSON-ready: numpy scalars and arrays as Python numbers and lists."""
    if isinstance(o, dict):
        return {str(k): _plain(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_plain(v) for v in o]
    if isinstance(o, np.ndarray):
        return _plain(o.tolist())
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, np.bool_):
        return bool(o)
    return o


@dataclass
class MethodResult:
    """One method's scores on the test split (and on the OOD dataset, ``ood_`` metrics).

    Attributes
    ----------
    name, kind, description : str
        The method (``kind``: analytic, learned, hybrid or history).
    metrics : dict of str to float
        Every metric of :data:`~contactbench.evaluation.scoring.METRIC_NAMES` (with
        ``_lo``/``_hi`` bounds of the 95 % episode-bootstrap interval where there is one).
    params : dict
        The estimator's parameters and what fitting chose (``fitted.*``).
    recall : dict of str to float
        Recall of each true state of the test split.
    confusion_labels : list of str
        The states that occur as truth or prediction, in catalogue order.
    confusion : list of list of int
        Counts: row the true state, column the predicted one.
    pair_accuracy : dict
        Candidate set → ``{"count", "accuracy"}`` on the most frequent ambiguous sets.
    model : str or None
        The saved model, relative to the comparison's folder.
    """

    name: str
    kind: str
    description: str
    metrics: dict = field(default_factory=dict)
    params: dict = field(default_factory=dict)
    recall: dict = field(default_factory=dict)
    confusion_labels: list = field(default_factory=list)
    confusion: list = field(default_factory=list)
    pair_accuracy: dict = field(default_factory=dict)
    model: str | None = None
    reliability: dict = field(default_factory=dict)    # the reliability diagram's bins (metrics.reliability)

    def to_dict(self) -> dict:
        """The JSON form (``name`` is the key it is stored under, so it is left out)."""
        d = _plain(asdict(self))
        d.pop("name")
        return d

    @classmethod
    def from_dict(cls, d: dict, name: str | None = None) -> "MethodResult":
        """The inverse of :meth:`to_dict`."""
        known = {f.name for f in fields(cls)}
        return cls(**{"name": name if name is not None else d.get("name", ""),
                      **{k: v for k, v in d.items() if k in known and k != "name"}})


@dataclass
class EfficiencyCurve:
    """Accuracy against the number of training episodes.

    ``points``: the episodes of each training subset; ``methods``: name → ``{"flat",
    "accuracy", "hard_ambiguity_accuracy"}`` (lists over ``points``, or one number when
    ``flat``: a method that was not retrained).
    """

    points: list = field(default_factory=list)
    methods: dict = field(default_factory=dict)

    def __bool__(self) -> bool:
        return bool(self.points)


@dataclass
class ComparisonResults:
    """Everything :func:`~contactbench.evaluation.compare.compare` measured."""

    dataset: str
    content_hash: str
    task: str
    task_sha256: str
    task_digest: str
    version: str
    settings: dict
    rows: dict
    test_episodes: int
    hard_ambiguity_count: int                             # the hard-ambiguity test rows (metrics.hard_ambiguous)
    hard_ambiguity_episodes: int
    hard_ambiguity_meaningful: bool
    prior_defeating_count: int                            # the hard rows the training prior gets wrong
    unseen_test_states: list
    methods: dict = field(default_factory=dict)          # name -> MethodResult, in run order
    ood: dict | None = None
    efficiency: EfficiencyCurve = field(default_factory=EfficiencyCurve)
    note: str = ""                                        # said first in the report (the demo's caveat)
    states: list = field(default_factory=list)            # the catalogue, in order (the labels' order)
    state_rows: dict = field(default_factory=dict)        # split -> state -> rows (train and test)
    paired: dict = field(default_factory=dict)            # metric -> statistics.paired_bootstrap's result

    def to_dict(self) -> dict:
        """The JSON form of ``results.json``."""
        d = {f.name: getattr(self, f.name) for f in fields(self) if f.name not in ("methods", "efficiency")}
        d["methods"] = {n: m.to_dict() for n, m in self.methods.items()}
        d["efficiency"] = asdict(self.efficiency) if self.efficiency else {}
        return _plain(d)

    @classmethod
    def from_dict(cls, d: dict) -> "ComparisonResults":
        """The inverse of :meth:`to_dict`."""
        known = {f.name for f in fields(cls)} - {"methods", "efficiency"}
        eff = d.get("efficiency") or {}
        return cls(**{k: v for k, v in d.items() if k in known},
                   methods={n: MethodResult.from_dict(m, n) for n, m in d["methods"].items()},
                   efficiency=EfficiencyCurve(eff.get("points", []), eff.get("methods", {})))

    def write(self, path: str | Path) -> Path:
        """Write the JSON form to ``path``; returns it."""
        return write_json(path, self.to_dict())

    @classmethod
    def read(cls, path: str | Path) -> "ComparisonResults":
        """Read a ``results.json``."""
        return cls.from_dict(json.loads(Path(path).read_text(encoding="utf-8")))
