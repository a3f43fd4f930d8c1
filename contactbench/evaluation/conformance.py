"""Does a method fit the framework? The contract every method of a comparison keeps, checked on a
small dataset (``contactbench check-method SPEC``): each check passes or fails, and a failure says
what to change.

scikit-learn's ``check_estimator`` cannot judge these classifiers (it feeds random inputs of other
widths and labels outside any catalogue); these checks ask what the comparison, the study, the
model files and the streams rely on, on the task's own rows:

1. ``fit`` returns the estimator itself;
2. ``classes_`` is the task's catalogue, in its order;
3. ``predict_proba`` is ``(n, S)``, finite, non-negative, each row summing to 1;
4. ``predict`` gives catalogue states, the most probable of ``predict_proba``'s;
5. the same ``random_state`` (the training seed) gives the same answer;
6. a history method is causal: its answer at a row does not change when later rows of the
   episode change;
7. a row with NaN, and rows of the wrong number of columns, are refused with an error, not
   answered;
8. it clones (``sklearn.base.clone``) and the clone fits to the same answer;
9. it round-trips through the model file (``save_model``/``load_model``: the same answer);
10. its stream (one sample at a time, as ``execute`` and ``stream`` use it) gives the batch's
    numbers.
"""

from __future__ import annotations

import tempfile
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from sklearn.base import clone

from contactbench.evaluation.scoring import ScoredRows, fit_kwargs, scored_rows
from contactbench.evaluation.methods import Method, Settings, method
from contactbench.learned.persistence import load_model, save_model
from contactbench.learned.streaming import stream
from contactbench.task import Task

__all__ = ["Check", "check_method", "CHECK_SETTINGS"]

# small sizes: the checks ask whether the contract holds, not how well the method does
CHECK_SETTINGS = Settings(svm_max_train=600, hgb_max_iter=20, mlp_hidden=(16,), mlp_epochs=4, gru_window=4,
                          gru_hidden=8, gru_epochs=2, particles=100)


@dataclass
class Check:
    """One check's outcome: its name, whether it passed, and what to change when it did not."""

    name: str
    passed: bool
    advice: str = ""

    def line(self) -> str:
        return f"{'PASS' if self.passed else 'FAIL'}  {self.name}" + ("" if self.passed else f": {self.advice}")


def _fit(m: Method, task: Task, settings: Settings, train: ScoredRows, val: ScoredRows):
    model = m.build(task, settings)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", category=UserWarning)
        returned = model.fit(train.X, train.y, **fit_kwargs(m, train, val))
    return model, returned


def _proba(model, m: Method, X: np.ndarray, episode: np.ndarray) -> np.ndarray:
    return np.asarray(model.predict_proba(X, **({"episode": episode} if m.history else {})), dtype=float)


def _refuses(call: Callable[[], object]) -> bool:
    try:
        call()
    except Exception:
        return True
    return False


