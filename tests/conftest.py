"""Shared fixtures: the built-in tasks, loaded once per session; the ``requires`` mark."""

from __future__ import annotations

import copy
import tomllib
from importlib import resources
from importlib.util import find_spec

from pathlib import Path

import pytest

from contactbench import Task
from contactbench.extras import missing_extra


def pytest_collection_modifyitems(items):
    """``@pytest.mark.requires("torch", ...)``: skipped, with the extra that brings it, where one
    of the optional modules is not installed (pybullet past Python 3.11, torch left out)."""
    for item in items:
        for mark in item.iter_markers("requires"):
            missing = [m for m in mark.args if find_spec(m) is None]
            if missing:
                item.add_marker(pytest.mark.skip(reason=str(missing_extra(missing[0]))))


@pytest.fixture(scope="session")
def learned_extra() -> None:
    """For a fixture that trains the learned methods: its tests are skipped where torch (the
    extra [learned]) is not installed."""
    if find_spec("torch") is None:
        pytest.skip(str(missing_extra("torch")))


@pytest.fixture(scope="session")
def paper() -> Task:
    return Task.paper()


@pytest.fixture(scope="session")
def chamfered() -> Task:
    return Task.builtin("chamfered")


@pytest.fixture
def paper_dict() -> dict:
    """A fresh, mutable copy of the paper's task file as parsed TOML."""
    text = resources.files("contactbench").joinpath("tasks/paper.toml").read_text("utf-8")
    return copy.deepcopy(tomllib.loads(text))


@pytest.fixture(scope="session")
def tiny_dataset(tmp_path_factory):
    """A small generated dataset of the paper's task (20 episodes, fixed seed)."""
    from contactbench.datasets import generate

    return generate(tmp_path_factory.mktemp("tiny") / "ds", 20, seed=5, progress=False)


@pytest.fixture(scope="session")
def trained(tiny_dataset, tmp_path_factory):
    """A model folder of the analytic method trained on the tiny dataset (contactbench train)."""
    from contactbench.cli.main import main

    out = tmp_path_factory.mktemp("model") / "analytic"
    assert main(["train", "--data", str(tiny_dataset.path), "--method", "analytic", "--out", str(out)]) == 0
    return out


@pytest.fixture(scope="session")
def tiny_splits(tiny_dataset):
    """``{split: (X, y, episode)}`` of the tiny dataset, catalogue states only."""
    out = {}
    task = tiny_dataset.task
    for split in ("train", "val", "test"):
        f = tiny_dataset.rows(split)
        f = f[f["state"].isin(task.state_order)]
        out[split] = (f[["x", "y", "phi", "fx", "fy", "tau"]].to_numpy(), f["state"].to_numpy(object),
                      f["episode"].to_numpy())
    return out


@pytest.fixture
def drawn(monkeypatch) -> list:
    """The matplotlib figures the code under test saves, in order (each still written as a PNG),
    so that a test can read what a figure shows rather than how big its file is."""
    import sys

    import contactbench.analytic.plotting  # noqa: F401  (the figure modules that bind save_figure by name)
    import contactbench.datasets.plotting  # noqa: F401
    import contactbench.plotting

    figures, save = [], contactbench.plotting.save_figure

    def keep(fig, out, **kwargs):
        figures.append(fig)
        return save(fig, out, **kwargs)

    for name, module in list(sys.modules.items()):
        if name.startswith("contactbench") and getattr(module, "save_figure", None) is save:
            monkeypatch.setattr(module, "save_figure", keep)
    return figures


CANONICAL = Path(__file__).resolve().parents[1] / "benchmarks" / "results" / "study"   # the canonical study's output
# the tests of the committed results wait for them: the canonical study (benchmarks/study.toml) runs for
# hours, and its output is committed whole once it has finished, never half
needs_canonical = pytest.mark.skipif(not (CANONICAL / "study.json").exists(),
                                     reason="the canonical study's results (benchmarks/results/study/) are not "
                                            "committed yet: its run has not finished")
