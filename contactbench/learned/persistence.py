"""Model files without pickle: skops for scikit-learn models, torch ``state_dict`` for the
neural ones (read back with ``weights_only=True``), a folder with a JSON manifest for the
composite ones (hybrids, history filters) and for the analytic classifiers (plain and tared),
which the core install saves and loads without skops or torch.

* ``save_model(model, path)`` writes ``path.skops``, ``path.pt`` or the folder ``path/``
  (by the model's kind) and returns what it wrote (an MLP's ``path.pt`` and an exact SVM's
  ``path.skops`` have their answers in plain arrays beside them, ``path.npz``:
  :mod:`~contactbench.learned.answers`);
* ``load_model(path)`` reads any of them back and refuses a file that would need
  unpickling: a skops file whose types are not scikit-learn's, numpy's, scipy's or
  contactbench's, or a torch file holding pickled objects.

A model's ``task`` is stored in its canonical form (:meth:`~contactbench.Task.to_json`:
replaced bounds and μ included; ``Task.load`` reads it back, and older files' task text too).
"""

from __future__ import annotations

import copy
import json
import pickle
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from sklearn.preprocessing import StandardScaler

from contactbench.analytic import AnalyticClassifier
from contactbench.analytic.filters import HistoryFilter
from contactbench.analytic.likelihood import WrenchLikelihood
from contactbench.analytic.model import AnalyticAnswers
from contactbench.analytic.particles import ParticleFilter
from contactbench.analytic.tare import TaredClassifier
from contactbench.errors import ContactBenchError
from contactbench.files import write_json
from contactbench.learned.answers import network_state
from contactbench.learned.features import SensedFeatures
from contactbench.learned.hybrid import HybridClassifier
from contactbench.learned.mlp import MLPClassifier, _mlp
from contactbench.learned.sequence import SequenceClassifier, gru_net
from contactbench.learned.tabular import SVMClassifier, svm_state
from contactbench.learned.user import UserClassifier
from contactbench.task import Task
from contactbench.extras import require

__all__ = ["save_model", "load_model", "UnsafeModelFile", "TRUSTED_PREFIXES"]

TRUSTED_PREFIXES = ("sklearn.", "numpy.", "scipy.", "contactbench.", "builtins.")
_NEURAL = ("MLPClassifier", "SequenceClassifier")


class UnsafeModelFile(ContactBenchError):
    """A model file that would need unpickling (or holds untrusted types): refused."""


def _portable_params(model) -> None:
    """Replace every Task among the (nested) parameters by its canonical form, in place."""
    for key, value in model.get_params(deep=True).items():
        if isinstance(value, Task):
            model.set_params(**{key: value.to_json()})


