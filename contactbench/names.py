"""Name resolution with close-match suggestions (tasks, states, contacts, later methods)."""

from __future__ import annotations

import difflib
from collections.abc import Iterable

from contactbench.errors import ContactBenchError

__all__ = ["resolve", "unknown", "suggestion"]


def suggestion(name: str, known: Iterable[str]) -> str:
    """``"; did you mean 'x'?"`` for the closest known name, or ``""``."""
    close = difflib.get_close_matches(name, list(known), n=1)
    return f"; did you mean {close[0]!r}?" if close else ""


def unknown(name: str, known: Iterable[str], kind: str) -> ContactBenchError:
    """The error for an unknown ``kind`` name: the close match and the known names."""
    known = list(known)
    return ContactBenchError(
        f"unknown {kind} {name!r}{suggestion(name, known)} Known: {', '.join(known)}"
    )


def resolve(name: str, known: Iterable[str], kind: str) -> str:
    """``name`` if it is one of ``known``, else :func:`unknown`'s error."""
    known = list(known)
    if name in known:
        return name
    raise unknown(name, known, kind)
