"""The study on a tiny configuration: cells, per-row files, resume, MLflow, the aggregate."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from conftest import needs_canonical

from contactbench.cli.main import main
from contactbench.evaluation.metrics import detection_delays, detection_scores, balanced_accuracy
from contactbench.evaluation.statistics import holm, paired_bootstrap
from contactbench.study import StudyConfig
from contactbench.datasets import load
from contactbench.datasets.conditions import Conditions
from contactbench.outputs import claim_folder
from contactbench.errors import ContactBenchError
from contactbench.task import Task

pytestmark = pytest.mark.slow   # a study in a module fixture, its resumes and copies

WIDE = Path(__file__).parents[1] / "benchmarks" / "tasks" / "paper-wide.toml"
ENGINE = Conditions().to_dict()     # what a record adds for this install's engine: {} in PyBullet, else its name
TINY = """
tasks = ["paper"]
dataset_seeds = [3, 4]
episodes = 10
training_seeds = [0, 1]
methods = ["analytic", "analytic-uniform", "analytic+bayes", "mlp"]
n_boot = 200
workers = 1

[settings]
mlp_hidden = [16]
mlp_epochs = 3

[[conditions]]
name = "wide"
transfer = "tasks/paper-wide.toml"   # relative to this file

[tuning]
trials = 2
episodes = 5

[tuning.grid.mlp]
lr = [1e-3, 3e-2]

