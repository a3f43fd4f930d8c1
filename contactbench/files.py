"""Writing files safely: whole or not at all, with the permissions the umask gives.

Every file contactbench writes (dataset shards and metadata, the catalogue cache, results)
goes through :func:`atomic_write`: the content is written to a temporary file in the target's
folder and renamed over the target, so a reader never sees half a file and an interrupted
write leaves the old file (or none). The temporary file is created private (``0600``) by
:func:`tempfile.mkstemp`; it is given the mode an ordinary ``open`` would (``0666`` less the
umask) before the rename, so a colleague can read a shared dataset.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
import tomllib
from collections.abc import Callable
from pathlib import Path

import numpy as np

from contactbench.errors import ContactBenchError

__all__ = ["atomic_write", "write_text_atomic", "write_json", "file_sha256", "default_mode", "read_toml",
           "recorded_path", "resolve_recorded"]


def recorded_path(path: str | Path, folder: str | Path) -> str:
    """``path`` as a file kept in ``folder`` records it.

    Relative to that folder, with ``/`` separators, so a result stays right on another machine,
    in another clone, or copied with its folder (a path on another drive, where no relative path
    exists, stays absolute).

    Parameters
    ----------
    path : str or Path
        The file recorded.
    folder : str or Path
        The folder of the file that records it.

    Returns
    -------
    str

    Examples
    --------
    >>> recorded_path("/data/results/plan.json", "/data/results/test-move")
    '../plan.json'
    """
    try:
        return Path(os.path.relpath(Path(path).resolve(), Path(folder).resolve())).as_posix()
    except ValueError:   # pragma: no cover - Windows: another drive
        return Path(path).resolve().as_posix()


def resolve_recorded(path: str | Path, folder: str | Path) -> Path:
    """The inverse of :func:`recorded_path`: a recorded path read back by a file in ``folder``.

    Parameters
    ----------
    path : str or Path
        As recorded (relative to ``folder``; an absolute one, as older results recorded, is kept).
    folder : str or Path
        The folder of the file that recorded it.

    Returns
    -------
    Path

    Examples
    --------
    >>> resolve_recorded("../plan.json", "/data/results/test-move").as_posix()
    '/data/results/plan.json'
    """
    return (Path(folder) / path).resolve() if not Path(path).is_absolute() else Path(path)


def default_mode() -> int:
    """The mode ``open(path, "w")`` gives a new file under the current umask.

    Returns
    -------
    int
        ``0o666`` less the umask (``0o644`` under the usual ``022``).
    """
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


def atomic_write(path: str | Path, write: Callable[[str], None]) -> Path:
    """Make ``path`` by ``write(tmp)`` on a temporary file of the same folder, then a rename.

    Parameters
    ----------
    path : str or Path
        The file to make (its folder is created when missing).
    write : callable
        ``write(tmp)`` receives the temporary file's path and fills it (``pyarrow`` writers
        take a path).

    Returns
    -------
    Path
        ``path``. On any exception in ``write`` the temporary file is removed and ``path`` is
        left as it was.

    Examples
    --------
    >>> import tempfile
    >>> folder = Path(tempfile.mkdtemp())
    >>> atomic_write(folder / "a.txt", lambda tmp: Path(tmp).write_text("hi")).read_text()
    'hi'
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        write(tmp)
        os.chmod(tmp, default_mode())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def write_text_atomic(path: str | Path, text: str) -> Path:
    """:func:`atomic_write` of a UTF-8 text.

    Parameters
    ----------
    path : str or Path
        The file to make.
    text : str
        Its whole content.

    Returns
    -------
    Path
        ``path``.
    """
    return atomic_write(path, lambda tmp: Path(tmp).write_text(text, encoding="utf-8"))


def write_json(path: str | Path, obj) -> Path:
    """Write ``obj`` as the JSON of a contactbench result, manifest or record: atomically
    (:func:`atomic_write`), indented by one space, ending in a newline.

    The one writer of every JSON file the package and its benchmarks make, so that they read
    alike and diff cleanly:

    * keys keep the order the producer built them in (a study's methods in the order the
      configuration lists them, which its reports follow); the order is deterministic, so a
      re-made result differs from the committed one only where a value does;
    * a :class:`~pathlib.Path` value is recorded relative to the file's folder
      (:func:`recorded_path`), so no result holds an absolute path of the machine that made it;
    * numpy scalars and arrays become plain numbers and lists;
    * NaN and infinities are written as ``NaN`` and ``Infinity``, which Python's :mod:`json`
      and pandas read back (an undefined metric stays a number, not ``null``).

    Parameters
    ----------
    path : str or Path
        The file to make.
    obj : object
        Dicts, lists, strings, numbers, booleans, ``None``, paths and numpy values.

    Returns
    -------
    Path
        ``path``.

    Examples
    --------
    >>> import tempfile
    >>> folder = Path(tempfile.mkdtemp())
    >>> f = write_json(folder / "r.json", {"b": np.float64(0.5), "plan": folder / "plans" / "p.json"})
    >>> print(f.read_text(), end="")
    {
     "b": 0.5,
     "plan": "plans/p.json"
    }
    """
    path = Path(path)

    def plain(value):
        if isinstance(value, Path):
            return recorded_path(value, path.parent)
        if isinstance(value, (np.generic, np.ndarray)):
            return value.tolist()
        raise TypeError(f"{type(value).__name__} is not JSON: {value!r}")

    return write_text_atomic(path, json.dumps(obj, indent=1, default=plain) + "\n")


def file_sha256(path: str | Path) -> str:
    """SHA-256 of a file's bytes.

    Parameters
    ----------
    path : str or Path
        A readable file.

    Returns
    -------
    str
        The digest, 64 hexadecimal digits.
    """
    with open(path, "rb") as f:
        return hashlib.file_digest(f, "sha256").hexdigest()


def read_toml(path: str | Path, what: str) -> dict:
    """A TOML file's data, or a :class:`~contactbench.errors.ContactBenchError` naming it.

    Parameters
    ----------
    path : str or Path
        The file.
    what : str
        What the file is, for the message ("settings", "study configuration").

    Returns
    -------
    dict
    """
    try:
        return tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except OSError as exc:
        raise ContactBenchError(f"{what} {path}: cannot be read: {exc.strerror or exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ContactBenchError(f"{what} {path}: not valid TOML: {exc}") from None

