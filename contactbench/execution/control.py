"""One episode of closed-loop control in the cell: every control period, sense, choose, act.

:func:`run_control` is the loop of the paper's figure 2 without the choice: it builds the cell
of one episode's deviated geometry, places the peg at the episode's start, and every control
period (``1 / rate`` s, the dataset's sampling period) hands the sample to a **chooser**
(:class:`Chooser`: the planner's exploring policy, or an execution policy over a method's
stream), then runs the operator it names for one period under the damping controller, with the
operator's force limit. The block's force on the peg is averaged over each control period (what
a force/torque sensor filtered at the control rate reads: a 1 ms impact spike of a rigid
contact, tens of newtons at 30 mm/s, is not what a force limit guards against).

An episode ends with
* ``success``: the true state is the goal at ``hold`` s of consecutive control periods (the
  goal's contacts — both tip vertices on the hole's bottom — mean the peg is fully inserted);
* ``force``: a control period's mean contact force exceeded the limit;
* ``timeout``.

**Draws.** Episode ``i`` of seed ``s`` draws from ``SeedSequence(s, spawn_key=(i,))`` in a
fixed order: the deviations (as :func:`~contactbench.datasets.generate.generate` draws them),
the start (the start pose of a dataset script: a tilted approach toward a wall (E1), a
jam-prone tilt (E5), a lateral miss beside the hole (E3), or a nearly upright peg), then one
sensor noise per control period. Every chooser sees the same geometry, start and noise
sequence for the same episode: runs of different methods are paired. A chooser that draws
random numbers gets its own generator (``spawn_key=(i, 1)``).

The peg's **jam** (a wedge, wherever it happens): in contact with two or more basic contacts,
outside the goal, and moved less than ``JAM_MOTION`` over ``hold`` seconds while an operator
pushes; *recovered* when the state then changes.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple, Protocol

import numpy as np

from contactbench.datasets.cell import F_MAX, TIME_STEP
from contactbench.datasets.conditions import Conditions
from contactbench.datasets.episodes import (EpisodeSetup, Observation, inner_box, observe, set_up_episode, track_sensor,
                                            steps_per_sample)
from contactbench.task import Task

from contactbench.execution.operators import OperatorSet

__all__ = ["Choice", "Chooser", "Trace", "run_control", "episode_rngs", "goal_state", "jams", "JAM_MOTION", "OUTCOMES"]

JAM_MOTION = (0.001, np.radians(1.0))    # m, rad: a jam moves less than this over `hold` seconds
OUTCOMES = ("success", "force", "timeout")


class Choice(NamedTuple):
    """A chooser's answer for one control period: the ``operator`` to run, the ``identified``
    state of this sample, the ``mode`` (``plan``, ``safe``, ``test``, ``goal``), whether it was
    ``decided`` anew (not held), the confirmed state it ``acted`` on and the ``rank`` of the
    operator among that state's (its stall count, :mod:`~contactbench.execution.tracker`)."""

    operator: str
    identified: str
    mode: str
    decided: bool
    acted: str
    rank: int = 0


class Chooser(Protocol):
    """What acts in the loop: ``reset()`` at an episode's start, then ``choose(obs)`` every
    control period, returning a :class:`Choice`."""

    def reset(self) -> None: ...

    def choose(self, obs: Observation) -> Choice: ...


@dataclass
class Trace:
    """One episode: a row per control period (``time`` [s] at its start, the true ``state``, the
    ``identified`` state, the ``operator`` run, the chooser's ``mode``, whether it was
    ``decided`` anew, the confirmed state it ``acted`` on and the operator's ``rank`` there, the
    period's mean contact ``force`` [N], the actual ``pose (3,)``, the ``sensed`` sample
    ``(6,)`` the chooser saw (:data:`~contactbench.schema.SENSED`), the number of basic
    ``contacts``, the whole ``observed`` sample (:class:`~contactbench.datasets.episodes.Observation`)
    and the world ``command`` ``(3,)`` the controller ran at the period's first step), its
    ``outcome``, the episode's ``setup`` and the simulation steps per period (``stride``)."""

    episode: int
    kind: str
    time: list[float] = field(default_factory=list)
    state: list[str] = field(default_factory=list)
    identified: list[str] = field(default_factory=list)
    operator: list[str] = field(default_factory=list)
    mode: list[str] = field(default_factory=list)
    force: list[float] = field(default_factory=list)
    pose: list[np.ndarray] = field(default_factory=list)
    sensed: list[np.ndarray] = field(default_factory=list)
    decided: list[bool] = field(default_factory=list)
    acted: list[str] = field(default_factory=list)
    rank: list[int] = field(default_factory=list)
    contacts: list[int] = field(default_factory=list)
    observed: list[Observation] = field(default_factory=list)
    command: list[np.ndarray] = field(default_factory=list)
    outcome: str = "timeout"
    end_time: float = 0.0
    goal_time: float = float("nan")
    setup: EpisodeSetup | None = None
    stride: int = 1

    @property
    def periods(self) -> int:
        return len(self.time)