[tuning.grid."analytic+bayes"]
smoothing = [1.0, 30.0]
"""


@pytest.fixture(scope="module")
def study(learned_extra, tmp_path_factory):
    base = tmp_path_factory.mktemp("study")
    (base / "tiny.toml").write_text(TINY)
    (base / "tasks").mkdir()
    (base / "tasks" / "paper-wide.toml").write_text(WIDE.read_text())
    out = base / "out"
    assert main(["study", "--config", str(base / "tiny.toml"), "--out", str(out), "--quiet",
                 "--results", str(base / "results")]) == 0
    return base, out


def _cells(out):
    return sorted((out / "cells" / "paper").glob("s*/*.json"))


def _own_copy(study, tmp_path):
    """A copy of the module's study, for a test that changes its folder: the module's study
    stays as the fixture made it, so every test runs alone and in any order. The transfer task
    and the configuration keep their places beside the copy (config.json names ../tasks/)."""
    import shutil

    base, out = study
    shutil.copytree(base / "tasks", tmp_path / "tasks")
    shutil.copyfile(base / "tiny.toml", tmp_path / "tiny.toml")
    shutil.copytree(out, tmp_path / "out")
    return tmp_path, tmp_path / "out"


def test_every_cell_leaves_its_rows_and_metrics(study):
    base, out = study
    config = StudyConfig.from_toml(base / "tiny.toml")
    # mlp with both training seeds on the first dataset seed, with the first elsewhere
    assert len(_cells(out)) == 2 * 3 + 2 + 1
    for path in _cells(out):
        record = json.loads(path.read_text())
        rows = pd.read_parquet(path.with_suffix(".parquet"))
        ds = load(out / "data" / f"paper-s{record['dataset_seed']}")
        test = ds.rows("test")
        test = test[test["state"].isin(ds.task.state_order)]
        assert len(rows) == len(test) == record["rows"]
        assert (rows["true"].to_numpy() == test["state"].to_numpy()).all()
        assert {"episode", "step", "pred", "top1", "p1", "candidates"} <= set(rows.columns)
        assert (rows["top1"] == rows["pred"]).all()
        # anyone can rescore the study from the rows alone: the recorded metrics, computed here by hand
        right = (rows["true"] == rows["pred"]).to_numpy()
        sets = [c.split("|") if c else [] for c in rows["candidates"]]
        hard = np.array([len(c) > 1 for c in sets]) & (rows["true"] != "E0").to_numpy()
        m = record["metrics"]
        assert m["accuracy"] == pytest.approx(right.mean())
        assert m["hard_ambiguity_accuracy"] == pytest.approx(right[hard].mean())
        assert m["analytic_soundness"] == pytest.approx(np.mean([t in c for t, c in zip(rows["true"], sets)]))
        e5 = (rows["true"] == "E5").to_numpy()
        if e5.any():
            assert m["e5_recall"] == pytest.approx(right[e5].mean())
    assert config.training_seeds_for("mlp", 3) == (0, 1) and config.training_seeds_for("mlp", 4) == (0,)
    assert (base / "results" / "study.md").read_text() == (out / "study.md").read_text()
    for name in ("scores.parquet", "intervals.parquet", "verdicts.parquet", "provenance.json"):   # copied with it
        assert (base / "results" / name).read_bytes() == (out / name).read_bytes()


def test_the_tables_hold_every_cell_s_metrics_and_the_aggregate_s_intervals(study):
    _, out = study
    results = json.loads((out / "study.json").read_text())
    assert results["tables"] == ["scores.parquet", "intervals.parquet", "verdicts.parquet"]
    scores = pd.read_parquet(out / "scores.parquet")
    cells = sorted((out / "cells").glob("*/s*/*.json"))
    assert scores[["group", "dataset_seed", "method", "training_seed"]].drop_duplicates().shape[0] == len(cells)
    for f in cells[:5]:
        cell = json.loads(f.read_text())
        mine = scores[(scores.group == cell["group"]) & (scores.dataset_seed == cell["dataset_seed"])
                      & (scores.method == cell["method"]) & (scores.training_seed == cell["training_seed"])]
        assert dict(zip(mine.metric, mine.value)) == pytest.approx(cell["metrics"], nan_ok=True)
        assert set(mine.episodes) == {pd.read_parquet(f.with_suffix(".parquet"))["episode"].nunique()}
    assert set(scores.condition) == {"nominal", "wide"}
    intervals = pd.read_parquet(out / "intervals.parquet")
    acc = results["tasks"]["paper"]["metrics"]["accuracy"]
    mine = intervals[(intervals.group == "paper") & (intervals.metric == "accuracy")]
    row = mine[mine.comparison == "best"].set_index("method")
    for name, e in acc["methods"].items():
        assert (row.loc[name, "value"], row.loc[name, "low"], row.loc[name, "high"]) == (e["value"], e["lo"], e["hi"])
        if name != acc["best"]:
            assert (row.loc[name, "difference"], row.loc[name, "p_holm"]) == (e["diff"], e["p_holm"])
    assert (row.reference == acc["best"]).all() and np.isnan(row.loc[acc["best"], "difference"])
    family = mine[mine.comparison == "learned-analytic"].iloc[0]
    d = acc["families"]["differences"]["learned-analytic"]
    assert (family.method, family.reference, family.difference, family.significant) == (
        d["of"], d["less"], d["diff"], d["significant"])
    claims = pd.read_parquet(out / "verdicts.parquet")
    best = claims[(claims.group == "paper") & (claims.metric == "accuracy") & (claims.claim == "best")].iloc[0]
    assert best.winner == acc["best"] and best.text.startswith(f"paper, accuracy: `{acc['best']}` is best")


def test_the_aggregate_answers_first_and_is_paired(study):
    _, out = study
    results = json.loads((out / "study.json").read_text())
    t = results["tasks"]["paper"]
    assert set(t["methods"]) == {"analytic", "analytic-uniform", "analytic+bayes", "mlp"}
    acc = t["metrics"]["accuracy"]
    assert acc["best"] in t["methods"] and acc["seeds"] == 2
    for name, e in acc["methods"].items():
        assert e["lo"] <= e["value"] <= e["hi"] <= 1.0
        if name != acc["best"]:
            assert e["diff"] <= 0 and e["diff_lo"] <= e["diff"] <= e["diff_hi"] and 0 < e["p_holm"] <= 1
    assert sum(e["p_best"] for e in acc["methods"].values()) == pytest.approx(1.0)
    report = (out / "study.md").read_text()
    assert report.index("The question") < report.index("The answer") < report.index("### Tables")
    assert "mlp" in t["training_spread"] and len(t["training_spread"]["mlp"]["accuracy"]) == 2


def test_a_killed_study_resumes_without_recomputing_finished_cells(study, tmp_path):
    base, out = _own_copy(study, tmp_path)
    victim = out / "cells" / "paper" / "s4" / "analytic+bayes-t0.json"
    before = {p: p.stat().st_mtime_ns for p in _cells(out) if p != victim}
    saved = json.loads(victim.read_text())
    victim.unlink()                    # as if killed after the rows, before the metrics
    assert main(["study", "--config", str(base / "tiny.toml"), "--out", str(out), "--quiet"]) == 0
    assert {p: p.stat().st_mtime_ns for p in _cells(out) if p != victim} == before
    assert json.loads(victim.read_text())["metrics"]["accuracy"] == saved["metrics"]["accuracy"]
    # each invocation's provenance, in order: the first ran every cell, the resumed one the lost one
    runs = json.loads((out / "study.json").read_text())["provenance"]
    assert [r["cells_run"] for r in runs] == [len(list((out / "cells").glob("*/s*/*.json"))), 1]
    assert all(r["peak_rss_mib"] > 0 and r["wall_seconds"] > 0 and r["cores"] and "numpy" in r["versions"]
               and r["finished"] for r in runs)
    # an invocation stopped before its end keeps its record, written as it goes, not finished
    from contactbench.provenance import Measured
    from contactbench.study.outputs import RunLedger

    ledger = RunLedger(out, Measured())
    ledger.counting(type("Bar", (), {"update": lambda self, n=1: None})()).update()
    ledger.note()
    stopped = json.loads((out / "provenance.json").read_text())
    assert len(stopped) == 3 and stopped[:2] == runs and (stopped[2]["cells_run"], stopped[2]["finished"]) == (1, False)


def test_a_finished_study_grows_training_seeds_on_every_dataset_seed_and_its_intervals_hold_them(study, tmp_path):
    base, out = _own_copy(study, tmp_path)
    before = {p: p.stat().st_mtime_ns for p in _cells(out)}
    first = json.loads((out / "study.json").read_text())["tasks"]["paper"]["metrics"]["accuracy"]["methods"]["mlp"]
    (base / "tiny.toml").write_text(TINY.replace("training_seeds = [0, 1]", 'training_seeds = [0, 1]\ntraining_seeds_on = "every"'))
    assert main(["study", "--config", str(base / "tiny.toml"), "--out", str(out), "--quiet"]) == 0
    added = sorted(set(_cells(out)) - set(before))
    assert [p.relative_to(out / "cells" / "paper").as_posix() for p in added] == ["s4/mlp-t1.json"]
    assert {p: p.stat().st_mtime_ns for p in before} == before          # nothing finished reran
    grown = json.loads((out / "study.json").read_text())["tasks"]["paper"]["metrics"]["accuracy"]["methods"]["mlp"]
    assert first["models"] == 3 and grown["models"] == 4                 # the new model is in the interval
    assert grown["spread"] >= first["spread"]
    # and on to every condition's dataset seeds: only the condition's new cells run
    def every_cell():
        return sorted((out / "cells").glob("*/s*/*.json"))

    before = {p: p.stat().st_mtime_ns for p in every_cell()}
    wide = json.loads((out / "study.json").read_text())["tasks"]["paper@wide"]["metrics"]["accuracy"]["methods"]["mlp"]
    (base / "tiny.toml").write_text(TINY.replace("training_seeds = [0, 1]", 'training_seeds = [0, 1]\ntraining_seeds_on = "all"'))
    assert main(["study", "--config", str(base / "tiny.toml"), "--out", str(out), "--quiet"]) == 0
    added = sorted(set(every_cell()) - set(before))
    assert [p.relative_to(out / "cells").as_posix() for p in added] == ["paper@wide/s3/mlp-t1.json"]
    assert {p: p.stat().st_mtime_ns for p in before} == before
    results = json.loads((out / "study.json").read_text())
    assert (wide["models"], results["tasks"]["paper@wide"]["metrics"]["accuracy"]["methods"]["mlp"]["models"]) == (1, 2)
    assert "under every condition too" in (out / "study.md").read_text()


def test_a_field_condition_trains_on_the_nominal_data_of_each_seed_and_scores_on_the_shifted(study, tmp_path):
    base, out = _own_copy(study, tmp_path)
    shifted = '\n[[conditions]]\nname = "far"\ndeviation_scale = 1.5\nseeds = 2\n'
    (base / "tiny.toml").write_text(TINY + shifted + shifted.replace('"far"', '"far-field"')
                                    + 'field = true\nmethods = ["analytic", "mlp"]\n')
    assert main(["study", "--config", str(base / "tiny.toml"), "--out", str(out), "--quiet"]) == 0
    cells = out / "cells"
    # the twin is scored on its matched condition's datasets (not generated again), with its methods only
    assert sorted(p.name for p in (out / "data").iterdir() if "far" in p.name) == ["paper@far-s3", "paper@far-s4"]
    assert sorted(p.name for p in (cells / "paper@far-field" / "s3").glob("*.json")) == ["analytic-t0.json", "mlp-t0.json"]
    for seed in (3, 4):
        nominal = json.loads((cells / "paper" / f"s{seed}" / "mlp-t0.json").read_text())
        matched = json.loads((cells / "paper@far" / f"s{seed}" / "mlp-t0.json").read_text())
        field = json.loads((cells / "paper@far-field" / f"s{seed}" / "mlp-t0.json").read_text())
        assert matched["trained_on_dataset"] == matched["content_hash"] != nominal["content_hash"]
        assert field["trained_on_dataset"] == nominal["content_hash"]
        assert field["content_hash"] == matched["content_hash"]           # the same shifted test rows
        # the field cell loads the nominal cell's fit (the same rows, method and settings) and predicts only
        assert (nominal["fit"], matched["fit"], field["fit"]) == ("fitted", "fitted", "reused")
        assert field["metrics"]["train_seconds"] == nominal["metrics"]["train_seconds"]
    # the plan counted the fits the runs made: every other cell reused one
    from contactbench.study.plan import plan_study

    plan = plan_study(StudyConfig.from_toml(base / "tiny.toml"))
    records = [json.loads(p.read_text()) for p in cells.glob("*/s*/*.json")]
    assert len(records) == len(plan.cells)
    assert sum(r["fit"] == "fitted" for r in records) == len(plan.fits) < len(plan.cells)
    results = json.loads((out / "study.json").read_text())
    assert results["tasks"]["paper@far-field"]["dataset_seeds"] == [3, 4]
    for seed in ("3", "4"):      # the report names the data each group scored and trained on
        scored = {label: results["tasks"][label]["datasets"][seed] for label in ("paper", "paper@far", "paper@far-field")}
        assert scored["paper@far-field"] == {"content_hash": scored["paper@far"]["content_hash"],
                                             "trained_on_dataset": scored["paper"]["content_hash"]}
        assert scored["paper"]["content_hash"] != scored["paper@far"]["content_hash"]
    assert results["tasks"]["paper@far-field"]["conditions"] == {"deviation_scale": 1.5, "field": True, **ENGINE}
    report = (out / "study.md").read_text()
    assert "`far-field (2 seeds)`" in report and "dataset seeds 3, 4" in report
    assert "| `analytic-uniform` |" in report and "| – |" in report     # not run in the field
    # the paired differences: field less matched, and each less the model's conditions, on the same seeds
    t, shift = results["tasks"], results["shifts"]["paper@far-field"]
    assert shift["against"] == {"vs_nominal": "paper", "vs_matched": "paper@far"} and shift["seeds"] == [3, 4]
    for m in ("analytic", "mlp"):
        d = shift["methods"][m]
        assert d["vs_matched"]["accuracy"]["diff"] == pytest.approx(
            t["paper@far-field"]["means"][m]["accuracy"] - t["paper@far"]["means"][m]["accuracy"], abs=1e-12)
        nominal = np.mean([t["paper"]["by_seed"][m][s]["accuracy"] for s in ("3", "4")])
        assert d["vs_nominal"]["accuracy"]["diff"] == pytest.approx(t["paper@far-field"]["means"][m]["accuracy"] - nominal,
                                                                     abs=1e-12)
        assert d["vs_matched"]["accuracy"]["diff_lo"] <= d["vs_matched"]["accuracy"]["diff"] <= d["vs_matched"]["accuracy"]["diff_hi"]
    assert "## The shift protocol: matched and field" in report and "| `mlp` |" in report.split("shift protocol")[1]
    # a reused fit answers as the fit made anew: the same study without its kept fits gives the same rows
    again = tmp_path / "again"
    again.mkdir()
    base2, out2 = _own_copy(study, again)
    shutil.rmtree(out2 / "fits")
    (base2 / "tiny.toml").write_text((base / "tiny.toml").read_text())
    assert main(["study", "--config", str(base2 / "tiny.toml"), "--out", str(out2), "--quiet"]) == 0
    for seed in (3, 4):
        refit = out2 / "cells" / "paper@far-field" / f"s{seed}" / "mlp-t0"
        assert json.loads(refit.with_suffix(".json").read_text())["fit"] == "fitted"
        pd.testing.assert_frame_equal(pd.read_parquet(refit.with_suffix(".parquet")),
                                      pd.read_parquet(cells / "paper@far-field" / f"s{seed}" / "mlp-t0.parquet"))
    with pytest.raises(ContactBenchError, match="methods"):
        StudyConfig.from_dict({"methods": ["analytic"], "conditions": [{"name": "x", "bias": 1.0, "methods": ["svm"]}]})
    with pytest.raises(ContactBenchError, match="seeds"):
        StudyConfig.from_dict({"dataset_seeds": [1, 2], "conditions": [{"name": "x", "bias": 1.0, "seeds": 3}]})
    # a condition grows to more seeds in a finished study: only its new cells would run
    one = StudyConfig.from_dict({"dataset_seeds": [1, 2], "conditions": [{"name": "x", "bias": 1.0}]})
    two = StudyConfig.from_dict({"dataset_seeds": [1, 2], "conditions": [{"name": "x", "bias": 1.0, "seeds": 2}]})
    assert two.extends(one.to_dict(relative_to=tmp_path), tmp_path) and not one.extends(two.to_dict(relative_to=tmp_path), tmp_path)
    assert len(two.cells()) > len(one.cells())


def test_a_trained_on_condition_trains_on_another_conditions_data_and_scores_on_its_own(study, tmp_path):
    # the field protocol the other way round: trained on the shifted episodes, scored on the nominal
    base, out = _own_copy(study, tmp_path)
    (base / "tiny.toml").write_text(TINY + '\n[[conditions]]\nname = "far"\ndeviation_scale = 1.5\nseeds = 2\n'
                                    '\n[[conditions]]\nname = "back"\ntrained_on = "far"\nseeds = 2\n'
                                    'methods = ["analytic", "mlp"]\n')
    assert main(["study", "--config", str(base / "tiny.toml"), "--out", str(out), "--quiet"]) == 0
    # scored on the nominal datasets (none generated for it)
    assert sorted(p.name for p in (out / "data").iterdir() if "back" in p.name) == []
    for seed in (3, 4):
        nominal = json.loads((out / "cells" / "paper" / f"s{seed}" / "mlp-t0.json").read_text())
        far = json.loads((out / "cells" / "paper@far" / f"s{seed}" / "mlp-t0.json").read_text())
        back = json.loads((out / "cells" / "paper@back" / f"s{seed}" / "mlp-t0.json").read_text())
        assert back["content_hash"] == nominal["content_hash"] != far["content_hash"]
        assert back["trained_on_dataset"] == far["content_hash"]
        assert back["rows"] == nominal["rows"]                                   # the same test rows
    results = json.loads((out / "study.json").read_text())
    assert results["tasks"]["paper@back"]["conditions"] == {"trained_on": "far", **ENGINE}
    shift = results["shifts"]["paper@back"]
    assert shift["against"] == {"vs_nominal": "paper"}
    t = results["tasks"]
    nominal = np.mean([t["paper"]["by_seed"]["mlp"][s]["accuracy"] for s in ("3", "4")])
    assert shift["methods"]["mlp"]["vs_nominal"]["accuracy"]["diff"] == pytest.approx(
        t["paper@back"]["means"]["mlp"]["accuracy"] - nominal, abs=1e-12)
    for bad, why in (({"name": "y", "trained_on": "nowhere"}, "nowhere"),
                     ({"name": "y", "trained_on": "x", "field": True}, "'x'"),
                     ({"name": "y", "trained_on": "x", "seeds": 2}, "'x'"),
                     ({"name": "y", "trained_on": "y"}, "'y'")):
        with pytest.raises(ContactBenchError, match=f"trained_on .*{why}"):
            StudyConfig.from_dict({"dataset_seeds": [1, 2], "conditions": [{"name": "x", "bias": 1.0}, bad]})


def test_a_labelled_log_is_a_group_trained_on_its_trials_or_scored_whole_by_the_nominal_models(study, tiny_dataset,
                                                                                                tmp_path):
    """A real cell's labelled log in a study (issue 46 §6): matched, trained and scored on its
    trials split by trial with each dataset seed; with field, every trial scored by the nominal
    models of each seed. Nothing is generated for it, and the plan counts its fits."""
    import hashlib

    from contactbench.datasets.robotlog import export_log
    from contactbench.study.plan import plan_study

    base, out = _own_copy(study, tmp_path)
    export_log(tiny_dataset, base / "robot.csv")
    digest = hashlib.sha256((base / "robot.csv").read_bytes()).hexdigest()
    trials = int(tiny_dataset.frame["episode"].nunique())
    logs = ('\n[[conditions]]\nname = "robot"\nlog = "robot.csv"\nseeds = 2\nmethods = ["analytic", "mlp"]\n'
            '\n[[conditions]]\nname = "robot-field"\nlog = "robot.csv"\nfield = true\nseeds = 2\n'
            'methods = ["analytic", "mlp"]\n[conditions.log_reading]\nangles = "rad"\n')
    (base / "tiny.toml").write_text(TINY + logs)
    assert main(["study", "--config", str(base / "tiny.toml"), "--out", str(out), "--quiet"]) == 0
    assert not [p for p in (out / "data").iterdir() if "robot" in p.name]          # read, not generated
    cells = out / "cells"
    matched_episodes = []
    for seed in (3, 4):
        nominal = json.loads((cells / "paper" / f"s{seed}" / "mlp-t0.json").read_text())
        matched = json.loads((cells / "paper@robot" / f"s{seed}" / "mlp-t0.json").read_text())
        field = json.loads((cells / "paper@robot-field" / f"s{seed}" / "mlp-t0.json").read_text())
        assert matched["content_hash"] == field["content_hash"] == matched["trained_on_dataset"] == digest
        assert field["trained_on_dataset"] == nominal["content_hash"]
        assert (matched["fit"], field["fit"]) == ("fitted", "reused")     # the nominal cell's fit, predicting only
        assert field["episodes"] == trials                                 # every trial a test trial
        assert 0 < matched["episodes"] < trials                            # its test trials only
        matched_episodes.append(set(pd.read_parquet(cells / "paper@robot" / f"s{seed}" / "mlp-t0.parquet")["episode"]))
        rows = pd.read_parquet(cells / "paper@robot-field" / f"s{seed}" / "analytic-t0.parquet")
        record = json.loads((cells / "paper@robot-field" / f"s{seed}" / "analytic-t0.json").read_text())
        assert record["metrics"]["accuracy"] == pytest.approx(float((rows["pred"] == rows["true"]).mean()))
    assert matched_episodes[0] != matched_episodes[1]          # each dataset seed splits the trials anew
    plan = plan_study(StudyConfig.from_toml(base / "tiny.toml"))
    records = [json.loads(p.read_text()) for p in cells.glob("*/s*/*.json")]
    assert len(records) == len(plan.cells) and sum(r["fit"] == "fitted" for r in records) == len(plan.fits)
    assert not {d for d in plan.generated if "robot" in d[0]}
    results = json.loads((out / "study.json").read_text())
    assert results["tasks"]["paper@robot-field"]["conditions"] == {"log": "robot.csv", "field": True, **ENGINE}
    assert "paper@robot" not in results["shifts"] and "paper@robot-field" not in results["shifts"]
    assert json.loads((out / "config.json").read_text())["conditions"][-1]["log"] == "../robot.csv"   # recorded relative
    for bad, why in (({"name": "y", "log": "robot.csv", "bias": 1.0}, "labelled log's group"),
                     ({"name": "y", "log": "nowhere.csv"}, "not a labelled log file"),
                     ({"name": "y", "log_reading": {"tare": 3}}, "give the log"),
                     ({"name": "y", "log": "robot.csv", "log_reading": {"bias": 3}}, "unknown key .*tare")):
        with pytest.raises(ContactBenchError, match=why):
            StudyConfig.from_dict({"conditions": [bad]}, root=base)


def test_a_motion_family_held_out_is_trained_without_it_and_scored_on_it_alone(study, tmp_path):
    base, out = _own_copy(study, tmp_path)
    (base / "tiny.toml").write_text(TINY + '\n[[conditions]]\nname = "no-tilted"\nholdout = "tilted"\nseeds = 2\n'
                                    'methods = ["analytic", "mlp"]\n')
    before = sorted(p.name for p in (out / "data").iterdir())
    assert main(["study", "--config", str(base / "tiny.toml"), "--out", str(out), "--quiet"]) == 0
    assert sorted(p.name for p in (out / "data").iterdir()) == before        # the nominal datasets, held out
    results = json.loads((out / "study.json").read_text())
    assert results["tasks"]["paper@no-tilted"]["conditions"] == {"holdout": "tilted", **ENGINE}
    shift = results["shifts"]["paper@no-tilted"]
    for seed in (3, 4):
        ds = load(out / "data" / f"paper-s{seed}")
        kinds = {int(e["episode"]): e["script"]["kind"] for e in ds.meta["episodes_meta"]}
        rows = pd.read_parquet(out / "cells" / "paper@no-tilted" / f"s{seed}" / "mlp-t0.parquet")
        assert {kinds[e] for e in rows["episode"]} == {"tilted"}              # scored on that family alone
        test = ds.frame[ds.frame["split"] == "test"]
        assert set(rows["episode"]) == {e for e in test["episode"] if kinds[e] == "tilted"}
        # trained without the family: its own fit, not the nominal one of the same dataset
        record = json.loads((out / "cells" / "paper@no-tilted" / f"s{seed}" / "mlp-t0.json").read_text())
        assert record["fit"] == "fitted" and record["trained_on_dataset"] == ds.content_hash
    # the change is against the nominal model on the same episodes
    acc = []
    for seed in (3, 4):
        rows = pd.read_parquet(out / "cells" / "paper@no-tilted" / f"s{seed}" / "analytic-t0.parquet")
        nominal = pd.read_parquet(out / "cells" / "paper" / f"s{seed}" / "analytic-t0.parquet")
        nominal = nominal[nominal["episode"].isin(rows["episode"].unique())]
        acc.append(np.mean(rows["pred"] == rows["true"]) - np.mean(nominal["pred"] == nominal["true"]))
    assert shift["methods"]["analytic"]["vs_nominal"]["accuracy"]["diff"] == pytest.approx(np.mean(acc), abs=1e-12)
    assert "## Motion families held out of training" in (out / "study.md").read_text()
    with pytest.raises(ContactBenchError, match="holdout"):
        StudyConfig.from_dict({"conditions": [{"name": "x", "holdout": "wiggle"}]})
    with pytest.raises(ContactBenchError, match="holdout"):
        StudyConfig.from_dict({"conditions": [{"name": "x", "holdout": "jam", "bias": 1.0}]})


def test_a_study_uses_a_finished_search_of_another_and_drops_its_base_s_conditions(study, tmp_path, capsys):
    """``base_conditions = false`` and ``tuning_from``: a study of other conditions on the settings
    and the search choices of a finished one, which searches nothing."""
    base, out = _own_copy(study, tmp_path)
    (base / "more.toml").write_text('base = "tiny.toml"\nbase_conditions = false\ndataset_seeds = [3]\n'
                                    'methods = ["analytic", "mlp"]\ntuning_from = "out/tuning/paper.json"\n'
                                    '[[conditions]]\nname = "b"\nbias = 1.0\n')
    config = StudyConfig.from_toml(base / "more.toml")
    assert [c.name for c in config.conditions] == ["b"]
    assert config.tuning_from == str((out / "tuning" / "paper.json").resolve())
    searched = json.loads((out / "tuning" / "paper.json").read_text())
    assert main(["study", "--config", str(base / "more.toml"), "--out", str(tmp_path / "more"), "--quiet",
                 "--results", str(tmp_path / "results")]) == 0
    assert json.loads((tmp_path / "more" / "tuning" / "paper.json").read_text()) == searched   # its record, kept
    for cell in (tmp_path / "more" / "cells").rglob("mlp-t*.json"):
        assert json.loads(cell.read_text())["params"]["mlp"] == searched["names"]["mlp"]["best"]
    assert not list((tmp_path / "results").glob("tuning-*.json"))       # the record stays where it is
    recorded = json.loads((tmp_path / "results" / "study.json").read_text())["config"]["tuning_from"]
    assert (tmp_path / "results" / recorded).resolve() == (out / "tuning" / "paper.json").resolve()
    # a record of another search is refused before any cell runs
    (base / "other.toml").write_text((base / "more.toml").read_text().replace("trials", "x") +
                                     '[tuning]\ntrials = 3\n')
    assert main(["study", "--config", str(base / "other.toml"), "--out", str(tmp_path / "other"), "--quiet"]) != 0
    assert "is not a finished search of this study's [tuning] table" in capsys.readouterr().err
    assert not (tmp_path / "other" / "cells").exists()


def test_a_further_search_s_choices_replace_the_first_s_for_the_names_it_searched(study, tmp_path, capsys):
    """``tuning_from`` as a list: the first record a search of the study's ``[tuning]`` table, a
    further one (a search of its own table: here one parameter of ``mlp`` that the first did not
    search) whose choices replace the first's parameter by parameter, for its names alone."""
    base, out = _own_copy(study, tmp_path)
    searched = json.loads((out / "tuning" / "paper.json").read_text())
    wider = {"grid": {"mlp": {"weight_decay": [0.0, 0.01]}}, "trials": 2, "episodes": 5,
             "select": "hard_ambiguity_accuracy", "seed": 0, "trials_per_name": {}}
    trials = [{"params": {"weight_decay": w}, "score": sc, "seconds": 1.0, "fitted": {}}
              for w, sc in ((0.0, 0.5), (0.01, 0.75))]
    further = {"config": wider, "rows": searched["rows"],
               "names": {"mlp": {"trials": trials, "best": {"weight_decay": 0.01}, "best_score": 0.75,
                                 "default_score": 0.5, "seconds": 2.0}}}
    (base / "wider.json").write_text(json.dumps(further))
    (base / "more.toml").write_text('base = "tiny.toml"\nbase_conditions = false\ndataset_seeds = [3]\n'
                                    'methods = ["analytic+bayes", "mlp"]\n'
                                    'tuning_from = ["out/tuning/paper.json", "wider.json"]\n')
    config = StudyConfig.from_toml(base / "more.toml")
    assert config.tuning_records == (str((out / "tuning" / "paper.json").resolve()), str((base / "wider.json").resolve()))
    assert main(["study", "--config", str(base / "more.toml"), "--out", str(tmp_path / "more"), "--quiet",
                 "--results", str(tmp_path / "results")]) == 0
    assert json.loads((tmp_path / "more" / "tuning" / "paper.1.json").read_text()) == further   # kept beside the first
    mlp_cells = list((tmp_path / "more" / "cells").rglob("mlp-t*.json"))
    assert mlp_cells
    for cell in mlp_cells:
        assert json.loads(cell.read_text())["params"]["mlp"] == {**searched["names"]["mlp"]["best"], "weight_decay": 0.01}
    for cell in (tmp_path / "more" / "cells").rglob("analytic+bayes-t*.json"):
        assert json.loads(cell.read_text())["params"]["analytic+bayes"] == searched["names"]["analytic+bayes"]["best"]
    results = json.loads((tmp_path / "results" / "study.json").read_text())
    names = results["tuning"]["names"]
    assert names["mlp"]["search"] == "paper.1.json" and "search" not in names["analytic+bayes"]
    assert names["mlp"]["best"] == {**searched["names"]["mlp"]["best"], "weight_decay": 0.01}
    assert "`mlp`: chosen by a further search" in (tmp_path / "results" / "study.md").read_text()
    recorded = results["config"]["tuning_from"]
    assert [(tmp_path / "results" / r).resolve() for r in recorded] == [(out / "tuning" / "paper.json").resolve(),
                                                                         (base / "wider.json").resolve()]
    # an unfinished further search is refused before any cell runs
    del further["names"]["mlp"]["best"]
    (base / "wider.json").write_text(json.dumps(further))
    assert main(["study", "--config", str(base / "more.toml"), "--out", str(tmp_path / "other"), "--quiet"]) != 0
    assert "wider.json is not a finished search" in capsys.readouterr().err
    assert not (tmp_path / "other" / "cells").exists()


