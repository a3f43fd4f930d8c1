"""The methods a comparison can run (DESIGN.md §7), by name, and the sizes they are built with.

Each method is built from the training dataset's task, so its ``classes_`` is that task's
catalogue and the analytic gate of a hybrid is that task's model.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass

from contactbench.errors import ContactBenchError
from contactbench.task import Task

__all__ = ["Method", "Settings", "METHODS", "method", "resolve_methods", "DEFAULT_METHODS"]


@dataclass(frozen=True)
class Settings:
    """Sizes of the learned methods (the comparison's defaults; the demo fixes smaller ones)."""

    svm_max_train: int = 5000
    hgb_max_iter: int = 200
    mlp_hidden: tuple[int, ...] = (128, 128)
    mlp_epochs: int = 60
    gru_window: int = 8
    gru_hidden: int = 64
    gru_epochs: int = 40
    seed: int = 0

    def as_params(self) -> dict:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(self).items()}


@dataclass(frozen=True)
class Method:
    name: str
    kind: str            # "analytic", "learned" or "hybrid"
    history: bool        # takes episode= in fit/predict
    description: str
    build: Callable[[Task, Settings], object]

    @property
    def analytic(self) -> bool:
        return self.kind == "analytic"


def _analytic(**kw):
    def build(task: Task, s: Settings):
        from contactbench.analytic import AnalyticClassifier

        return AnalyticClassifier(task, **kw)
    return build


def _filter(mode: str):
    def build(task: Task, s: Settings):
        from contactbench.analytic.filters import HistoryFilter

        return HistoryFilter(mode=mode, task=task)
    return build


def _svm(task, s):
    from contactbench.learned.tabular import SVMClassifier

    return SVMClassifier(task, max_train=s.svm_max_train, random_state=s.seed)


def _hgb(task, s):
    from contactbench.learned.tabular import HGBClassifier

    return HGBClassifier(task, max_iter=s.hgb_max_iter, random_state=s.seed)


def _mlp(task, s):
    from contactbench.learned.mlp import MLPClassifier

    return MLPClassifier(task, hidden=tuple(s.mlp_hidden), epochs=s.mlp_epochs, random_state=s.seed)


def _gru(task, s):
    from contactbench.learned.sequence import SequenceClassifier

    return SequenceClassifier(task, window=s.gru_window, hidden=s.gru_hidden, epochs=s.gru_epochs,
                              random_state=s.seed)


def _hybrid(inner, mode="mask"):
    def build(task, s):
        from contactbench.learned.hybrid import HybridClassifier

        return HybridClassifier(inner(task, s), mode=mode)
    return build


METHODS: dict[str, Method] = {m.name: m for m in (
    Method("analytic-config", "analytic", False, "configuration test alone (DC)", _analytic(force=False)),
    Method("analytic", "analytic", False, "DC and DG, contact=conditioned, block=per-vertex", _analytic()),
    Method("analytic-paper", "analytic", False, "DC and DG, contact=paper", _analytic(contact="paper")),
    Method("analytic-rigid", "analytic", False, "DC and DG, block=rigid", _analytic(block="rigid")),
    Method("analytic+keep", "analytic", True, "analytic, keep the previous estimate while a candidate",
           _filter("keep")),
    Method("analytic+graph", "analytic", True, "analytic, restricted to G-Nom neighbours of the previous estimate",
           _filter("graph")),
    Method("analytic+hmm", "analytic", True, "analytic candidates as emissions of a forward filter", _filter("hmm")),
    Method("svm", "learned", False, "RBF SVM on the shared features", _svm),
    Method("hgb", "learned", False, "histogram gradient-boosted trees on the shared features", _hgb),
    Method("mlp", "learned", False, "MLP (torch) on the shared features", _mlp),
    Method("gru", "learned", True, "GRU over the last samples of the episode", _gru),
    Method("hybrid-mlp", "hybrid", False, "MLP probabilities masked by the analytic candidates", _hybrid(_mlp)),
    Method("hybrid-gru", "hybrid", True, "GRU probabilities masked by the analytic candidates", _hybrid(_gru)),
    Method("hybrid-mlp-bits", "hybrid", False, "MLP with the analytic candidate bits as features",
           _hybrid(_mlp, "bits")),
    Method("hybrid-hgb", "hybrid", False, "HGB probabilities masked by the analytic candidates", _hybrid(_hgb)),
)}

DEFAULT_METHODS = tuple(m for m in METHODS if m != "hybrid-hgb")


def method(name: str) -> Method:
    from contactbench.registry import unknown

    if name not in METHODS:
        raise unknown(name, list(METHODS), "method")
    return METHODS[name]


def resolve_methods(names) -> list[Method]:
    """Methods by name (a list or a comma-separated string; None: ``DEFAULT_METHODS``)."""
    if names is None:
        names = DEFAULT_METHODS
    if isinstance(names, str):
        names = [n.strip() for n in names.split(",") if n.strip()]
    out = [method(n) for n in names]
    if not out:
        raise ContactBenchError("no method to compare")
    return out
