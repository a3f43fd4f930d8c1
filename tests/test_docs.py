"""The documentation of the foundation and of the analytic layer: every example runs, every
public class has one, every public function says what its parameters and result mean."""

from __future__ import annotations

import doctest
import importlib
import inspect
import pkgutil

import pytest

import contactbench
import contactbench.analytic
import contactbench.catalogue

# the foundation's modules and the analytic layer's (the other layers are packages of their own)
_LAYERED = {"analytic", "catalogue", "cli", "datasets", "learned", "evaluation", "study", "execution", "serving"}
MODULES = sorted(
    [f"contactbench.{m.name}" for m in pkgutil.iter_modules(contactbench.__path__) if m.name not in _LAYERED]
    + [f"contactbench.catalogue.{m.name}" for m in pkgutil.iter_modules(contactbench.catalogue.__path__)]
    + [f"contactbench.analytic.{m.name}" for m in pkgutil.iter_modules(contactbench.analytic.__path__)])


def _public(module):
    for name in getattr(module, "__all__", ()):
        obj = getattr(module, name)
        if (inspect.isclass(obj) or inspect.isfunction(obj)) and obj.__module__ == module.__name__:
            yield name, obj


@pytest.mark.parametrize("name", MODULES)
def test_examples_run(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE, verbose=False)
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples of {name} fail"


@pytest.mark.parametrize("name", MODULES)
def test_public_classes_have_examples_and_functions_numpydoc(name):
    module = importlib.import_module(name)
    missing = []
    for attr, obj in _public(module):
        doc = inspect.getdoc(obj) or ""
        if inspect.isclass(obj) and "Examples\n--------" not in doc:
            missing.append(f"{attr}: no Examples")
        if inspect.isfunction(obj):
            params = [p for p in inspect.signature(obj).parameters if p not in ("self", "cls")]
            if params and "Parameters\n----------" not in doc:
                missing.append(f"{attr}: no Parameters")
            returns = inspect.signature(obj).return_annotation
            if returns not in (None, "None", inspect.Signature.empty) and "Returns\n-------" not in doc:
                missing.append(f"{attr}: no Returns")
    assert missing == [], missing


def test_the_examples_are_counted():
    """A module whose examples stopped being collected would pass the test above silently."""
    attempted = sum(doctest.testmod(importlib.import_module(n), verbose=False, report=False).attempted
                    for n in MODULES)
    assert attempted >= 40
