"""The command line: task show / task plot, errors, and a fast start."""

from __future__ import annotations

import subprocess
import sys

import pytest

from contactbench.cli.main import main


def test_task_show_lists_the_catalogue(capsys, paper):
    assert main(["task", "show"]) == 0
    out = capsys.readouterr().out
    for name in ("E0", "E1", "E2", "E3", "E4", "E5", "E6"):
        assert f"\n  {name} = {{" in out
    assert "E5 = {hv_1-pe_3, pv_1-he_4}" in out
    assert "hv_2-pe_2+pv_1-he_3+pv_1-he_4+pv_2-he_3" in out
    assert f"states ({len(paper.states)})" in out
    assert "neighbours" in out


def test_task_plot_writes_a_png(tmp_path, paper):
    out = tmp_path / "task.png"
    assert main(["task", "plot", "--out", str(out)]) == 0
    import matplotlib.image

    img = matplotlib.image.imread(out)
    assert img.shape[0] > 500 and img.shape[1] > 1000


def test_bad_task_file_is_one_clear_error(tmp_path, capsys):
    f = tmp_path / "bad.toml"
    f.write_text('name = "x"\n')
    assert main(["task", "show", "--task", str(f)]) == 2
    err = capsys.readouterr().err
    assert "error: task" in err and "block: is missing" in err


def test_unknown_builtin_task_suggests(capsys):
    assert main(["task", "show", "--task", "chamferd"]) == 2
    assert "did you mean 'chamfered'" in capsys.readouterr().err


def test_help_does_not_import_heavy_libraries():
    code = ("import sys; from contactbench.cli.main import build_parser; build_parser(); "
            "heavy = [m for m in ('mlflow', 'torch', 'pybullet', 'matplotlib', 'sklearn') if m in sys.modules]; "
            "print(heavy)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_console_script_runs():
    res = subprocess.run([sys.executable, "-m", "contactbench.cli.main", "--version"],
                         capture_output=True, text=True)
    assert res.returncode == 0 and "contactbench" in res.stdout


def test_subpackages_are_not_top_level_modules(tmp_path):
    """Installed, the folders are contactbench.*; nothing named `datasets` is put at the top."""
    code = ("import importlib, importlib.util, json; out = {}\n"
            "for m in ('analytic', 'learned', 'datasets'):\n"
            "    sub = importlib.import_module('contactbench.' + m)\n"
            "    spec = importlib.util.find_spec(m)\n"
            "    out[m] = spec is not None and spec.origin == sub.__file__\n"
            "print(json.dumps(out))")
    # run outside the checkout, so that only what is installed can be found
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path,
                         check=True)
    assert res.stdout.strip() == '{"analytic": false, "learned": false, "datasets": false}'


