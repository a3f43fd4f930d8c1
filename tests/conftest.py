"""Shared fixtures: the built-in tasks, loaded once per session."""

from __future__ import annotations

import copy
import tomllib
from importlib import resources

import pytest

from contactbench import Task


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
