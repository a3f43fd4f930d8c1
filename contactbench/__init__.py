"""contactbench: analytical versus learned contact-state classification in planar assembly.

The foundation: the task model (:class:`Task`), its contact-state catalogue and G-Nom
(:mod:`contactbench.catalogue`), and the command line. Subpackages:
``contactbench.analytic`` (configuration and force domains), ``contactbench.learned``
(learned classifiers) and ``contactbench.datasets`` (the simulated cell and datasets).
"""

from contactbench.errors import ContactBenchError, TaskError
from contactbench.task import BasicContact, Body, Bounds, Task, Workspace

__version__ = "0.1.0"

__all__ = ["Task", "Body", "BasicContact", "Bounds", "Workspace", "ContactBenchError", "TaskError",
           "__version__"]
