"""Never destroy what a user has (contactbench.outputs): every command that writes refuses a
user's folder, an input, and an existing output without --overwrite, leaving every file byte for
byte; --overwrite replaces only the command's own unchanged files; make clean removes build
artefacts only."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

from contactbench.cli.main import main
from contactbench.errors import ContactBenchError
from contactbench.outputs import LEDGER, claim_file, claim_folder, output_file

ROOT = Path(__file__).resolve().parent.parent


def snapshot(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` (hidden ones included) and its bytes."""
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def refused(argv: list[str], capsys) -> str:
    """Run the command line in process; it must refuse (exit 2) with one line and no traceback."""
    try:
        code = main(argv)
    except SystemExit as exc:     # argparse's own refusals
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2, (argv, err)
    assert "Traceback" not in err
    assert "error:" in err.strip().splitlines()[-1], err
    return err.strip().splitlines()[-1]


# ------------------------------------------------------------------ the rule itself
def test_a_folder_of_the_user_s_is_refused_and_an_empty_one_taken(tmp_path):
    user = tmp_path / "user"
    user.mkdir()
    (user / "notes.txt").write_text("mine")
    with pytest.raises(ContactBenchError, match=r"did not make \(it holds notes.txt\)"):
        claim_folder(user, "compare", overwrite=True)
    empty = tmp_path / "empty"
    empty.mkdir()
    with claim_folder(empty, "study", resume=True):
        pass
    assert (empty / LEDGER).exists()
    with pytest.raises(ContactBenchError, match="holds the output of `contactbench study`"):
        claim_folder(empty, "generate", resume=True)


def test_an_output_that_is_holds_or_lies_inside_an_input_is_refused(tmp_path):
    data = tmp_path / "ds"
    data.mkdir()
    for out, why in ((data, "is the input"), (data / "sub", "lies inside the input"), (tmp_path, "holds the input")):
        with pytest.raises(ContactBenchError, match=why):
            claim_folder(out, "compare", inputs=(("--data", data),))
        with pytest.raises(ContactBenchError, match=why):
            claim_file(out, "export", inputs=(("--data", data),))


def test_overwrite_replaces_the_command_s_own_files_only(tmp_path):
    out = tmp_path / "out"
    with claim_folder(out, "compare", staged=True) as folder:
        (folder.work / "report.md").write_text("first")
        (folder.work / "models").mkdir()
        (folder.work / "models" / "old.skops").write_text("model")
    (out / "notes.txt").write_text("the user's")
    with pytest.raises(ContactBenchError, match="give --overwrite"):
        claim_folder(out, "compare", staged=True)
    with claim_folder(out, "compare", overwrite=True, staged=True) as folder:
        (folder.work / "report.md").write_text("second")
    assert (out / "report.md").read_text() == "second"
    assert (out / "notes.txt").read_text() == "the user's"
    assert not (out / "models").exists()              # the earlier run's own file, and its emptied folder
    (out / "report.md").write_text("edited by the user")
    with pytest.raises(ContactBenchError, match="report.md was changed since"):
        claim_folder(out, "compare", overwrite=True, staged=True)
    assert (out / "report.md").read_text() == "edited by the user"


def test_a_failed_staged_run_leaves_the_old_output_or_no_folder(tmp_path):
    out = tmp_path / "model"
    with pytest.raises(RuntimeError):
        with claim_folder(out, "train", staged=True) as folder:
            (folder.work / "half").write_text("x")
            raise RuntimeError("the fit failed")
    assert not out.exists() and list(tmp_path.iterdir()) == []
    with claim_folder(out, "train", staged=True) as folder:
        (folder.work / "manifest.json").write_text("{}")
    before = snapshot(out)
    with pytest.raises(RuntimeError):
        with claim_folder(out, "train", overwrite=True, staged=True) as folder:
            raise RuntimeError("the fit failed")
    assert snapshot(out) == before and sorted(p.name for p in tmp_path.iterdir()) == ["model"]