def save_model(model, path: str | Path) -> Path:
    """Save a fitted model (see the module docstring); returns the file or folder written."""
    path = Path(path)
    kind = type(model).__name__
    model = copy.copy(model)
    if kind in _NEURAL:
        return _save_neural(model, path.with_suffix(".pt"))
    if isinstance(model, ParticleFilter):
        path.mkdir(parents=True, exist_ok=True)
        for name in ("transitions_", "initial_"):
            np.save(path / f"{name}.npy", getattr(model, name), allow_pickle=False)
        params = {k: v for k, v in model.get_params(deep=False).items() if k != "task"}
        manifest = {"kind": kind, "params": params, "task": _task_text(Task.load(model.task)),
                    "parts": {"analytic_": save_model(model.analytic_, path / "analytic").name},
                    "likelihood": {"log_median": model.likelihood_.log_median_,
                                   "log_spread": model.likelihood_.log_spread_}}
        write_json(path / "manifest.json", manifest)
        return path
    if isinstance(model, AnalyticClassifier) or (isinstance(model, TaredClassifier) and model.classifier is None):
        return _save_analytic(model, path)
    if isinstance(model, UserClassifier):
        path.mkdir(parents=True, exist_ok=True)
        parts = {"estimator_": save_model(model.estimator_, path / "estimator").name}
        if model.inputs_ == "candidates":
            parts["analytic_"] = save_model(model.analytic_, path / "analytic").name
        kind_of = type(model.estimator_)
        write_json(path / "manifest.json", {
            "kind": kind, "estimator": f"{kind_of.__module__}:{kind_of.__qualname__}",
            "task": _task_text(Task.load(model.task)), "inputs": model.inputs_, "history": bool(model.history_),
            "columns": [int(c) for c in model.columns_], "n_features_in": int(model.n_features_in_), "parts": parts})
        return path
    if isinstance(model, (HybridClassifier, HistoryFilter)):
        path.mkdir(parents=True, exist_ok=True)
        parts = {}
        if isinstance(model, HybridClassifier):
            parts["analytic_"] = save_model(model.analytic_, path / "analytic").name
            parts["learned_"] = save_model(model.learned_, path / "learned").name
            manifest = {"kind": kind, "mode": model.mode, "parts": parts}
            if model.mode == "soft":
                manifest["epsilon"] = float(model.epsilon_)
        else:
            parts["classifier_"] = save_model(model.classifier_, path / "classifier").name
            for name in ("transitions_", "initial_", "adjacency_"):
                np.save(path / f"{name}.npy", getattr(model, name), allow_pickle=False)
            manifest = {"kind": kind, "mode": model.mode, "smoothing": model.smoothing, "floor": model.floor,
                        "emission": model.emission, "classifier_history": model.classifier_history,
                        "configuration": bool(model.configuration), "occam": float(model.occam),
                        "task": _task_text(model.task), "classes": [str(c) for c in model.classes_], "parts": parts}
            if model.likelihood_ is not None:   # its magnitude prior (the solid angles are recomputed)
                manifest["likelihood"] = {"log_median": model.likelihood_.log_median_,
                                          "log_spread": model.likelihood_.log_spread_}
        write_json(path / "manifest.json", manifest)
        return path
    sio = require("skops.io")

    model = copy.deepcopy(model)
    _portable_params(model)
    out = path.with_suffix(".skops")
    out.parent.mkdir(parents=True, exist_ok=True)
    sio.dump(model, out)
    state = svm_state(model) if isinstance(model, SVMClassifier) else None
    if state is not None:
        # its answers in plain arrays beside it: served without scikit-learn (learned.answers)
        np.savez(out.with_suffix(".npz"), **state)
    return out


_ANALYTIC_PARAMS = ("contact", "block", "force", "tie_break", "random_state")


def _save_analytic(model, path: Path) -> Path:
    """An analytic classifier as a folder of JSON: its parameters, its task's canonical text and
    what it learned (the training prior); a tared one with its inner classifier as a part."""
    path.mkdir(parents=True, exist_ok=True)
    if isinstance(model, TaredClassifier):
        manifest = {"kind": "TaredClassifier", "params": {"samples": int(model.samples), "online": bool(model.online)},
                    "task": None if model.task is None else _task_text(Task.load(model.task)),
                    "parts": {"classifier_": _save_analytic(model.classifier_, path / "classifier").name}}
    else:
        manifest = {"kind": "AnalyticClassifier", "params": {k: getattr(model, k) for k in _ANALYTIC_PARAMS},
                    "task": _task_text(Task.load(model.task)), "classes": [str(c) for c in model.classes_],
                    "prior": [float(p) for p in model.prior_], "n_features_in": int(model.n_features_in_)}
    write_json(path / "manifest.json", manifest)
    return path


def _task_text(task) -> str | None:
    return task.to_json() if isinstance(task, Task) else task


def _save_neural(model, out: Path) -> Path:
    torch = require("torch")

    params = model.get_params(deep=False)
    params["task"] = _task_text(params["task"])
    params = {k: (list(v) if isinstance(v, tuple) else v) for k, v in params.items()}
    blob = {
        "kind": type(model).__name__,
        "params": json.dumps(params),
        "classes": [str(c) for c in model.classes_],
        "seen": torch.as_tensor(model.seen_),
        "mean": torch.as_tensor(model.scaler_.mean_),
        "scale": torch.as_tensor(model.scaler_.scale_),
        "n_samples_seen": int(model.scaler_.n_samples_seen_),
        "features_length": None if model.features_ is None else float(model.features_.length_),
        "n_features_in": int(model.n_features_in_),
        "in_dim": int(len(model.scaler_.mean_)),
        "state_dict": model.module_.state_dict(),
        "history": json.dumps({k: v for k, v in model.history_.items()}),
    }
    out.parent.mkdir(parents=True, exist_ok=True)
    torch.save(blob, out)
    if isinstance(model, MLPClassifier):
        # its answers in plain arrays beside it: served without torch or scikit-learn (learned.answers)
        np.savez(out.with_suffix(".npz"), **network_state(model))
    return out


