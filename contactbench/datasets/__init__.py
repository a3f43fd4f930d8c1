"""The simulated planar cell (PyBullet) and contact-episode datasets (docs/architecture.md §6).

``generate(out, episodes, seed)`` simulates and labels episodes into a Parquet dataset;
``load(path)`` opens one. Modules: ``deviations`` (one episode's draw of the uncertainty
model), ``cell`` (the PyBullet world and its damping controller), ``labels`` (contact
states from geometry), ``episodes`` (operator scripts, sampling), ``store`` (files and
``content_hash``), ``generate`` (parallel, resumable generation).
"""

from contactbench.datasets.generate import DEFAULT_RATE, EPISODES_PER_SHARD, generate
from contactbench.datasets.store import SENSED, SPLITS, Dataset, DatasetError, load

__all__ = ["generate", "load", "Dataset", "DatasetError", "SENSED", "SPLITS", "DEFAULT_RATE", "EPISODES_PER_SHARD"]