def episode_rngs(seed: int, episode: int) -> tuple[np.random.Generator, np.random.Generator]:
    """The cell's generator (deviations, start, noise) and a chooser's own, for one episode."""
    return (np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(episode,))),
            np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(episode, 1))))


def goal_state(task: Task) -> str:
    """The name of the task's goal state (its ``[insertion] goal`` contacts)."""
    for s in task.states:
        if s.contacts == task.goal:
            return s.name
    raise ValueError(f"task {task.name!r} names no goal state in its catalogue")


def run_control(task: Task, episode: int, seed: int, chooser: Chooser, operators: OperatorSet, *,
                rate: float = 50.0, conditions: Conditions | dict | None = None, deviations: str = "rigid") -> Trace:
    """Run one episode under ``chooser`` (see the module docstring) and return its trace;
    ``conditions`` and ``deviations`` as :func:`~contactbench.datasets.generate` takes them."""
    # None: this install's defaults; a dict: a record's (one that names no engine was made in PyBullet)
    conditions = (Conditions() if conditions is None else conditions if isinstance(conditions, Conditions)
                  else Conditions.from_dict(conditions))
    rng, _ = episode_rngs(seed, episode)
    setup = set_up_episode(task, rng, deviations=deviations, conditions=conditions)
    script = setup.script
    stride = steps_per_sample(rate)
    period = stride * TIME_STEP
    hold = operators.limits.periods(operators.limits.hold, rate)
    limit = operators.limits.contact_force
    goal = goal_state(task)
    low, high = inner_box(task)
    trace = Trace(episode, script.kind, setup=setup, stride=stride)
    chooser.reset()
    in_goal = 0
    applied: tuple[float, ...] = (0.0, 0.0, 0.0)
    with setup.cell() as cell:
        for k in range(operators.limits.periods(operators.limits.timeout, rate)):
            t = k * period
            obs = observe(cell, setup, conditions, rng, applied, t)
            in_goal = in_goal + 1 if obs.state == goal else 0
            if in_goal == 1:
                trace.goal_time = t
            if in_goal > hold:
                trace.outcome, trace.end_time = "success", t
                return trace
            choice = Choice(*chooser.choose(obs))
            op = operators[choice.operator]
            command = op.world(obs.pose[2]).tolist()
            f_max = (op.force_limit, op.force_limit, float(F_MAX[2]))
            total = 0.0
            for i in range(stride):
                ran, applied = cell.step(command, low, high, f_max)
                track_sensor(cell, setup, conditions, applied)
                total += cell.contact_force()
                if i == 0:
                    trace.command.append(np.asarray(ran, dtype=float))
            peak = total / stride
            trace.time.append(t)
            trace.state.append(obs.state)
            trace.identified.append(choice.identified)
            trace.operator.append(choice.operator)
            trace.mode.append(choice.mode)
            trace.decided.append(bool(choice.decided))
            trace.acted.append(choice.acted)
            trace.rank.append(int(choice.rank))
            trace.force.append(peak)
            trace.pose.append(obs.pose)
            trace.sensed.append(obs.sensed)
            trace.observed.append(obs)
            trace.contacts.append(0 if not obs.contacts else obs.contacts.count(",") + 1)
            if peak > limit:
                trace.outcome, trace.end_time = "force", t + period
                return trace
        trace.end_time = operators.limits.timeout
    return trace


def jams(trace: Trace, goal: str, hold_periods: int) -> tuple[int, int]:
    """``(entered, recovered)``: jams of the trace (see the module docstring)."""
    entered = recovered = 0
    n = trace.periods
    if n <= hold_periods:
        return 0, 0
    pose = np.asarray(trace.pose)
    moved = np.abs(pose[hold_periods:] - pose[:-hold_periods])
    still = (moved[:, :2].max(axis=1) < JAM_MOTION[0]) & (moved[:, 2] < JAM_MOTION[1])
    state = np.asarray(trace.state)[hold_periods:]
    two = (np.asarray(trace.contacts)[hold_periods:] >= 2) & (state != goal)
    jam = still & two
    k = 0
    while k < len(jam):
        if jam[k]:
            entered += 1
            s = state[k]
            j = k
            while j < len(jam) and jam[j]:
                j += 1
            if j < len(jam) and (state[j:] != s).any():
                recovered += 1
            k = j
        else:
            k += 1
    return entered, recovered
