"""A plan as data: the operator per state of G-Plan, and what the planner measured.

A plan file (JSON, ``format_version`` 2) holds the task (its JSON and digest), the operator set
and limits it was made with (:class:`~contactbench.execution.operators.OperatorSet`), the
control rate [Hz], the goal state, ``policy`` — the ranked operators of every state of G-Plan:
the first runs when the state is confirmed, the next each time it stalls
(:mod:`~contactbench.execution.tracker`), the last again until the retreat — and,
per state, what the planner's rollouts measured: ``visits`` (evaluation episodes that reached
it), ``success`` (the share of those that then held the goal: the state's estimated success
probability) and ``next`` (the share of each next state). ``meta`` says how it was made.
A state outside ``policy`` gets the safe operator (docs/architecture.md §8).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from contactbench.errors import ContactBenchError
from contactbench.files import write_json
from contactbench.task import Task

from contactbench.execution.operators import OperatorSet

__all__ = ["Plan", "PLAN_VERSION"]

PLAN_VERSION = 2
READS = (PLAN_VERSION,)    # version 1 held one operator per state and no stall motion


@dataclass
class Plan:
    """A plan (see the module docstring)."""

    task: Task
    operators: OperatorSet
    policy: dict[str, list[str]]
    goal: str
    rate: float
    states: dict[str, dict]
    meta: dict

    def __post_init__(self):      # a single operator stands for a list of one
        self.policy = {s: [ops] if isinstance(ops, str) else list(ops) for s, ops in self.policy.items()}

    def operator(self, state: str, rank: int = 0) -> str | None:
        """The plan's operator for ``state`` after ``rank`` stalls (its last one past the end of
        its list); None outside G-Plan."""
        ops = self.policy.get(state)
        return ops[min(rank, len(ops) - 1)] if ops else None

    def to_dict(self) -> dict:
        return {"format_version": PLAN_VERSION, "task": self.task.name, "task_digest": self.task.digest,
                "task_json": self.task.to_json(), "goal": self.goal, "rate": self.rate,
                "operators": self.operators.to_dict(), "policy": self.policy, "states": self.states,
                "meta": self.meta}

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        write_json(path, self.to_dict())
        return path

    @classmethod
    def from_dict(cls, d: dict, source: str = "<dict>") -> "Plan":
        if not isinstance(d, dict) or d.get("format_version") not in READS:
            got = d.get("format_version") if isinstance(d, dict) else None
            raise ContactBenchError(f"plan {source}: format_version {got!r}, this contactbench reads "
                                    f"{', '.join(map(str, READS))}")
        ops = OperatorSet.from_dict(d["operators"], source)
        for state, ranked in d["policy"].items():
            for op in [ranked] if isinstance(ranked, str) else ranked:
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