def load_model(path: str | Path, trusted: tuple[str, ...] = ()):
    """Load a model saved by :func:`save_model` (a ``.skops`` or ``.pt`` file, or a folder).
    ``trusted``: module names whose types a skops file may hold beyond :data:`TRUSTED_PREFIXES`
    (a user's classifier, ``("mypackage",)``): the user's word, never the file's."""
    path = Path(path)
    trusted = tuple(trusted)
    if path.is_dir():
        return _load_composite(path, trusted)
    if not path.exists():
        for suffix in (".skops", ".pt"):
            if path.with_suffix(suffix).exists():
                path = path.with_suffix(suffix)
                break
        else:
            raise ContactBenchError(f"no model at {path}")
    if path.suffix == ".pt":
        return _load_neural(path)
    if path.suffix == ".skops":
        sio = require("skops.io")

        try:
            untrusted = sio.get_untrusted_types(file=path)
        except Exception as exc:
            raise UnsafeModelFile(f"{path} is not a skops file: {exc}") from None
        allowed = TRUSTED_PREFIXES + tuple(f"{m.rstrip('.')}." for m in trusted)
        bad = [t for t in untrusted if not t.startswith(allowed)]
        if bad:
            modules = sorted({b.split(".")[0] for b in bad})
            raise UnsafeModelFile(f"{path} holds types that are not trusted: {bad[:5]}; refused (if you trust "
                                  f"them, name their module: --trust {','.join(modules)})")
        return sio.load(path, trusted=untrusted)
    raise UnsafeModelFile(f"{path}: unknown model format {path.suffix!r} (expected .skops, .pt or a folder); "
                          "pickle files are refused")


def _load_neural(path: Path):
    torch = require("torch")

    try:
        blob = torch.load(path, weights_only=True)
    except pickle.UnpicklingError as exc:
        raise UnsafeModelFile(f"{path} would need unpickling, refused: {str(exc).splitlines()[0]}") from None
    except Exception as exc:
        raise UnsafeModelFile(f"{path} is not a contactbench torch model: {exc}") from None
    kinds = {"MLPClassifier": MLPClassifier, "SequenceClassifier": SequenceClassifier}
    if not isinstance(blob, dict) or blob.get("kind") not in kinds:
        raise UnsafeModelFile(f"{path} is not a contactbench torch model")
    params = json.loads(blob["params"])
    if "hidden" in params and isinstance(params["hidden"], list):
        params["hidden"] = tuple(params["hidden"])
    model = kinds[blob["kind"]](**params)
    model.classes_ = np.array(blob["classes"], dtype=object if model.task is not None else None)
    model.seen_ = blob["seen"].numpy()
    model.scaler_ = _fitted_scaler(blob["mean"].numpy(), blob["scale"].numpy(), blob["n_samples_seen"])
    model.n_features_in_ = blob["n_features_in"]
    if blob["features_length"] is None:
        model.features_ = None
    else:
        model.features_ = SensedFeatures(length=blob["features_length"])
        model.features_.length_ = blob["features_length"]
        model.features_.n_features_in_ = blob["n_features_in"]
    n_out = len(model.classes_)
    if blob["kind"] == "MLPClassifier":
        model.module_ = _mlp(blob["in_dim"], tuple(model.hidden), n_out)
    else:
        model.module_ = gru_net(blob["in_dim"], int(model.hidden), n_out)
    model.module_.load_state_dict(blob["state_dict"])
    model.module_.eval()
    model.history_ = json.loads(blob["history"])
    model.n_iter_ = model.history_["epochs_run"]
    return model