@pytest.mark.slow
def test_analytic_plot_writes_the_papers_figures(tmp_path, capsys, drawn):
    from contactbench.cli.main import main

    out = tmp_path / "fig5.png"
    assert main(["analytic", "plot", "--states", "E1,E4,E5", "--sample", "E5", "--out", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    (fig,) = drawn
    titles = [ax.get_title() for ax in fig.axes]
    # the paper's figure 5: the single-contact states' regions in (c) and (d), every state's DGr in (e)/(f)
    assert any(t.startswith("(c) E1") for t in titles) and any(t.startswith("(d) E4") for t in titles)
    legends = {t.get_text() for ax in fig.axes if ax.get_legend() for t in ax.get_legend().get_texts()}
    assert {"DGr of E1", "DGr of E4", "DGr of E5", "sensed wrench"} <= legends
    assert "task 'paper'" in fig._suptitle.get_text()
    other = tmp_path / "ch.png"
    assert main(["analytic", "plot", "--task", "chamfered", "--states", "E0", "--phi", "-80",
                 "--sample", "0,0.02,-90,-5,0.1,0.01", "--out", str(other)]) == 0
    assert other.exists()
    assert main(["analytic", "plot", "--sample", "1,2,3", "--out", str(tmp_path / "x.png")]) == 2
    assert "six numbers" in capsys.readouterr().err
    assert main(["analytic", "plot", "--states", "E9", "--out", str(tmp_path / "y.png")]) == 2


def test_dual_point_is_the_papers_map():
    import numpy as np

    from contactbench.analytic.plotting import dual_point

    np.testing.assert_allclose(dual_point(np.array([1.0, 2.0, 0.5])), [4.0, -2.0])


def test_warnings_name_their_source():
    from contactbench.cli import main as cli_main
    import contactbench.evaluation.compare as ours

    mine = cli_main._warning_line("x", UserWarning, ours.__file__, 1)
    theirs = cli_main._warning_line("old API", DeprecationWarning,
                                    "/venv/lib/python3.11/site-packages/sqlalchemy/orm/strategies.py", 1)
    assert mine == "contactbench: warning: x\n"
    assert theirs == "warning from sqlalchemy (DeprecationWarning): old API\n"


def test_a_method_named_twice_runs_once():
    import warnings

    from contactbench.evaluation.methods import resolve_methods

    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        assert [m.name for m in resolve_methods("analytic,svm,analytic")] == ["analytic", "svm"]
    assert any("more than once" in str(w.message) for w in seen)


def test_the_install_page_and_the_help_say_the_same_demo_time():
    import re
    from pathlib import Path

    from contactbench.cli.main import build_parser

    sub = next(a for a in build_parser()._actions if a.dest == "command")
    demo_help = next(c.help for c in sub._choices_actions if c.dest == "demo")
    said = re.search(r"\((about [^)]*?) on 2 cores\)", demo_help).group(1)
    page = (Path(__file__).resolve().parents[1] / "docs" / "install.md").read_text()
    assert f"({said} on 2 cores" in page


def test_make_refuses_another_python_in_one_line(tmp_path):
    """`make demo PYTHON=python3.12` once retried a torch download five times and ended in
    ResolutionImpossible: the interpreter is checked first, and the message says what is supported
    (3.11 with both engines; 3.12 and 3.13 with MuJoCo, which it says)."""
    import shutil
    from pathlib import Path

    if shutil.which("make") is None:  # pragma: no cover - CI runs the suite through make
        import pytest

        pytest.skip("no make on this machine")
    def fake(version: str) -> str:      # answers the version check as that Python would, and can do nothing else
        path = tmp_path / f"python{version}"
        path.write_text(f"#!/bin/sh\necho {version}\n")
        path.chmod(0o755)
        return str(path)

    root = Path(__file__).resolve().parents[1]
    venv = tmp_path / "venv"

    def make(python: str) -> subprocess.CompletedProcess:
        return subprocess.run(["make", "-C", str(root), "venv", f"PYTHON={python}", f"VENV={venv}"],
                              capture_output=True, text=True, timeout=60)

    for python in (fake("3.10"), str(tmp_path / "no-such-python")):
        run = make(python)
        assert run.returncode != 0 and "needs Python 3.11 (both engines), 3.12 or 3.13 (MuJoCo)" in run.stderr
        assert not venv.exists()
    assert "is 3.10;" in make(fake("3.10")).stderr
    said = make(fake("3.13")).stdout         # accepted (the fake then fails to make the venv)
    assert "Python 3.13: pybullet has no wheels past 3.11, so the cell runs in MuJoCo" in said


def test_every_help_text_names_only_commands_that_exist():
    """Walk every command's --help: each `contactbench WORD` it mentions is a command."""
    import argparse
    import re

    from contactbench.cli.main import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    commands = set(sub.choices)
    texts = [parser.format_help()] + [p.format_help() for p in sub.choices.values()]
    for p in sub.choices.values():     # command groups (task show, dataset info, ...)
        texts += [q.format_help() for a in p._actions if isinstance(a, argparse._SubParsersAction)
                  for q in a.choices.values()]
    named = {w for text in texts for w in re.findall(r"contactbench ([a-z][a-z-]*)", " ".join(text.split()))}
    assert named and named <= commands, sorted(named - commands)


def test_one_concept_one_spelling_and_the_earlier_names_still_read():
    """Issue 47's command-line language: a dataset folder is --data DIR everywhere (dataset info and
    plot take it too), a list of methods is --methods (execute reads it as --method did), the number
    of free samples to tare on is --tare K (classify, stream, compare) and generate's sensor offset
    --offset K (--bias K was each one's earlier name: tests/test_conventions.py), and every command's
    default --workers is the same (two, or fewer cores)."""
    from contactbench.cli.main import build_parser
    from contactbench.workers import default_workers

    p = build_parser()
    assert p.parse_args(["dataset", "info", "--data", "d"]).data == "d"
    assert p.parse_args(["dataset", "info", "d"]).path == "d"
    assert p.parse_args(["execute", "--plan", "x.json", "--methods", "mlp,gru", "--episodes", "1", "--seed", "0"]).method == "mlp,gru"
    for words in (["classify", "--model", "m", "--log", "l.csv"], ["stream", "--model", "m"], ["compare", "--data", "d"]):
        assert p.parse_args([*words, "--tare", "5"]).bias == 5
    assert p.parse_args(["generate", "--episodes", "1", "--out", "o"]).workers is None   # default_workers() then
    assert 1 <= default_workers() <= 2
    assert "MuJoCo" in next(a for a in p._subparsers._group_actions[0].choices["generate"].description.split("(") if "MuJoCo" in a)


def test_dataset_info_refuses_two_folders_in_one_line(tiny_dataset, tmp_path, capsys):
    assert main(["dataset", "info", str(tiny_dataset.path), "--data", str(tmp_path)]) == 2
    assert "give one" in capsys.readouterr().err
    assert main(["dataset", "info", "--data", str(tiny_dataset.path)]) == 0
