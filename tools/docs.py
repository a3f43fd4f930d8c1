"""Write the generated reference pages of docs/: the commands (from the parsers) and the study
configuration's keys (from the typed model). A test keeps the committed files equal to these.

    python tools/docs.py
"""

from __future__ import annotations

from pathlib import Path

from contactbench.cli.main import build_parser
from contactbench.cli.reference import command_reference
from contactbench.files import write_text_atomic
from contactbench.study.keys import reference

DOCS = Path(__file__).resolve().parents[1] / "docs"

if __name__ == "__main__":
    for name, text in (("commands.md", command_reference(build_parser())), ("study-keys.md", reference())):
        write_text_atomic(DOCS / name, text)
        print(f"docs: {DOCS / name}")
