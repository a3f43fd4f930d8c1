"""Library values that the command line reads only when argparse needs them.

The parser's choices and help texts come from the library (one source of truth: the mode
tuples, the methods, the defaults), but importing the library loads scikit-learn and more,
and ``contactbench --help`` should answer at once. ``library("module", "NAME")`` names a
value; :class:`Choices` and :class:`Help` read it on first use (a subcommand's own
``--help``, or parsing its arguments).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from importlib import import_module
from typing import Any

__all__ = ["library", "Choices", "Help"]


def library(module: str, name: str) -> Callable[[], Any]:
    """A function giving ``contactbench.<module>.<name>`` (imported when called)."""
    return lambda: getattr(import_module(f"contactbench.{module}"), name)


class Choices(Sequence):
    """argparse ``choices`` read from the library on first use."""

    def __init__(self, get: Callable[[], Sequence[str]]):
        self._get = get

    def _values(self) -> tuple[str, ...]:
        return tuple(self._get())

    def __getitem__(self, i):
        return self._values()[i]

    def __len__(self) -> int:
        return len(self._values())

    def __contains__(self, value: object) -> bool:
        return value in self._values()


class Help(str):
    """An argparse ``help`` text made from library values when argparse formats it."""

    def __new__(cls, make: Callable[[], str]):
        obj = super().__new__(cls, "(from the library)")
        obj._make = make
        return obj

    def __mod__(self, params):   # argparse expands help as `help % params`
        return self._make() % params