def test_groups_share_the_datasets_they_would_generate_alike():
    c = StudyConfig.from_dict({"tasks": ["paper", "chamfered"], "conditions": [
        {"name": "b", "bias": 1.0}, {"name": "b-field", "bias": 1.0, "field": True}, {"name": "b2", "bias": 2.0},
        {"name": "to-chamfered", "transfer": "chamfered"}, {"name": "no-jam", "holdout": "jam"},
        {"name": "back", "tasks": ["chamfered"], "transfer": "paper"}]})
    label = {cond: c.data_label(f"{t}@{cond}", cond) for _, t, cond, _ in c.groups() if cond}
    assert label == {"b": "paper@b", "b-field": "paper@b", "b2": "paper@b2", "to-chamfered": "chamfered",
                     "no-jam": "paper", "back": "paper"}
    assert c.data_label("paper", None) == "paper"


def test_one_parent_run_and_a_run_per_cell(study):
    from mlflow.tracking import MlflowClient

    _, out = study
    client = MlflowClient(tracking_uri=f"sqlite:///{out / 'mlflow.db'}")
    parent = (out / "mlflow-parent-run").read_text().strip()
    exp = client.get_run(parent).info.experiment_id
    children = client.search_runs([exp], filter_string=f"tags.mlflow.parentRunId = '{parent}'")
    tuning = [r for r in children if r.info.run_name.startswith("tuning")]
    cells = [r for r in children if not r.info.run_name.startswith("tuning")]
    assert len(cells) == len(list((out / "cells").glob("*/s*/*.json")))
    assert all("accuracy" in r.data.metrics for r in cells)
    # the search is logged once: its choices and scores
    assert len(tuning) == 1
    assert "mlp.lr" in tuning[0].data.params and "analytic_bayes.best_score" in tuning[0].data.metrics


