"""The ``contactbench`` command: one module per command group, heavy imports inside them."""

from __future__ import annotations

import argparse
import sys

from contactbench.errors import ContactBenchError

__all__ = ["main", "build_parser"]


def build_parser() -> argparse.ArgumentParser:
    from contactbench import __version__
    from contactbench.cli import analytic as analytic_cmd
    from contactbench.cli import compare as compare_cmd
    from contactbench.cli import dataset as dataset_cmd
    from contactbench.cli import plan as plan_cmd
    from contactbench.cli import robot as robot_cmd
    from contactbench.cli import study as study_cmd
    from contactbench.cli import task as task_cmd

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
    study_cmd.register(sub)
    robot_cmd.register(sub)
    plan_cmd.register(sub)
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


def main(argv: list[str] | None = None) -> int:
    import warnings

    warnings.formatwarning = _warning_line
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.run(args) or 0)
    except ContactBenchError as exc:
        print(f"contactbench: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # pragma: no cover - interactive
        print("contactbench: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
