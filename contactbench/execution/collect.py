"""Labelled datasets from executions: the plan run in closed loop, with exploration.

Scripted episodes (:mod:`contactbench.datasets.episodes`) visit the states their four kinds of
motion lead to; a deployed classifier meets the states an execution leads to, in another mix
(``execution.json``'s ``closed_loop.state_mix``). :class:`PlanEpisodes` makes a dataset of the
second kind with :func:`contactbench.datasets.generate` (``contactbench generate --policy
PLAN.json``): episode ``i`` of seed ``s`` is an execution of the plan
(:func:`~contactbench.execution.control.run_control`: the same deviations, start situations,
sensor noise and conditions as an execution of that episode), identified by the oracle (the true
state) or by a trained model, and **exploring**: on a share ``explore`` of the policy's
decisions in a planned state, the operator of a G-Nom neighbour of that state is run instead
(the plan's operator there, or, where the neighbour has none or the same one, another operator
drawn from the operator file), so the data also holds what lies beside the plan's path.

A **mixed** dataset executes a share ``share`` of its episodes and scripts the rest (episode
``i`` is executed when ``floor((i + 1) · share) > floor(i · share)``: every second one for 0.5),
each drawn as the scripted or executed dataset of the same seed draws that episode, so a mixed
dataset holds the same episodes as the two pure ones, interleaved.

Every control period is one row, labelled exactly as a scripted sample (the geometric label of
the actual polygons, :meth:`~contactbench.datasets.labels.Labeller.label`), in the same schema:
the sample sensed at the period's start, the command of the period (``cmd_*``, as the
controller clipped it at its first step). ``dataset.json`` records the policy (``policy``: the
plan's file digest, the exploration share, the identifying model), and the resume key holds it,
so another policy never resumes into the folder. Draws: the chooser's exploration from the
episode's own second generator (``spawn_key=(i, 1)``), so the cell's draws are an execution's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from contactbench.datasets.episodes import EPISODE_COLUMNS, run_episode
from contactbench.errors import ContactBenchError
from contactbench.files import file_sha256
from contactbench.task import Task

from contactbench.execution.control import Choice, episode_rngs, run_control
from contactbench.execution.plan import Plan
from contactbench.execution.policy import ORACLE, OracleIdentifier, Policy, StreamIdentifier
from contactbench.serving.models import load_trained

__all__ = ["PlanEpisodes", "Exploring", "DEFAULT_EXPLORE"]

DEFAULT_EXPLORE = 0.2   # share of the policy's decisions that act on a neighbour's operator


class Exploring:
    """A chooser that follows ``policy`` but, on a share ``share`` of its decisions in a planned
    state, runs the operator of a random G-Nom neighbour of that state instead (held, like any
    decision, until the policy decides again); ``rng`` draws the choices."""

    def __init__(self, policy: Policy, share: float, rng: np.random.Generator):
        self.policy, self.share, self.rng = policy, float(share), rng
        plan = policy.plan
        reserved = {plan.operators.safe.operator, plan.operators.test_move.operator}
        self.candidates = [n for n in plan.operators if n not in reserved]
        self.graph = plan.task.graph
        self.override: str | None = None

    def reset(self) -> None:
        self.policy.reset()
        self.override = None

    def choose(self, obs) -> Choice:
        c = Choice(*self.policy.choose(obs))
        if c.decided:
            self.override = None
            if c.mode == "plan" and self.rng.random() < self.share:
                self.override = self._neighbour_operator(c.acted, c.operator)
        if self.override is not None and c.mode == "plan":
            return c._replace(operator=self.override, mode="explore")
        return c

    def _neighbour_operator(self, state: str, current: str) -> str:
        neighbours = self.graph.neighbours(state) if state in self.policy.plan.task.state_order else ()
        if neighbours:
            op = self.policy.plan.operator(str(self.rng.choice(list(neighbours))))
            if op is not None and op != current:
                return op
        others = [o for o in self.candidates if o != current] or self.candidates
        return str(self.rng.choice(others))


@lru_cache(maxsize=4)
def _identifier_model(path: str):
    return load_trained(path)[0]


@lru_cache(maxsize=4)
def _plan(path: str) -> Plan:
    return Plan.load(path)


@dataclass(frozen=True)
class PlanEpisodes:
    """The episode runner of :func:`contactbench.datasets.generate` for closed-loop data (see
    the module docstring): ``plan`` a plan file, ``explore`` the share of decisions that explore,
    ``model`` a model folder that identifies the states (default: the oracle)."""

    plan: str
    explore: float = DEFAULT_EXPLORE
    model: str | None = None
    share: float = 1.0

    def __post_init__(self):
        if not 0.0 <= self.explore <= 1.0:
            raise ContactBenchError(f"--explore must be a share in [0, 1], got {self.explore}")
        if not 0.0 < self.share <= 1.0:
            raise ContactBenchError(f"--policy-share must be a share in (0, 1], got {self.share}")
        if not Path(self.plan).is_file():
            raise ContactBenchError(f"no plan file at {self.plan}; make one with `contactbench plan`")
        object.__setattr__(self, "plan", str(Path(self.plan).resolve()))
        if self.model is not None:
            object.__setattr__(self, "model", str(Path(self.model).resolve()))
            load_trained(self.model)      # a bad folder fails here, before any episode

    @property
    def task(self) -> Task:
        return _plan(self.plan).task

    @property
    def rate(self) -> float:
        """The plan's control rate [Hz]: the dataset's sample rate."""
        return _plan(self.plan).rate

    def to_dict(self) -> dict:
        """What ``dataset.json`` and the resume key record of the policy (no machine's path:
        the plan by its file's digest, the model by its manifest's)."""
        return {"kind": "plan", "plan_sha256": file_sha256(self.plan), "explore": self.explore,
                "identified_by": ORACLE if self.model is None else file_sha256(Path(self.model) / "manifest.json"),
                "share": self.share}

    def executes(self, episode: int) -> bool:
        """Whether episode ``episode`` is an execution (else a script): see the module docstring."""
        return math.floor((episode + 1) * self.share + 1e-9) > math.floor(episode * self.share + 1e-9)

    def __call__(self, task: Task, episode: int, seed: int, settings: dict) -> tuple[dict, dict]:
        """Episode ``episode`` of ``seed``: its columns (``EPISODE_COLUMNS``) and metadata."""
        plan = _plan(self.plan)
        if task.digest != plan.task.digest:
            raise ContactBenchError(f"the plan is for task {plan.task.name!r}, the dataset for {task.name!r}")
        if not self.executes(episode):
            rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(episode,)))
            return run_episode(task, episode, rng, **settings)
        identify = OracleIdentifier() if self.model is None else StreamIdentifier(_identifier_model(self.model))
        _, chooser_rng = episode_rngs(seed, episode)
        chooser = Exploring(Policy(plan, identify), self.explore, chooser_rng)
        trace = run_control(task, episode, seed, chooser, plan.operators, rate=settings["rate"],
                            conditions=settings["conditions"], deviations=settings["deviations"])
        obs, cmd = trace.observed, np.asarray(trace.command, dtype=float).reshape(-1, 3)
        step = np.arange(trace.periods, dtype=np.int64) * trace.stride
        values = {"episode": np.full(trace.periods, episode, dtype=np.int64), "step": step,
                  "time": np.asarray(trace.time, dtype=float)}
        blocks = {"sensed": [o.sensed for o in obs], "pose": [o.pose for o in obs],
                  "wrench": [o.wrench for o in obs], "wrist": [o.wrist for o in obs]}
        stacked = {k: np.asarray(v, dtype=float).reshape(-1, 6 if k == "sensed" else 3) for k, v in blocks.items()}
        numeric = np.hstack([stacked["sensed"], stacked["pose"], stacked["wrench"], stacked["wrist"]])
        numeric_names = [c for c in EPISODE_COLUMNS[3:] if c not in ("contacts", "state") and not c.startswith("cmd_")]
        for i, name in enumerate(numeric_names):
            values[name] = numeric[:, i]
        values["contacts"] = np.asarray([o.contacts for o in obs], dtype=object)
        values["state"] = np.asarray([o.state for o in obs], dtype=object)
        for i, name in enumerate(("cmd_vx", "cmd_vy", "cmd_w")):
            values[name] = cmd[:, i]
        columns = {c: values[c] for c in EPISODE_COLUMNS}
        meta = {"episode": episode, "deviations": trace.setup.deviations.to_dict(),
                "script": {"kind": trace.kind, "start": trace.setup.script.start.tolist(), "segments": []},
                "outcome": trace.outcome}
        if settings["conditions"]:
            meta.update(trace.setup.meta())
        return columns, meta
