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

* **Rollouts**: episodes of :func:`~contactbench.execution.control.run_control` from the
  execution's start situations (a seed of their own, far from the execution seeds, so a plan
  is never scored on the episodes it was chosen on), executed by the oracle (the true state)
  under the same :class:`~contactbench.execution.policy.Policy` as execution.
* **Search** (coordinate ascent, common random numbers): the plan starts with the operator
  file's first operator in every state (or a ``start`` plan's operators). A **slot** is a state
  and a rank: the operator run there after that many stalls (:mod:`~contactbench.execution.tracker`).
  In each sweep, the slots the batch's *failed* episodes ran are taken by how many failed
  episodes ran them, ``entries`` of them at most; for a slot, every candidate operator is first
  tried on the failed episodes that ran it; those that turn some into successes are then tried,
  the one that rescues most first, on the successful episodes that ran it, each abandoned as
  soon as it has lost more of them than it can afford (an episode that never ran the slot
  cannot change: the cell is deterministic for an episode). The candidate with the most
  successes overall is kept, if it wins by at least one episode. A ``checkpoint`` saves the
  search after each sweep (a stopped search resumes).
* **G-Plan and its estimates**: the final plan is run on ``evaluate`` fresh episodes; G-Plan
  is every state they reach, with the share of each next state, and each state's success
  probability is the share of the episodes reaching it that then held the goal.

