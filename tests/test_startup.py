"""Start-up (issue 46): a saved analytic model answers without scikit-learn, numba or torch
(benchmarks/startup.py times it), and with the estimator's numbers."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pandas as pd

from contactbench.analytic.model import AnalyticAnswers
from contactbench.datasets.robotlog import LOG_COLUMNS, export_log
from contactbench.serving.models import load_served, load_trained

HEAVY = ("sklearn", "numba", "torch", "skops", "mlflow", "scipy.stats")


def test_a_saved_analytic_model_answers_as_the_estimator(tiny_dataset, trained):
    served, _ = load_served(trained)
    model, _ = load_trained(trained)
    assert isinstance(served, AnalyticAnswers) and type(model).__name__ == "AnalyticClassifier"
    X = tiny_dataset.rows("test")[["x", "y", "phi", "fx", "fy", "tau"]].to_numpy(float)
    assert np.array_equal(served.predict_proba(X), model.predict_proba(X))
    assert np.array_equal(served.predict(X), model.predict(X))
    assert np.array_equal(served.candidates(X), model.candidates(X))
    served.compiled = False                                   # numpy's test, as a short log gets it
    assert np.array_equal(served.candidates(X), model.candidates(X, compiled=False))
    a, b = served.stream(), model.stream()
    for x in X[:20]:
        (sa, pa), (sb, pb) = a.update(x), b.update(x)
        assert sa == sb and np.array_equal(pa, pb)


def test_classifying_a_short_log_imports_only_what_an_analytic_model_needs(tiny_dataset, trained, tmp_path):
    export_log(tiny_dataset, tmp_path / "full.csv", split="test")
    pd.read_csv(tmp_path / "full.csv")[["trial", *LOG_COLUMNS]].head(10).to_csv(tmp_path / "log.csv", index=False)
    script = ("import sys, json; from contactbench.cli.main import main; "
              f"code = main(['classify', '--model', {str(trained)!r}, '--log', {str(tmp_path / 'log.csv')!r}, "
              f"'--out', {str(tmp_path / 'out.csv')!r}]); "
              f"print(json.dumps([code, [m for m in {list(HEAVY)!r} if m in sys.modules]]))")
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True)
    code, heavy = json.loads(done.stdout.strip().splitlines()[-1])
    assert code == 0 and heavy == []
    out = pd.read_csv(tmp_path / "out.csv")
    assert len(out) == 10 and out["state"].notna().all()
