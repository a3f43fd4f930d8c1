"""The ``contactbench`` command line, above everything (docs/architecture.md §1): one module per command
group. Command modules import the library inside their ``run`` functions so that
``contactbench --help`` answers without loading scikit-learn, torch or mlflow (the CLI is the
top layer, so these late imports cannot hide an upward arrow)."""
