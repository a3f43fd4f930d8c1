"""A study's plan before it runs (contactbench.study.plan): its cells, the fits they share, the
datasets, and the hours it will take from a finished study's recorded costs."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from conftest import needs_canonical

from contactbench.cli.main import main
from contactbench.study import StudyConfig
from contactbench.study.plan import CostModel, plan_study

ROOT = Path(__file__).resolve().parents[1]
CONFIG = {"tasks": ["paper"], "dataset_seeds": [1, 2, 3], "episodes": 100, "training_seeds": [0, 1],
          "methods": ["analytic", "mlp", "hybrid-mlp"],
          "conditions": [{"name": "bias", "bias": 2.0}, {"name": "bias-field", "bias": 2.0, "field": True},
                         {"name": "no-jam", "holdout": "jam"}]}


def test_the_plan_counts_the_cells_the_fits_they_share_and_the_datasets():
    config = StudyConfig.from_dict(CONFIG)
    plan = plan_study(config)
    assert [(c.group, c.dataset_seed, c.method, c.training_seed) for c in plan.cells] == config.cells()
    # nominal: 3 seeds × (analytic + 2 stochastic methods × 2 training seeds on the first seed, 1 elsewhere)
    nominal = [c for c in plan.cells if c.condition is None]
    assert len(nominal) == 1 * 3 + 2 * (2 + 1 + 1)
    field = [c for c in plan.cells if c.condition == "bias-field"]
    # a field cell shares the nominal fit of its seed, method and training seed; it scores the matched twin's data
    assert all(c.fit in {n.fit for n in nominal} for c in field)
    assert {c.data for c in field} == {("paper@bias", 1)}
    holdout = [c for c in plan.cells if c.condition == "no-jam"]
    assert not {c.fit for c in holdout} & {n.fit for n in nominal} and {c.data for c in holdout} == {("paper", 1)}
    assert len(plan.fits) == len(plan.cells) - len(field)
    assert plan.datasets == {("paper", 1), ("paper", 2), ("paper", 3), ("paper@bias", 1)}
    # units: per group, seed and training seed, the analytic methods together and mlp with its hybrid
    assert len(plan.units()) == (2 + 1 + 2 + 2) + 3 * 2
    assert plan.text().endswith("no cost reference (--costs STUDY.json): no estimate")
    assert plan.text().startswith(f"study plan: {len(plan.cells)} cells in 4 groups, {len(plan.fits)} distinct fits")


def test_a_transfer_is_fitted_on_the_study_tasks_nominal_rows_and_scored_on_the_new_tasks():
    config = StudyConfig.from_dict({**CONFIG, "conditions": [{"name": "to-chamfered", "transfer": "chamfered"}]})
    plan = plan_study(config)
    moved = [c for c in plan.cells if c.condition == "to-chamfered"]
    assert {c.data for c in moved} == {("paper@to-chamfered", 1)}
    # fitted on the nominal dataset (no dataset of its own to train on): a learned model is the nominal fit,
    # what is analytic is rebuilt on the new task (its own fit, a hybrid's learner the nominal one)
    assert {c.method: c.fit[:2] for c in moved} == {"analytic": (("paper", 1), "transfer"), "mlp": (("paper", 1), "all"),
                                                    "hybrid-mlp": (("paper", 1), "transfer")}
    nominal = {c.fit for c in plan.cells if c.condition is None}
    assert {c.method for c in moved if c.fit in nominal} == {"mlp"}
    assert plan.datasets == {("paper", 1), ("paper", 2), ("paper", 3), ("paper@to-chamfered", 1)}


def test_the_estimate_prices_each_distinct_fit_once_and_bounds_the_wall_time_by_the_longest_unit():
    config = StudyConfig.from_dict({**CONFIG, "conditions": [{"name": "bias", "bias": 2.0},
                                                             {"name": "bias-field", "bias": 2.0, "field": True}]})
    plan = plan_study(config)
    costs = CostModel({"analytic": 0.0, "mlp": 1.0, "hybrid-mlp": 0.5}, {"analytic": 1e-3, "mlp": 1e-3, "hybrid-mlp": 1e-3},
                      generation_seconds=0.5, rows_per_episode=100)
    train, rows = 100 * 0.70, 100 * 0.15 * 100
    fits = {c.fit for c in plan.cells if c.method == "mlp"}
    hybrid_fits = {c.fit for c in plan.cells if c.method == "hybrid-mlp"}
    predictions = len(plan.cells) * rows * 1e-3
    e = plan.estimate(costs, 2)
    # each mlp fit once (a hybrid's learner fit is the mlp cell's, in its unit), each hybrid's own part once
    assert e.work_seconds == pytest.approx(len(fits) * train * 1.0 + len(hybrid_fits) * train * 0.5 + predictions)
    assert e.generation_seconds == pytest.approx(len(plan.datasets) * 100 * 0.5)
    assert e.wall_seconds == pytest.approx(max(e.work_seconds / 2, e.longest_unit_seconds) + e.generation_seconds / 2)
    assert plan.estimate(costs, 10_000).wall_seconds == pytest.approx(e.longest_unit_seconds + e.generation_seconds / 10_000)


@needs_canonical
def test_costs_come_from_a_finished_study_with_a_hybrid_priced_without_its_learner():
    costs = CostModel.from_study(ROOT / "benchmarks" / "results" / "study" / "study.json", generation_seconds=0.2)
    study = json.loads((ROOT / "benchmarks" / "results" / "study" / "study.json").read_text())
    by_seed = study["tasks"]["paper"]["by_seed"]
    assert costs.fit_per_episode["hybrid-mlp"] < costs.fit_per_episode["mlp"]       # its own part: the mask
    assert costs.fit_per_episode["mlp"] > 0 and costs.predict_per_row["analytic"] > 0
    assert by_seed["hybrid-mlp"]["1"]["train_seconds"] >= by_seed["mlp"]["1"]["train_seconds"] * 0.5


def test_study_plan_prints_the_counts_and_runs_nothing(tmp_path, capsys):
    config = tmp_path / "study.toml"
    config.write_text('tasks = ["paper"]\ndataset_seeds = [1, 2]\nepisodes = 50\nmethods = ["analytic", "svm"]\n')
    assert main(["study", "plan", str(config)]) == 0
    out = capsys.readouterr().out
    assert out.startswith("study plan: 6 cells in 1 groups, 6 distinct fits (0 cells reuse one), 2 datasets of 50 "
                          "episodes") and "no cost reference" in out
    assert sorted(p.name for p in tmp_path.iterdir()) == ["study.toml"]
    assert main(["study", "plan", str(config), "--costs", str(tmp_path / "none.json")]) == 2