Execution's rules hold in the search: a state is acted on once confirmed, an operator that
stalls gives way (:mod:`~contactbench.execution.tracker`), ``other`` and unplanned states get
the safe operator.
"""

from __future__ import annotations

import json
from collections import Counter, defaultdict
from pathlib import Path

import numpy as np

from contactbench.backends import DEFAULT_BACKEND, check_backend, pool
from contactbench.outputs import record_file
from contactbench.datasets.conditions import Conditions
from contactbench.datasets.engines import DEFAULT_ENGINE, REFERENCE_ENGINE
from contactbench.errors import ContactBenchError
from contactbench.files import write_json
from contactbench.progress import Progress
from contactbench.task import Task

from contactbench.execution.control import goal_state, run_control
from contactbench.execution.policy import OracleIdentifier, Policy
from contactbench.execution.operators import OperatorSet
from contactbench.execution.plan import Plan
from contactbench.workers import default_workers

__all__ = ["make_plan", "rollout", "PLAN_SEED"]

PLAN_SEED = 1_000_000


def rollout(plan: Plan, episode: int, seed: int, engine: str = DEFAULT_ENGINE) -> dict:
    """One oracle episode under ``plan`` in ``engine``: ``success``, ``end_time`` [s], the true
    ``states`` reached (in order of arrival), the confirmed state changes ``moves`` (pairs) and
    the ``slots`` (state, rank) whose operator ran."""
    trace = run_control(plan.task, episode, seed, Policy(plan, OracleIdentifier()), plan.operators, rate=plan.rate,
                        conditions=Conditions(engine=engine))
    states = list(dict.fromkeys(trace.state))
    slots = sorted({(s, int(k)) for s, k, m in zip(trace.acted, trace.rank, trace.mode) if m == "plan"})
    confirmed = trace.acted
    moves = [(a, b) for a, b in zip(confirmed, confirmed[1:]) if a != b]
    if trace.outcome == "success" and confirmed and confirmed[-1] != plan.goal:
        moves.append((confirmed[-1], plan.goal))
    return {"success": trace.outcome == "success", "end_time": trace.end_time, "outcome": trace.outcome,
            "states": states, "moves": moves, "slots": slots}


def _job(args) -> dict:
    plan_dict, episode, seed, engine = args
    return rollout(Plan.from_dict(plan_dict), episode, seed, engine)


def _successes(results: dict[int, dict]) -> int:
    return sum(r["success"] for r in results.values())


def make_plan(task: Task | str | None = None, *, operators: OperatorSet | str | None = None, batch: int = 200,
              sweeps: int = 3, entries: int | None = None, evaluate: int = 200, seed: int = PLAN_SEED,
              rate: float = 50.0, start: Plan | None = None, checkpoint: str | Path | None = None,
              workers: int | None = None, progress: bool = True, engine: str = DEFAULT_ENGINE,
              backend: str = DEFAULT_BACKEND, address: str | None = None, log=print) -> Plan:
    """Plan ``task`` (see the module docstring): ``batch`` search episodes, ``sweeps`` sweeps of
    at most ``entries`` slots each (all the failed episodes ran, by default), from ``start``'s
    operators if given, then ``evaluate`` fresh episodes for G-Plan and its estimates.
    Deterministic for a seed (the order of the pool's answers does not matter). With
    ``checkpoint`` (a JSON file), the search is saved after each sweep and a rerun with the same
    arguments resumes after the last sweep saved. ``engine``: where the rollouts run (recorded in
    the plan's ``meta`` when it is not the default)."""
    task = Task.load(task)
    ops = operators if isinstance(operators, OperatorSet) else OperatorSet.load(operators)
    goal = goal_state(task)
    check_backend(backend, address)
    workers = workers or default_workers()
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
            "candidates": candidates, "initial": candidates[0], "start": start is not None,
            "start_policy": policy if start is not None else None, "task": task.digest, "search": []}
    if engine != REFERENCE_ENGINE:    # absent for the reference: older checkpoints still resume
        meta["engine"] = engine

    def plan_of(p: dict) -> Plan:
        return Plan(task, ops, p, goal, rate, {}, {})      # Plan copies the lists

    def with_slot(p: dict, state: str, rank: int, op: str) -> dict:
        ranked = list(p[state]) + [p[state][-1]] * (rank + 1 - len(p[state]))
        ranked[rank] = op
        while len(ranked) > 1 and ranked[-1] == ranked[-2]:     # a repeated last operator says nothing
            ranked.pop()
        return {**p, state: ranked}

    resume = _read_checkpoint(checkpoint, meta)
    if resume:
        policy, meta["search"] = resume["policy"], resume["search"]
        log(f"plan: resuming after sweep {resume['sweeps_done']} ({checkpoint})")
    with pool(workers, backend=backend, address=address) as rollouts:
        def run(p: dict, episodes, s: int) -> dict[int, dict]:
            d = plan_of(p).to_dict()
            return dict(zip(episodes, rollouts.map(_job, [(d, e, s, engine) for e in episodes], chunksize=1)))

        def run_until(p: dict, episodes, s: int, budget: int) -> dict[int, dict] | None:
            """The episodes' results, or None once more than ``budget`` of them have failed."""
            out, chunk = {}, 4 * workers
            for a in range(0, len(episodes), chunk):
                out.update(run(p, episodes[a:a + chunk], s))
                if sum(not r["success"] for r in out.values()) > budget:
                    return None
            return out

        current = run(policy, list(range(batch)), seed)
        log(f"plan: the starting plan: {_successes(current)}/{batch} episodes succeed")
        for sweep in range(resume["sweeps_done"] if resume else 0, sweeps):
            failed = Counter(slot for r in current.values() if not r["success"] for slot in r["slots"])
            order = sorted(failed, key=lambda slot: (-failed[slot], slot))[:entries]
            with Progress(len(order), f"slots (sweep {sweep + 1})", enabled=progress) as bar:
                for state, rank in order:
                    ran = [e for e, r in current.items() if any(s == state and k >= rank for s, k in r["slots"])]
                    lost = [e for e in ran if not current[e]["success"]]
                    won = [e for e in ran if current[e]["success"]]
                    was = plan_of(policy).operator(state, rank)
                    rescues = {}
                    for op in candidates:
                        if op != was:
                            runs = run(with_slot(policy, state, rank, op), lost, seed)
                            if any(r["success"] for r in runs.values()):
                                rescues[op] = runs
                    best, best_total, best_runs = was, len(won), None
                    for op in sorted(rescues, key=lambda o: -_successes(rescues[o])):
                        rescued = _successes(rescues[op])
                        budget = rescued + len(won) - best_total - 1    # losses it may afford and still win
                        if budget < 0:
                            break
                        more = run_until(with_slot(policy, state, rank, op), won, seed, budget)
                        if more is not None:
                            best, best_runs = op, {**rescues[op], **more}
                            best_total = _successes(best_runs)
                    if best_runs is not None:
                        meta["search"].append({"sweep": sweep + 1, "state": state, "rank": rank, "was": was,
                                               "now": best, "successes": [len(won), best_total],
                                               "episodes": len(ran)})
                        policy = with_slot(policy, state, rank, best)
                        current.update(best_runs)
                    bar.update()
            log(f"plan: sweep {sweep + 1}: {_successes(current)}/{batch} episodes succeed")
            _write_checkpoint(checkpoint, meta, policy, sweep + 1)
        final = run(policy, list(range(evaluate)), seed + 1)
    states = _g_plan(final, goal)
    meta["evaluation_success"] = float(np.mean([r["success"] for r in final.values()]))
    meta["batch_success"] = _successes(current) / batch
    used = {s: ranked for s, ranked in policy.items() if s in states}
    return Plan(task, ops, used, goal, rate, states, meta)


def _g_plan(results: dict[int, dict], goal: str) -> dict[str, dict]:
    """Per state reached (``other`` and ``outside`` included, the goal left out): visits,
    success share and next states (see :mod:`~contactbench.execution.plan`)."""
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


def _write_checkpoint(path, meta: dict, policy: dict, sweeps_done: int) -> None:
    if path is not None:
        write_json(path, {"arguments": _arguments(meta), "sweeps_done": sweeps_done, "policy": policy,
                          "search": meta["search"]})
        record_file(path, "plan")   # its own: a rerun may read it, and the finished plan remove it


def _read_checkpoint(path, meta: dict) -> dict | None:
    """A checkpoint made with the same arguments, or None (none yet, or another search's: it is
    then started afresh and overwritten)."""
    if path is None or not Path(path).exists():
        return None
    try:
        saved = json.loads(Path(path).read_text(encoding="utf-8"))
    except json.JSONDecodeError:
        return None
    return saved if saved.get("arguments") == _arguments(meta) else None


def _arguments(meta: dict) -> dict:
    return {k: meta[k] for k in ("batch", "entries", "seed", "candidates", "initial", "start_policy", "task", "engine")
            if k in meta}



