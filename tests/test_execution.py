"""Plan execution: operators as data, the control loop, the policy's rules, the planner, the
scores and the command end to end."""

from __future__ import annotations

import copy
import json
import re
import tomllib

import numpy as np
import pandas as pd
import pytest

from contactbench.cli.main import main
from contactbench.datasets.conditions import Conditions
from contactbench.execution.control import OUTCOMES, Trace, goal_state, jams, run_control
from contactbench.execution.policy import OracleIdentifier, Policy, score_trace
from contactbench.execution.scores import summarize
from contactbench.execution.operators import DEFAULT_OPERATORS, OperatorSet
from contactbench.execution.plan import Plan
from contactbench.execution.tracker import Tracker
from contactbench.execution.planner import make_plan
from contactbench.errors import ContactBenchError

pytestmark = pytest.mark.slow   # closed-loop episodes in the cell, a plan search


@pytest.fixture
def ops_dict() -> dict:
    return copy.deepcopy(tomllib.loads(DEFAULT_OPERATORS.read_text("utf-8")))


@pytest.fixture(scope="module")
def ops() -> OperatorSet:
    return OperatorSet.load()


class Constant:
    """A chooser that runs one operator whatever it sees."""

    def __init__(self, op):
        self.op = op

    def reset(self):
        pass

    def choose(self, obs):
        return self.op, obs.state, "plan", True, obs.state


# ------------------------------------------------------------------ operators
def test_operators_are_read_from_data_and_commanded_in_their_frame(ops):
    down = np.radians(-90.0)
    np.testing.assert_allclose(ops["retract"].world(down), [0.0, 0.03, 0.0], atol=1e-12)  # back along the axis
    # a world-frame operator does not turn with the gripper
    np.testing.assert_allclose(ops["down"].world(down + 0.5), ops["down"].world(down))
    # a gripper-frame one does
    tilted = ops["retract"].world(down + np.radians(30.0))
    assert tilted[0] < -0.01 and tilted[1] > 0.02
    assert ops.safe.operator == "retract" and ops.limits.timeout > 0


def test_a_bad_operator_file_is_an_error_naming_the_field(ops_dict):
    bad = copy.deepcopy(ops_dict)
    bad["operators"]["down"]["velocity"] = [0.0, -0.03]
    with pytest.raises(ContactBenchError, match="operators.down.velocity"):
        OperatorSet.from_dict(bad)
    bad = copy.deepcopy(ops_dict)
    bad["safe"]["operator"] = "retrakt"
    with pytest.raises(ContactBenchError, match="retract"):
        OperatorSet.from_dict(bad)
    bad = copy.deepcopy(ops_dict)
    bad["operators"]["down"]["frame"] = "tool"
    with pytest.raises(ContactBenchError, match="frame"):
        OperatorSet.from_dict(bad)


def test_the_examples_of_operators_and_the_tracker_run():
    import doctest

    from contactbench.execution import operators, tracker

    for module in (operators, tracker):
        result = doctest.testmod(module, verbose=False)
        assert result.attempted and not result.failed


# ------------------------------------------------------------------ the tracker
def _follow(t: Tracker, samples) -> list[tuple[str, bool]]:
    seen = []
    for state, pose in samples:
        confirmed, due = t.observe(state, pose)
        if due:
            t.decide(pose)
        t.tick()
        seen.append((confirmed, due))
    return seen


def test_the_tracker_confirms_states_and_counts_a_stall_only_when_the_peg_does_not_move():
    still = np.array([0.0, 0.05, -1.57])
    t = Tracker(min_hold=1, stall=3, stalls=1, confirm=2, motion=(0.001, 0.01))
    seen = _follow(t, [("E0", still)] + [("E3", still), ("E0", still)] + [("E3", still)] * 8)
    assert seen[1] == ("E0", False)                        # one period of E3 is flicker
    assert seen[4] == ("E3", True) and t.rank == 1         # two in a row: confirmed, decided anew
    assert seen[7] == ("E3", True)                         # 3 periods still: the operator gives way
    assert seen[10] == ("E3", True) and t.exhausted        # past `stalls`: the chooser must retreat
    t.retreated()
    assert not t.exhausted and t.rank == 0                 # then it retries
    # a peg still moving in one state (falling toward the hole) has not stalled
    falling = Tracker(min_hold=1, stall=3, stalls=1, confirm=2, motion=(0.001, 0.01))
    seen = _follow(falling, [("E0", still - [0.0, 0.002 * k, 0.0]) for k in range(20)])
    assert [due for _, due in seen] == [True] + [False] * 19 and falling.stalled == 0


