"""The ``contactbench`` command: one module per command group, heavy imports inside them."""

from __future__ import annotations

import argparse
import re
import sys

from contactbench.errors import ContactBenchError
from contactbench.extras import missing_extra

__all__ = ["main", "build_parser"]


def build_parser() -> argparse.ArgumentParser:
    from contactbench import __version__
    from contactbench.cli import analytic as analytic_cmd
    from contactbench.cli import check as check_cmd
    from contactbench.cli import compare as compare_cmd
    from contactbench.cli import dataset as dataset_cmd
    from contactbench.cli import plan as plan_cmd
    from contactbench.cli import robot as robot_cmd
    from contactbench.cli import study as study_cmd
    from contactbench.cli import task as task_cmd
    from contactbench.cli import ui as ui_cmd

    parser = argparse.ArgumentParser(
        prog="contactbench",
        description="Analytical versus learned contact-state classification in planar assembly.",
    )
    parser.add_argument("--version", action="version", version=f"contactbench {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    task_cmd.register(sub)
    dataset_cmd.register(sub)
    analytic_cmd.register(sub)
    compare_cmd.register(sub)
    check_cmd.register(sub)
    study_cmd.register(sub)
    robot_cmd.register(sub)
    plan_cmd.register(sub)
    ui_cmd.register(sub)
    return parser


def _ours(filename: str) -> bool:
    """Whether a warning was raised by contactbench's own code (not by a library)."""
    from pathlib import Path

    import contactbench

    root = Path(contactbench.__file__).resolve().parent.parent   # the folder of every layer
    path = Path(filename).resolve()
    return path.is_relative_to(root) and "site-packages" not in path.parts


def _library_of(filename: str) -> str:
    """The library a file belongs to (its folder under site-packages), or the file's name."""
    parts = filename.replace("\\", "/").split("/")
    if "site-packages" in parts and parts.index("site-packages") + 1 < len(parts):
        return parts[parts.index("site-packages") + 1]
    return parts[-1]


def _warning_line(message, category, filename, lineno, line=None) -> str:
    # a warning is news for the user, not a traceback: one line, no source; a library's own
    # warning is named as such, never passed off as contactbench's
    if _ours(filename):
        return f"contactbench: warning: {message}\n"
    return f"warning from {_library_of(filename)} ({category.__name__}): {message}\n"


_NUMBER_LIST = re.compile(r"^-[0-9.eE+-]*(,[-+0-9.eE]*)+$")


def _joined_number_lists(argv: list[str]) -> list[str]:
    """``--opt -0.012,0.008,15`` as ``--opt=-0.012,0.008,15``: argparse takes a value that starts
    with ``-`` for an option unless it is one plain number, and a comma-separated list of numbers
    (a sensor offset left of P_r) is never an option's name."""
    out: list[str] = []
    for arg in argv:
        if out and out[-1].startswith("--") and "=" not in out[-1] and _NUMBER_LIST.match(arg):
            out[-1] = f"{out[-1]}={arg}"
        else:
            out.append(arg)
    return out


def main(argv: list[str] | None = None) -> int:
    import warnings

    warnings.formatwarning = _warning_line
    parser = build_parser()
    args = parser.parse_args(_joined_number_lists(sys.argv[1:] if argv is None else list(argv)))
    try:
        return int(args.run(args) or 0)
    except ContactBenchError as exc:
        print(f"contactbench: error: {exc}", file=sys.stderr)
        return 2
    except ModuleNotFoundError as exc:      # an optional package imported without require()
        error = missing_extra(exc.name or "")
        if error is None:
            raise
        print(f"contactbench: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # pragma: no cover - interactive
        print("contactbench: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