def test_another_configuration_in_the_same_folder_is_refused(study, tmp_path):
    base, out = study
    other = tmp_path / "other.toml"
    other.write_text(TINY.replace("episodes = 10", "episodes = 12"))
    assert main(["study", "--config", str(other), "--out", str(out), "--quiet"]) == 2
    with pytest.raises(ContactBenchError, match="unknown key 'episode'; did you mean 'episodes'"):
        StudyConfig.from_dict({"episode": 3})
    with pytest.raises(ContactBenchError, match="did you mean 'mlp'"):
        StudyConfig.from_dict({"methods": ["mpl"]})


# ------------------------------------------------------------- the statistics, by hand
def test_paired_bootstrap_finds_a_paired_difference_that_unpaired_intervals_hide():
    rng = np.random.default_rng(0)
    episode = np.repeat(np.arange(30), 20)
    hardness = np.repeat(rng.random(30), 20)               # episodes differ a lot
    base = rng.random(600) > hardness * 0.8
    better = base | (rng.random(600) < 0.05)               # the same rows right, and a few more
    out = paired_bootstrap({"base": base, "better": better}, [episode], n_boot=1000)
    b = out["methods"]["base"]
    assert out["best"] == "better" and b["significant"] and b["diff_hi"] < 0
    assert b["hi"] > out["methods"]["better"]["lo"]          # the unpaired intervals overlap
    same = paired_bootstrap({"a": base, "b": base.copy()}, [episode], n_boot=200)
    assert not same["methods"]["b"]["significant"] and same["methods"]["b"]["p_holm"] == 1.0
    assert paired_bootstrap({"all": np.ones(600, bool), "x": base}, [episode], n_boot=50)["methods"]["all"]["saturated"]


def test_holm_by_hand():
    assert holm([0.01, 0.04, 0.03]) == [0.03, 0.06, 0.06]
    assert holm([0.5]) == [0.5]


def test_detection_delay_and_scores_by_hand():
    y = np.array(["E0"] * 5 + ["E1"] * 6 + ["E5"] * 2 + ["E1"] * 4, dtype=object)
    p = np.array(["E0"] * 7 + ["E1"] * 4 + ["E1"] * 2 + ["E1"] * 4, dtype=object)
    delays, missed = detection_delays(y, p, np.zeros(len(y)), 20.0)
    assert delays.tolist() == [40.0, 0.0] and missed == 1        # E5 is never followed
    d = detection_scores(y, p, ["E5"])
    assert d["recall"] == 0.0 and np.isnan(d["precision"]) and d["support"] == 2
    assert balanced_accuracy(y, p) == pytest.approx((1 + 8 / 10 + 0) / 3)