def _fitted_scaler(mean: NDArray, scale: NDArray, n_samples_seen: int) -> StandardScaler:
    """The ``StandardScaler`` that ``fit`` made, from its learned attributes (a weights-only
    torch file holds tensors, not objects)."""
    scaler = StandardScaler()
    scaler.mean_, scaler.scale_ = mean, scale   # var_ is not needed to transform
    scaler.n_samples_seen_, scaler.n_features_in_ = n_samples_seen, len(mean)
    return scaler


def _load_composite(path: Path, trusted: tuple[str, ...] = ()):
    manifest = json.loads((path / "manifest.json").read_text())
    parts = {k: load_model(path / v, trusted) for k, v in manifest.get("parts", {}).items()}
    if manifest["kind"] == "UserClassifier":
        model = UserClassifier(parts["estimator_"], Task.from_json(manifest["task"]), inputs=manifest["inputs"],
                               history=manifest["history"])
        model.estimator_, model.inputs_, model.history_ = parts["estimator_"], manifest["inputs"], manifest["history"]
        model.classes_ = np.asarray(model.task.state_order, dtype=object)
        model.columns_ = np.asarray(manifest["columns"], dtype=np.int64)
        model.n_features_in_ = manifest["n_features_in"]
        if "analytic_" in parts:
            model.analytic_ = parts["analytic_"]
        return model
    if manifest["kind"] == "AnalyticClassifier":   # its saved state read once, as the lean server reads it
        saved = AnalyticAnswers(manifest)
        model = AnalyticClassifier(saved.task, **manifest["params"])
        model.classes_, model.prior_, model.n_features_in_ = saved.classes_, saved.prior_, saved.n_features_in_
        return model
    if manifest["kind"] == "TaredClassifier":
        task = None if manifest["task"] is None else Task.from_json(manifest["task"])
        model = TaredClassifier(task=task, **manifest["params"])
        model.classifier_ = parts["classifier_"]
        model.classes_, model.n_features_in_ = model.classifier_.classes_, model.classifier_.n_features_in_
        return model
    if manifest["kind"] == "HybridClassifier":
        model = HybridClassifier(parts["learned_"], parts["analytic_"], mode=manifest["mode"])
        model.analytic_, model.learned_ = parts["analytic_"], parts["learned_"]
        model.classes_ = model.analytic_.classes_
        if manifest["mode"] == "soft":
            model.epsilon = model.epsilon_ = manifest["epsilon"]
        return model
    if manifest["kind"] == "ParticleFilter":
        task = Task.from_json(manifest["task"])
        model = ParticleFilter(task, **manifest["params"])
        model.analytic_ = parts["analytic_"]
        model.classes_ = np.asarray(task.state_order, dtype=object)
        for name in ("transitions_", "initial_"):
            setattr(model, name, np.load(path / f"{name}.npy", allow_pickle=False))
        model.likelihood_ = WrenchLikelihood(task)
        model.likelihood_.log_median_ = manifest["likelihood"]["log_median"]
        model.likelihood_.log_spread_ = manifest["likelihood"]["log_spread"]
        model._geometry(task)
        return model
    if manifest["kind"] == "HistoryFilter":
        model = HistoryFilter(parts["classifier_"], mode=manifest["mode"], task=manifest["task"],
                              smoothing=manifest["smoothing"], floor=manifest["floor"],
                              emission=manifest.get("emission", "candidates"),
                              classifier_history=manifest.get("classifier_history", False),
                              configuration=manifest.get("configuration", False),
                              occam=manifest.get("occam", 1.0))
        model.classifier_ = parts["classifier_"]
        model.likelihood_ = None
        if "likelihood" in manifest:
            c = model.classifier_
            model.likelihood_ = WrenchLikelihood(c.task, contact=c.contact, block=c.block,
                                                 configuration=bool(model.configuration), occam=float(model.occam))
            model.likelihood_.log_median_ = manifest["likelihood"]["log_median"]
            model.likelihood_.log_spread_ = manifest["likelihood"]["log_spread"]
        model.classes_ = np.array(manifest["classes"], dtype=object)
        for name in ("transitions_", "initial_", "adjacency_"):
            setattr(model, name, np.load(path / f"{name}.npy", allow_pickle=False))
        return model
    raise UnsafeModelFile(f"{path}: unknown model kind {manifest['kind']!r}")
