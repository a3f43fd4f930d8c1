"""The methods a comparison can run (docs/architecture.md §7), by name, and the sizes they are built with.

Each method is built from the training dataset's task, so its ``classes_`` is that task's
catalogue and the analytic gate of a hybrid is that task's model.
"""

from __future__ import annotations

import importlib.util
import warnings
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, fields

from sklearn.frozen import FrozenEstimator

from contactbench.analytic import AnalyticClassifier
from contactbench.analytic.filters import HistoryFilter
from contactbench.analytic.particles import ParticleFilter
from contactbench.analytic.regions import gaussian_task
from contactbench.analytic.tare import TaredClassifier
from contactbench.datasets.conditions import Conditions
from contactbench.errors import ContactBenchError
from contactbench.extras import MissingExtra, missing_extra
from contactbench.files import read_toml
from contactbench.learned.hybrid import HybridClassifier
from contactbench.learned.mlp import MLPClassifier
from contactbench.learned.sequence import SequenceClassifier
from contactbench.learned.tabular import HGBClassifier, SVMClassifier
from contactbench.learned.user import (HYBRID_PREFIX, UserClassifier, build_user_estimator, declares_history, is_spec,
                                       resolve_spec)
from contactbench.names import unknown
from contactbench.params import InstanceOf, ParameterError, check_arguments
from contactbench.task import Task

__all__ = ["method_names", "runnable", "left_out_text", "Method", "Settings", "METHODS", "method", "resolve_methods",
           "DEFAULT_METHODS", "FAMILIES", "STOCHASTIC_FAMILIES"]

# every method's kind (its family), in the order reports, figures and family comparisons show them
FAMILIES = ("analytic", "learned", "hybrid")
# the families fitted from a seed: a study runs them with every training seed
STOCHASTIC_FAMILIES = ("learned", "hybrid")


_SETTINGS_CONSTRAINTS = {
    "svm_max_train": SVMClassifier._parameter_constraints["max_train"],
    "hgb_max_iter": HGBClassifier._parameter_constraints["max_iter"],
    "mlp_epochs": MLPClassifier._parameter_constraints["epochs"],
    "gru_window": SequenceClassifier._parameter_constraints["window"],
    "gru_hidden": SequenceClassifier._parameter_constraints["hidden"],
    "gru_epochs": SequenceClassifier._parameter_constraints["epochs"],
    "particles": ParticleFilter._parameter_constraints["n_particles"],
    "seed": ParticleFilter._parameter_constraints["random_state"],
    "params": InstanceOf(dict),
}


@dataclass(frozen=True)
class Settings:
    """Sizes of the learned methods (the comparison's defaults; the demo fixes smaller ones).

    ``params`` maps a learner (``svm``, ``hgb``, ``mlp``, ``gru``, ``gru-episode``) or a
    filter method (``analytic+hmm``, ``analytic+bayes``, ``hybrid-mlp+hmm``, ...) to
    estimator parameters set on top of the sizes: what the study's validation search chose
    (:mod:`~contactbench.study.tuning`), or a user's own. A learner's parameters hold in
    every method built on it (``mlp``'s in ``hybrid-mlp`` and ``hybrid-mlp+hmm``).
    """

    svm_max_train: int = 5000
    hgb_max_iter: int = 200
    mlp_hidden: tuple[int, ...] = (128, 128)
    mlp_epochs: int = 60
    gru_window: int = 8
    gru_hidden: int = 64
    gru_epochs: int = 40
    particles: int = 1000
    seed: int = 0
    params: dict = field(default_factory=dict)

    def __post_init__(self):
        # checked when made, by the settings' own names (not the estimator parameter each sets);
        # the constraints are the estimators' own, declared once there
        check_arguments("settings", _SETTINGS_CONSTRAINTS, **{k: getattr(self, k) for k in _SETTINGS_CONSTRAINTS})
        hidden = self.mlp_hidden
        if not (isinstance(hidden, tuple) and hidden and all(isinstance(h, int) and not isinstance(h, bool)
                                                             and h >= 1 for h in hidden)):
            raise ParameterError(f"The 'mlp_hidden' parameter of settings must be a list of layer widths, each an "
                                 f"integer >= 1. Got {hidden!r} instead.")

    def as_params(self) -> dict:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(self).items()}

    def of(self, name: str, **sizes) -> dict:
        """The keyword arguments of learner or method ``name``: ``sizes``, then its ``params``."""
        return {**sizes, **self.params.get(name, {})}

    def with_params(self, name: str, values: dict) -> "Settings":
        """These settings with ``values`` as the parameters of ``name`` (replacing its own)."""
        return Settings(**{**asdict(self), "params": {**self.params, name: dict(values)}})

    @classmethod
    def from_toml(cls, path) -> "Settings":
        """Settings from a TOML file of its fields (others are errors)."""
        data = read_toml(path, "settings")
        known = {f.name for f in fields(cls)}
        if set(data) - known:
            raise ContactBenchError(f"settings {path}: unknown keys {sorted(set(data) - known)}; known: {sorted(known)}")
        try:
            return cls(**{k: (tuple(v) if isinstance(v, list) else v) for k, v in data.items()})
        except ParameterError as exc:
            raise ParameterError(f"settings {path}: {exc}") from None