def test_a_study_can_be_given_more_conditions(study, tmp_path):
    """Appending a condition adds its cells and the robustness table; nothing else reruns."""
    base, out = _own_copy(study, tmp_path)
    before = {p: p.stat().st_mtime_ns for p in _cells(out)}
    extended = base / "more.toml"
    extended.write_text(TINY + '\n[[conditions]]\nname = "gaussian"\nnoise = "gaussian"\nnoise_sigma = 0.5\n')
    assert main(["study", "--config", str(extended), "--out", str(out), "--quiet"]) == 0
    assert {p: p.stat().st_mtime_ns for p in _cells(out)} == before
    cells = sorted((out / "cells" / "paper@gaussian").glob("s3/*.json"))
    assert len(cells) == 4                                     # one per method, the first seeds
    assert json.loads(cells[0].read_text())["conditions"] == {"noise": "gaussian", **ENGINE}
    report = (out / "study.md").read_text()
    assert "assumptions broken" in report and "`gaussian`" in report
    results = json.loads((out / "study.json").read_text())
    assert results["tasks"]["paper@gaussian"]["means"]["analytic"]["analytic_soundness"] < 1.0
    assert results["tasks"]["paper"]["by_seed"]["analytic"]["3"]["analytic_soundness"] == 1.0
    # but a changed configuration is still refused
    assert main(["study", "--config", str(base / "tiny.toml"), "--out", str(out), "--quiet"]) == 2


def test_a_partial_study_is_reported_as_such(study, tmp_path):
    _, partial = _own_copy(study, tmp_path)
    for p in (partial / "cells" / "paper" / "s4").glob("mlp-*"):
        p.unlink()                                   # mlp has not finished its second dataset seed
    assert main(["study", "--out", str(partial), "--report-only"]) == 0
    results = json.loads((partial / "study.json").read_text())
    assert results["cells"]["finished"] < results["cells"]["total"]
    assert "mlp" not in results["tasks"]["paper"]["methods"] and "analytic" in results["tasks"]["paper"]["methods"]
    assert "**Incomplete**" in (partial / "study.md").read_text()


def test_a_balanced_metric_that_varies_between_episodes_has_an_interval_with_width():
    """A method right on whole states and wrong on others, each state in one or two episodes:
    every state's recall is the same in every draw that holds it, yet the balanced accuracy of
    a set of episodes changes with the episodes (the tiny study of issue 23: 0.822 [0.822, 0.822])."""
    episode = np.repeat(np.arange(12), 20)
    groups = np.repeat(np.arange(12) % 6, 20)               # state k in episodes k and k + 6
    groups[(episode == 3) & (np.arange(240) % 20 < 10)] = 6  # state 6 in episode 3 alone
    right = np.isin(groups, [0, 1, 2, 4])                    # right on whole states, wrong on 3, 5, 6
    per_episode = [np.mean([right[(episode == e) & (groups == g)].mean() for g in np.unique(groups[episode == e])])
                   for e in range(12)]
    assert np.ptp(per_episode) > 0.4                         # the metric varies between episodes
    out = paired_bootstrap({"m": right, "n": ~right}, [episode], groups=[groups], n_boot=500)
    e = out["methods"]["m"]
    assert e["value"] == pytest.approx(4 / 7)
    assert e["hi"] - e["lo"] > 0.05 and e["lo"] <= e["value"] <= e["hi"]


def test_a_rare_hard_state_widens_the_balanced_interval_upward():
    """The draws that miss a rare, hard state score the easy ones only: the interval's upper end
    shows how much the value rests on the two episodes that hold it."""
    rng = np.random.default_rng(2)
    episode = np.repeat(np.arange(40), 10)
    groups = np.where(rng.random(400) < 0.5, 0, 1)
    groups[episode < 2] = 2                                   # a state seen in two episodes only
    right = np.where(groups == 2, rng.random(400) < 0.1, rng.random(400) < 0.95)
    out = paired_bootstrap({"m": right, "n": right.copy()}, [episode], groups=[groups], n_boot=500)
    e = out["methods"]["m"]
    easy = np.mean([right[groups == g].mean() for g in (0, 1)])
    assert e["lo"] <= e["value"] <= e["hi"]
    assert e["value"] < easy - 0.2 and e["hi"] > easy - 0.02    # some draws have no rare state


def test_too_few_test_episodes_support_no_finding():
    """Six test episodes: a difference may look clear, but a bootstrap over so few clusters
    cannot support it, so it is not called significant."""
    rng = np.random.default_rng(0)
    episode = np.repeat(np.arange(6), 100)
    a = rng.random(600) < 0.95
    b = a & (rng.random(600) < 0.9)
    few = paired_bootstrap({"a": a, "b": b}, [episode], n_boot=500)
    assert few["few_episodes"] and few["episodes"] == 6
    assert few["methods"]["b"]["diff_hi"] < 0 and not few["methods"]["b"]["significant"]
    many = paired_bootstrap({"a": a, "b": b}, [np.repeat(np.arange(30), 20)], n_boot=500)
    assert not many["few_episodes"] and many["methods"]["b"]["significant"]


def test_prior_defeating_rows_by_hand():
    """The hard rows where the prior's answer is wrong; easy rows never count."""
    from contactbench.evaluation.metrics import prior_defeating

    hard = np.array([True, True, True, False])
    prior = np.array(["E1", "E5", "E6", "E2"], dtype=object)
    y = np.array(["E1", "E1", "E6", "E0"], dtype=object)
    assert prior_defeating(hard, prior, y).tolist() == [False, True, False, False]


def test_ece_by_hand():
    """Ten bins: 0.9-confident rows all right (|1 − 0.9|), 0.6-confident rows half right (|0.5 − 0.6|)."""
    from contactbench.evaluation.metrics import expected_calibration_error

    conf = np.array([0.9] * 4 + [0.6] * 4)
    right = np.array([True] * 4 + [True, False, True, False])
    assert expected_calibration_error(conf, right, bins=10) == pytest.approx(0.5 * 0.1 + 0.5 * 0.1)
    assert expected_calibration_error(np.array([0.7] * 10), np.arange(10) < 7) == pytest.approx(0.0)
    assert np.isnan(expected_calibration_error(np.array([]), np.array([], bool)))


def test_the_validation_search_chooses_on_validation_and_every_cell_uses_it(study):
    base, out = study
    record = json.loads((out / "tuning" / "paper.json").read_text())
    assert record["rows"]["train_episodes"] == 5
    for name, grid in (("mlp", [1e-3, 3e-2]), ("analytic+bayes", [1.0, 30.0])):
        e = record["names"][name]
        key = next(iter(e["best"]))
        assert [t["params"][key] for t in e["trials"]] == grid       # the whole (small) grid, in order
        scores = [t["score"] for t in e["trials"]]
        assert e["best"] == e["trials"][int(np.argmax(scores))]["params"]
        assert e["best_score"] == max(scores) and e["default_score"] == scores[0]
        for path in _cells(out):
            cell = json.loads(path.read_text())
            assert cell["params"][name] == e["best"]
    results = json.loads((out / "study.json").read_text())
    assert results["tuning"]["names"]["mlp"]["best"] == record["names"]["mlp"]["best"]
    assert "## The validation search" in (out / "study.md").read_text()
    # the chosen smoothing is the filter's: a cell's model is built with it
    from contactbench.evaluation.methods import Settings, method
    chosen = record["names"]["analytic+bayes"]["best"]["smoothing"]
    model = method("analytic+bayes").build(Task.paper(), Settings(params={"analytic+bayes": {"smoothing": chosen}}))
    assert model.smoothing == chosen


def test_task_files_are_recorded_relative_to_the_file_that_records_them(study, tmp_path, monkeypatch):
    """The configuration names its transfer task relative to itself; config.json, study.json and
    the copy in --results record it relative to their own folders, so `train --study-settings`
    reads a copied study.json from any working folder."""
    base, out = study
    task_file = (base / "tasks" / "paper-wide.toml").resolve()
    for folder in (out, base / "results"):
        name = "config.json" if folder == out else "study.json"
        data = json.loads((folder / name).read_text())
        config = data if name == "config.json" else data["config"]
        recorded = config["conditions"][0]["transfer"]
        assert not Path(recorded).is_absolute() and (folder / recorded).resolve() == task_file
    monkeypatch.chdir(tmp_path)
    assert main(["train", "--data", str(out / "data" / "paper-s3"), "--method", "analytic", "--out", "model",
                 "--study-settings", str(base / "results" / "study.json")]) == 0
    manifest = json.loads((tmp_path / "model" / "manifest.json").read_text())
    assert (tmp_path / "model" / manifest["dataset"]).resolve() == (out / "data" / "paper-s3").resolve()


def test_a_transfer_condition_trains_on_the_study_task_and_scores_on_the_new_one(study):
    """Every method is trained on the paper rows and scored on the wider hole's test rows; the
    analytic candidates are the new task's."""
    _, out = study
    wide = Task.load(WIDE)
    cells = sorted((out / "cells" / "paper@wide").glob("s3/*.json"))
    assert {json.loads(p.read_text())["method"] for p in cells} == {"analytic", "analytic-uniform",
                                                                   "analytic+bayes", "mlp"}
    for path in cells:
        record = json.loads(path.read_text())
        assert record["trained_on"] == "paper" and record["task"] == "paper-wide"
        rows = pd.read_parquet(path.with_suffix(".parquet"))
        test = load(out / "data" / "paper@wide-s3").rows("test")
        assert (rows["true"].to_numpy() == test[test["state"].isin(wide.state_order)]["state"].to_numpy()).all()
        # the predictions are states of the new catalogue
        assert set(rows["pred"]) <= set(wide.state_order)
    # the mlp's training states are the paper's (its seen states), the rows the new task's
    mlp = json.loads((out / "cells" / "paper@wide" / "s3" / "mlp-t0.json").read_text())
    paper_mlp = json.loads((out / "cells" / "paper" / "s3" / "mlp-t0.json").read_text())
    assert mlp["seen_states"] == paper_mlp["seen_states"]
    results = json.loads((out / "study.json").read_text())
    assert results["tasks"]["paper@wide"]["conditions"] == {"transfer": "paper-wide", **ENGINE}
    assert "`wide`" in (out / "study.md").read_text()


