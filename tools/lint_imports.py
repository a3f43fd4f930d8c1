"""Check the layer contract of pyproject.toml (``[tool.importlinter]``) on this source tree.

``lint-imports`` (import-linter, on grimp) reads a package from the folder of its root
package, but contactbench's subpackages live in top-level folders mapped by setuptools'
``package-dir`` (docs/architecture.md §1). This script mirrors the mapped tree into a temporary folder
— ``contactbench/`` with ``analytic/`` as ``contactbench/analytic/`` and so on, as an
installed wheel lays it out — and runs ``lint-imports`` there with the project's contracts.

    python tools/lint_imports.py        # exit status 0 when every contract is kept
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def mirror(into: Path) -> Path:
    """Lay the package out under ``into`` as installed; returns ``into``."""
    setup = tomllib.loads((ROOT / "pyproject.toml").read_text("utf-8"))["tool"]["setuptools"]
    mapped = setup.get("package-dir", {})
    for package in setup["packages"]:
        parent = next((p for p in sorted(mapped, key=len, reverse=True)
                       if package == p or package.startswith(p + ".")), None)
        source = ROOT / mapped[parent] / Path(*package[len(parent):].strip(".").split(".")) if parent else \
            ROOT / Path(*package.split("."))
        target = into / Path(*package.split("."))
        target.mkdir(parents=True, exist_ok=True)
        for f in source.glob("*.py"):
            shutil.copy2(f, target / f.name)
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
