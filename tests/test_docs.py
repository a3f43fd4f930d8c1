"""The documentation of the foundation and of the analytic layer: every example runs, every
public class has one, every public function says what its parameters and result mean."""

from __future__ import annotations

import doctest
import json
import importlib
import inspect
import pkgutil
import tomllib
from pathlib import Path

import pytest

from conftest import CANONICAL, needs_canonical

import contactbench
import contactbench.analytic
import contactbench.catalogue
import contactbench.evaluation
import contactbench.study
import contactbench.datasets
import contactbench.testing

# the foundation's modules and the analytic layer's (the other layers are packages of their own)
_LAYERED = {"analytic", "catalogue", "cli", "datasets", "learned", "evaluation", "study", "execution", "serving"}
MODULES = sorted(
    [f"contactbench.{m.name}" for m in pkgutil.iter_modules(contactbench.__path__) if m.name not in _LAYERED]
    + [f"contactbench.catalogue.{m.name}" for m in pkgutil.iter_modules(contactbench.catalogue.__path__)]
    + [f"contactbench.testing.{m.name}" for m in pkgutil.iter_modules(contactbench.testing.__path__)]
    + [f"contactbench.analytic.{m.name}" for m in pkgutil.iter_modules(contactbench.analytic.__path__)])


def _public(module):
    for name in getattr(module, "__all__", ()):
        obj = getattr(module, name)
        if (inspect.isclass(obj) or inspect.isfunction(obj)) and obj.__module__ == module.__name__:
            yield name, obj


# the datasets, study and evaluation layers' examples run too (their classes are not all required to have one)
EXAMPLES = (MODULES + [f"contactbench.datasets.{m.name}" for m in pkgutil.iter_modules(contactbench.datasets.__path__)]
            + [f"contactbench.study.{m.name}" for m in pkgutil.iter_modules(contactbench.study.__path__)]
            + [f"contactbench.evaluation.{m.name}" for m in pkgutil.iter_modules(contactbench.evaluation.__path__)])


@pytest.mark.parametrize("name", EXAMPLES)
def test_examples_run(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE, verbose=False)
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples of {name} fail"


@pytest.mark.parametrize("name", MODULES)
def test_public_classes_have_examples_and_functions_numpydoc(name):
    module = importlib.import_module(name)
    missing = []
    for attr, obj in _public(module):
        doc = inspect.getdoc(obj) or ""
        if inspect.isclass(obj) and "Examples\n--------" not in doc:
            missing.append(f"{attr}: no Examples")
        if inspect.isfunction(obj):
            params = [p for p in inspect.signature(obj).parameters if p not in ("self", "cls")]
            if params and "Parameters\n----------" not in doc:
                missing.append(f"{attr}: no Parameters")
            returns = inspect.signature(obj).return_annotation
            if returns not in (None, "None", inspect.Signature.empty) and "Returns\n-------" not in doc:
                missing.append(f"{attr}: no Returns")
    assert missing == [], missing


@pytest.mark.slow
def test_the_examples_are_counted():
    """A module whose examples stopped being collected would pass the test above silently."""
    attempted = sum(doctest.testmod(importlib.import_module(n), verbose=False, report=False).attempted
                    for n in MODULES)
    assert attempted >= 40


def _keys(typed) -> set[str]:
    return set(typed.__required_keys__) | set(typed.__optional_keys__)


STUDY = CANONICAL


@needs_canonical
def test_the_committed_results_hold_the_documented_keys_and_only_those():
    """The canonical study's study.json as the TypedDicts of study.results document it: a key the
    code writes and the schema does not name (or the reverse) fails."""
    from contactbench.evaluation.intervals import MethodInterval
    from contactbench.study.results import MetricResults, StudyResults, TaskResults

    study = json.loads((STUDY / "study.json").read_text())
    assert set(study) <= _keys(StudyResults)
    for task in study["tasks"].values():
        assert set(task) <= _keys(TaskResults)
        for metric in task["metrics"].values():
            assert set(metric) <= _keys(MetricResults) - {"draws"}
            assert all(set(e) <= _keys(MethodInterval) for e in metric["methods"].values())


@needs_canonical
def test_the_committed_results_page_is_rebuilt_from_the_committed_tables():
    """benchmarks/results/study/RESULTS.md is what `contactbench report` writes from the committed
    tables alone, and every figure it shows is committed beside it."""
    from contactbench.study.page import PAGE, figure_names, render_page

    figures = figure_names(STUDY)
    assert render_page(STUDY, figures) == (STUDY / PAGE).read_text()
    assert all((STUDY / name).stat().st_size > 5_000 for name in figures.values())
    provenance = json.loads((STUDY / "provenance.json").read_text())
    assert provenance and provenance[-1]["finished"] and all(p["commit"] for p in provenance)


def _tool(name: str):
    import importlib.util

    path = Path(__file__).resolve().parents[1] / "tools" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(name, path)
    tool = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tool)
    return tool


def test_every_generated_block_is_what_tools_docs_writes():
    """The README's headline (from the canonical study's committed tables) and the docs pages'
    benchmark blocks (from benchmarks/results/) hold exactly what ``python tools/docs.py`` writes."""
    tool = _tool("docs")
    found = tool.blocks()
    assert {name for _, name, *_ in found} >= {"headline", "ci-times", "analytic-speed", "stream-rate", "scaling"}
    for path, name, source, block in found:
        text = path.read_text()
        assert tool.fill(text, name, source, block, path) == text, f"{path.name}: {name}: regenerate: python tools/docs.py"