def test_seconds_are_whole_control_periods_of_the_cell(ops):
    """One conversion: a period is a whole number of 1 ms simulation steps, so at 30 Hz it lasts
    33 ms (10 s: 303 periods), at 50 Hz 20 ms (10 s: 500); never less than one period."""
    assert ops.limits.periods(10.0, 30.0) == 303
    assert ops.limits.periods(10.0, 50.0) == 500
    assert ops.limits.periods(0.2, 50.0) == 10
    assert ops.limits.periods(0.001, 50.0) == 1


def test_a_stalled_state_runs_its_next_operator_then_retreats_then_retries(paper, ops):
    plan = _plan(paper, ops, {"E3": ["down", "slide+x"]})
    still = [0.0, 0.1, np.radians(-90), 0, 0, 0]
    pol = Policy(plan, OracleIdentifier())
    pol.reset()
    stall = 50                                                     # 1 s of 20 ms periods (plan at 50 Hz)
    assert ops.limits.stall == 1.0 and plan.rate == 50.0
    runs = [pol.choose(Obs("E3", still)).operator for _ in range((ops.limits.stalls + 1) * stall + ops.safe.periods + 2)]
    assert runs[:stall] == ["down"] * stall
    assert runs[stall:2 * stall] == ["slide+x"] * stall            # the first stall: the next operator
    assert runs[2 * stall:3 * stall] == ["slide+x"] * stall        # its last one, again
    assert runs[3 * stall:3 * stall + ops.safe.periods] == ["retract"] * ops.safe.periods
    assert runs[-1] == "down"                                      # retract, then retry


# ---------------------------------------------------------------- the loop
def test_the_same_episode_gives_the_same_trace_and_ends_with_an_outcome(paper, ops):
    a = run_control(paper, 3, 7, Constant("down"), ops)
    b = run_control(paper, 3, 7, Constant("down"), ops)
    assert a.outcome in OUTCOMES and a.state == b.state and a.force == b.force
    np.testing.assert_array_equal(np.asarray(a.pose), np.asarray(b.pose))
    c = run_control(paper, 4, 7, Constant("down"), ops)
    assert c.pose[0].tolist() != a.pose[0].tolist()        # another episode, another start


def test_the_force_limit_ends_an_episode(paper, ops_dict):
    ops_dict["limits"]["contact_force"] = 2.0               # N: below what a push of 15 N gives
    tr = run_control(paper, 0, 0, Constant("down"), OperatorSet.from_dict(ops_dict))
    assert tr.outcome == "force" and tr.force[-1] > 2.0 and max(tr.force[:-1], default=0) <= 2.0


def test_a_jam_is_counted_and_its_recovery(paper):
    tr = Trace(0, "jam")
    still = np.zeros(3)
    for k in range(30):
        tr.time.append(k * 0.02)
        jammed = 5 <= k < 20
        tr.state.append("E5" if jammed else "E0" if k < 5 else "E6")
        tr.contacts.append(2 if jammed else 0)
        tr.pose.append(still if jammed else np.array([0.0, -0.001 * (k + 1), 0.0]))
    entered, recovered = jams(tr, goal_state(paper), hold_periods=5)
    assert (entered, recovered) == (1, 1)


# ---------------------------------------------------------------- the policy
def _plan(paper, ops, policy) -> Plan:
    return Plan(paper, ops, policy, goal_state(paper), 50.0, {}, {})


class Obs:
    def __init__(self, state, sensed):
        self.state, self.sensed = state, np.asarray(sensed, float)


class Fixed:
    """An identifier with a fixed answer."""

    def __init__(self, classes, p):
        self.classes, self.p = classes, np.asarray(p, float)

    def reset(self):
        pass

    def __call__(self, obs):
        return self.classes[int(np.argmax(self.p))], self.classes, self.p


def test_unplanned_or_outside_states_get_the_safe_operator_then_a_retry(paper, ops):
    plan = _plan(paper, ops, {"E0": "down"})
    inside = [0.0, 0.1, np.radians(-90), 0, 0, 0]
    pol = Policy(plan, OracleIdentifier())
    pol.reset()
    assert pol.choose(Obs("E3", inside))[:3] == ("retract", "E3", "safe")
    modes = [pol.choose(Obs("E0", inside))[2] for _ in range(ops.safe.periods + 3)]
    assert modes[:ops.safe.periods - 1] == ["safe"] * (ops.safe.periods - 1) and modes[-1] == "plan"
    pol.reset()
    assert pol.choose(Obs("E0", [5.0, 0.1, np.radians(-90), 0, 0, 0]))[1] == "outside"


