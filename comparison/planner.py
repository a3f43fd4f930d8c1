"""The planner: states_to_operators and G-Plan, chosen by rollouts in the cell.

The paper's §2 chooses, for a sequence of G-Nom states from the initial state to the goal, an
operator T per state, and expands the sequence into **G-Plan**, the subgraph of the states the
operators may reach, with one terminal node: the goal. Its construction of the operators (its
reference [14]: the directions in C that cross a portion of a DCr frontier) is not in the
seed. What this planner does instead, and why: it *measures*, in the simulated cell under
deviations drawn from the uncertainty model, how often the whole plan succeeds with each
candidate operator in a state, and keeps the best — a direct estimate of "the operator that
most probably progresses toward the goal", with the cell's real friction, jams and contact
flicker, and no hand-made frontier analysis for a new task.

* **Rollouts**: episodes of :func:`~contactbench.comparison.control.run_control` from the
  execution's start situations (a seed of their own, far from the execution seeds, so a plan
  is never scored on the episodes it was chosen on), executed by the oracle (the true state)
  under the same :class:`~contactbench.comparison.execution.Policy` as execution.
* **Search** (coordinate ascent, common random numbers): the plan starts with the operator
  file's first operator in every state (or a ``start`` plan's operators). A **slot** is a state
  and a rank: the operator run there after that many stalls (:mod:`~contactbench.comparison.tracker`).
  In each sweep, the slots the batch's *failed* episodes ran are taken by how many failed
  episodes ran them, ``entries`` of them at most; for a slot, every candidate operator is first
  tried on the failed episodes that ran it, and those that turn some into successes are then
  tried on the successful episodes that ran it (an episode that never ran the slot cannot
  change: the cell is deterministic for an episode). The candidate with the most successes
  overall is kept, if it wins by at least one episode (then by the shorter mean episode).
* **G-Plan and its estimates**: the final plan is run on ``evaluate`` fresh episodes; G-Plan
  is every state they reach, with the share of each next state, and each state's success
  probability is the share of the episodes reaching it that then held the goal.

Execution's rules hold in the search: a state is acted on once confirmed, an operator that
stalls gives way (:mod:`~contactbench.comparison.tracker`), ``other`` and unplanned states get
the safe operator.
"""

from __future__ import annotations

import os
from collections import Counter, defaultdict
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context

import numpy as np

from contactbench.errors import ContactBenchError
from contactbench.progress import Progress
from contactbench.task import Task

from contactbench.comparison.control import goal_state, run_control
from contactbench.comparison.execution import OracleIdentifier, Policy
from contactbench.comparison.operators import OperatorSet
from contactbench.comparison.plan import Plan

__all__ = ["make_plan", "rollout", "PLAN_SEED", "NOT_PLANNED"]

PLAN_SEED = 1_000_000
NOT_PLANNED = ("other", "outside")


def rollout(plan: Plan, episode: int, seed: int) -> dict:
    """One oracle episode under ``plan``: ``success``, ``end_time`` [s], the true ``states``
    reached (in order of arrival), the confirmed state changes ``moves`` (pairs) and the
    ``slots`` (state, rank) whose operator ran."""
    trace = run_control(plan.task, episode, seed, Policy(plan, OracleIdentifier()), plan.operators, rate=plan.rate)
    states = list(dict.fromkeys(trace.state))
    slots = sorted({(s, int(k)) for s, k, m in zip(trace.acted, trace.rank, trace.mode) if m == "plan"})
    confirmed = trace.acted
    moves = [(a, b) for a, b in zip(confirmed, confirmed[1:]) if a != b]
    if trace.outcome == "success" and confirmed and confirmed[-1] != plan.goal:
        moves.append((confirmed[-1], plan.goal))
    return {"success": trace.outcome == "success", "end_time": trace.end_time, "outcome": trace.outcome,
            "states": states, "moves": moves, "slots": slots}


def _job(args) -> dict:
    plan_dict, episode, seed = args
    return rollout(Plan.from_dict(plan_dict), episode, seed)


def _score(results: dict[int, dict]) -> tuple[int, float]:
    """Successes, then minus the mean episode length: larger is better."""
    return (sum(r["success"] for r in results.values()),
            -float(np.mean([r["end_time"] for r in results.values()])) if results else 0.0)