@dataclass(frozen=True)
class Method:
    """A method of the comparison: how to build it, and what it can do.

    ``kind`` is its family, one of :data:`FAMILIES`. The capabilities say how the
    comparison calls the built model, instead of asking the model (``hasattr``):
    ``history`` — ``fit``/``predict_proba`` take ``episode=``; ``candidates`` — the model (or
    the analytic classifier inside it, ``analytic_model(model)``) gives the analytic candidate
    sets, scored as such (``candidate_sets(model, X, episode)``: of the samples the classifier
    sees, tared where the method tares); ``eval_set`` — ``fit`` takes ``eval_set=`` (early stopping on the
    validation split). ``learner`` names the method whose fitted model this one contains
    unchanged (``mlp`` in ``hybrid-mlp``): ``build(task, settings, learner=fitted)`` uses that
    fitted model as is, so that a comparison fits it once for all the methods built on it.
    """

    name: str
    kind: str
    description: str
    build: Callable[[Task, Settings], object]
    history: bool = False
    candidates: bool = False
    eval_set: bool = False
    learner: str | None = None
    needs: tuple[str, ...] = ()

    def __post_init__(self):
        if self.kind not in FAMILIES:
            raise ContactBenchError(f"method {self.name!r}: kind {self.kind!r} is not a family ({', '.join(FAMILIES)})")

    @property
    def analytic(self) -> bool:
        return self.kind == "analytic"

    @property
    def stochastic(self) -> bool:
        """Whether the method is fitted from a seed (:data:`STOCHASTIC_FAMILIES`)."""
        return self.kind in STOCHASTIC_FAMILIES

    def missing(self) -> MissingExtra | None:
        """The error naming the extra of the first optional package the method needs (to fit,
        or to save its model: ``needs``) that is not installed; None when all are."""
        for module in self.needs:
            try:
                found = importlib.util.find_spec(module) is not None
            except (ImportError, ValueError):   # blocked, or set to None in sys.modules
                found = False
            if not found:
                return missing_extra(module)
        return None

    def analytic_model(self, model) -> AnalyticClassifier:
        """The analytic classifier whose candidates a ``candidates`` method answers with."""
        if isinstance(model, AnalyticClassifier):
            return model
        if isinstance(model, HistoryFilter):
            return model.classifier_
        if isinstance(model, (HybridClassifier, ParticleFilter)):
            return model.analytic_
        if isinstance(model, TaredClassifier):
            return model.classifier_
        raise ContactBenchError(f"method {self.name!r} has no analytic candidates")

    def candidate_sets(self, model, X, episode=None):
        """The analytic candidates ``(n, S)`` the method's classifier gives rows ``X`` (a tared
        method's of its tared rows)."""
        if isinstance(model, TaredClassifier):
            return model.candidates(X, episode)
        return self.analytic_model(model).candidates(X)


def _analytic(**kw):
    def build(task: Task, s: Settings, learner=None):
        return AnalyticClassifier(task, **kw)
    return build


def _filter(name: str, mode: str, emission: str = "candidates"):
    def build(task: Task, s: Settings, learner=None):
        return HistoryFilter(mode=mode, task=task, emission=emission, **s.of(name))
    return build


