"""The command reference (``docs/commands.md``), generated from the parsers themselves.

:func:`command_reference` walks :func:`~contactbench.cli.main.build_parser`'s commands and their
subcommands: for each, its one-line help, its description, its usage and a table of its
arguments with their help (defaults as the parser fills them in). ``python tools/docs.py``
writes it; a test keeps the committed file equal to it, so the reference never drifts from what
``--help`` says.
"""

from __future__ import annotations

import argparse

__all__ = ["command_reference"]

WIDTH = 100   # the usage lines' width: the same file on any terminal


def _subcommands(parser: argparse.ArgumentParser) -> list[tuple[str, str, argparse.ArgumentParser]]:
    """``(name, one-line help, parser)`` of a parser's subcommands, in their order."""
    out = []
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            helps = {a.dest: a.help or "" for a in action._choices_actions}
            out += [(name, helps.get(name, ""), sub) for name, sub in action.choices.items()]
    return out


def _usage(parser: argparse.ArgumentParser) -> str:
    formatter = parser.formatter_class(prog=parser.prog, width=WIDTH)
    formatter.add_usage(parser.usage, parser._actions, parser._mutually_exclusive_groups, prefix="")
    return formatter.format_help().strip()


def _cell(text: str) -> str:
    return " ".join(text.split()).replace("|", "\\|")


def _arguments(parser: argparse.ArgumentParser) -> list[str]:
    formatter = parser._get_formatter()
    rows = []
    for action in parser._actions:
        if isinstance(action, (argparse._HelpAction, argparse._SubParsersAction)) or action.help == argparse.SUPPRESS:
            continue
        if action.option_strings:
            metavar = "" if action.nargs == 0 else " " + formatter._format_args(action, action.dest.upper())
            name = ", ".join(f"`{o}{metavar}`" for o in action.option_strings)
        else:
            name = f"`{formatter._format_args(action, action.dest)}`"
        rows.append(f"| {name} | {_cell(formatter._expand_help(action) if action.help else '')} |")
    return (["| argument | meaning |", "|---|---|", *rows] if rows else [])


def _section(name: str, help_text: str, parser: argparse.ArgumentParser, depth: int) -> list[str]:
    lines = [f"{'#' * depth} `{parser.prog}`", ""]
    if help_text:
        lines += [_cell(help_text[0].upper() + help_text[1:]) + ("" if help_text.endswith(".") else "."), ""]
    if parser.description and parser.description != help_text:
        lines += [_cell(parser.description), ""]
    lines += ["```", _usage(parser), "```", ""]
    table = _arguments(parser)
    if table:
        lines += [*table, ""]
    for sub_name, sub_help, sub in _subcommands(parser):
        lines += _section(sub_name, sub_help, sub, depth + 1)
    return lines


def command_reference(parser: argparse.ArgumentParser) -> str:
    """The Markdown reference of every command of ``parser`` (see the module docstring).

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The ``contactbench`` parser (:func:`~contactbench.cli.main.build_parser`).

    Returns
    -------
    str
    """
    lines = ["# Command reference", "",
             "Generated from the parsers (`contactbench/cli/`) by `python tools/docs.py`; a test keeps this file "
             "equal to what `contactbench COMMAND --help` says.", ""]
    lines += [f"- [`{parser.prog} {name}`](#{parser.prog}-{name}): {_cell(h)}" for name, h, _ in _subcommands(parser)]
    lines.append("")
    for name, help_text, sub in _subcommands(parser):
        lines += _section(name, help_text, sub, 2)
    return "\n".join(lines).rstrip() + "\n"
