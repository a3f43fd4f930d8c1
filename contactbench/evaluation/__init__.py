"""The evaluation of methods (docs/architecture.md §7): the methods by name, the comparison, its
metrics and paired statistics, typed results, the report, MLflow tracking and the demo. It stands
above the classifiers and datasets; the study, execution and serving build on it."""