def make_plan(task: Task | str | None = None, *, operators: OperatorSet | str | None = None, batch: int = 200,
              sweeps: int = 3, entries: int | None = None, evaluate: int = 200, seed: int = PLAN_SEED,
              rate: float = 50.0, start: Plan | None = None, workers: int | None = None, progress: bool = True,
              log=print) -> Plan:
    """Plan ``task`` (see the module docstring): ``batch`` search episodes, ``sweeps`` sweeps of
    at most ``entries`` slots each (all the failed episodes ran, by default), from ``start``'s
    operators if given, then ``evaluate`` fresh episodes for G-Plan and its estimates.
    Deterministic for a seed (the order of the pool's answers does not matter)."""
    task = Task.load(task)
    ops = operators if isinstance(operators, OperatorSet) else OperatorSet.load(operators)
    goal = goal_state(task)
    workers = workers or min(2, os.cpu_count() or 1)
    reserved = {ops.safe.operator, ops.test_move.operator}
    candidates = [n for n in ops if n not in reserved]
    ranks = ops.limits.stalls + 1
    policy = {s.name: [candidates[0]] for s in task.states if s.name != goal}
    if start is not None:
        if start.task.digest != task.digest:
            raise ContactBenchError(f"the start plan is for task {start.task.name!r} ({start.task.digest[:12]}), "
                                    f"not {task.name!r} ({task.digest[:12]})")
        for state, ranked in start.policy.items():
            if state in policy:
                policy[state] = [ops[op].name for op in ranked][:ranks]
    meta = {"batch": batch, "sweeps": sweeps, "entries": entries, "evaluate": evaluate, "seed": seed,
            "candidates": candidates, "initial": candidates[0], "start": start is not None, "search": []}

    def plan_of(p: dict) -> Plan:
        return Plan(task, ops, {s: list(v) for s, v in p.items()}, goal, rate, {}, {})

    def with_slot(p: dict, state: str, rank: int, op: str) -> dict:
        ranked = list(p[state]) + [p[state][-1]] * (rank + 1 - len(p[state]))
        ranked[rank] = op
        while len(ranked) > 1 and ranked[-1] == ranked[-2]:     # a repeated last operator says nothing
            ranked.pop()
        return {**p, state: ranked}

    with ProcessPoolExecutor(workers, mp_context=get_context("spawn"), initializer=_one_thread) as pool:
        def run(p: dict, episodes, s: int) -> dict[int, dict]:
            d = plan_of(p).to_dict()
            return dict(zip(episodes, pool.map(_job, [(d, e, s) for e in episodes], chunksize=1)))

        current = run(policy, list(range(batch)), seed)
        log(f"plan: the starting plan: {_score(current)[0]}/{batch} episodes succeed")
        for sweep in range(sweeps):
            failed = Counter(slot for r in current.values() if not r["success"] for slot in r["slots"])
            order = sorted(failed, key=lambda slot: (-failed[slot], slot))[:entries]
            with Progress(len(order), f"slots (sweep {sweep + 1})", enabled=progress) as bar:
                for state, rank in order:
                    ran = [e for e, r in current.items() if any(s == state and k >= rank for s, k in r["slots"])]
                    lost = [e for e in ran if not current[e]["success"]]
                    won = [e for e in ran if current[e]["success"]]
                    was = plan_of(policy).operator(state, rank)
                    base = _score({e: current[e] for e in ran})
                    best, best_score, best_runs = was, base, None
                    for op in candidates:
                        if op == was:
                            continue
                        trial = with_slot(policy, state, rank, op)
                        runs = run(trial, lost, seed)
                        if not any(r["success"] for r in runs.values()):
                            continue
                        runs.update(run(trial, won, seed))
                        score = _score(runs)
                        if score[0] > best_score[0] or (score[0] == best_score[0] and best_runs is not None
                                                        and score[1] > best_score[1]):
                            best, best_score, best_runs = op, score, runs
                    if best_runs is not None and best_score[0] > base[0]:
                        meta["search"].append({"sweep": sweep + 1, "state": state, "rank": rank, "was": was,
                                               "now": best, "successes": [base[0], best_score[0]],
                                               "episodes": len(ran)})
                        policy = with_slot(policy, state, rank, best)
                        current.update(best_runs)
                    bar.update()
            log(f"plan: sweep {sweep + 1}: {_score(current)[0]}/{batch} episodes succeed")
        final = run(policy, list(range(evaluate)), seed + 1)
    states = _g_plan(final, goal)
    meta["evaluation_success"] = float(np.mean([r["success"] for r in final.values()]))
    meta["batch_success"] = _score(current)[0] / batch
    used = {s: ranked for s, ranked in policy.items() if s in states}
    return Plan(task, ops, used, goal, rate, states, meta)


def _g_plan(results: dict[int, dict], goal: str) -> dict[str, dict]:
    """Per state reached (``other`` and ``outside`` included, the goal left out): visits,
    success share and next states (see :mod:`~contactbench.comparison.plan`)."""
    visits, wins = Counter(), Counter()
    nxt: dict[str, Counter] = defaultdict(Counter)
    for r in results.values():
        for s in r["states"]:
            visits[s] += 1
            wins[s] += r["success"]
        for a, b in r["moves"]:
            nxt[a][b] += 1
        if not r["success"] and r["moves"]:
            nxt[r["moves"][-1][1]]["fail" if r["outcome"] == "force" else "timeout"] += 1
    out = {}
    for s in visits:
        if s == goal:
            continue
        total = sum(nxt[s].values())
        out[s] = {"visits": int(visits[s]), "success": wins[s] / visits[s],
                  "next": {b: c / total for b, c in sorted(nxt[s].items())} if total else {}}
    return out


def _one_thread() -> None:
    os.environ["OMP_NUM_THREADS"] = "1"
