"""The core runs without the extras: with torch, pybullet, mujoco, numba, mlflow, matplotlib and skops made
unimportable, the task, the catalogue, the analytic classifier, the observation model, a dataset
and a robot log all work, and each missing extra is one message naming it."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

BLOCK = textwrap.dedent("""
    import importlib.abc, sys
    BLOCKED = {"torch", "pybullet", "pybullet_utils", "mujoco", "numba", "mlflow", "matplotlib", "skops"}

    class Absent(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path, target=None):
            if name.split(".")[0] in BLOCKED:
                raise ModuleNotFoundError(f"No module named {name!r}", name=name)

    sys.meta_path.insert(0, Absent())
""")


def _run(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", BLOCK + textwrap.dedent(code)], capture_output=True, text=True,
                          timeout=300)


@pytest.mark.slow
def test_the_core_works_without_the_extras(tiny_dataset, tmp_path):
    run = _run(f"""
        import numpy as np, pandas as pd
        from contactbench import Task
        from contactbench.analytic import AnalyticClassifier
        from contactbench.analytic.likelihood import WrenchLikelihood
        from contactbench.datasets import load
        from contactbench.datasets.robotlog import read_log
        from contactbench.extras import MissingExtra

        task = Task.paper()
        assert len(task.states) > 40 and task.graph.neighbours("E1")
        ds = load({str(tiny_dataset.path)!r})
        X, y = ds.X("train", trainable=True), ds.y("train", trainable=True)
        clf = AnalyticClassifier(task).fit(X, y)
        assert (clf.predict(X) == y).mean() > 0.8
        assert np.isfinite(WrenchLikelihood(task).fit(X, y).log_likelihood(X[:20], clf.candidates(X[:20]))).any()
        log = pd.DataFrame({{"time": [0.0, 0.02], "x": 0.0, "y": 0.1, "phi": -1.5, "fx": 0.0, "fy": 0.0, "tau": 0.0}})
        assert read_log(log).sensed.shape == (2, 6)
        for needs in ("torch", "pybullet", "mujoco", "numba", "mlflow", "matplotlib", "skops"):
            assert needs not in sys.modules, needs
        from contactbench.learned import MLPClassifier
        try:
            MLPClassifier(task, epochs=1).fit(X, y)
        except MissingExtra as exc:
            print("learned:", exc)
        from contactbench.datasets import generate
        try:
            generate({str(tmp_path / "d")!r}, 1, 0, progress=False)
        except MissingExtra as exc:
            print("sim:", exc)
    """)
    assert run.returncode == 0, run.stderr
    assert "learned: this needs torch, which comes with the extra [learned]" in run.stdout
    assert "sim: this needs pybullet, which comes with the extra [sim]" in run.stdout
    assert not (tmp_path / "d").exists()                  # refused before anything was written


def test_the_command_line_names_the_missing_extra(tmp_path):
    run = _run(f"""
        from contactbench.cli.main import main
        assert main(["task", "show"]) == 0
        sys.exit(main(["generate", "--episodes", "1", "--out", {str(tmp_path / "d")!r}]))
    """)
    assert run.returncode == 2, run.stderr
    assert "contactbench: error: this needs pybullet, which comes with the extra [sim]" in run.stderr
    assert "Traceback" not in run.stderr and not (tmp_path / "d").exists()


@pytest.mark.slow
def test_the_core_trains_saves_and_classifies_with_the_analytic_methods(tiny_dataset, tmp_path):
    """Without skops and torch (and every other extra): `train` writes an analytic model folder
    of JSON, and `classify` reads it back and labels a log."""
    run = _run(f"""
        import json
        from pathlib import Path
        from contactbench.cli.main import main
        from contactbench.datasets import load
        from contactbench.datasets.robotlog import export_log

        tmp = Path({str(tmp_path)!r})
        export_log(load({str(tiny_dataset.path)!r}), tmp / "log.csv", split="test")
        for name in ("analytic", "analytic+tare"):
            folder = tmp / name.replace("+", "-")
            assert main(["train", "--data", {str(tiny_dataset.path)!r}, "--method", name, "--out", str(folder)]) == 0
            assert not list(folder.rglob("*.skops")) and not list(folder.rglob("*.pt"))
            out = tmp / f"{{folder.name}}.csv"
            assert main(["classify", "--model", str(folder), "--log", str(tmp / "log.csv"), "--prefix", "pred_",
                         "--out", str(out)]) == 0
            print(name, out.read_text().splitlines()[0].split(",")[-4:])
        for needs in ("torch", "skops", "mlflow", "matplotlib"):
            assert needs not in sys.modules, needs
        sys.exit(main(["train", "--data", {str(tiny_dataset.path)!r}, "--method", "svm", "--out", str(tmp / "svm")]))
    """)
    assert run.returncode == 2, run.stderr
    assert "analytic " in run.stdout and "analytic+tare " in run.stdout
    assert "contactbench: error: this needs skops, which comes with the extra [learned]" in run.stderr
    assert "Traceback" not in run.stderr and not (tmp_path / "svm").exists()


@pytest.mark.slow
def test_the_demo_without_torch_runs_what_it_can_and_says_what_it_left_out(tmp_path):
    """torch and skops absent (the [learned] extra not installed): the demo leaves out the methods
    that need them, says which and why, and writes its report; compare refuses a named one."""
    run = _run(f"""
        BLOCKED.clear(); BLOCKED.update({{"torch", "skops"}})
        from pathlib import Path
        import contactbench.evaluation.demo as demo
        from contactbench.cli.main import main

        demo.EPISODES, demo.OOD_EPISODES, demo.EFFICIENCY = 20, 4, (1.0,)
        out = Path({str(tmp_path / "demo")!r})
        assert main(["demo", "--out", str(out)]) == 0
        report = (out / "report" / "report.md").read_text()
        assert "Left out, their packages not installed here: " in report
        code = main(["compare", "--data", str(out / "data"), "--methods", "analytic,mlp", "--out", str(out / "c")])
        assert code == 2 and not (out / "c").exists()
    """)
    assert run.returncode == 0, run.stderr[-3000:]
    assert "[methods] left out, their packages not installed: svm, hgb: this needs skops" in run.stdout
    assert "mlp, gru, gru-episode, hybrid-mlp" in run.stdout and "this needs torch, which comes with" in run.stdout
    assert "analytic+particles" in run.stdout          # what it can run, it ran
    assert "contactbench: error: cannot run mlp: this needs torch" in run.stderr
