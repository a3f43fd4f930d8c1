"""The core runs without the extras: with torch, pybullet, mujoco, numba, mlflow, matplotlib and skops made
unimportable, the task, the catalogue, the analytic classifier, the observation model, a dataset
and a robot log all work, and each missing extra is one message naming it."""

from __future__ import annotations

import subprocess
import sys
import textwrap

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
