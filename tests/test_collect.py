"""Closed-loop data: datasets whose episodes are executions of a plan, with exploration."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from contactbench.analytic import AnalyticClassifier
from contactbench.cli.main import main
from contactbench.datasets import generate, load
from contactbench.datasets.store import COLUMNS
from contactbench.errors import ContactBenchError
from contactbench.execution.collect import PlanEpisodes
from contactbench.execution.plan import Plan
from contactbench.execution.policy import execute_episodes

pytestmark = pytest.mark.slow   # closed-loop episodes in the cell

PLAN = Path(__file__).resolve().parents[1] / "benchmarks" / "results" / "plan-paper.json"


@pytest.fixture(scope="module")
def explored(tmp_path_factory):
    out = tmp_path_factory.mktemp("loop") / "explored"
    return generate(out, 4, 3, runner=PlanEpisodes(str(PLAN), explore=0.3), rate=Plan.load(PLAN).rate,
                    progress=False, workers=2)


def test_an_executed_dataset_has_the_scripted_schema_and_records_its_policy(explored):
    assert tuple(explored.frame.columns) == COLUMNS
    policy = explored.meta["policy"]
    assert policy["kind"] == "plan" and policy["explore"] == 0.3 and policy["identified_by"] == "oracle"
    assert len(policy["plan_sha256"]) == 64 and str(PLAN.parent) not in json.dumps(explored.meta)
    assert sorted(set(explored.frame["split"])) == ["test", "train", "val"]
    # the same seed gives the same data, with one worker as with two
    again = generate(explored.path.parent / "again", 4, 3, runner=PlanEpisodes(str(PLAN), explore=0.3),
                     rate=Plan.load(PLAN).rate, progress=False, workers=1)
    assert again.content_hash == explored.content_hash


def test_executed_labels_are_the_geometry_s_and_within_the_analytic_candidates(explored):
    ds = explored
    X, y = ds.X("train", trainable=True), ds.y("train", trainable=True)
    model = AnalyticClassifier(ds.task).fit(X, y)
    Xa, ya = ds.X("test", trainable=True), ds.y("test", trainable=True)
    cand = model.candidates(Xa)
    index = {s: i for i, s in enumerate(model.classes_)}
    sound = np.mean([cand[i, index[s]] for i, s in enumerate(ya)])
    assert sound >= 0.999          # the labels of the actual polygons, as a scripted sample's
    contact = ds.frame["state"] != "E0"
    assert contact.mean() > 0.3    # an execution spends its time in contact


def test_without_exploration_the_rows_are_the_oracle_s_execution(explored, tmp_path):
    plan = Plan.load(PLAN)
    ds = generate(tmp_path / "plain", 2, 3, runner=PlanEpisodes(str(PLAN), explore=0.0), rate=plan.rate,
                  progress=False)
    _, periods = execute_episodes(plan, "oracle", [0, 1], 3)
    for e in (0, 1):
        rows = ds.frame[ds.frame["episode"] == e]
        run = periods[periods["episode"] == e]
        assert rows["state"].tolist() == run["state"].tolist()
        assert np.allclose(rows[["x", "y", "phi", "fx", "fy", "tau"]].to_numpy(), run[["x", "y", "phi", "fx", "fy", "tau"]])
    # exploration changes what the cell is made to do, on the same episodes
    a = explored.frame[explored.frame["episode"] == 0]
    b = ds.frame[ds.frame["episode"] == 0]
    n = min(len(a), len(b))
    assert not np.allclose(a[["cmd_vx", "cmd_vy", "cmd_w"]].to_numpy()[:n], b[["cmd_vx", "cmd_vy", "cmd_w"]].to_numpy()[:n])


def test_another_policy_is_refused_in_a_folder_and_bad_input_is_named(explored, tmp_path):
    with pytest.raises(ContactBenchError, match="other arguments"):
        generate(explored.path, 4, 3, runner=PlanEpisodes(str(PLAN), explore=0.5), rate=Plan.load(PLAN).rate,
                 progress=False)
    with pytest.raises(ContactBenchError, match="share in"):
        PlanEpisodes(str(PLAN), explore=1.5)
    with pytest.raises(ContactBenchError, match="no plan file"):
        PlanEpisodes(str(tmp_path / "none.json"))


def test_generate_policy_from_the_command_line(tmp_path, capsys):
    out = tmp_path / "cli"
    assert main(["generate", "--policy", str(PLAN), "--explore", "0.25", "--episodes", "1", "--seed", "4",
                 "--out", str(out), "--quiet"]) == 0
    ds = load(out)
    assert ds.meta["policy"]["explore"] == 0.25 and ds.meta["rate"] == Plan.load(PLAN).rate
    assert main(["generate", "--policy", str(PLAN), "--rate", "20", "--episodes", "1", "--out",
                 str(tmp_path / "bad"), "--quiet"]) == 2
    assert "controls at" in capsys.readouterr().err


def test_a_mixed_dataset_interleaves_the_scripted_and_the_executed_episodes(explored, tmp_path):
    rate = Plan.load(PLAN).rate
    mixed = generate(tmp_path / "mixed", 4, 3, runner=PlanEpisodes(str(PLAN), explore=0.3, share=0.5), rate=rate,
                     progress=False)
    scripted = generate(tmp_path / "scripted", 4, 3, rate=rate, progress=False)
    assert [PlanEpisodes(str(PLAN), share=0.5).executes(e) for e in range(4)] == [False, True, False, True]
    for e, source in ((0, scripted), (1, explored), (2, scripted), (3, explored)):
        a = mixed.frame[mixed.frame["episode"] == e].drop(columns="split").reset_index(drop=True)
        b = source.frame[source.frame["episode"] == e].drop(columns="split").reset_index(drop=True)
        assert a.equals(b)
    assert mixed.meta["policy"]["share"] == 0.5