def test_a_test_movement_when_the_two_best_states_call_for_different_operators(paper, ops):
    plan = _plan(paper, ops, {"E1": "down", "E5": "turn+", "E6": "down"})
    x = [0.0, 0.1, np.radians(-90), 0, 0, 0]
    differ = Policy(plan, Fixed(["E1", "E5"], [0.6, 0.4]), test_move=True)
    differ.reset()
    assert differ.choose(Obs("E1", x))[0] == ops.test_move.operator
    same = Policy(plan, Fixed(["E1", "E6"], [0.6, 0.4]), test_move=True)
    same.reset()
    assert same.choose(Obs("E1", x))[0] == "down"
    off = Policy(plan, Fixed(["E1", "E5"], [0.6, 0.4]))
    off.reset()
    assert off.choose(Obs("E1", x))[0] == "down"


def test_a_plan_file_round_trips_and_a_bad_one_is_refused(paper, ops, tmp_path):
    plan = _plan(paper, ops, {"E0": "down", "E3": "slide+x"})
    back = Plan.load(plan.save(tmp_path / "p.json"))
    assert back.policy == plan.policy and back.task == paper and back.operator("E3") == "slide+x"
    ranked = _plan(paper, ops, {"E3": ["slide+x", "turn+"]})
    assert [ranked.operator("E3", r) for r in range(3)] == ["slide+x", "turn+", "turn+"]
    assert ranked.operator("E5") is None
    d = json.loads((tmp_path / "p.json").read_text())
    d["policy"]["E3"] = ["slyde"]
    (tmp_path / "q.json").write_text(json.dumps(d))
    with pytest.raises(ContactBenchError, match="slide"):
        Plan.load(tmp_path / "q.json")
    (tmp_path / "r.json").write_text(json.dumps({"format_version": 99}))
    with pytest.raises(ContactBenchError, match="format_version"):
        Plan.load(tmp_path / "r.json")


def test_the_oracle_s_scores_of_an_episode(paper, ops):
    plan = _plan(paper, ops, {s.name: "down" for s in paper.states})
    tr = run_control(paper, 1, 0, Policy(plan, OracleIdentifier()), ops)
    s = score_trace(tr, plan)
    assert s["wrong_periods"] == 0 and s["wrong_operator_periods"] == 0
    assert s["success"] == (tr.outcome == "success")
    assert np.isnan(s["time_to_goal"]) != s["success"]


# ---------------------------------------------------------------- the planner
def test_the_planner_keeps_an_operator_only_when_it_wins_episodes(paper, ops_dict, tmp_path):
    # three candidates, a small batch: the search must not get worse than where it starts
    keep = {"down", "slide+x", "down-x turn+", "retract", "press"}
    ops_dict["operators"] = {k: v for k, v in ops_dict["operators"].items() if k in keep}
    ops = OperatorSet.from_dict(ops_dict)
    plan = make_plan(paper, operators=ops, batch=6, sweeps=1, entries=2, evaluate=4, workers=1, progress=False,
                     log=lambda *_: None)
    assert {op for ranked in plan.policy.values() for op in ranked} <= keep - {"retract", "press"}
    for step in plan.meta["search"]:
        assert step["successes"][1] > step["successes"][0]
    assert all(0 <= d["success"] <= 1 and d["visits"] >= 1 for d in plan.states.values())
    assert "E0" in plan.states and 0 <= plan.meta["evaluation_success"] <= 1
    again = make_plan(paper, operators=ops, batch=6, sweeps=1, entries=2, evaluate=4, workers=2, progress=False,
                      log=lambda *_: None)
    assert again.policy == plan.policy and again.states == plan.states     # whatever the workers
    # the search is saved after each sweep; the same call again resumes after it
    said = []
    resumed = make_plan(paper, operators=ops, batch=6, sweeps=1, entries=2, evaluate=4, workers=1, progress=False,
                        checkpoint=tmp_path / "search.json", log=said.append)
    again = make_plan(paper, operators=ops, batch=6, sweeps=1, entries=2, evaluate=4, workers=1, progress=False,
                      checkpoint=tmp_path / "search.json", log=said.append)
    assert resumed.policy == plan.policy == again.policy and any("resuming after sweep 1" in m for m in said)
    # a warm start keeps the start plan's operators where it does not search
    warm = make_plan(paper, operators=ops, batch=2, sweeps=0, evaluate=2, start=plan, workers=1, progress=False,
                     log=lambda *_: None)
    assert warm.meta["start"] and all(warm.policy[s] == plan.policy.get(s, [plan.meta["initial"]])
                                      for s in warm.policy)
    with pytest.raises(ContactBenchError, match="chamfered"):
        make_plan("chamfered", operators=ops, batch=2, sweeps=0, evaluate=2, start=plan, workers=1,
                  progress=False, log=lambda *_: None)