def _inner(inner, task, s, learner):
    """The learned model inside a hybrid: ``learner`` (fitted, kept as is) or a new one."""
    return FrozenEstimator(learner) if learner is not None else inner(task, s)


def _hybrid_hmm(name: str, inner, history: bool = False):
    """An HMM over a hybrid's posterior divided by the training prior (a scaled likelihood)."""
    def build(task, s, learner=None):
        return HistoryFilter(HybridClassifier(_inner(inner, task, s, learner)), mode="hmm", task=task,
                             emission="posterior", classifier_history=history, **s.of(name))
    return build


def _tared(task: Task, s: Settings, learner=None):
    return TaredClassifier(task=task, **s.of("analytic+tare"))


def _online_tared(task: Task, s: Settings, learner=None):
    return TaredClassifier(task=task, **s.of("analytic+online-tare", online=True))


# the Gaussian region's defaults: the datasets' Gaussian noise (σ as a share of the box) and the
# share of samples the region holds on all three axes
GAUSSIAN_REGION = {"sigma_share": Conditions().noise_sigma, "level": 0.999}


def _gaussian(task: Task, s: Settings, learner=None):
    """The analytic classifier with the sensor region matched to a Gaussian noise
    (:func:`~contactbench.analytic.regions.gaussian_task`; ``params["analytic-gauss"]`` may
    set ``sigma_share`` and ``level``)."""
    return AnalyticClassifier(gaussian_task(task, **{**GAUSSIAN_REGION, **s.of("analytic-gauss")}))


def _particles(task: Task, s: Settings, learner=None):
    return ParticleFilter(task, **s.of("analytic+particles", n_particles=s.particles, random_state=s.seed))


def _svm(task, s, learner=None):
    return SVMClassifier(task, **s.of("svm", max_train=s.svm_max_train, random_state=s.seed))


def _hgb(task, s, learner=None):
    return HGBClassifier(task, **s.of("hgb", max_iter=s.hgb_max_iter, random_state=s.seed))


def _mlp(task, s, learner=None):
    return MLPClassifier(task, **s.of("mlp", hidden=tuple(s.mlp_hidden), epochs=s.mlp_epochs, random_state=s.seed))


def _gru(task, s, learner=None):
    return SequenceClassifier(task, **s.of("gru", window=s.gru_window, hidden=s.gru_hidden, epochs=s.gru_epochs,
                                           random_state=s.seed))


def _gru_episode(task, s, learner=None):
    """The GRU over the whole causal history of the episode (no window). Its learning rate is
    5e-3: trained in chunks of whole episodes it makes fewer updates per epoch than the windowed
    GRU, and at 2e-3 it needed more epochs to the same validation loss (measured on paper-s1:
    33 epochs to a validation loss of 0.074 at 5e-3)."""
    return SequenceClassifier(task, **s.of("gru-episode", window=None, hidden=s.gru_hidden, epochs=s.gru_epochs,
                                           lr=5e-3, random_state=s.seed))


def _hybrid(inner, mode="mask", gate=None, name=None):
    """A hybrid of ``inner`` gated by ``gate(task, s)`` (default the analytic classifier); a soft
    gate takes ``epsilon`` from ``params[name]`` ("auto": chosen on the validation rows)."""
    def build(task, s, learner=None):
        extra = {"epsilon": s.of(name).get("epsilon", "auto")} if mode == "soft" else {}
        return HybridClassifier(_inner(inner, task, s, learner), None if gate is None else gate(task, s), mode=mode,
                                **extra)
    return build


def _filtered(name: str, inner, history: bool = False, params: str | None = None):
    """An HMM over ``inner(task, s, learner)``'s posterior divided by the training prior, with the
    filter parameters of ``params`` (default ``name``'s): the ablations and the robust hybrids use
    their counterpart's (``hybrid-mlp+hmm``'s), so that only the gate differs."""
    def build(task, s, learner=None):
        return HistoryFilter(inner(task, s, learner), mode="hmm", task=task, emission="posterior",
                             classifier_history=history, **s.of(params or name))
    return build


def _learner(inner):
    """The learner itself (fitted and kept as is when given), under a filter."""
    def build(task, s, learner=None):
        return _inner(inner, task, s, learner)
    return build