def check_method(spec: str, train: ScoredRows, val: ScoredRows, test: ScoredRows, task: Task,
                 settings: Settings = CHECK_SETTINGS, trusted: tuple[str, ...] = ()) -> list[Check]:
    """Run the framework's contract (the module docstring) on method ``spec``.

    Parameters
    ----------
    spec : str
        A built-in method's name, a user's classifier's import path (``package.module:Name``),
        a published name, or either behind ``hybrid:``.
    train, val, test : ScoredRows
        The rows to fit on, validate on (early stopping) and answer.
    task : Task
        Their task.
    settings : Settings
        The sizes the method is built with.
    trusted : tuple of str
        Modules whose types its model file may hold (a user's own package).

    Returns
    -------
    list of Check
        In the order of the module docstring; a check that cannot run after an earlier failure
        fails with the reason.
    """
    checks: list[Check] = []
    m = method(spec)
    first = test.episode == test.episode[0]
    X, e = test.X, test.episode
    try:
        model, returned = _fit(m, task, settings, train, val)
    except Exception as exc:
        return [Check("fit", False, f"fit raised {type(exc).__name__}: {exc}")]
    checks.append(Check("fit returns self", returned is model,
                        "end fit with `return self` (scikit-learn's contract: pipelines and clone rely on it)"))
    classes = tuple(str(c) for c in getattr(model, "classes_", ()))
    checks.append(Check("classes_ is the catalogue", classes == task.state_order,
                        "set classes_ to the task's catalogue, in its order (task.state_order); a plain scikit-learn "
                        "classifier is wrapped so by the framework: give it by its import path"))
    try:
        p = _proba(model, m, X, e)
    except Exception as exc:
        return checks + [Check("predict_proba", False, f"predict_proba raised {type(exc).__name__}: {exc}")]
    ok = p.shape == (len(X), len(task.state_order)) and np.isfinite(p).all() and (p >= 0).all() \
        and np.allclose(p.sum(axis=1), 1.0, atol=1e-6)
    checks.append(Check("predict_proba rows sum to 1 over the catalogue", bool(ok),
                        f"return an (n, {len(task.state_order)}) array of probabilities in classes_ order, each row "
                        f"summing to 1 (got shape {p.shape})"))
    pred = np.asarray(model.predict(X, **({"episode": e} if m.history else {})), dtype=object)
    top = np.asarray(task.state_order, dtype=object)[np.argmax(p, axis=1)] if ok else None
    checks.append(Check("predict gives catalogue states, the most probable", bool(
        set(pred) <= set(task.state_order) and top is not None and np.mean(pred == top) > 0.999),
        "predict should return the state of the largest predict_proba entry, a catalogue state"))
    again, _ = _fit(m, task, settings, train, val)
    checks.append(Check("the same random_state gives the same answer", np.allclose(_proba(again, m, X, e), p),
                        "draw every random number from random_state (the training seed), e.g. "
                        "np.random.default_rng(self.random_state), torch.manual_seed(...)"))
    if m.history:
        Xe = X[first]
        t = len(Xe) // 2
        changed = np.concatenate([Xe[:t + 1], Xe[t + 1:][::-1] + 0.01])
        zero = np.zeros(len(Xe), dtype=np.int64)
        causal = np.allclose(_proba(model, m, changed, zero)[:t + 1], _proba(model, m, Xe, zero)[:t + 1])
        checks.append(Check("causal: later rows do not change an answer", bool(causal),
                            "an answer at a row may use that row and the earlier rows of its episode only"))
    bad = X[:5].copy()
    bad[2, 3] = np.nan
    checks.append(Check("refuses a NaN row", _refuses(lambda: _proba(model, m, bad, e[:5])),
                        "raise ValueError on non-finite input (sklearn.utils.check_array does) instead of answering"))
    checks.append(Check("refuses the wrong number of columns", _refuses(lambda: _proba(model, m, X[:5, :4], e[:5])),
                        "check that X has the six sensed columns (x, y, phi, fx, fy, tau) and raise ValueError"))
    try:
        copy, _ = clone(model), None
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", category=UserWarning)
            copy.fit(train.X, train.y, **fit_kwargs(m, train, val))
        cloned = np.allclose(_proba(copy, m, X, e), p)
        advice = "a clone fitted on the same rows answers differently: keep every setting in __init__'s parameters"
    except Exception as exc:
        cloned, advice = False, (f"sklearn.base.clone failed ({type(exc).__name__}: {exc}): store __init__'s "
                                 "arguments unchanged as attributes of the same names")
    checks.append(Check("clones (sklearn.base.clone)", cloned, advice))
    with tempfile.TemporaryDirectory() as tmp:
        try:
            loaded = load_model(save_model(model, Path(tmp) / "model"), trusted)
            saved = np.allclose(_proba(loaded, m, X, e), p)
            advice = "the model read back answers differently: keep every learned attribute (trailing _) in it"
        except Exception as exc:
            saved, advice = False, (f"{type(exc).__name__}: {exc}" + ("" if trusted else
                                    " (a user's package: name it as trusted, --trust PACKAGE)"))
    checks.append(Check("round-trips through the model file", saved, advice))
    try:
        s = stream(model)
        online = np.array([s.update(x)[1] for x in X[first]])
        streamed = np.allclose(online, _proba(model, m, X[first], e[first]), rtol=1e-5, atol=1e-6)
        advice = "its stream answers differently from predict_proba over the episode: fix stream() or drop it"
    except Exception as exc:
        streamed, advice = False, f"stream(model).update(x) raised {type(exc).__name__}: {exc}"
    checks.append(Check("its stream gives the batch's numbers", streamed, advice))
    return checks


def check_dataset(path: str | Path, task: Task) -> tuple[ScoredRows, ScoredRows, ScoredRows]:
    """The train, val and test rows of a dataset folder, as the comparison scores them."""
    from contactbench.datasets import load

    ds = load(path)
    return tuple(scored_rows(ds.rows(split), task) for split in ("train", "val", "test"))