@pytest.mark.requires("torch")
def test_a_transferred_model_answers_over_the_new_catalogue(paper, tiny_splits):
    from contactbench.evaluation.scoring import ScoredRows
    from contactbench.evaluation.methods import Settings, method
    from contactbench.study.transfer import fit_transfer, transferable

    wide = Task.load(WIDE)
    X, y, e = tiny_splits["train"]
    rows = ScoredRows(X, y, e, len(y), 0, 0)
    settings = Settings(mlp_hidden=(16,), mlp_epochs=3)
    shared = {}
    mlp, _ = fit_transfer(method("mlp"), paper, wide, settings, rows, None, shared)
    hybrid, _ = fit_transfer(method("hybrid-mlp"), paper, wide, settings, rows, None, shared)
    assert tuple(mlp.classes_) == tuple(hybrid.classes_) == wide.state_order
    Xt = tiny_splits["test"][0]
    p = mlp.predict_proba(Xt)
    assert np.allclose(p.sum(axis=1), 1.0)
    # the hybrid's gate is the new task's analytic model: it never answers outside its candidates
    cand = hybrid.candidates(Xt)
    pred = np.asarray([wide.state_order.index(s) for s in hybrid.predict(Xt)])
    has = cand.any(axis=1)
    assert cand[np.arange(len(pred)), pred][has].all()
    assert hybrid.analytic_.task.name == "paper-wide"
    assert not transferable(method("hybrid-mlp-bits"))
    with pytest.raises(ContactBenchError, match="candidate bits"):
        fit_transfer(method("hybrid-mlp-bits"), paper, wide, settings, rows, None)


def test_a_parallel_study_split_by_shared_fit_has_the_serial_cells(study, tmp_path):
    """A parallel run splits each unit by training seed and by what its cells share
    (study.run.by_shared_fit): a learner goes with the hybrids built on it, the analytic methods
    together, any other method alone. The cells are those of a serial run, the learners a hybrid
    reuses included."""
    import shutil

    from contactbench.study.run import by_shared_fit

    todo = [("analytic", 0), ("analytic+hmm", 0), ("svm", 0), ("mlp", 0), ("mlp", 1), ("hybrid-mlp", 0),
            ("hybrid-mlp", 1), ("gru", 0), ("hybrid-gru+hmm", 0), ("hybrid-mlp+hmm", 1)]
    assert [u[4] for u in by_shared_fit([("g", "paper", None, 3, todo)])] == [
        [("analytic", 0), ("analytic+hmm", 0)], [("svm", 0)], [("mlp", 0), ("hybrid-mlp", 0)],
        [("mlp", 1), ("hybrid-mlp", 1), ("hybrid-mlp+hmm", 1)], [("gru", 0), ("hybrid-gru+hmm", 0)]]
    assert all(u[:4] == ("g", "paper", None, 3) for u in by_shared_fit([("g", "paper", None, 3, todo)]))
    _, out = study
    text = ('tasks = ["paper"]\ndataset_seeds = [3, 4]\nepisodes = 10\ntraining_seeds = [0, 1]\n'
            'methods = ["analytic", "mlp", "hybrid-mlp"]\nn_boot = 50\nworkers = {}\n\n'
            '[settings]\nmlp_hidden = [16]\nmlp_epochs = 3\n')
    cells = {}
    for workers in (1, 2):
        config = tmp_path / f"w{workers}.toml"
        config.write_text(text.format(workers))
        folder = tmp_path / f"w{workers}"
        with claim_folder(folder, "study", resume=True):   # a study's folder, given the same datasets
            for seed in (3, 4):
                shutil.copytree(out / "data" / f"paper-s{seed}", folder / "data" / f"paper-s{seed}")
        assert main(["study", "--config", str(config), "--out", str(folder), "--quiet"]) == 0
        cells[workers] = {p.relative_to(folder).as_posix(): pd.read_parquet(p)
                          for p in sorted((folder / "cells").rglob("*.parquet"))}
    # the training seeds on the first dataset seed (3): there a unit of three parts (analytic; mlp
    # and hybrid-mlp with t0; with t1)
    assert sorted(k.split("/")[-1] for k in cells[1] if "/s3/" in k) == [
        "analytic-t0.parquet", "hybrid-mlp-t0.parquet", "hybrid-mlp-t1.parquet", "mlp-t0.parquet", "mlp-t1.parquet"]
    assert len(cells[1]) == 8 and cells[2].keys() == cells[1].keys()
    for name, rows in cells[1].items():
        pd.testing.assert_frame_equal(cells[2][name], rows, obj=name)


def test_cells_in_worker_processes_give_the_same_rows_and_one_run_each(study, tmp_path):
    from mlflow.tracking import MlflowClient

    _, out = study
    config = tmp_path / "parallel.toml"
    config.write_text('tasks = ["paper"]\ndataset_seeds = [3, 4]\nepisodes = 10\ntraining_seeds = [0]\n'
                      'methods = ["analytic", "analytic-uniform"]\nn_boot = 50\nworkers = 2\n')
    other = tmp_path / "out"
    with claim_folder(other, "study", resume=True):   # the same datasets (their generation is tested elsewhere)
        import shutil
        for seed in (3, 4):
            shutil.copytree(out / "data" / f"paper-s{seed}", other / "data" / f"paper-s{seed}")
    assert main(["study", "--config", str(config), "--out", str(other), "--quiet"]) == 0
    for seed in (3, 4):
        for name in ("analytic", "analytic-uniform"):
            mine = pd.read_parquet(other / "cells" / "paper" / f"s{seed}" / f"{name}-t0.parquet")
            theirs = pd.read_parquet(out / "cells" / "paper" / f"s{seed}" / f"{name}-t0.parquet")
            pd.testing.assert_frame_equal(mine, theirs)
            assert json.loads((other / "cells" / "paper" / f"s{seed}" / f"{name}-t0.json").read_text())["pid"] > 0
    pids = {json.loads(p.read_text())["pid"] for p in (other / "cells" / "paper").glob("s*/*.json")}
    import os
    assert os.getpid() not in pids                            # computed in worker processes
    client = MlflowClient(tracking_uri=f"sqlite:///{other / 'mlflow.db'}")
    parent = (other / "mlflow-parent-run").read_text().strip()
    exp = client.get_run(parent).info.experiment_id
    runs = client.search_runs([exp], filter_string=f"tags.mlflow.parentRunId = '{parent}'")
    assert len(runs) == 4 and len((other / "mlflow-logged-cells").read_text().split()) == 4
    # mlflow did not leave the first study's store in the environment for the second to take
    assert os.environ.get("MLFLOW_TRACKING_URI") is None


def test_a_parallel_study_makes_each_dataset_once_in_its_driver(study, tmp_path, monkeypatch):
    """Two units (training seeds 0 and 1 of the first dataset seed) share one dataset: the
    driver generates (or reopens) each dataset once, and leaves loading its rows to the units."""
    import shutil

    from contactbench.study import run

    _, out = study
    config = tmp_path / "parallel.toml"
    config.write_text('tasks = ["paper"]\ndataset_seeds = [3, 4]\nepisodes = 10\ntraining_seeds = [0, 1]\n'
                      'methods = ["analytic", "mlp"]\nn_boot = 20\nworkers = 2\n\n'
                      '[settings]\nmlp_hidden = [8]\nmlp_epochs = 2\n')
    other = tmp_path / "out"
    with claim_folder(other, "study", resume=True):   # a study's folder, given the same datasets
        for seed in (3, 4):
            shutil.copytree(out / "data" / f"paper-s{seed}", other / "data" / f"paper-s{seed}")
    made = []
    generate = run.generate
    monkeypatch.setattr(run, "generate", lambda folder, *a, **kw: made.append(Path(folder).name) or generate(folder, *a, **kw))
    monkeypatch.setattr(run.Setup, "of", lambda *a, **kw: pytest.fail("the driver set up a dataset's rows"))
    assert main(["study", "--config", str(config), "--out", str(other), "--quiet"]) == 0
    assert made == ["paper-s3", "paper-s4"]
    assert sorted(p.name for p in (other / "cells" / "paper" / "s3").glob("*.parquet")) == [
        "analytic-t0.parquet", "mlp-t0.parquet", "mlp-t1.parquet"]


def test_the_report_draws_its_figures_and_shows_them(study):
    base, out = study
    results = json.loads((out / "study.json").read_text())
    assert results["figures"] == ["study-paper.png", "study-paper-reliability.png", "study-paper-conditions.png"]
    r = results["tasks"]["paper"]["reliability"]["mlp"]
    assert sum(r["count"]) == results["tasks"]["paper"]["test_rows"] and all(0 <= a <= 1 for a in r["accuracy"])
    report = (out / "study.md").read_text()
    for name in results["figures"]:
        assert (out / name).stat().st_size > 5000 and f"({name})" in report
        assert (base / "results" / name).exists()          # copied with --results