_ANALYTIC = dict(candidates=True)
_TORCH = dict(needs=("torch",))      # fitted and saved with torch (a hybrid's analytic part needs nothing)
_SKOPS = dict(needs=("skops",))      # a scikit-learn model, saved with skops
METHODS: dict[str, Method] = {m.name: m for m in (
    Method("analytic-config", "analytic", "configuration test alone (DC)", _analytic(force=False), **_ANALYTIC),
    Method("analytic", "analytic", "DC and DG, contact=conditioned, block=per-vertex", _analytic(), **_ANALYTIC),
    Method("analytic-uniform", "analytic", "DC and DG, ties broken uniformly at random (no training prior)",
           _analytic(tie_break="uniform"), **_ANALYTIC),
    Method("analytic-paper", "analytic", "DC and DG, contact=paper", _analytic(contact="paper"), **_ANALYTIC),
    Method("analytic-rigid", "analytic", "DC and DG, block=rigid", _analytic(block="rigid"), **_ANALYTIC),
    Method("analytic+keep", "analytic", "analytic, keep the previous estimate while a candidate",
           _filter("analytic+keep", "keep"), history=True, **_ANALYTIC),
    Method("analytic+graph", "analytic", "analytic, restricted to G-Nom neighbours of the previous estimate",
           _filter("analytic+graph", "graph"), history=True, **_ANALYTIC),
    Method("analytic+hmm", "analytic", "forward filter with hard emissions (the analytic candidates, 0/1)",
           _filter("analytic+hmm", "hmm"), history=True, **_ANALYTIC),
    Method("analytic+bayes", "analytic", "forward filter with the observation model's likelihood as emissions",
           _filter("analytic+bayes", "hmm", "likelihood"), history=True, **_ANALYTIC),
    Method("analytic+tare", "analytic", "DC and DG of the wrench tared on each episode's first samples (free space), "
           "as an F/T user zeroes a sensor", _tared, history=True, **_ANALYTIC),
    Method("analytic+online-tare", "analytic", "DC and DG of the wrench tared again in every stretch the "
           "configuration test puts in free space, for a sensor that drifts", _online_tared, history=True,
           **_ANALYTIC),
    Method("analytic-gauss", "analytic", "DC and DG with the sensor region of a Gaussian noise (σ half the box) "
           "holding 99.9 % of its samples instead of the box", _gaussian, **_ANALYTIC),
    Method("analytic+particles", "analytic", "particle filter over (contact formation, geometric deviations)",
           _particles, history=True),
    Method("svm", "learned", "RBF SVM on the shared features", _svm, **_SKOPS),
    Method("hgb", "learned", "histogram gradient-boosted trees on the shared features", _hgb, **_SKOPS),
    Method("mlp", "learned", "MLP (torch) on the shared features", _mlp, eval_set=True, **_TORCH),
    Method("gru", "learned", "GRU over the last samples of the episode", _gru, history=True, eval_set=True, **_TORCH),
    Method("gru-episode", "learned", "GRU over the whole causal history of the episode", _gru_episode,
           history=True, eval_set=True, **_TORCH),
    Method("hybrid-mlp", "hybrid", "MLP probabilities masked by the analytic candidates", _hybrid(_mlp),
           eval_set=True, learner="mlp", **_TORCH),
    Method("hybrid-gru", "hybrid", "GRU probabilities masked by the analytic candidates", _hybrid(_gru),
           history=True, eval_set=True, learner="gru", **_TORCH),
    Method("hybrid-mlp-bits", "hybrid", "MLP with the analytic candidate bits as features",
           _hybrid(_mlp, "bits"), eval_set=True, **_TORCH),
    Method("hybrid-gru-bits", "hybrid", "GRU over the whole history of the features and the analytic candidate bits",
           _hybrid(_gru_episode, "bits"), history=True, eval_set=True, **_TORCH),
    Method("hybrid-hgb", "hybrid", "HGB probabilities masked by the analytic candidates", _hybrid(_hgb),
           learner="hgb", **_SKOPS),
    Method("hybrid-mlp+hmm", "hybrid", "forward filter over hybrid-mlp's posterior / training prior",
           _hybrid_hmm("hybrid-mlp+hmm", _mlp), history=True, eval_set=True, learner="mlp", **_TORCH),
    Method("hybrid-gru+hmm", "hybrid", "forward filter over hybrid-gru's posterior / training prior",
           _hybrid_hmm("hybrid-gru+hmm", _gru, history=True), history=True, eval_set=True, learner="gru", **_TORCH),
    # robust gates (issue 44): the candidates of the wrench tared again in free space, for a sensor
    # with an offset or a drift, or a soft gate that keeps the learner's answer, down-weighted,
    # outside the candidates; their filters run hybrid-X+hmm's parameters
    Method("hybrid-mlp+online-tare", "hybrid", "MLP probabilities masked by analytic+online-tare's candidates",
           _hybrid(_mlp, gate=_online_tared), history=True, eval_set=True, learner="mlp", **_TORCH),
    Method("hybrid-gru+online-tare", "hybrid", "GRU probabilities masked by analytic+online-tare's candidates",
           _hybrid(_gru, gate=_online_tared), history=True, eval_set=True, learner="gru", **_TORCH),
    Method("hybrid-mlp+online-tare+hmm", "hybrid", "forward filter over hybrid-mlp+online-tare's posterior",
           _filtered("hybrid-mlp+online-tare+hmm", _hybrid(_mlp, gate=_online_tared), history=True,
                     params="hybrid-mlp+hmm"), history=True, eval_set=True, learner="mlp", **_TORCH),
    Method("hybrid-gru+online-tare+hmm", "hybrid", "forward filter over hybrid-gru+online-tare's posterior",
           _filtered("hybrid-gru+online-tare+hmm", _hybrid(_gru, gate=_online_tared), history=True,
                     params="hybrid-gru+hmm"), history=True, eval_set=True, learner="gru", **_TORCH),
    Method("hybrid-mlp-soft", "hybrid", "MLP probabilities down-weighted outside the analytic candidates "
           "(the weight chosen on the validation rows)", _hybrid(_mlp, "soft", name="hybrid-mlp-soft"),
           eval_set=True, learner="mlp", **_TORCH),
    Method("hybrid-gru-soft", "hybrid", "GRU probabilities down-weighted outside the analytic candidates "
           "(the weight chosen on the validation rows)", _hybrid(_gru, "soft", name="hybrid-gru-soft"),
           history=True, eval_set=True, learner="gru", **_TORCH),
    Method("hybrid-mlp-soft+hmm", "hybrid", "forward filter over hybrid-mlp-soft's posterior",
           _filtered("hybrid-mlp-soft+hmm", _hybrid(_mlp, "soft", name="hybrid-mlp-soft"), params="hybrid-mlp+hmm"),
           history=True, eval_set=True, learner="mlp", **_TORCH),
    Method("hybrid-gru-soft+hmm", "hybrid", "forward filter over hybrid-gru-soft's posterior",
           _filtered("hybrid-gru-soft+hmm", _hybrid(_gru, "soft", name="hybrid-gru-soft"), history=True,
                     params="hybrid-gru+hmm"), history=True, eval_set=True, learner="gru", **_TORCH),
    # ablations: the history filter over the learner, without the mask
    Method("mlp+hmm", "learned", "forward filter over mlp's posterior / training prior (no analytic mask)",
           _filtered("mlp+hmm", _learner(_mlp), params="hybrid-mlp+hmm"), history=True, eval_set=True,
           learner="mlp", **_TORCH),
    Method("gru+hmm", "learned", "forward filter over gru's posterior / training prior (no analytic mask)",
           _filtered("gru+hmm", _learner(_gru), history=True, params="hybrid-gru+hmm"), history=True,
           eval_set=True, learner="gru", **_TORCH),
)}

