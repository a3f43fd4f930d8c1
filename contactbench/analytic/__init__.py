"""Analytic contact-state classification: configuration domains DC and force domains DG.

``AnalyticClassifier`` (the paper's classifier with the scikit-learn estimator contract),
built on ``ConfigurationDomains`` (:mod:`.domains`) and ``ForceDomains`` (:mod:`.forces`),
whose fast exact test is :func:`in_cone_plus_box` (:mod:`.cones`).

The names below are read from their modules when first asked for, so that importing a
submodule does not import the estimator and scikit-learn with it: a saved analytic model is
served through :mod:`.model` alone (``contactbench classify`` of a short log starts in about a
second).
"""

from importlib import import_module

__all__ = ["AnalyticClassifier", "ConfigurationDomains", "ForceDomains", "in_cone_plus_box", "OUTSIDE"]

_WHERE = {"AnalyticClassifier": "classifier", "ConfigurationDomains": "domains", "ForceDomains": "forces",
          "in_cone_plus_box": "cones", "OUTSIDE": "model"}


def __getattr__(name: str):
    if name in _WHERE:
        return getattr(import_module(f"contactbench.analytic.{_WHERE[name]}"), name)
    raise AttributeError(f"module 'contactbench.analytic' has no attribute {name!r}")