def test_a_file_is_replaced_only_when_the_command_wrote_it_unchanged(tmp_path):
    mine = tmp_path / "mynotes.csv"
    mine.write_text("a,b\n")
    with pytest.raises(ContactBenchError, match="was not written by `contactbench classify`"):
        claim_file(mine, "classify", overwrite=True)
    f = tmp_path / "log.states.csv"
    with output_file(f, "classify") as path:
        path.write_text("state\nE0\n")
    with pytest.raises(ContactBenchError, match="exists; give --overwrite"):
        claim_file(f, "classify")
    with pytest.raises(ContactBenchError, match="not written by `contactbench export`"):
        claim_file(f, "export", overwrite=True)
    assert claim_file(f, "classify", overwrite=True) == f
    f.write_text("state\nE1\n")
    with pytest.raises(ContactBenchError, match="changed since"):
        claim_file(f, "classify", overwrite=True)
    assert mine.read_text() == "a,b\n"


# --------------------------------------------- every command that writes, against a user's folder
@pytest.fixture
def user_folder(tmp_path, tiny_dataset, monkeypatch):
    """The working folder of a user: notes, a dataset, a log, a task file, a plan, and files of the
    user's under the names that a command's copies (--results) and the UI's store take."""
    from contactbench.datasets.robotlog import export_log

    user = tmp_path / "user"
    (user / "sub").mkdir(parents=True)
    (user / "notes.txt").write_text("my notes\n")
    (user / "sub" / "more.txt").write_text("more\n")
    shutil.copytree(tiny_dataset.path, user / "ds")
    export_log(tiny_dataset, user / "log.csv")
    shutil.copy(ROOT / "contactbench" / "tasks" / "paper.toml", user / "task.toml")
    shutil.copy(ROOT / "benchmarks" / "results" / "plan-paper.json", user / "plan.json")
    for name in ("execution-paper.json", "study.md", "mlflow.db"):   # the user's, under names commands write
        (user / name).write_text(f"the user's {name}\n")
    monkeypatch.chdir(user)
    return user


def test_no_command_destroys_a_user_s_file_or_an_input(user_folder, capsys, trained):
    """Every subcommand that takes --out (or --results, --plot, --pidfile), aimed at the user's
    folder, the working folder, an input, a path inside one, or a file of the user's: refused
    with one line, before any work, and every file survives byte for byte."""
    before, model_before = snapshot(user_folder), snapshot(trained)
    model = str(trained)
    cases = [
        ["compare", "--data", "ds", "--out", "."],
        ["compare", "--data", "ds", "--out", str(user_folder)],
        ["compare", "--data", "ds", "--out", "ds"],
        ["compare", "--data", "ds", "--out", "ds/report"],
        ["compare", "--data", "ds", "--out", "sub", "--overwrite"],
        ["demo", "--out", "."],
        ["demo", "--out", "sub", "--overwrite"],
        ["train", "--data", "ds", "--method", "analytic", "--out", "."],
        ["train", "--data", "ds", "--method", "analytic", "--out", "ds"],
        ["train", "--data", "ds", "--method", "analytic", "--out", "sub", "--overwrite"],
        ["generate", "--episodes", "1", "--out", "."],
        ["generate", "--episodes", "1", "--out", "sub"],
        ["generate", "--episodes", "1", "--out", "task.toml", "--task", "task.toml"],
        ["study", "--out", "."],
        ["study", "--out", "sub"],
        ["study", "--out", "ds"],
        ["study", "--out", "st", "--results", "."],
        ["study", "--out", "st", "--results", ".", "--overwrite", "--report-only"],
        ["execute", "--plan", "plan.json", "--out", "."],
        ["execute", "--plan", "plan.json", "--out", "plan.json"],
        ["execute", "--plan", "plan.json", "--out", "ex", "--data", "ds", "--results", "."],
        ["execute", "--plan", "plan.json", "--out", "ex", "--results", ".", "--overwrite"],
        ["plan", "--out", "notes.txt"],
        ["plan", "--out", "task.toml", "--task", "task.toml"],
        *(["classify", "--model", model, "--log", "log.csv", "--prefix", "pred_", *more] for more in (
            ["--out", "notes.txt"], ["--out", "notes.txt", "--overwrite"], ["--out", "log.csv", "--overwrite"],
            ["--out", f"{model}/x.csv"], ["--out", "new.csv", "--plot", "notes.txt"])),
        ["export", "--data", "ds", "--out", "notes.txt", "--overwrite"],
        ["export", "--data", "ds", "--out", "ds/log.csv"],
        ["task", "plot", "--out", "notes.txt", "--overwrite"],
        ["analytic", "plot", "--states", "E1", "--out", "notes.txt"],
        ["dataset", "plot", "ds", "--episode", "0", "--out", "ds/episode-0.png"],
        ["dataset", "plot", "ds", "--episode", "0", "--out", "notes.txt", "--overwrite"],
        ["ui", "start", "--store", "mlflow.db", "--pidfile", "notes.txt"],
        ["ui", "stop", "--pidfile", "notes.txt"],
    ]
    for argv in cases:
        refused(argv, capsys)
        assert snapshot(user_folder) == before and snapshot(trained) == model_before, argv
    assert sorted(p.name for p in user_folder.iterdir()) == sorted(
        ["notes.txt", "sub", "ds", "log.csv", "task.toml", "plan.json", "execution-paper.json", "study.md", "mlflow.db"])