def test_the_readme_is_short_and_gives_the_headline_after_the_two_commands():
    lines = (Path(__file__).resolve().parents[1] / "README.md").read_text().splitlines()
    at = {tag: next(i for i, line in enumerate(lines) if tag in line)
          for tag in ("<!-- main command -->", "<!-- test command -->", "<!-- headline: end -->")}
    assert len(lines) <= 400
    assert at["<!-- main command -->"] < at["<!-- test command -->"] < at["<!-- headline: end -->"] < 80
    # every docs page the README links to exists
    for line in lines:
        for link in [w.split("](", 1)[1].split(")", 1)[0] for w in line.split("[")[1:] if "](" in w]:
            if not link.startswith("http"):
                assert (Path(__file__).resolve().parents[1] / link).exists(), link


CONFIGS = sorted((Path(__file__).resolve().parents[1] / "benchmarks").glob("study*.toml"))


@pytest.mark.parametrize("path", CONFIGS, ids=[p.stem for p in CONFIGS])
def test_every_committed_study_configuration_loads_and_its_command_names_it(path):
    """A study configuration of benchmarks/ loads (its base, its tuning file and its conditions),
    has cells to run, and the command its header gives runs that very file (or, for a base, a
    configuration built on it)."""
    from contactbench.study import StudyConfig

    config = StudyConfig.from_toml(path)
    assert config.groups() and all(seeds for *_, seeds in config.groups())
    # `contactbench study --config FILE ...` or `contactbench study run FILE ...`
    commands = [line for line in path.read_text().splitlines()
                if "contactbench study --config" in line or "contactbench study run " in line]
    assert commands, f"{path.name}: its header gives no command that runs it"
    file = next(w for w in commands[0].split("contactbench study", 1)[1].split() if w.endswith(".toml"))
    named = path.parent / file.removeprefix("benchmarks/")
    chain = [named]
    while "base" in (d := tomllib.loads(chain[-1].read_text())):
        chain.append(chain[-1].parent / d["base"])
    assert path in chain, f"{path.name}: its command runs {named.name}, which is not built on it"


def test_the_ci_times_are_read_from_a_run_s_markers_and_a_cut_log_is_refused():
    """``benchmarks/ci_times.py`` takes each stage's time from what ``.ci/run``, pytest and the demo
    print (set-up: the tests' marker less pytest's time), and refuses a log that is not a whole run."""
    import importlib.util

    path = Path(__file__).resolve().parents[1] / "benchmarks" / "ci_times.py"
    spec = importlib.util.spec_from_file_location("ci_times", path)
    tool = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tool)
    log = "\n".join([
        "ci: test command: make test",
        "========== 10 passed, 3 warnings in 100.50s (0:01:40) ==========",
        "ci: tests done [160 s since the start]",
        "[generate] 80 + 24 episodes (13939 + 4408 samples, 2 workers): 12.9 s",
        "[compare] train, score, report and log: 50.0 s",
        "total: 62.9 s",
        "ci: Python 3.12 test command: make test PYTHON=python3.12 [230 s since the start]",
        "===== 7 passed, 3 skipped, 1 warning in 40.00s =====",
        "ci: Python 3.12 run done [330 s since the start]"])
    r = tool.read_log(log)
    assert r["setup_s"] == 60 and r["total_s"] == 330
    assert r["tests"] == {"passed": 10, "skipped": 0, "pytest_s": 100.5}
    assert r["demo"] == {"generate_s": 12.9, "compare_s": 50.0, "total_s": 62.9, "wall_s": 70}
    assert r["python_3_12"] == {"passed": 7, "skipped": 3, "pytest_s": 40.0, "wall_s": 100}
    with pytest.raises(SystemExit, match="Python 3.12 run done"):
        tool.read_log(log.rsplit("\n", 1)[0])


def test_the_command_reference_is_generated_from_the_parsers():
    from contactbench.cli.main import build_parser
    from contactbench.cli.reference import command_reference

    text = command_reference(build_parser())
    assert (Path(__file__).parents[1] / "docs" / "commands.md").read_text() == text, \
        "regenerate it: python tools/docs.py"
    # every command and subcommand is in it, with its usage
    for name in ("generate", "compare", "study", "report", "train", "classify", "stream", "plan", "execute", "ui"):
        assert f"## `contactbench {name}`" in text and f"contactbench {name} [-h]" in text


@pytest.mark.slow
@pytest.mark.requires("mkdocs", "mkdocstrings")
def test_the_api_reference_builds_with_warnings_as_errors(tmp_path):
    """docs/ with the API reference rendered from the docstrings (mkdocs.yml, docs/api.md): a
    docstring that mkdocstrings cannot read, or a page outside the navigation, fails the build."""
    import subprocess
    import sys

    root = Path(__file__).parents[1]
    done = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path / "site")],
                          cwd=root, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-3000:]
    page = (tmp_path / "site" / "api" / "index.html").read_text("utf-8")
    for name in ("AnalyticClassifier", "HistoryFilter", "classify_log", "paired_bootstrap", "read_log"):
        assert name in page, name
