"""A small progress bar on standard error (no dependency): ``with Progress(n, "episodes") as p: p.update()``.

On a terminal it redraws one line; elsewhere (CI logs, pipes) it prints a line at every
tenth of the work, so logs stay short.
"""

from __future__ import annotations

import sys
import time

__all__ = ["Progress"]


class Progress:
    """A progress bar over ``total`` units of work, drawn on ``stream`` (standard error).

    Parameters
    ----------
    total : int
        The units of work.
    unit : str
        Their name, for the line ("episodes").
    enabled : bool
        False draws nothing (the count is still kept).
    stream : file-like, optional
        Where to draw (default: ``sys.stderr``).
    initial : int
        Units already done (a resumed run).

    Examples
    --------
    >>> import io
    >>> out = io.StringIO()
    >>> with Progress(2, "episodes", stream=out) as p:
    ...     p.update(); p.update()
    >>> " ".join(out.getvalue().splitlines()[-1].split()[:3])
    '[##############################] 2/2 episodes'
    """

    def __init__(self, total: int, unit: str, *, enabled: bool = True, stream=None, initial: int = 0):
        self.total, self.unit, self.enabled = int(total), unit, enabled
        self.stream = stream or sys.stderr
        self.done = int(initial)
        self.start = time.perf_counter()
        self._last_tenth = -1
        self._tty = hasattr(self.stream, "isatty") and self.stream.isatty()

    def update(self, n: int = 1) -> None:
        """Count ``n`` more units done (and redraw when due)."""
        self.done += n
        if not self.enabled:
            return
        tenth = int(10 * self.done / max(self.total, 1))
        if self._tty or tenth != self._last_tenth or self.done == self.total:
            self._last_tenth = tenth
            self._draw()

    def _draw(self) -> None:
        elapsed = time.perf_counter() - self.start
        frac = self.done / max(self.total, 1)
        bar = "#" * int(30 * frac) + "-" * (30 - int(30 * frac))
        line = f"[{bar}] {self.done}/{self.total} {self.unit} {elapsed:6.1f} s"
        self.stream.write(("\r" + line) if self._tty else (line + "\n"))
        self.stream.flush()

    def __enter__(self) -> "Progress":
        return self

    def __exit__(self, *exc) -> None:
        if self.enabled and self._tty:
            self.stream.write("\n")
            self.stream.flush()