def test_a_rerun_is_refused_without_overwrite_and_replaces_only_its_own(user_folder, capsys):
    """train into a folder twice: refused, then --overwrite replaces the model (an mlp can no
    longer silently become an svm), keeping the user's file put in it; classify's default output
    likewise."""
    assert main(["train", "--data", "ds", "--method", "analytic", "--out", "model"]) == 0
    (Path("model") / "README.txt").write_text("my note on this model\n")
    first = (Path("model") / "manifest.json").read_bytes()
    assert "give --overwrite" in refused(["train", "--data", "ds", "--method", "analytic+tare", "--out", "model"],
                                         capsys)
    assert (Path("model") / "manifest.json").read_bytes() == first
    assert main(["train", "--data", "ds", "--method", "analytic+tare", "--out", "model", "--overwrite"]) == 0
    assert '"method": "analytic+tare"' in (Path("model") / "manifest.json").read_text()
    assert (Path("model") / "README.txt").read_text() == "my note on this model\n"
    assert main(["classify", "--model", "model", "--log", "log.csv", "--prefix", "pred_"]) == 0
    assert "give --overwrite" in refused(["classify", "--model", "model", "--log", "log.csv", "--prefix", "pred_"],
                                         capsys)
    assert main(["classify", "--model", "model", "--log", "log.csv", "--prefix", "pred_", "--overwrite"]) == 0
    assert Path("notes.txt").read_text() == "my notes\n"


def test_make_clean_removes_build_artefacts_only(tmp_path):
    shutil.copy(ROOT / "Makefile", tmp_path / "Makefile")
    for folder in (".venv/bin", "contactbench/__pycache__", "contactbench.egg-info", ".pytest_cache"):
        (tmp_path / folder).mkdir(parents=True)
        (tmp_path / folder / "f").write_text("build")
    keep = {"contactbench-demo/report/report.md": "a demo's report", "contactbench-task.png": "a figure",
            "comparison/results.json": "{}", "notes.txt": "mine", "contactbench/module.py": "code"}
    for name, text in keep.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text(text)
    # a make of its own: not the variables of a `make test VENV=...` this suite may run under
    env = {k: v for k, v in os.environ.items() if k not in ("MAKEFLAGS", "MFLAGS", "MAKELEVEL", "MAKEOVERRIDES")}
    run = subprocess.run(["make", "clean", "VENV=.venv"], cwd=tmp_path, capture_output=True, text=True, env=env)
    assert run.returncode == 0, run.stderr
    for name, text in keep.items():
        assert (tmp_path / name).read_text() == text, name
    for folder in (".venv", "contactbench/__pycache__", "contactbench.egg-info", ".pytest_cache"):
        assert not (tmp_path / folder).exists(), folder
    for target in ("demo", "test"):   # the others remove nothing (make -n: what each would run)
        dry = subprocess.run(["make", "-n", target], cwd=tmp_path, capture_output=True, text=True, env=env).stdout
        assert "rm " not in dry, (target, dry)
