"""Learned contact-state classifiers (docs/architecture.md §7): the SVM, gradient-boosted trees, an MLP,
a GRU sequence model, and hybrids gated by the analytic candidates.

All follow scikit-learn's estimator contract; with ``task=`` their ``classes_`` is the
task's catalogue. Every method reads the six sensed columns and shares one feature transform
(:class:`SensedFeatures`). torch is imported only by the neural models.
"""

from importlib import import_module

__all__ = ["SensedFeatures", "SVMClassifier", "HGBClassifier", "MLPClassifier", "SequenceClassifier",
           "HybridClassifier", "UserClassifier", "save_model", "load_model"]

_WHERE = {"SensedFeatures": "features", "SVMClassifier": "tabular", "HGBClassifier": "tabular",
          "MLPClassifier": "mlp", "SequenceClassifier": "sequence", "HybridClassifier": "hybrid",
          "UserClassifier": "user",
          "save_model": "persistence", "load_model": "persistence"}


def __getattr__(name: str):
    if name in _WHERE:
        return getattr(import_module(f"contactbench.learned.{_WHERE[name]}"), name)
    raise AttributeError(f"module 'contactbench.learned' has no attribute {name!r}")
