"""Plan execution: identify the state with a method's stream, apply the plan's operator.

The loop of the paper's figure 2 in the cell (:func:`~contactbench.execution.control.run_control`):
every control period the method's online form (:func:`contactbench.learned.streaming.stream`,
the numbers of its batch ``predict_proba``, one sample at a time) identifies the state from the
sensed sample, and :class:`Policy` picks the operator:

* the plan's operator for the identified state (ambiguity: the most probable state's);
* a stall (:mod:`~contactbench.execution.tracker`: the state unchanged, the peg not moving):
  the state's next operator in the plan; past the limit of stalls, the safe operator, then a
  retry;
* ``outside`` (a sensed pose outside the task's workspace), ``other`` or a state outside
  G-Plan: the **safe operator** (retract) for its ``periods``, then identify again and retry;
* with ``test_move``, when the two most probable states' operators differ and the second holds
  at least the threshold: the **test movement** for its periods (the stream keeps identifying
  through it), then the best state's operator for as long again before another test.

Two bounds stand beside the registry's methods: ``oracle`` identifies the true state (the
simulation's label) and ``analytic-config`` (configuration only) is the weakest classifier.

:func:`execute_episodes` runs one method over episodes ``0..n-1`` of a seed and returns one
record per episode (:data:`EPISODE_FIELDS`) and one row per control period
(:data:`PERIOD_FIELDS`: what the method identified from what it sensed, beside the truth); the
same seed gives the same records.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from contactbench.execution.control import Choice, Trace, goal_state, jams, run_control
from contactbench.learned.user import trusted_for
from contactbench.serving.models import load_trained
from contactbench.execution.plan import Plan
from contactbench.errors import ContactBenchError
from contactbench.learned.streaming import stream
from contactbench.schema import SENSED

__all__ = ["Policy", "OracleIdentifier", "StreamIdentifier", "execute_episodes", "score_trace", "period_rows",
           "ORACLE", "EPISODE_FIELDS", "PERIOD_FIELDS", "NOT_PLANNED"]

ORACLE = "oracle"
NOT_PLANNED = ("outside", "other")     # never the plan's: the safe operator
EPISODE_FIELDS = ("method", "episode", "kind", "outcome", "success", "time_to_goal", "end_time", "periods",
                  "wrong_periods", "wrong_operator_periods", "safe_periods", "test_moves", "peak_force",
                  "jams_entered", "jams_recovered")
# one row per control period: the truth, the identification (``outside`` where the sensed pose
# left the workspace: the policy's, not the method's), the chooser's mode and operator, the
# period's mean contact force [N], the sensed sample
PERIOD_FIELDS = ("method", "episode", "period", "time", "state", "identified", "mode", "operator", "force", *SENSED)


class OracleIdentifier:
    """The true state of the simulation, certain: the upper bound of execution."""

    def reset(self) -> None:
        pass

    def __call__(self, obs) -> tuple[str, list[str], np.ndarray]:
        return obs.state, [obs.state], np.ones(1)


class StreamIdentifier:
    """A fitted model's online form on the sensed samples: ``(state, classes, probabilities)``."""

    def __init__(self, model):
        self.online = stream(model)
        self.classes = [str(c) for c in model.classes_]

    def reset(self) -> None:
        self.online.reset()

    def __call__(self, obs) -> tuple[str, list[str], np.ndarray]:
        state, p = self.online.update(obs.sensed)
        return str(state), self.classes, np.asarray(p, dtype=float)


class Policy:
    """The execution's chooser (see the module docstring) over an identifier."""

    def __init__(self, plan: Plan, identify, *, test_move: bool = False):
        self.plan, self.identify, self.test_move = plan, identify, bool(test_move)
        self.ops = plan.operators
        self.workspace = plan.task.workspace
        self.tracker = self.ops.limits.tracker(plan.rate)

    def reset(self) -> None:
        self.identify.reset()
        self.tracker.reset()
        self.op, self.mode, self.tested = None, None, None
        self.acted, self.rank = None, 0

    def choose(self, obs) -> Choice:
        state, classes, p = self.identify(obs)      # every sample reaches the stream, retreats included
        pose = obs.sensed[:3]
        if not self.workspace.contains(pose[None, :])[0]:
            state = "outside"
        confirmed, decided = self.tracker.observe(state, pose)
        if decided:
            self._decide(confirmed, pose, classes, p)
        self.tracker.tick()
        return Choice(self.op, state, self.mode, decided, self.acted, self.rank)

    def _decide(self, state: str, pose, classes, p) -> None:
        if self.mode == "safe" and self.tracker.exhausted:
            self.tracker.retreated()                 # retract, then retry
        self.acted, self.rank = state, self.tracker.rank
        if state == self.plan.goal:
            self.op, self.mode = self.ops.goal, "goal"
            self.tracker.decide(pose)
            return
        op = None
        if state not in NOT_PLANNED and not self.tracker.exhausted:
            op = self.plan.operator(state, self.rank)
        if op is None:
            self.op, self.mode = self.ops.safe.operator, "safe"
            self.tracker.decide(pose, self.ops.safe.periods, again=True)
            return
        if self.test_move and self.tested != (state, self.rank) and len(p) > 1:
            second = np.argsort(p)[::-1][1]
            if p[second] >= self.ops.test_move.threshold and self.plan.operator(classes[second]) != op:
                self.op, self.mode, self.tested = self.ops.test_move.operator, "test", (state, self.rank)
                self.tracker.decide(pose, self.ops.test_move.periods, again=True)
                return
        self.op, self.mode = op, "plan"
        self.tracker.decide(pose)


