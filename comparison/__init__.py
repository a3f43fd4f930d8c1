"""The comparison layer (docs/architecture.md §7): the methods by name, the comparison, its metrics,
report and MLflow tracking, and the demo. It stands above the classifiers and datasets and
below the command line: nothing in ``analytic``, ``learned`` or ``datasets`` imports it.
"""
