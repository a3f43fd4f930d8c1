"""Check the layer contract of pyproject.toml (``[tool.importlinter]``) on a copy of the source
tree, for the tests that show the contract has teeth (they add a forbidden import to the copy).
On the tree itself, plain ``lint-imports`` in the repository root does the same.

    python tools/lint_imports.py        # exit status 0 when every contract is kept
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def mirror(into: Path) -> Path:
    """Copy the package's source (its ``.py`` files) under ``into``; returns ``into``."""
    shutil.copytree(ROOT / "contactbench", into / "contactbench", ignore=shutil.ignore_patterns("__pycache__"))
    return into


def check(tree: Path) -> subprocess.CompletedProcess:
    """Run ``lint-imports`` with the project's contracts on a mirrored ``tree``."""
    lint = Path(sys.executable).with_name("lint-imports")
    env = {**os.environ, "PYTHONPATH": str(tree)}
    return subprocess.run([str(lint), str(ROOT / "pyproject.toml"), "--no-cache"], cwd=tree, env=env,
                          capture_output=True, text=True)


def main() -> int:
    with tempfile.TemporaryDirectory(prefix="contactbench-layers-") as tmp:
        done = check(mirror(Path(tmp)))
        print(done.stdout + done.stderr)
        return done.returncode


if __name__ == "__main__":
    sys.exit(main())