def test_a_base_only_method_runs_under_the_model_s_conditions_only(study, tmp_path):
    from contactbench.study import run_study

    base, out = _own_copy(study, tmp_path)
    before = {p: p.stat().st_mtime_ns for p in out.glob("cells/*/s*/*.json")}
    current = json.loads((out / "config.json").read_text())           # as the fixture made it
    grown = {**current, "methods": current["methods"] + ["analytic+graph"], "base_only": ["analytic+graph"]}
    run_study(StudyConfig.from_dict(grown, out), out, progress=False, log=lambda *_: None)
    assert {p: p.stat().st_mtime_ns for p in before} == before                 # nothing reran
    assert (out / "cells" / "paper" / "s3" / "analytic+graph-t0.json").exists()
    assert not list(out.glob("cells/paper@*/s3/analytic+graph-t0.json"))
    # a method already run under conditions cannot be made base-only afterwards
    refused = {**grown, "base_only": ["analytic+graph", "mlp"]}
    with pytest.raises(ContactBenchError, match="another configuration"):
        run_study(StudyConfig.from_dict(refused, out), out, progress=False, log=lambda *_: None)
    # leaving base_only adds its cells under the conditions, and reruns nothing
    before = {p: p.stat().st_mtime_ns for p in out.glob("cells/*/s*/*.json")}
    run_study(StudyConfig.from_dict({**grown, "base_only": []}, out), out, progress=False, log=lambda *_: None)
    assert {p: p.stat().st_mtime_ns for p in before} == before
    assert (out / "cells" / "paper@wide" / "s3" / "analytic+graph-t0.json").exists()


def test_a_model_is_trained_with_the_settings_a_study_ran_with(study, tiny_dataset, tmp_path):
    from contactbench.serving.models import load_trained
    from contactbench.study import study_settings

    _, out = study
    results = json.loads((out / "study.json").read_text())
    settings = study_settings(out / "study.json")
    assert settings.params["mlp"] == results["tuning"]["names"]["mlp"]["best"]
    assert settings.mlp_epochs == 3 and settings.mlp_hidden == (16,)      # the study's sizes
    model_dir = tmp_path / "mlp"
    assert main(["train", "--data", str(tiny_dataset.path), "--method", "mlp", "--out", str(model_dir),
                 "--study-settings", str(out / "study.json")]) == 0
    model, manifest = load_trained(model_dir)
    assert model.lr == results["tuning"]["names"]["mlp"]["best"]["lr"] and manifest["settings"]["mlp_epochs"] == 3
    with pytest.raises(ContactBenchError, match="no study results"):
        study_settings(tmp_path / "missing.json")


@needs_canonical
def test_the_committed_study_serves_train_from_any_folder(tmp_path, monkeypatch):
    """`train --study-settings benchmarks/results/study/study.json` once worked only from the repository
    root (the transfer task was recorded relative to the working folder)."""
    from contactbench.study import study_settings

    committed = Path(__file__).resolve().parents[1] / "benchmarks" / "results" / "study" / "study.json"
    monkeypatch.chdir(tmp_path)
    settings = study_settings(committed)
    assert settings.params["mlp"] == json.loads(committed.read_text())["tuning"]["names"]["mlp"]["best"]


def test_the_results_page_is_made_from_the_tables_alone(study, tmp_path):
    _, out = _own_copy(study, tmp_path)
    assert main(["report", str(out)]) == 0
    page = (out / "RESULTS.md").read_text()
    assert "**ambiguity-resolution accuracy** (`hard_ambiguity_accuracy`)" in page
    assert "**prior-defeating accuracy** (`prior_defeating_accuracy`)" in page
    claims = pd.read_parquet(out / "verdicts.parquet")
    assert len(claims) and all(text in page for text in claims.text)
    assert "![paper](results-paper.png)" in page and (out / "results-paper.png").stat().st_size > 5_000
    assert "| invocation | commit | machine |" in page
    # from the tables alone: without the cells and study.json the page is the same, byte for byte
    shutil.rmtree(out / "cells")
    (out / "study.json").unlink()
    assert main(["report", str(out)]) == 2                    # an earlier page: --overwrite replaces it
    assert main(["report", str(out), "--overwrite"]) == 0
    assert (out / "RESULTS.md").read_text() == page


def test_the_learning_curve_trains_on_fewer_nominal_episodes_and_scores_the_same_rows(study, tmp_path):
    from contactbench.study.curve import first_episodes
    from contactbench.evaluation.scoring import Setup

    base, out = _own_copy(study, tmp_path)
    (base / "tiny.toml").write_text(TINY + '\n[[conditions]]\nname = "train-3"\ntrain_episodes = 3\nseeds = 2\n'
                                    'methods = ["analytic", "mlp"]\n')
    before = sorted(p.name for p in (out / "data").iterdir())
    assert main(["study", "--config", str(base / "tiny.toml"), "--out", str(out), "--quiet"]) == 0
    assert sorted(p.name for p in (out / "data").iterdir()) == before        # the nominal datasets
    for seed in (3, 4):
        nominal = pd.read_parquet(out / "cells" / "paper" / f"s{seed}" / "mlp-t0.parquet")
        small = pd.read_parquet(out / "cells" / "paper@train-3" / f"s{seed}" / "mlp-t0.parquet")
        assert small[["episode", "step", "true"]].equals(nominal[["episode", "step", "true"]])   # the same test rows
        record = json.loads((out / "cells" / "paper@train-3" / f"s{seed}" / "mlp-t0.json").read_text())
        assert record["fit"] == "fitted" and record["trained_on_dataset"] == record["content_hash"]
        # three of the training split's episodes, nested in any larger size of the same seed
        train = Setup.of(load(out / "data" / f"paper-s{seed}"), None, lambda *_: None).train
        three, five = first_episodes(train, 3, seed), first_episodes(train, 5, seed)
        assert len(np.unique(three.episode)) == 3 and set(three.episode) <= set(five.episode)
    results = json.loads((out / "study.json").read_text())
    assert (results["tasks"]["paper@train-3"]["train_episodes"], results["tasks"]["paper"]["train_episodes"]) == (3, "all")
    assert results["tasks"]["paper@train-3"]["conditions"] == {"train_episodes": 3, **ENGINE}
    # its prior-defeating rows are the nominal group's (the prior of every training episode): the same rows
    t = results["tasks"]
    assert (t["paper@train-3"]["metrics"]["prior_defeating_accuracy"]["rows"]
            == t["paper"]["metrics"]["prior_defeating_accuracy"]["rows"])
    intervals = pd.read_parquet(out / "intervals.parquet")
    curve = intervals[intervals["comparison"] == "vs-analytic"]
    assert set(curve["group"]) == {"paper", "paper@train-3"} and set(curve["train_episodes"]) == {"3", "all"}
    mlp = curve[(curve["method"] == "mlp") & (curve["metric"] == "accuracy")].set_index("train_episodes")
    means = {"3": t["paper@train-3"], "all": t["paper"]}
    for size, group in means.items():   # each size's difference is its own group's, against analytic trained on as many
        assert mlp.loc[size, "difference"] == pytest.approx(
            group["metrics"]["accuracy"]["methods"]["mlp"]["value"] - group["metrics"]["accuracy"]["methods"]["analytic"]["value"])
    claims = pd.read_parquet(out / "verdicts.parquet")
    crossing = claims[(claims["claim"] == "crossing") & (claims["winner"] == "mlp") & (claims["metric"] == "accuracy")]
    assert len(crossing) == 1 and crossing["condition"].iloc[0] in {"3", "all", "never"}
    assert main(["report", str(out)]) == 0
    page = (out / "RESULTS.md").read_text()
    assert "## The learning curve" in page and (out / "results-paper-curve.png").stat().st_size > 0
    assert crossing["text"].iloc[0] in page
    with pytest.raises(ContactBenchError, match="train_episodes"):
        StudyConfig.from_dict({"conditions": [{"name": "x", "train_episodes": 3, "bias": 1.0}]})
    with pytest.raises(ContactBenchError, match="train_episodes"):
        StudyConfig.from_dict({"episodes": 10, "conditions": [{"name": "x", "train_episodes": 10}]})


PLAN = Path(__file__).parents[1] / "benchmarks" / "results" / "plan-paper.json"


