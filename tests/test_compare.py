"""The comparison: same rows for every method, MLflow runs, the report, errors."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest

from contactbench.analytic import AnalyticClassifier
from contactbench.cli.main import main
from contactbench.evaluation.scoring import ANALYTIC_METRICS, METRIC_NAMES
from contactbench.evaluation.compare import compare
from contactbench.datasets import DatasetError, generate
from contactbench.errors import ContactBenchError
from contactbench.evaluation.methods import DEFAULT_METHODS, METHODS, Settings
from contactbench.evaluation.report import terminal_table
from contactbench.evaluation.results import ComparisonResults

pytestmark = pytest.mark.slow   # every method trained and scored, MLflow

TINY = Settings(svm_max_train=600, hgb_max_iter=30, mlp_hidden=(32,), mlp_epochs=10, gru_window=4, gru_hidden=16,
                gru_epochs=4)


@pytest.fixture(scope="module")
def run(learned_extra, tiny_dataset, tmp_path_factory):
    import mlflow

    base = tmp_path_factory.mktemp("cmp")
    ood = generate(base / "ood", 3, seed=9, deviations="per-vertex", progress=False)
    uri = f"sqlite:///{base / 'mlflow.db'}"
    with pytest.warns(UserWarning):   # too few hard-ambiguity rows in a tiny dataset: said, not hidden
        c = compare(tiny_dataset.path, ood=ood.path, out=base / "report", tracking_uri=uri, experiment="t",
                    settings=TINY, efficiency=(0.5, 1.0), n_boot=100, log=lambda *_: None)
    yield c, uri
    mlflow.set_tracking_uri(None)


def test_one_parent_run_with_a_nested_run_per_method(run):
    from mlflow.tracking import MlflowClient

    c, uri = run
    client = MlflowClient(tracking_uri=uri)
    parent = client.get_run(c.parent_run_id)
    assert parent.data.params["content_hash"] == c.results.content_hash
    inputs = parent.inputs.dataset_inputs
    assert len(inputs) == 1 and inputs[0].dataset.digest == c.results.content_hash[:36]
    children = client.search_runs([parent.info.experiment_id],
                                  filter_string=f"tags.mlflow.parentRunId = '{c.parent_run_id}'")
    assert sorted(r.data.tags["mlflow.runName"] for r in children) == sorted(DEFAULT_METHODS)
    for r in children:
        name = r.data.tags["mlflow.runName"]
        mine = c.results.methods[name].metrics
        # a metric of an empty subset is NaN, and MLflow is given finite numbers only
        expected = {m for m in METRIC_NAMES if np.isfinite(mine[m])} | {"accuracy_lo", "accuracy_hi", "ood_accuracy"}
        if METHODS[name].analytic:
            expected |= set(ANALYTIC_METRICS)
        assert expected <= set(r.data.metrics), (name, expected - set(r.data.metrics))
        # the report's numbers are the logged ones
        logged = r.data.metrics
        for k, v in mine.items():
            if np.isfinite(v):
                assert logged[k] == pytest.approx(v, rel=1e-12, abs=1e-12), (name, k)
        arts = {a.path for a in client.list_artifacts(r.info.run_id)}
        assert {"model", "per_state.json", "figures"} <= arts


def test_report_and_results_agree(run):
    c, _ = run
    results = json.loads((c.out / "results.json").read_text())
    report = c.report.read_text()
    for name, e in results["methods"].items():
        m = e["metrics"]
        assert f"| `{name}` | {m['accuracy']:.3f} [{m['accuracy_lo']:.3f}, {m['accuracy_hi']:.3f}]" in report
    for fig in ("accuracy.png", "efficiency.png", f"confusion-{DEFAULT_METHODS[0]}.png"):
        assert (c.out / fig).stat().st_size > 5_000
    assert "Where the ambiguity lies" in report and "not meaningful" in report
    assert not list(c.out.parent.glob(".report.partial-*"))
    # the first screen answers the question: the best, each method's paired difference, what the sample allows
    first = report.split("## The data", 1)[0]
    paired = results["paired"]["accuracy"]
    best = paired["best"]
    assert f"best `{best}` {paired['methods'][best]['value']:.3f}" in first
    other = next(n for n in paired["methods"] if n != best)
    e = paired["methods"][other]
    def bound(x):   # an adjusted interval from too few draws has no bounds: shown as –
        return f"{x:.3f}" if np.isfinite(x) else "–"

    assert f"| `{other}` | {e['value']:.3f} ({e['diff']:+.3f} [{bound(e['diff_lo'])}, {bound(e['diff_hi'])}]" in first
    assert "**Small test split**" in first and "nothing is called significant" in first
    eff = results["efficiency"]
    # every method is refitted on the subsets, the analytic ones too (their prior is learned)
    assert not eff["methods"]["analytic"]["flat"] and len(eff["methods"]["analytic"]["accuracy"]) == 2
    assert len(eff["methods"]["mlp"]["accuracy"]) == 2


def test_results_json_reads_back_as_the_typed_results(run):
    c, _ = run
    back = ComparisonResults.read(c.out / "results.json")
    assert json.dumps(back.to_dict(), sort_keys=True) == json.dumps(c.results.to_dict(), sort_keys=True)
    assert list(back.methods) == list(c.results.methods) and back.efficiency.points == c.results.efficiency.points
    assert terminal_table(back) == terminal_table(c.results)


def test_every_method_scored_the_test_split(run, tiny_splits, tiny_dataset):
    """Counted from the dataset, not from the comparison's own bookkeeping: each method's
    confusion rows are the test split's true-state counts, and its hard-ambiguity rows are those
    in contact with several analytic candidates."""
    c, _ = run
    X, y, _ = tiny_splits["test"]
    truth = dict(zip(*np.unique(y, return_counts=True)))
    Xt, yt, _ = tiny_splits["train"]
    reference = AnalyticClassifier(tiny_dataset.task).fit(Xt, yt)
    several = reference.candidates(X).sum(axis=1) > 1
    hard = int((several & (y != "E0")).sum())
    defeating = int((several & (y != "E0") & (reference.predict(X) != y)).sum())   # the prior is wrong there
    assert 0 < hard < several.sum()             # the free-space rows with several candidates are left out
    assert c.results.rows["test"] == len(y)
    for name, e in c.results.methods.items():
        rows = dict(zip(e.confusion_labels, np.asarray(e.confusion).sum(axis=1)))
        assert {s: n for s, n in rows.items() if n} == truth, name
        assert e.metrics["hard_ambiguity_count"] == hard, name
        assert e.metrics["prior_defeating_count"] == defeating, name
    # analytic answers the prior: right on every hard row but the prior-defeating ones
    a = c.results.methods["analytic"].metrics
    assert a["hard_ambiguity_accuracy"] == pytest.approx(1 - defeating / hard)


def test_errors_are_clear(tiny_dataset, tmp_path, capsys):
    with pytest.raises(ContactBenchError, match="unknown method 'svn'.*did you mean 'svm'"):
        compare(tiny_dataset.path, methods="svn", out=tmp_path / "x", tracking_uri=f"sqlite:///{tmp_path}/m.db")
    with pytest.raises(DatasetError, match="no dataset"):
        compare(tmp_path / "missing", out=tmp_path / "x", tracking_uri=f"sqlite:///{tmp_path}/m.db")
    t0 = time.perf_counter()
    with pytest.raises(ContactBenchError, match="tracking store 'http://127.0.0.1:9' cannot be used"):
        compare(tiny_dataset.path, methods="analytic", out=tmp_path / "y", tracking_uri="http://127.0.0.1:9")
    assert time.perf_counter() - t0 < 60
    assert not (tmp_path / "y").exists()          # nothing was written for a failed run
    assert main(["compare", "--data", str(tiny_dataset.path), "--methods", "nope"]) == 2
    assert "Known: analytic-config" in capsys.readouterr().err


def test_compare_takes_the_settings_from_a_file(tmp_path):
    (tmp_path / "s.toml").write_text("svm_max_train = 1234\ngru_epochs = 3\nmlp_hidden = [16, 8]\n")
    s = Settings.from_toml(tmp_path / "s.toml")
    assert (s.svm_max_train, s.gru_epochs, s.mlp_hidden) == (1234, 3, (16, 8))
    (tmp_path / "bad.toml").write_text("svm_cap = 3\n")
    with pytest.raises(ContactBenchError, match="unknown keys.*svm_cap"):
        Settings.from_toml(tmp_path / "bad.toml")


@pytest.mark.requires("torch")
def test_the_robust_gates_and_the_ablations_run_by_name_on_their_learner_s_fit(tiny_dataset):
    """Every method of issue 44 builds from its name, takes its learner's fit as is (the same
    numbers as fitting it alone) and answers over the catalogue; its stream gives the batch's."""
    from contactbench.evaluation.scoring import fit_method, predict_rows, scored_rows
    from contactbench.evaluation.methods import ROBUST
    from contactbench.learned.streaming import stream

    task = tiny_dataset.task
    train, val, test = (scored_rows(tiny_dataset.rows(s), task) for s in ("train", "val", "test"))
    shared: dict = {}
    first = test.episode == test.episode[0]
    for name in ROBUST:
        m = METHODS[name]
        assert name not in DEFAULT_METHODS and m.learner in ("mlp", "gru")
        model, _ = fit_method(m, task, TINY, train, val, shared)
        pred, proba, _ = predict_rows(model, m, test)
        assert set(pred) <= set(task.state_order) and np.allclose(proba.sum(axis=1), 1.0), name
        if name in ("hybrid-mlp+online-tare", "mlp+hmm"):      # fitted alone: the learner fitted anew, same numbers
            alone, _ = fit_method(m, task, TINY, train, val, None)
            np.testing.assert_allclose(predict_rows(alone, m, test)[1], proba, rtol=1e-6, atol=1e-9, err_msg=name)
        s = stream(model)
        online = np.array([s.update(x)[1] for x in test.X[first]])
        np.testing.assert_allclose(online, proba[first], rtol=1e-5, atol=1e-6, err_msg=name)
    assert set(shared) == {"mlp", "gru"}