def score_trace(trace: Trace, plan: Plan) -> dict:
    """One episode's scores (see :data:`EPISODE_FIELDS`)."""
    goal = goal_state(plan.task)
    safe = plan.operators.safe.operator
    state = np.asarray(trace.state)
    identified = np.asarray(trace.identified)
    mode = np.asarray(trace.mode)
    acting = mode != "safe"
    known = state != "other"
    # the operator run against the plan's for the true state (at the same stall count)
    oracle_op = np.asarray([plan.operator(s, r) or safe for s, r in zip(trace.state, trace.rank)])
    hold = plan.operators.limits.periods(plan.operators.limits.hold, plan.rate)
    entered, recovered = jams(trace, goal, hold)
    success = trace.outcome == "success"
    return {"kind": trace.kind, "outcome": trace.outcome, "success": bool(success),
            "time_to_goal": float(trace.goal_time) if success else math.nan, "end_time": float(trace.end_time),
            "periods": trace.periods,
            "wrong_periods": int(np.sum(acting & known & (identified != state))),
            "wrong_operator_periods": int(np.sum(known & (np.asarray(trace.operator) != oracle_op) & (mode == "plan")
                                                 & (state != goal))),
            "safe_periods": int(np.sum(mode == "safe")),
            "test_moves": int(np.sum((mode == "test") & np.r_[True, mode[:-1] != "test"])) if len(mode) else 0,
            "peak_force": float(max(trace.force, default=0.0)),
            "jams_entered": entered, "jams_recovered": recovered}


def period_rows(trace: Trace, method: str) -> dict[str, np.ndarray]:
    """One episode's control periods as columns (:data:`PERIOD_FIELDS`)."""
    n = trace.periods
    sensed = np.asarray(trace.sensed, dtype=float).reshape(n, len(SENSED))
    return {"method": np.full(n, method, dtype=object), "episode": np.full(n, trace.episode, dtype=np.int64),
            "period": np.arange(n, dtype=np.int64), "time": np.asarray(trace.time, dtype=float),
            "state": np.asarray(trace.state, dtype=object), "identified": np.asarray(trace.identified, dtype=object),
            "mode": np.asarray(trace.mode, dtype=object), "operator": np.asarray(trace.operator, dtype=object),
            "force": np.asarray(trace.force, dtype=float), **{c: sensed[:, i] for i, c in enumerate(SENSED)}}


def _identifier(method: str, model_dir: str | Path | None):
    if method == ORACLE:
        return OracleIdentifier()
    if model_dir is None:
        raise ContactBenchError(f"method {method!r} needs a model folder")
    model, _ = load_trained(model_dir, trusted_for(method))
    return StreamIdentifier(model)


def execute_episodes(plan: Plan, method: str, episodes, seed: int, *, model_dir: str | Path | None = None,
                     test_move: bool = False, conditions: dict | None = None,
                     model=None) -> tuple[list[dict], pd.DataFrame]:
    """Run ``method`` (``oracle`` or a model folder's method) over ``episodes`` (indices) of
    ``seed`` under ``plan``, in a cell of ``conditions`` (:class:`~contactbench.datasets.conditions.Conditions`
    fields; default: the model's): one record per episode (:data:`EPISODE_FIELDS`) and the
    control periods of all of them (:data:`PERIOD_FIELDS`). ``model``: a fitted model to
    identify with, in place of a model folder (a study's fit)."""
    identify = StreamIdentifier(model) if model is not None else _identifier(method, model_dir)
    policy = Policy(plan, identify, test_move=test_move)
    records, periods = [], []
    for i in episodes:
        trace = run_control(plan.task, int(i), seed, policy, plan.operators, rate=plan.rate, conditions=conditions)
        records.append({"method": method, "episode": int(i), **score_trace(trace, plan)})
        periods.append(pd.DataFrame(period_rows(trace, method)))
    return records, pd.concat(periods, ignore_index=True)
