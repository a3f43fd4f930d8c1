"""The one exception family of contactbench."""

from __future__ import annotations

__all__ = ["ContactBenchError", "TaskError"]


class ContactBenchError(ValueError):
    """Any error that contactbench raises about its input.

    A ``ValueError`` so that callers that guard against bad values catch it too.

    Examples
    --------
    >>> from contactbench import Task
    >>> try:
    ...     Task.load("no-such-task")
    ... except ValueError as exc:
    ...     print(isinstance(exc, ContactBenchError))
    True
    """


class TaskError(ContactBenchError):
    """A task file that cannot be accepted.

    The message names the file, the field (as a dotted path, ``block.vertices[2].at``),
    what was expected and what was found.

    Examples
    --------
    >>> str(TaskError("my.toml", "block.vertices[2]", "expected a number, got 'x'"))
    "task my.toml: block.vertices[2]: expected a number, got 'x'"
    """

    def __init__(self, source: str, field: str, reason: str):
        self.source = source
        self.field = field
        self.reason = reason
        super().__init__(f"task {source}: {field}: {reason}")