# not run by default: hybrid-hgb; analytic-gauss (for Gaussian sensor noise; on the model's own
# box it only widens the test); analytic+online-tare (for a sensor that drifts; without drift it is
# analytic+online-tare is analytic+tare with a later offset); the robust gates and the ablations
# (issue 44) are run by name, in the study that measures them
ROBUST = ("hybrid-mlp+online-tare", "hybrid-gru+online-tare", "hybrid-mlp+online-tare+hmm", "hybrid-gru+online-tare+hmm",
          "hybrid-mlp-soft", "hybrid-gru-soft", "hybrid-mlp-soft+hmm", "hybrid-gru-soft+hmm", "mlp+hmm", "gru+hmm")
DEFAULT_METHODS = tuple(m for m in METHODS if m not in ("hybrid-hgb", "analytic-gauss", "analytic+online-tare", *ROBUST))


def user_method(spec: str) -> Method:
    """A user's classifier as a method (:mod:`contactbench.learned.user`): ``package.module:Name``
    or a published name, behind ``hybrid:`` for the analytic mask over it. Its constructor's
    parameters are ``Settings.params[spec]`` (a hybrid's, its learner's), with ``task=`` and
    ``random_state=`` (the training seed) where it takes them."""
    hybrid = spec.startswith(HYBRID_PREFIX)
    inner = spec.removeprefix(HYBRID_PREFIX)
    target = resolve_spec(inner)
    # what the classifier declares, read from its class; a factory may declare it itself, or
    # else it is read from what the factory builds (a factory's product is known only by building one)
    declared = getattr(target, "contactbench_history", None)
    if declared is not None or isinstance(target, type):
        history = bool(declared) or declares_history(target)
    else:
        history = declares_history(build_user_estimator(target, Task.paper(), {}, 0))

    def learner(task: Task, s: Settings):
        return UserClassifier(build_user_estimator(target, task, s.of(inner), s.seed), task)

    def build(task: Task, s: Settings, learner_fit=None):
        if not hybrid:
            return learner(task, s)
        return HybridClassifier(_inner(learner, task, s, learner_fit))

    what = getattr(target, "__name__", inner)
    return Method(spec, "hybrid" if hybrid else "learned",
                  f"{what} ({inner}) " + ("masked by the analytic candidates" if hybrid else "on the shared features"),
                  lambda task, s, learner=None: build(task, s, learner), history=history,
                  learner=inner if hybrid else None)


