"""A plan as data: the operator per state of G-Plan, and what the planner measured.

A plan file (JSON, ``format_version`` 1) holds the task (its JSON and digest), the operator set
and limits it was made with (:class:`~contactbench.comparison.operators.OperatorSet`), the
control rate [Hz], the goal state, ``policy`` — the operator of every state of G-Plan — and,
per state, what the planner's rollouts measured: ``visits`` (evaluation episodes that reached
it), ``success`` (the share of those that then held the goal: the state's estimated success
probability) and ``next`` (the share of each next state). ``meta`` says how it was made.
A state outside ``policy`` gets the safe operator (DESIGN.md §8).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from contactbench.errors import ContactBenchError
from contactbench.files import write_text_atomic
from contactbench.task import Task

from contactbench.comparison.nodes import state_of
from contactbench.comparison.operators import OperatorSet

__all__ = ["Plan", "PLAN_VERSION"]

PLAN_VERSION = 1


@dataclass
class Plan:
    """A plan (see the module docstring)."""

    task: Task
    operators: OperatorSet
    policy: dict[str, str]
    goal: str
    rate: float
    states: dict[str, dict]
    meta: dict

    def operator(self, key: str) -> str | None:
        """The plan's operator for a state or a node (:mod:`~contactbench.comparison.nodes`);
        None outside G-Plan."""
        return self.policy.get(state_of(key))

    def to_dict(self) -> dict:
        return {"format_version": PLAN_VERSION, "task": self.task.name, "task_digest": self.task.digest,
                "task_json": self.task.to_json(), "goal": self.goal, "rate": self.rate,
                "operators": self.operators.to_dict(), "policy": self.policy, "states": self.states,
                "meta": self.meta}

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        write_text_atomic(path, json.dumps(self.to_dict(), indent=1, sort_keys=True) + "\n")
        return path

    @classmethod
    def from_dict(cls, d: dict, source: str = "<dict>") -> "Plan":
        if not isinstance(d, dict) or d.get("format_version") != PLAN_VERSION:
            got = d.get("format_version") if isinstance(d, dict) else None
            raise ContactBenchError(f"plan {source}: format_version {got!r}, this contactbench reads {PLAN_VERSION}")
        ops = OperatorSet.from_dict(d["operators"], source)
        for state, op in d["policy"].items():
            ops[op]     # an unknown operator is an error naming the close match
        return cls(Task.from_json(d["task_json"]), ops, dict(d["policy"]), d["goal"], float(d["rate"]),
                   d.get("states", {}), d.get("meta", {}))

    @classmethod
    def load(cls, path: str | Path) -> "Plan":
        try:
            d = json.loads(Path(path).read_text(encoding="utf-8"))
        except (OSError, json.JSONDecodeError) as exc:
            raise ContactBenchError(f"plan {path}: {exc}") from None
        return cls.from_dict(d, str(path))
