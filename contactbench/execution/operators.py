"""Operators and the limits of plan execution, read from data (``operators.toml``).

An **operator** is a commanded generalized velocity ``(v_x, v_y, ω)`` [m/s, m/s, rad/s] in the
gripper frame (x_g the gripper's symmetry axis, toward the peg's tip) or the world frame (the
operator's ``frame``) with a force limit [N]:
the cell's generalized damper ``F = B (v_cmd − v)`` (:mod:`contactbench.datasets.cell`)
saturated at that limit on each world axis while it runs, so that in contact the peg presses
with at most ``B·v`` or the limit, and slides along the constraints — the compliant motions of
the paper's operators T ("a direction in C", its §2). The set shipped
(``contactbench/execution/operators.toml``) has pushes down, slides, rotations of either sign and their
combinations in the world frame, and a slow press (the test movement) and a retreat (the safe
operator) along the peg's axis; the file says why. Another file of the same form may replace it.

:class:`OperatorSet` also holds the execution's limits: the contact force that ends an episode
as a failure, the timeout, how long the goal must hold, the safe operator and the test movement.
The goal's own operator (a light press while the goal must hold) is there too. They are not in the task file because the task's digest identifies every dataset and model
made from it.

Examples
--------
>>> ops = OperatorSet.load()
>>> round(float(ops["retract"].world(-1.5707963267948966)[1]), 3)   # peg pointing down: up
0.03
>>> ops.safe.operator, ops.limits.timeout
('retract', 10.0)
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from contactbench.datasets.cell import TIME_STEP
from contactbench.datasets.episodes import steps_per_sample
from contactbench.errors import ContactBenchError
from contactbench.geometry import rotate
from contactbench.names import unknown

from contactbench.execution.tracker import Tracker

__all__ = ["Operator", "OperatorSet", "Limits", "SafeAction", "TestMove", "DEFAULT_OPERATORS"]

DEFAULT_OPERATORS = Path(__file__).with_name("operators.toml")
FRAMES = ("gripper", "world")


@dataclass(frozen=True)
class Operator:
    """A commanded velocity ``velocity (3,)`` in the gripper frame and a ``force_limit`` [N]."""

    name: str
    velocity: tuple[float, float, float]
    force_limit: float
    description: str = ""
    frame: str = "gripper"

    def world(self, phi: float) -> NDArray[np.float64]:
        """The command ``(vx, vy, ω)`` in world axes for the gripper at angle ``phi`` [rad]."""
        v = np.asarray(self.velocity, dtype=float)
        return v if self.frame == "world" else np.r_[rotate(float(phi), v[:2]), v[2]]

    def to_dict(self) -> dict:
        return {"velocity": list(self.velocity), "force_limit": self.force_limit, "description": self.description,
                "frame": self.frame}


@dataclass(frozen=True)
class Limits:
    """``contact_force`` [N] ends an episode as a failure; ``timeout`` [s]; ``hold`` [s] the
    goal must hold for success; ``min_hold`` [s] the shortest run of a chosen operator;
    ``stall`` [s] how long an operator may leave the state unchanged, with the peg moving less
    than ``stall_motion`` [m] and ``stall_turn`` [deg], before the state's next operator is
    chosen, at most ``stalls`` times in one state (then the safe operator, then a retry);
    ``confirm`` [s] how long a new state must be identified before it is acted on."""

    contact_force: float
    timeout: float
    hold: float
    min_hold: float
    stall: float
    stalls: int
    confirm: float
    stall_motion: float
    stall_turn: float

    @staticmethod
    def periods(seconds: float, rate: float) -> int:
        """Control periods in ``seconds`` at ``rate`` [Hz], at least one: the one conversion of
        the execution (limits, tracker, scores, the closed-loop episode). A period is the
        cell's whole number of simulation steps (:func:`~contactbench.datasets.episodes.steps_per_sample`),
        so at 30 Hz it lasts 33 ms and 10 s are 303 periods, not 300."""
        return max(1, int(round(seconds / (steps_per_sample(rate) * TIME_STEP))))

    def tracker(self, rate: float):
        """A :class:`~contactbench.execution.tracker.Tracker` of these limits at ``rate`` [Hz]."""
        return Tracker(self.periods(self.min_hold, rate), self.periods(self.stall, rate), self.stalls,
                       self.periods(self.confirm, rate),
                       motion=(self.stall_motion, float(np.radians(self.stall_turn))))


@dataclass(frozen=True)
class SafeAction:
    """The operator for `outside`, `other` and states outside G-Plan, held ``periods`` control periods."""

    operator: str
    periods: int


@dataclass(frozen=True)
class TestMove:
    """The test movement: ``operator`` for ``periods`` control periods when the two most probable
    states' operators differ and the second holds at least ``threshold``."""

    operator: str
    periods: int
    threshold: float


