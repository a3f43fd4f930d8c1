"""The command line's shared flags: one spelling, meaning, unit and default per concept, and the
earlier spellings that keep working for one release with a warning.

A command adds a concept's flag through this module (:func:`add_task`, :func:`add_tare`) so that
no two commands spell or explain it differently; :data:`EARLIER` lists the renamed spellings,
which :func:`add_earlier` accepts with a ``FutureWarning`` naming the new one.
``docs/command-line.md``'s conventions table is generated from the parsers
(:func:`conventions`) and a test walks every command against it.
"""

from __future__ import annotations

import argparse
import warnings

__all__ = ["add_task", "add_tare", "add_earlier", "EARLIER", "SPELLED_BY_COMMAND", "TASK_HELP", "conventions", "commands", "given_once"]

TASK_HELP = "a task file or a built-in name (default: the paper's)"

#: renamed flags: (the earlier spelling, the flag it is now, why), in every command that has it
EARLIER = (
    ("--bias", "--tare", "in classify, stream and compare: the samples to tare on, not an offset"),
    ("--bias", "--offset", "in generate: the sensor offset in boxes, not the samples to tare on"),
    ("--method", "--methods", "in execute: a list of methods (train's --method is one)"),
    ("--register", "--registration", "in project-log: a known pose (train's --register names a model)"),
)


#: flags whose value is spelled differently in some commands, and why (the others have one spelling)
SPELLED_BY_COMMAND = {
    "--out": "a folder or a file, by what the command writes",
    "--data": "compare takes a labelled robot log as well as a dataset folder",
    "--model": "execute takes one folder per method (METHOD=DIR), repeatable",
    "--methods": "execute also takes 'all', the default methods",
    "--columns": "stream's is the order of a datagram's values, project-log's a map of the wrench's columns",
}


class _Earlier(argparse.Action):
    """An earlier spelling of a flag: stores into the new flag's destination, with a warning."""

    def __init__(self, option_strings, dest, now: str = "", **kwargs):
        self.now = now
        super().__init__(option_strings, dest, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None):
        warnings.warn(f"{option_string} is now {self.now} (the earlier spelling goes in the next release)",
                      FutureWarning, stacklevel=2)
        setattr(namespace, self.dest, values)


def add_earlier(parser: argparse.ArgumentParser, earlier: str, now: str) -> None:
    """Accept ``earlier`` as ``now`` (added already) with a warning; hidden from ``--help``.

    Parameters
    ----------
    parser : argparse.ArgumentParser
    earlier, now : str
        The earlier spelling and the flag it is now (a pair of :data:`EARLIER`).
    """
    if (earlier, now) not in {(e, n) for e, n, _ in EARLIER}:
        raise ValueError(f"{earlier} -> {now} is not a renaming of EARLIER")
    action = next(a for a in parser._actions if now in a.option_strings)
    parser.add_argument(earlier, dest=action.dest, type=action.type, action=_Earlier, now=now,
                        help=argparse.SUPPRESS)


def given_once(positional: str | None, flag: str | None, what: str, name: str) -> str:
    """The one value given as a positional argument (its earlier form) or as the flag ``name``.

    Parameters
    ----------
    positional, flag : str or None
        The two places it may come from.
    what : str
        What it is, for the message (``"dataset folder"``).
    name : str
        The flag (``"--data"``), and its value's name after a space (``"--data DIR"``).

    Returns
    -------
    str
    """
    from contactbench.errors import ContactBenchError

    if positional and flag and positional != flag:
        raise ContactBenchError(f"two {what}s given, {positional} and {name.split()[0]} {flag}: give one")
    if not (positional or flag):
        raise ContactBenchError(f"no {what}: give {name}")
    return positional or flag


def add_task(parser: argparse.ArgumentParser, help: str = "") -> None:
    """``--task FILE|NAME``: the task, a file or a built-in name, the paper's by default.

    Parameters
    ----------
    parser : argparse.ArgumentParser
    help : str
        What the task is to this command, before the default.
    """
    parser.add_argument("--task", default=None, metavar="FILE|NAME",
                        help=f"{help}: {TASK_HELP}" if help else TASK_HELP)


def add_tare(parser: argparse.ArgumentParser, help: str) -> None:
    """``--tare K``: each trial's wrench less its mean over the first ``K`` samples (``--bias`` its
    earlier spelling).

    Parameters
    ----------
    parser : argparse.ArgumentParser
    help : str
        What is tared, in this command's words.
    """
    parser.add_argument("--tare", dest="bias", type=int, default=0, metavar="K", help=help)
    add_earlier(parser, "--bias", "--tare")


def commands(parser: argparse.ArgumentParser, prog: str = ""):
    """``(name, parser)`` of every command that takes arguments, nested ones by their full name.

    Parameters
    ----------
    parser : argparse.ArgumentParser
    prog : str
        The name of ``parser``'s command (empty for the top).

    Yields
    ------
    tuple of (str, argparse.ArgumentParser)
    """
    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    if not subs:
        yield prog, parser
    for action in subs:
        for name, sub in action.choices.items():
            yield from commands(sub, f"{prog} {name}".strip())


def _flags(parser: argparse.ArgumentParser) -> dict[str, argparse.Action]:
    return {a.option_strings[-1] if a.option_strings[-1].startswith("--") else a.option_strings[0]: a
            for a in parser._actions if a.option_strings and a.help != argparse.SUPPRESS
            and not isinstance(a, argparse._HelpAction)}


def conventions(parser: argparse.ArgumentParser) -> str:
    """The Markdown table of the flags that several commands take: each flag's value, the commands
    that take it and their defaults, and its meaning in each where the words differ; then the
    earlier spellings (:data:`EARLIER`).

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The ``contactbench`` parser.

    Returns
    -------
    str
    """
    seen: dict[str, list[tuple[str, argparse.Action]]] = {}
    for name, command in commands(parser):
        for flag, action in _flags(command).items():
            seen.setdefault(flag, []).append((name, action))
    formatter = parser._get_formatter()
    lines = ["| flag | value | commands (default) | meaning |", "|---|---|---|---|"]
    for flag, uses in sorted(seen.items()):
        if len(uses) < 2:
            continue
        values = sorted({"" if a.nargs == 0 else formatter._format_args(a, a.dest.upper()) for _, a in uses})
        where = ", ".join(f"{n} (`{a.default!r}`)" if a.default not in (None, False, [], "", argparse.SUPPRESS) else n
                          for n, a in uses)
        helps = [" ".join(str(formatter._expand_help(a)).split()) for _, a in uses if a.help]
        # the wording most commands share, each shortened to its first clause
        common = max(dict.fromkeys(helps), key=helps.count) if helps else ""
        meaning = common if len(common) <= 160 else common[:157].rsplit(" ", 1)[0] + " …"
        others = len(set(helps)) - 1
        cells = (f"`{flag}`", " / ".join(f"`{v}`" for v in values if v) or "(switch)", where,
                 meaning + (f" ({others} other wording{'s' * (others > 1)})" if others > 0 else ""))
        lines.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
    lines += ["", "A value spelled differently by command: "
              + "; ".join(f"`{f}`: {why}" for f, why in SPELLED_BY_COMMAND.items()) + ".", "",
              "Earlier spellings, accepted with a warning until the next release:", ""]
    lines += [f"- `{e}` is now `{n}` ({why})" for e, n, why in EARLIER]
    return "\n".join(lines) + "\n"
