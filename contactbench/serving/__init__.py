"""A trained model outside a comparison (docs/architecture.md §9): training a model folder and
classifying robot logs (``classify``), live streams (``stream``) and the MLflow pyfunc model
(``pyfunc``)."""
