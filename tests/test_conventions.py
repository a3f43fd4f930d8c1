"""One command-line language (issue 47): a flag that several commands take is spelled, valued and
explained the same way in each (docs/command-line.md's table, generated from the parsers), and the
earlier spellings still work, with a warning naming the new one."""

from __future__ import annotations

import argparse
import warnings

import pytest

from contactbench.cli.flags import EARLIER, SPELLED_BY_COMMAND, TASK_HELP, commands
from contactbench.cli.main import build_parser


def _uses(parser):
    seen: dict[str, list[tuple[str, argparse.Action]]] = {}
    for name, command in commands(parser):
        for action in command._actions:
            if action.option_strings and action.help != argparse.SUPPRESS:
                seen.setdefault(max(action.option_strings, key=len), []).append((name, action))
    return seen


def test_a_flag_several_commands_take_has_one_value_spelling_and_one_type():
    parser = build_parser()
    formatter = parser._get_formatter()
    for flag, uses in _uses(parser).items():
        if len(uses) < 2 or flag in SPELLED_BY_COMMAND or flag == "--help":
            continue
        spellings = {name: formatter._format_args(a, a.dest.upper()) if a.nargs != 0 else "" for name, a in uses}
        assert len(set(spellings.values())) == 1, f"{flag} is spelled {spellings}"
        types = {name: getattr(a.type, "__name__", a.type) for name, a in uses}
        assert len(set(types.values())) == 1, f"{flag} reads {types}"


def test_every_task_flag_takes_a_file_or_a_name_and_defaults_to_the_paper():
    uses = _uses(build_parser())["--task"]
    assert len(uses) >= 9
    for name, action in uses:
        assert (action.metavar, action.default) == ("FILE|NAME", None), name
        assert action.help.endswith(TASK_HELP), name


def test_no_earlier_spelling_is_shown_and_each_still_works_with_a_warning():
    parser = build_parser()
    shown = {flag for uses in _uses(parser).values() for _, a in uses for flag in a.option_strings}
    for earlier, now, _ in EARLIER:
        assert now in shown
    # hidden from --help, but they parse to the new flag's value, saying so
    cases = [(["classify", "--model", "m", "--log", "l.csv", "--bias", "3"], "bias", 3, "--tare"),
             (["stream", "--model", "m", "--bias", "2"], "bias", 2, "--tare"),
             (["generate", "--episodes", "2", "--out", "d", "--bias", "1.5"], "bias", 1.5, "--offset"),
             (["execute", "--plan", "p.json", "--method", "mlp"], "method", "mlp", "--methods"),
             (["project-log", "--log", "l.csv", "--out", "o.csv", "--register", "0=0,0.1,-90"], "register",
              "0=0,0.1,-90", "--registration")]
    for argv, dest, value, now in cases:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            args = parser.parse_args(argv)
        assert getattr(args, dest) == value, argv
        assert any(issubclass(w.category, FutureWarning) and now in str(w.message) for w in caught), argv
        helped = next(c for n, c in commands(parser) if n == argv[0]).format_help()
        assert f"{argv[-2]} " not in helped.replace(now, ""), f"{argv[-2]} still shown in {argv[0]} --help"


def test_the_new_spellings_parse_without_a_warning():
    parser = build_parser()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert parser.parse_args(["classify", "--model", "m", "--log", "l.csv", "--tare", "3"]).bias == 3
        assert parser.parse_args(["generate", "--episodes", "2", "--out", "d", "--offset", "1.5"]).bias == 1.5
        assert parser.parse_args(["execute", "--plan", "p.json", "--methods", "mlp"]).method == "mlp"


@pytest.mark.parametrize("earlier,now", [(e, n) for e, n, _ in EARLIER])
def test_an_earlier_spelling_is_one_of_the_listed_renamings(earlier, now):
    from contactbench.cli.flags import add_earlier

    parser = argparse.ArgumentParser()
    parser.add_argument(now, default=None)
    add_earlier(parser, earlier, now)
    with pytest.raises(ValueError, match="not a renaming"):
        add_earlier(parser, "--nonsense", now)
