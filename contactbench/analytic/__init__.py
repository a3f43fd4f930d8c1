"""Analytic contact-state classification: configuration domains DC and force domains DG.

``AnalyticClassifier`` (the paper's classifier with the scikit-learn estimator contract),
built on ``ConfigurationDomains`` (:mod:`.domains`) and ``ForceDomains`` (:mod:`.forces`),
whose fast exact test is :func:`in_cone_plus_box` (:mod:`.cones`).
"""

from contactbench.analytic.classifier import OUTSIDE, AnalyticClassifier
from contactbench.analytic.cones import in_cone_plus_box
from contactbench.analytic.domains import ConfigurationDomains
from contactbench.analytic.forces import ForceDomains

__all__ = ["AnalyticClassifier", "ConfigurationDomains", "ForceDomains", "in_cone_plus_box", "OUTSIDE"]
