"""The layer contract (docs/architecture.md §1, pyproject.toml [tool.importlinter]) holds, and has teeth."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
spec = importlib.util.spec_from_file_location("lint_imports", ROOT / "tools" / "lint_imports.py")
lint_imports = importlib.util.module_from_spec(spec)
spec.loader.exec_module(lint_imports)


def test_every_layer_contract_is_kept(tmp_path):
    done = lint_imports.check(lint_imports.mirror(tmp_path))
    assert done.returncode == 0, done.stdout + done.stderr
    assert "0 broken" in done.stdout


@pytest.mark.parametrize("module, bad", [
    ("analytic/filters.py", "from contactbench.learned.base import CatalogueClassesMixin"),   # analytic -> learned
    ("datasets/labels.py", "from contactbench.learned import features"),                       # datasets -> learned
    ("task.py", "from contactbench.analytic import classifier"),                               # foundation -> analytic
    ("learned/hybrid.py", "from contactbench.evaluation import metrics"),                      # learned -> evaluation
    ("testing/samples.py", "from contactbench.analytic import domains"),                       # oracle -> classifier
    ("catalogue/cache.py", "from contactbench.task import Task"),                              # catalogue -> task
    ("evaluation/compare.py", "from contactbench.serving import stream"),                      # evaluation -> serving
    ("serving/stream.py", "from contactbench.execution import plan"),                          # serving -> execution
    ("execution/run.py", "from contactbench.study import config"),                             # execution -> study (the study runs executions)
])
def test_an_upward_import_breaks_the_contract(tmp_path, module, bad):
    """The same check fails on a copy with one forbidden import added, even inside a function."""
    tree = lint_imports.mirror(tmp_path)
    f = tree / "contactbench" / module
    f.write_text(f.read_text("utf-8") + f"\n\ndef _late():\n    {bad}\n", "utf-8")
    done = lint_imports.check(tree)
    assert done.returncode != 0 and "BROKEN" in done.stdout.upper(), done.stdout


def test_plain_lint_imports_in_the_repository_root_keeps_every_contract():
    """What a contributor types, on the one tree there is: every room is a folder under
    contactbench/ (no symbolic link, no package-dir mapping), so each module has one path and
    lint-imports, grimp and editors all read the same files."""
    import subprocess
    import sys

    lint = Path(sys.executable).with_name("lint-imports")
    done = subprocess.run([str(lint), "--no-cache"], cwd=ROOT, capture_output=True, text=True)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "0 broken" in done.stdout and "Missing layer" not in done.stdout + done.stderr
    assert not [p for p in (ROOT / "contactbench").rglob("*") if p.is_symlink()]
    for room in ("analytic", "learned", "datasets", "evaluation", "study", "execution", "serving", "cli"):
        assert (ROOT / "contactbench" / room / "__init__.py").is_file(), room
        assert not (ROOT / room).exists(), room          # nothing at the top that `import datasets` would find


def test_no_circle_between_the_task_model_and_its_catalogue():
    """The task model imports its catalogue (Task.states calls it: an explicit dependency, no
    registry), and the catalogue reads a task through its TaskModel protocol: counting
    type-checking imports too (as tools that read the source do), nothing in
    contactbench.catalogue leads to contactbench.task."""
    import grimp

    graph = grimp.build_graph("contactbench", exclude_type_checking_imports=False)
    assert not graph.chain_exists("contactbench.catalogue", "contactbench.task", as_packages=True)
    assert graph.chain_exists("contactbench.task", "contactbench.catalogue", as_packages=True)