def test_the_loop_trains_on_executions_and_deploys_every_fit_in_the_plans_executions(study, tmp_path):
    from contactbench.study.plan import plan_study

    base, out = _own_copy(study, tmp_path)
    shutil.copyfile(PLAN, base / "plan.json")
    few = 'methods = ["analytic", "mlp"]\n'
    (base / "tiny.toml").write_text(
        TINY + '\n[[conditions]]\nname = "executed"\npolicy = "plan.json"\n' + few
        + '\n[[conditions]]\nname = "executed-field"\npolicy = "plan.json"\nfield = true\n' + few
        + '\n[[conditions]]\nname = "loop"\nexecute = "plan.json"\nexecute_episodes = 3\nseeds = 2\n' + few
        + '\n[[conditions]]\nname = "loop-executed"\nexecute = "plan.json"\nexecute_episodes = 3\ntrained_on = "executed"\n'
        + few)
    assert main(["study", "--config", str(base / "tiny.toml"), "--out", str(out), "--quiet"]) == 0
    executed = load(out / "data" / "paper@executed-s3")
    assert executed.meta["policy"]["kind"] == "plan" and executed.meta["policy"]["share"] == 1.0
    cells = out / "cells"
    field = json.loads((cells / "paper@executed-field" / "s3" / "mlp-t0.json").read_text())
    nominal = {s: json.loads((cells / "paper" / f"s{s}" / "mlp-t0.json").read_text()) for s in (3, 4)}
    # scripted-trained models scored on the executed episodes: the nominal fit, the executed rows
    assert (field["fit"], field["content_hash"], field["trained_on_dataset"]) == (
        "reused", executed.content_hash, nominal[3]["content_hash"])
    episodes = {}
    for s in (3, 4):
        for name in ("oracle", "analytic", "mlp"):
            record = json.loads((cells / "paper@loop" / f"s{s}" / f"{name}-t0.json").read_text())
            assert record["execution_seed"] == 1000 + s and record["episodes"] == 3
            frame = pd.read_parquet(cells / "paper@loop" / f"s{s}" / f"{name}-t0.episodes.parquet")
            episodes[(s, name)] = frame
            assert record["metrics"]["success"] == pytest.approx(frame["success"].mean())
        oracle = json.loads((cells / "paper@loop" / f"s{s}" / "oracle-t0.json").read_text())
        assert oracle["metrics"]["loop_accuracy"] == 1.0 and oracle["fit"] == "none"
        deployed = json.loads((cells / "paper@loop" / f"s{s}" / "mlp-t0.json").read_text())
        # the open-loop cell's fit, deployed: loaded, not made again
        assert (deployed["fit"], deployed["trained_on_dataset"]) == ("reused", nominal[s]["content_hash"])
        assert {tuple(f["episode"]) for (seed, _), f in episodes.items() if seed == s} == {(0, 1, 2)}   # paired
    from_executed = json.loads((cells / "paper@loop-executed" / "s3" / "mlp-t0.json").read_text())
    assert (from_executed["fit"], from_executed["trained_on_dataset"]) == ("reused", executed.content_hash)
    results = json.loads((out / "study.json").read_text())
    loop = results["tasks"]["paper@loop"]
    success = loop["metrics"]["success"]
    assert set(success["methods"]) == {"analytic", "mlp"} and success["vs_reference"]["reference"] == "oracle"
    assert success["methods"]["mlp"]["value"] == pytest.approx(np.mean([episodes[(s, "mlp")]["success"].mean()
                                                                        for s in (3, 4)]))
    assert "paper@loop" not in (out / "study.md").read_text()        # on the results page, not study.md
    intervals = pd.read_parquet(out / "intervals.parquet")
    gap = intervals[(intervals["group"] == "paper@loop") & (intervals["comparison"] == "vs-oracle")]
    assert set(gap["method"]) == {"analytic", "mlp"} and set(gap["metric"]) >= {"success", "loop_accuracy"}
    claims = pd.read_parquet(out / "verdicts.parquet")
    assert {"best", "oracle-gap"} <= set(claims[claims["group"] == "paper@loop"]["claim"])
    assert main(["report", str(out)]) == 0
    page = (out / "RESULTS.md").read_text()
    assert "success rate in the loop" in page and "| `oracle` | bound |" in page    # the bound beside the methods
    # the answer: the best by success in the loop of the scripted-trained executions, with the runner-up
    from contactbench.study.page import headline

    best = claims[(claims["group"] == "paper@loop") & (claims["metric"] == "success") & (claims["claim"] == "best")].iloc[0]
    answer = headline(out)[0]
    assert answer in page and f"`{best['winner']}`" in answer and f"`{best['runner_up']}`" in answer
    assert "paper@loop: 6 executions over 2 training sets" in answer and "The oracle" in answer
    # the plan: the oracle fits nothing, a deployed method's fit is its open-loop twin's
    plan = plan_study(StudyConfig.from_toml(base / "tiny.toml"))
    by = {(c.group, c.dataset_seed, c.method): c for c in plan.cells if c.training_seed == 0}
    assert by[("paper@loop", 3, "mlp")].fit == by[("paper", 3, "mlp")].fit
    assert by[("paper@loop-executed", 3, "mlp")].fit == by[("paper@executed", 3, "mlp")].fit
    assert all(c.method != "oracle" for c in plan.fits.values())
    assert plan.datasets == {("paper", 3), ("paper", 4), ("paper@executed", 3), ("paper@wide", 3)}   # the oracle's none
    records = [json.loads(p.read_text()) for p in cells.glob("*/s*/*.json")]
    assert sum(r["fit"] == "fitted" for r in records) == len(plan.fits)
    for bad, why in (({"name": "x", "execute": str(PLAN), "bias": 1.0}, "execution group"),
                     ({"name": "x", "policy": str(PLAN), "policy_share": 1.5}, "policy_share"),
                     ({"name": "x", "execute_episodes": 3}, "execute_episodes"),
                     ({"name": "x", "policy": str(PLAN), "tasks": ["chamfered"]}, "plan of task 'paper'")):
        with pytest.raises(ContactBenchError, match=why):
            StudyConfig.from_dict({"tasks": ["paper", "chamfered"], "conditions": [bad]})


def test_a_hybrid_appended_to_a_finished_study_loads_its_learners_fit(study, tmp_path, monkeypatch):
    import contactbench.evaluation.scoring as scoring
    from contactbench.study import run_study

    base, out = _own_copy(study, tmp_path)
    fitted, fit = [], scoring.fit_method

    def counted(m, *args, **kwargs):       # every learner fit the hybrids ask for goes through here
        fitted.append(m.name)
        return fit(m, *args, **kwargs)

    monkeypatch.setattr(scoring, "fit_method", counted)

    def fits_of(name):
        return sorted(p.parent.name for p in (out / "fits").glob("*/fit.json") if json.loads(p.read_text())["method"] == name)

    mlp_fits = fits_of("mlp")
    current = json.loads((out / "config.json").read_text())
    grown = {**current, "methods": current["methods"] + ["hybrid-mlp"]}
    run_study(StudyConfig.from_dict(grown, out), out, progress=False, log=lambda *_: None)
    assert fits_of("mlp") == mlp_fits and "mlp" not in fitted     # no learner fitted again: the kept ones loaded
    # the transfer's mlp is the nominal fit, wrapped for the new task
    assert json.loads((out / "cells" / "paper@wide" / "s3" / "mlp-t0.json").read_text())["fit"] == "reused"
    assert len(fits_of("hybrid-mlp")) > 0
    for s in (3, 4):
        hybrid = json.loads((out / "cells" / "paper" / f"s{s}" / "hybrid-mlp-t0.json").read_text())
        learner = json.loads((out / "cells" / "paper" / f"s{s}" / "mlp-t0.json").read_text())
        # its time holds its learner's fit, as a hybrid's does
        assert hybrid["metrics"]["train_seconds"] >= learner["metrics"]["train_seconds"]


def test_a_long_run_s_record_names_the_code_it_started_with(monkeypatch):
    """The checkout may move while a study runs for hours (a commit, a branch switched): each
    invocation's record keeps the commit of the code it started with, not the checkout's later one."""
    import contactbench.provenance as prov

    monkeypatch.setattr(prov, "source_commit", lambda root=None: ("started-with", False))
    run = prov.Measured()
    monkeypatch.setattr(prov, "source_commit", lambda root=None: ("moved-to", True))
    record = run.provenance()
    assert (record["commit"], record["dirty"]) == ("started-with", False)
    assert prov.provenance()["commit"] == "moved-to"          # a record made now: the checkout's now


KILLABLE = """
tasks = ["paper"]
dataset_seeds = [3, 4]
episodes = 8
training_seeds = [0]
methods = ["analytic", "analytic-uniform", "analytic-config", "analytic+hmm", "analytic+keep"]
n_boot = 100
workers = 2
"""


def test_a_study_killed_with_sigkill_mid_run_resumes_to_the_tables_of_an_uninterrupted_run(tmp_path):
    """kill -9 of the whole study (its pool's workers too) while its cells run: rerunning the
    command finishes it, and every cell's metrics and the aggregate tables are those of a run
    that was never stopped."""
    import os
    import signal
    import subprocess
    import sys
    import time

    (tmp_path / "k.toml").write_text(KILLABLE)
    command = [sys.executable, "-m", "contactbench.cli.main", "study", "--config", str(tmp_path / "k.toml"), "--quiet"]
    whole, killed = tmp_path / "whole", tmp_path / "killed"
    subprocess.run([*command, "--out", str(whole)], check=True, capture_output=True)
    proc = subprocess.Popen([*command, "--out", str(killed)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    deadline = time.monotonic() + 300
    while not list((killed / "cells").glob("*/s*/*.json")) and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    cells = {p.relative_to(killed) for p in (killed / "cells").glob("*/s*/*.json")}
    every = {p.relative_to(whole) for p in (whole / "cells").glob("*/s*/*.json")}
    assert cells < every, "the kill came after the last cell: nothing was left to resume"
    subprocess.run([*command, "--out", str(killed)], check=True, capture_output=True)
    assert {p.relative_to(killed) for p in (killed / "cells").glob("*/s*/*.json")} == every
    for cell in every:
        assert _measured(json.loads((killed / cell).read_text())["metrics"]) == \
            _measured(json.loads((whole / cell).read_text())["metrics"])
    tables = [_measured(json.loads((out / "study.json").read_text())["tasks"]) for out in (whole, killed)]
    assert tables[0] == tables[1]


def _measured(tree):
    """A result as text with its clock readings (``*_seconds``, ``*_us``) left out: NaN equals NaN."""
    def strip(node):
        if isinstance(node, dict):
            return {k: strip(v) for k, v in node.items() if not k.endswith(("_seconds", "_us", "_s"))}
        return [strip(v) for v in node] if isinstance(node, list) else node
    return json.dumps(strip(tree), sort_keys=True)
