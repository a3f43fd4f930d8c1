"""Name resolution with close-match suggestions (tasks, states, contacts, later methods)."""

from __future__ import annotations

import difflib
from collections.abc import Iterable

from contactbench.errors import ContactBenchError

__all__ = ["resolve", "unknown", "suggestion"]


def suggestion(name: str, known: Iterable[str]) -> str:
    """The suggestion for a misspelt name.

    Parameters
    ----------
    name : str
        The name given.
    known : iterable of str
        The names that exist.

    Returns
    -------
    str
        ``"; did you mean 'x'?"`` for the closest known name, or ``""`` when none is close.

    Examples
    --------
    >>> suggestion("svn", ["svm", "mlp"])
    "; did you mean 'svm'?"
    """
    close = difflib.get_close_matches(name, list(known), n=1)
    return f"; did you mean {close[0]!r}?" if close else ""


def unknown(name: str, known: Iterable[str], kind: str) -> ContactBenchError:
    """The error for an unknown name: the close match and the known names.

    Parameters
    ----------
    name : str
        The name given.
    known : iterable of str
        The names that exist.
    kind : str
        What is named ("state", "method", ...), for the message.

    Returns
    -------
    ContactBenchError
        To be raised by the caller.

    Examples
    --------
    >>> str(unknown("foo", ["svm", "mlp"], "method"))
    "unknown method 'foo'. Known: svm, mlp."
    """
    known = list(known)
    return ContactBenchError(
        f"unknown {kind} {name!r}{suggestion(name, known) or '.'} Known: {', '.join(known)}."
    )


def resolve(name: str, known: Iterable[str], kind: str) -> str:
    """A name checked against the known ones.

    Parameters
    ----------
    name : str
        The name given.
    known : iterable of str
        The names that exist.
    kind : str
        What is named, for the message.

    Returns
    -------
    str
        ``name``, when it is one of ``known``.

    Raises
    ------
    ContactBenchError
        :func:`unknown`'s error otherwise.

    Examples
    --------
    >>> resolve("E1", ["E0", "E1"], "state")
    'E1'
    >>> resolve("svn", ["svm", "mlp"], "method")
    Traceback (most recent call last):
    ...
    contactbench.errors.ContactBenchError: unknown method 'svn'; did you mean 'svm'? Known: svm, mlp.
    """
    known = list(known)
    if name in known:
        return name
    raise unknown(name, known, kind)