@dataclass(frozen=True)
class OperatorSet:
    """The operators by name and the execution's limits (see the module docstring)."""

    operators: dict[str, Operator]
    limits: Limits
    safe: SafeAction
    test_move: TestMove
    goal: str

    @classmethod
    def load(cls, path: str | Path | None = None) -> "OperatorSet":
        """Read an operator file (default: the shipped ``operators.toml``)."""
        path = Path(path) if path is not None else DEFAULT_OPERATORS
        try:
            data = tomllib.loads(path.read_text(encoding="utf-8"))
        except (OSError, tomllib.TOMLDecodeError) as exc:
            raise ContactBenchError(f"operator file {path}: {exc}") from None
        return cls.from_dict(data, str(path))

    @classmethod
    def from_dict(cls, data: dict, source: str = "<dict>") -> "OperatorSet":
        def fail(field: str, why: str) -> ContactBenchError:
            return ContactBenchError(f"operator file {source}: {field}: {why}")

        def positive(table: dict, key: str, field: str) -> float:
            value = table.get(key)
            if not isinstance(value, (int, float)) or isinstance(value, bool) or not value > 0:
                raise fail(f"{field}.{key}", f"expected a positive number, got {value!r}")
            return float(value)

        for table in ("operators", "limits", "safe", "test_move", "goal"):
            if not isinstance(data.get(table), dict):
                raise fail(table, "missing table")
        ops = {}
        for name, o in data["operators"].items():
            v = o.get("velocity") if isinstance(o, dict) else None
            if not (isinstance(v, list) and len(v) == 3 and all(isinstance(c, (int, float)) for c in v)):
                raise fail(f"operators.{name}.velocity", f"expected [v_x, v_y, omega], got {v!r}")
            frame = o.get("frame", "gripper")
            if frame not in FRAMES:
                raise fail(f"operators.{name}.frame", f"expected one of {', '.join(FRAMES)}, got {frame!r}")
            ops[name] = Operator(name, tuple(float(c) for c in v), positive(o, "force_limit", f"operators.{name}"),
                                 str(o.get("description", "")), frame)
        lim, safe, test = data["limits"], data["safe"], data["test_move"]
        limits = Limits(positive(lim, "contact_force", "limits"), positive(lim, "timeout", "limits"),
                        positive(lim, "hold", "limits"), positive(lim, "min_hold", "limits"),
                        positive(lim, "stall", "limits"), int(positive(lim, "stalls", "limits")),
                        positive(lim, "confirm", "limits"), positive(lim, "stall_motion", "limits"),
                        positive(lim, "stall_turn", "limits"))
        for field, table in (("safe", safe), ("test_move", test), ("goal", data["goal"])):
            if table.get("operator") not in ops:
                raise unknown(str(table.get("operator")), list(ops), f"operator ({field}.operator in {source})")
        return cls(ops, limits, SafeAction(safe["operator"], int(positive(safe, "periods", "safe"))),
                   TestMove(test["operator"], int(positive(test, "periods", "test_move")),
                            positive(test, "threshold", "test_move")), data["goal"]["operator"])

    def to_dict(self) -> dict:
        return {"operators": {n: o.to_dict() for n, o in self.operators.items()},
                "limits": vars(self.limits).copy(), "safe": vars(self.safe).copy(),
                "test_move": vars(self.test_move).copy(), "goal": {"operator": self.goal}}

    def __getitem__(self, name: str) -> Operator:
        if name not in self.operators:
            raise unknown(name, list(self.operators), "operator")
        return self.operators[name]

    def __iter__(self):
        return iter(self.operators)

    def __len__(self) -> int:
        return len(self.operators)
