"""The one rule of every output contactbench writes: never destroy what a user has.

Every command that writes a file or a folder the user names (``--out``, ``--results``,
``--plot``, a default such as ``./comparison`` or ``LOG.states.csv``) claims it here first,
before any work starts, and records what it wrote when it is done. The rule:

1. An output that is, holds or lies inside one of the command's inputs is refused.
2. A folder output is written only into a folder the command makes (absent, or empty) or one
   whose ledger names the same command. A folder that holds anything else (a user's folder, the
   working folder, a folder of another command) is refused, whatever the options.
3. An existing output is refused with one line naming it and ``--overwrite``. A resumable
   command (``generate``, ``study``, ``execute``) continues in its own folder instead: resuming
   adds what is missing and replaces nothing the user wrote.
4. With ``--overwrite``, only what the same command wrote earlier, unchanged since (the same
   size and SHA-256), is replaced or removed. A file the user edited since, or one contactbench
   never wrote, is refused by name; anything else in the folder is left as it is, byte for byte.
5. A staged folder output (``compare``, ``train``) is made in a hidden sibling folder and moved
   into place when complete, so a failed run leaves the old output, or no folder at all.

A folder that holds contactbench outputs keeps a **ledger**, ``.contactbench.json``: the command
whose folder output it is (``owner``; none for a folder where file outputs were only written
beside the user's files) and every file contactbench wrote there, with the command, its size and
its SHA-256. The ledger is how ``--overwrite`` knows what is its own to replace.

Examples
--------
>>> import tempfile
>>> folder = Path(tempfile.mkdtemp())
>>> (folder / "notes.txt").write_text("mine")
4
>>> try:
...     claim_folder(folder, "compare")
... except ContactBenchError as exc:
...     print(str(exc).replace(str(folder), "DIR"))
--out DIR: is a folder that contactbench did not make (it holds notes.txt); nothing in it is touched:
give a new or empty folder
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

from contactbench.errors import ContactBenchError
from contactbench.files import file_sha256, write_json

__all__ = ["LEDGER", "Ledger", "OutputFolder", "claim_folder", "claim_file", "record_file", "output_file", "write_files",
           "check_inputs", "OVERWRITE_HELP"]

LEDGER = ".contactbench.json"
FORMAT = 1
OVERWRITE_HELP = ("replace this command's own earlier output (only the files it wrote and nobody changed since; "
                  "nothing else in the folder is touched)")


@dataclass
class Ledger:
    """The ledger of one folder: its owner command and the files contactbench wrote there.

    ``files`` maps a path relative to the folder (``/`` separators) to ``{"command", "size",
    "sha256"}``.

    Examples
    --------
    >>> import tempfile
    >>> folder = Path(tempfile.mkdtemp())
    >>> _ = (folder / "report.md").write_text("# report")
    >>> ledger = Ledger(folder, "compare")
    >>> ledger.add("report.md", "compare")
    >>> ledger.write()
    >>> again = Ledger.read(folder)
    >>> again.owner, again.ours("report.md", "compare"), again.unchanged("report.md")
    ('compare', True, True)
    """

    folder: Path
    owner: str | None = None
    files: dict[str, dict] = field(default_factory=dict)

    @classmethod
    def read(cls, folder: str | Path) -> "Ledger | None":
        """The ledger kept in ``folder``, or None where there is none."""
        f = Path(folder) / LEDGER
        if not f.is_file():
            return None
        try:
            data = json.loads(f.read_text(encoding="utf-8"))
            return cls(Path(folder), data.get("owner"), dict(data.get("files", {})))
        except (OSError, ValueError, AttributeError):
            raise ContactBenchError(f"{f}: not a readable contactbench ledger; nothing in {folder} is replaced "
                                    "while it is damaged (move the folder away, or restore the file)") from None

    def write(self) -> None:
        write_json(self.folder / LEDGER, {"format": FORMAT, "owner": self.owner, "files": self.files})

    def ours(self, rel: str, command: str) -> bool:
        """Whether ``command`` wrote the file ``rel`` of this folder."""
        entry = self.files.get(rel)
        return entry is not None and entry.get("command") == command

    def unchanged(self, rel: str) -> bool:
        """Whether the file ``rel`` is still as contactbench wrote it (size and SHA-256)."""
        path, entry = self.folder / rel, self.files[rel]
        return (path.is_file() and path.stat().st_size == entry.get("size")
                and file_sha256(path) == entry.get("sha256"))

    def add(self, rel: str, command: str) -> None:
        path = self.folder / rel
        self.files[rel] = {"command": command, "size": path.stat().st_size, "sha256": file_sha256(path)}


def _umask() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return umask


def _named(option: str, path: Path) -> str:
    return f"{option} {path}" if option else str(path)


def check_inputs(out: str | Path, inputs: Iterable[tuple[str, str | Path | None]], *, option: str = "--out") -> None:
    """Refuse an output that is, holds or lies inside an input.

    Parameters
    ----------
    out : str or Path
        The output (file or folder) as the user named it.
    inputs : iterable of (str, path or None)
        The command's inputs, each with the option that named it (``("--data", "ds")``); a None,
        a URI (``models:/...``) or a path that does not exist is passed over (nothing is there to
        destroy).
    option : str
        The output's option, for the message.
    """
    o = Path(out).resolve()
    for name, given in inputs:
        if given is None or "://" in str(given) or str(given).startswith("models:/"):
            continue
        p = Path(given)
        if not p.exists():
            continue
        i = p.resolve()
        if o == i:
            why = f"is the input given as {name}"
        elif o.is_relative_to(i):
            why = f"lies inside the input given as {name} ({given})"
        elif i.is_relative_to(o):
            why = f"holds the input given as {name} ({given})"
        else:
            continue
        raise ContactBenchError(f"{_named(option, Path(out))}: {why}; an output never replaces an input: "
                                "choose another path")


def _listing(folder: Path, limit: int = 3) -> str:
    names = sorted(p.name + ("/" if p.is_dir() else "") for p in folder.iterdir() if p.name != LEDGER)
    more = f" and {len(names) - limit} more" if len(names) > limit else ""
    return ", ".join(names[:limit]) + more


def _refuse_changed(ledger: Ledger, command: str, option: str) -> None:
    for rel in sorted(r for r in ledger.files if ledger.ours(r, command)):
        if (ledger.folder / rel).exists() and not ledger.unchanged(rel):
            raise ContactBenchError(f"{ledger.folder / rel} was changed since `contactbench {command}` wrote it, so "
                                    f"it is not replaced, even with --overwrite: move it away first, or give "
                                    f"another {option}")


@dataclass
class OutputFolder:
    """A folder output claimed by :func:`claim_folder`; use it as a context manager.

    ``work`` is where the command writes: the folder itself, or for a staged output a hidden
    sibling folder moved into place when the ``with`` block ends without an error (and removed,
    with the claim, when it ends with one).

    Examples
    --------
    >>> import tempfile
    >>> out = Path(tempfile.mkdtemp()) / "model"
    >>> with claim_folder(out, "train", staged=True) as folder:
    ...     _ = (folder.work / "manifest.json").write_text("{}")
    >>> sorted(p.name for p in out.iterdir())
    ['.contactbench.json', 'manifest.json']
    """

    path: Path
    command: str
    staged: bool = False
    work: Path | None = None
    _made: bool = False

    def __enter__(self) -> "OutputFolder":
        if self.staged:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.work = Path(tempfile.mkdtemp(prefix=f".{self.path.name}.partial-", dir=self.path.parent))
            os.chmod(self.work, 0o777 & ~_umask())   # mkdtemp's 0700 would stay on the renamed folder
            return self
        self._made = not self.path.exists()
        self.path.mkdir(parents=True, exist_ok=True)
        ledger = Ledger.read(self.path)
        if ledger is None or ledger.owner != self.command:
            ledger = ledger or Ledger(self.path)
            ledger.owner = self.command
            ledger.write()
        self.work = self.path
        return self

    def __exit__(self, kind, value, traceback) -> None:
        if not self.staged:
            return
        if kind is None:
            self.commit()
        else:   # the stage is ours alone: nothing of the user's is in it
            shutil.rmtree(self.work, ignore_errors=True)

    def commit(self) -> None:
        """Move the stage's files into the folder: the command's own earlier files (unchanged)
        are removed first; a file of anyone else at a path the stage holds stops the move, and
        the new output stays in the stage, named in the message."""
        stage, target = self.work, self.path
        files = sorted(p for p in stage.rglob("*") if p.is_file() or p.is_symlink())
        if not target.exists():
            stage.rename(target)
            ledger = Ledger(target, self.command)
            for f in files:
                ledger.add(f.relative_to(stage).as_posix(), self.command)
            ledger.write()
            return
        ledger = Ledger.read(target) or Ledger(target)
        _refuse_changed(ledger, self.command, "--out")   # changed during the run: still refused
        for f in files:
            rel = f.relative_to(stage).as_posix()
            if (target / rel).exists() and not ledger.ours(rel, self.command):
                raise ContactBenchError(f"{target / rel} exists and was not written by `contactbench {self.command}`; "
                                        f"it is left as it is, and the new output is kept in {stage}")
        emptied = set()
        for rel in [r for r in ledger.files if ledger.ours(r, self.command)]:
            (target / rel).unlink(missing_ok=True)
            del ledger.files[rel]
            emptied.update(p for p in (target / rel).parents if p.is_relative_to(target) and p != target)
        for f in files:
            rel = f.relative_to(stage).as_posix()
            (target / rel).parent.mkdir(parents=True, exist_ok=True)
            os.replace(f, target / rel)
            ledger.add(rel, self.command)
        for folder in sorted(emptied, key=lambda p: len(p.parts), reverse=True):
            if folder.is_dir() and not any(folder.iterdir()):
                folder.rmdir()   # a folder only our removed files were in
        ledger.owner = self.command
        ledger.write()
        shutil.rmtree(stage, ignore_errors=True)


def claim_folder(path: str | Path, command: str, *, overwrite: bool = False, resume: bool = False,
                 staged: bool = False, inputs: Iterable[tuple[str, str | Path | None]] = (),
                 legacy: tuple[str, ...] = (), option: str = "--out") -> OutputFolder:
    """Claim the folder output ``path`` of ``command`` under the rule (see the module docstring).

    Parameters
    ----------
    path : str or Path
        The folder, as the user named it.
    command : str
        The command that writes it (``"compare"``), recorded as the folder's owner.
    overwrite : bool
        The user's ``--overwrite``: an earlier output of the same command may be replaced.
    resume : bool
        The command continues in its own earlier folder (``generate``, ``study``, ``execute``).
    staged : bool
        Write into a hidden sibling folder, moved into place at the end (see :class:`OutputFolder`).
    inputs : iterable of (option, path)
        The command's inputs (:func:`check_inputs`).
    legacy : tuple of str
        Files that mark this command's folder as written before contactbench kept ledgers
        (``"dataset.json"``): such a folder is resumed, and nothing already in it is ever
        replaced by ``--overwrite`` (none of it is in the ledger).
    option : str
        The option that named ``path``, for the messages.

    Returns
    -------
    OutputFolder
        Not yet written: enter it (``with claim_folder(...) as out:``) to make the folder.

    Raises
    ------
    ContactBenchError
        One line naming the path, why it is refused, and what to do.
    """
    path = Path(path)
    check_inputs(path, inputs, option=option)
    named = _named(option, path)
    if path.exists() and not path.is_dir():
        raise ContactBenchError(f"{named}: is a file, not a folder; give a new folder")
    ledger = Ledger.read(path) if path.is_dir() else None
    nonempty = path.is_dir() and any(p.name != LEDGER for p in path.iterdir())
    if ledger is None or ledger.owner is None:
        if nonempty and not (resume and any((path / f).exists() for f in legacy)):
            raise ContactBenchError(f"{named}: is a folder that contactbench did not make (it holds "
                                    f"{_listing(path)}); nothing in it is touched: give a new or empty folder")
    elif ledger.owner != command:
        raise ContactBenchError(f"{named}: holds the output of `contactbench {ledger.owner}`, not of "
                                f"`contactbench {command}`; give another folder")
    elif not resume:
        if not overwrite:
            raise ContactBenchError(f"{named}: exists (the output of an earlier `contactbench {command}`); give "
                                    f"--overwrite to replace what that run wrote, or another {option}")
        _refuse_changed(ledger, command, option)
    return OutputFolder(path, command, staged=staged)


def claim_file(path: str | Path, command: str, *, overwrite: bool = False, resume: bool = False,
               inputs: Iterable[tuple[str, str | Path | None]] = (), option: str = "--out") -> Path:
    """Claim the file output ``path`` of ``command`` under the rule; returns it as a Path.

    A new file may be written anywhere; an existing one only with ``overwrite`` and only when
    the ledger of its folder says ``command`` wrote it and it is unchanged since (``resume``: a
    checkpoint the command rewrites as it goes, taken whenever the ledger says it is the
    command's). Call :func:`record_file` once it is written.

    Parameters
    ----------
    path : str or Path
        The file, as the user named it.
    command : str
        The command that writes it (``"classify"``).
    overwrite : bool
        The user's ``--overwrite``.
    resume : bool
        The file is the command's checkpoint (see above).
    inputs : iterable of (option, path)
        The command's inputs (:func:`check_inputs`).
    option : str
        The option that named ``path``, for the messages.

    Returns
    -------
    Path

    Raises
    ------
    ContactBenchError
        One line naming the file, why it is refused, and what to do.
    """
    path = Path(path)
    check_inputs(path, inputs, option=option)
    named = _named(option, path)
    if path.is_dir():
        raise ContactBenchError(f"{named}: is a folder; give a file name")
    if path.exists() and resume:
        ledger = Ledger.read(path.parent)
        if ledger is None or not ledger.ours(path.name, command):
            raise ContactBenchError(f"{named}: exists and was not written by `contactbench {command}`, so it is "
                                    "neither read nor replaced; move it away, or choose another name")
    elif path.exists():
        if not overwrite:
            raise ContactBenchError(f"{named}: exists; give --overwrite to replace it (only a file that "
                                    f"`contactbench {command}` wrote, unchanged since, is replaced), or another "
                                    f"{option}")
        ledger = Ledger.read(path.parent)
        if ledger is None or not ledger.ours(path.name, command):
            raise ContactBenchError(f"{named}: exists and was not written by `contactbench {command}`, so it is not "
                                    f"replaced, even with --overwrite; give another {option}")
        if not ledger.unchanged(path.name):
            raise ContactBenchError(f"{named}: was changed since `contactbench {command}` wrote it, so it is not "
                                    f"replaced, even with --overwrite: move it away first, or give another {option}")
    return path


def record_file(path: str | Path, command: str) -> None:
    """Enter the file ``path``, just written by ``command``, in its folder's ledger.

    Parameters
    ----------
    path : str or Path
        The file (nothing is recorded when it does not exist).
    command : str
        The command that wrote it.
    """
    path = Path(path)
    if not path.is_file():
        return
    ledger = Ledger.read(path.parent) or Ledger(path.parent)
    ledger.add(path.name, command)
    ledger.write()


@contextmanager
def output_file(path: str | Path, command: str, *, overwrite: bool = False,
                inputs: Iterable[tuple[str, str | Path | None]] = (), option: str = "--out") -> Iterator[Path]:
    """:func:`claim_file` on entry, :func:`record_file` when the block ends without an error.

    Parameters
    ----------
    path, command, overwrite, inputs, option
        As for :func:`claim_file`.

    Returns
    -------
    context manager of Path
        The claimed file, to be written inside the block.

    Examples
    --------
    >>> import tempfile
    >>> f = Path(tempfile.mkdtemp()) / "figure.png"
    >>> with output_file(f, "task plot") as out:
    ...     _ = out.write_bytes(b"png")
    >>> with output_file(f, "task plot", overwrite=True) as out:    # its own, unchanged: replaced
    ...     _ = out.write_bytes(b"png2")
    >>> f.read_bytes()
    b'png2'
    """
    claimed = claim_file(path, command, overwrite=overwrite, inputs=inputs, option=option)
    yield claimed
    record_file(claimed, command)


def write_files(folder: str | Path, writers: dict[str, Callable[[Path], object]], command: str, *,
                overwrite: bool = False, inputs: Iterable[tuple[str, str | Path | None]] = (),
                option: str = "--results") -> Path:
    """Write several files into ``folder`` under the file rule: every one is claimed
    (:func:`claim_file`) before the first is written, so a refused one leaves the folder as it
    was; each is then entered in the folder's ledger.

    Parameters
    ----------
    folder : str or Path
        Where the files go (made when missing).
    writers : dict
        ``{name: write}``, ``write(path)`` making the file ``folder / name``.
    command : str
        The command that writes them.
    overwrite, inputs, option
        As for :func:`claim_file`.

    Returns
    -------
    Path
        ``folder``.
    """
    folder, inputs = Path(folder), tuple(inputs)
    claimed = {name: claim_file(folder / name, command, overwrite=overwrite, inputs=inputs, option=option)
               for name in writers}
    folder.mkdir(parents=True, exist_ok=True)
    ledger = Ledger.read(folder) or Ledger(folder)
    for name, write in writers.items():
        write(claimed[name])
        ledger.add(name, command)
    ledger.write()
    return folder