# ---------------------------------------------------------------- the scores
def test_paired_scores_and_the_gap_closed():
    rng = np.random.default_rng(0)
    n = 80
    oracle = rng.random(n) < 0.95
    lower = oracle & (rng.random(n) < 0.5)
    half = np.where(rng.random(n) < 0.5, oracle, lower)
    rows = []
    for m, ok in (("oracle", oracle), ("analytic-config", lower), ("mid", half), ("twin", oracle)):
        for e in range(n):
            rows.append({"method": m, "episode": e, "kind": "tilted", "outcome": "success" if ok[e] else "timeout",
                         "success": bool(ok[e]), "time_to_goal": 2.0 if ok[e] else np.nan, "end_time": 2.0,
                         "wrong_periods": 0, "wrong_operator_periods": 0, "safe_periods": 0, "test_moves": 0,
                         "peak_force": 10.0, "jams_entered": 0, "jams_recovered": 0, "periods": 100})
    s = summarize(pd.DataFrame(rows), n_boot=500)
    m = s["methods"]
    assert m["twin"]["to_oracle"]["difference"] == 0 and not m["twin"]["to_oracle"]["significant"]
    assert m["analytic-config"]["to_oracle"]["significant"] and m["analytic-config"]["gap_closed"] == 0
    assert m["oracle"]["gap_closed"] == 1 and 0 < m["mid"]["gap_closed"] < 1
    lo, hi = m["mid"]["success_interval"]
    assert lo <= m["mid"]["success_rate"] <= hi
    # the study's p-value rule: never 0, however clear the difference (500 draws show p >= 1/501)
    assert m["analytic-config"]["to_oracle"]["p"] == pytest.approx(1 / 501)


def _identification_frame(rng, n_episodes, rows, right_share, hard_right_share):
    """Rows of ``n_episodes`` episodes: half of them hard-ambiguity rows; right with the given
    shares off and on the hard rows; the wrong rows say E2 for E1."""
    episode = np.repeat(np.arange(n_episodes), rows)
    hard = rng.random(len(episode)) < 0.5
    right = np.where(hard, rng.random(len(episode)) < hard_right_share, rng.random(len(episode)) < right_share)
    state = np.full(len(episode), "E1", dtype=object)
    return pd.DataFrame({"episode": episode, "state": state, "identified": np.where(right, "E1", "E2"),
                         "right": right, "hard": hard, "defeating": hard & (rng.random(len(episode)) < 0.2)})


def test_identification_in_the_loop_beside_the_scripts():
    from contactbench.execution.scores import closed_loop_scores, identification_sums

    rng = np.random.default_rng(3)
    scripted = {m: _identification_frame(rng, 30, 40, 1.0, 1.0) for m in ("steady", "loses")}
    loop = {"steady": _identification_frame(rng, 40, 50, 1.0, 1.0), "loses": _identification_frame(rng, 40, 50, 0.9, 0.5)}
    s = closed_loop_scores(loop, scripted, n_boot=400)
    steady, loses = s["methods"]["steady"], s["methods"]["loses"]
    assert steady["accuracy"]["closed"] == steady["accuracy"]["open"] == 1.0 and steady["accuracy"]["change"] == 0
    f = loop["loses"]
    assert loses["accuracy"]["closed"] == pytest.approx(f["right"].mean())
    assert loses["hard_ambiguity_accuracy"]["closed"] == pytest.approx(f["right"][f["hard"]].mean())
    assert loses["hard_ambiguity_accuracy"]["closed_periods"] == int(f["hard"].sum())
    lo, hi = loses["hard_ambiguity_accuracy"]["change_interval"]
    assert hi < 0 and lo < loses["hard_ambiguity_accuracy"]["change"] < hi      # a loss the interval shows
    assert s["best"]["accuracy"] == "steady" and s["open_test_episodes"] == 30 and s["periods"] == 2 * 40 * 50
    assert s["confusions"]["loses"][0] == ["E1", "E2", int((~f["right"]).sum())] and s["confusions"]["steady"] == []
    # the per-episode sums the bootstrap resamples: right rows and rows of each subset, per episode
    right, rows = identification_sums(f, np.arange(40))["hard_ambiguity_accuracy"]
    first = f[f["episode"] == 0]
    assert rows[0] == first["hard"].sum() and right[0] == (first["hard"] & first["right"]).sum()