def method(name: str) -> Method:
    """The method of that name: a built-in one, or a user's classifier by its import path or
    published name (:func:`user_method`); an unknown name is an error with the close match."""
    if name in METHODS:
        return METHODS[name]
    if is_spec(name):
        return user_method(name)
    raise unknown(name, list(METHODS), "method")


def method_names(names) -> list[str]:
    """The method names a user gave, in order, each once: a list, or a comma-separated string
    (spaces and empty items ignored); ``None`` or ``"all"`` is :data:`DEFAULT_METHODS`. A name
    given twice runs once (with a warning); an unknown name is an error with the close match.
    The one parser of ``--methods``/``--method`` lists (compare, study, execute)."""
    if names is None or names == "all":
        names = DEFAULT_METHODS
    if isinstance(names, str):
        names = [n.strip() for n in names.split(",") if n.strip()]
    names = [str(n).strip() for n in names if str(n).strip()]
    unique = list(dict.fromkeys(names))
    if len(unique) < len(names):
        twice = sorted({n for n in names if names.count(n) > 1})
        warnings.warn(f"methods named more than once run once: {', '.join(twice)}", UserWarning, stacklevel=3)
    for n in unique:
        method(n)
    return unique


def runnable(names) -> tuple[list[str], dict[str, str]]:
    """The methods among ``names`` (:func:`method_names`' forms) whose optional packages are
    installed, in order, and the others, each with the line that names its extra."""
    names = method_names(names)
    left_out = {n: str(error) for n in names if (error := method(n).missing()) is not None}
    return [n for n in names if n not in left_out], left_out


def left_out_text(left_out: dict[str, str]) -> str:
    """:func:`runnable`'s left-out methods in one line, grouped by the extra they need
    (``"mlp, gru: this needs torch, ...; svm: this needs skops, ..."``)."""
    by_reason: dict[str, list[str]] = {}
    for name, reason in left_out.items():
        by_reason.setdefault(reason, []).append(name)
    return "; ".join(f"{', '.join(names)}: {reason}" for reason, names in by_reason.items())


def resolve_methods(names) -> list[Method]:
    """Methods by name (:func:`method_names`' forms; None: ``DEFAULT_METHODS``)."""
    out = [method(n) for n in method_names(names)]
    if not out:
        raise ContactBenchError("no method to compare")
    return out