# ---------------------------------------------------------------- end to end
def test_execute_end_to_end_is_deterministic_and_tracked(paper, ops, tiny_dataset, tmp_path):
    plan = _plan(paper, ops, {s.name: "down" for s in paper.states})
    path = plan.save(tmp_path / "plan.json")
    runs = []
    for out in ("a", "b"):
        code = main(["execute", "--plan", str(path), "--methods", "analytic", "--episodes", "3", "--seed", "2",
                     "--data", str(tiny_dataset.path), "--out", str(tmp_path / out), "--workers", "1", "--quiet",
                     "--results", str(tmp_path / "results"), *(["--overwrite"] if out == "b" else [])])
        assert code == 0   # b's copies replace a's in results (its own, unchanged), with --overwrite
        runs.append(json.loads((tmp_path / out / "execution.json").read_text()))
        for f in ("execution.md", "execution.png", "g-plan.png", "episodes/oracle.parquet", "periods/oracle.parquet"):
            assert (tmp_path / out / f).exists()
    assert set(runs[0]["methods"]) == {"oracle", "analytic-config", "analytic"}
    # every control period kept: as many as the episodes ran, the oracle's identification the truth
    oracle = pd.read_parquet(tmp_path / "a" / "periods" / "oracle.parquet")
    episodes = pd.read_parquet(tmp_path / "a" / "episodes" / "oracle.parquet")
    assert len(oracle) == episodes["periods"].sum() and (oracle["identified"] == oracle["state"]).all()
    loop = runs[0]["closed_loop"]
    assert set(loop["methods"]) == {"analytic-config", "analytic"}          # the oracle is right by definition
    analytic = pd.read_parquet(tmp_path / "a" / "periods" / "analytic.parquet")
    assert loop["methods"]["analytic"]["accuracy"]["closed_periods"] <= len(analytic)
    assert "## Identification in the loop" in (tmp_path / "a" / "execution.md").read_text()
    assert runs[0]["closed_loop"] == runs[1]["closed_loop"]                 # deterministic
    a = pd.read_parquet(tmp_path / "a" / "episodes" / "analytic.parquet")
    b = pd.read_parquet(tmp_path / "b" / "episodes" / "analytic.parquet")
    pd.testing.assert_frame_equal(a, b)
    assert runs[0]["methods"]["oracle"]["wrong_periods"] == 0
    assert "demonstration" in (tmp_path / "a" / "execution.md").read_text()
    # the copies under the task's names, the report's figures linked under theirs
    report = (tmp_path / "results" / "execution-paper.md").read_text()
    figures = re.findall(r"!\[[^]]*\]\(([^)]+)\)", report)
    assert len(figures) == 2 and all((tmp_path / "results" / f).exists() for f in figures)

    from mlflow.tracking import MlflowClient

    client = MlflowClient(tracking_uri=f"sqlite:///{tmp_path / 'a' / 'mlflow.db'}")
    exp = client.get_experiment_by_name("contactbench-execution")
    found = client.search_runs([exp.experiment_id])
    parents = [r for r in found if "mlflow.parentRunId" not in r.data.tags]
    assert len(parents) == 1 and len(found) == 4
    # another run's arguments in the same folder are refused
    assert main(["execute", "--plan", str(path), "--methods", "analytic", "--episodes", "4", "--seed", "2",
                 "--data", str(tiny_dataset.path), "--out", str(tmp_path / "a"), "--quiet"]) == 2
    # so is a heavier cell; in a folder of its own it reaches every worker's executions and is recorded
    assert main(["execute", "--plan", str(path), "--methods", "analytic", "--episodes", "3", "--seed", "2",
                 "--data", str(tiny_dataset.path), "--out", str(tmp_path / "a"), "--quiet", "--peg-mass", "0.5"]) == 2
    assert main(["execute", "--plan", str(path), "--methods", "analytic-config", "--episodes", "2", "--seed", "2",
                 "--data", str(tiny_dataset.path), "--out", str(tmp_path / "heavy"), "--workers", "2", "--quiet",
                 "--peg-mass", "0.5"]) == 0
    heavy = json.loads((tmp_path / "heavy" / "execution.json").read_text())
    words = Conditions(peg_mass=0.5).options()             # and the engine, where the install's is not PyBullet
    assert heavy["conditions"] == Conditions(peg_mass=0.5).to_dict() and heavy["command"].endswith(" ".join(["", *words]))
    start = pd.read_parquet(tmp_path / "heavy" / "periods" / "oracle.parquet").groupby("episode").head(1)
    weight = np.hypot(start["fx"], start["fy"])       # in free space at the start: the peg's weight alone
    assert ((weight > 0.5 * 9.81 * 0.85) & (weight < 0.5 * 9.81 * 1.15)).all()
