"""When an execution chooser decides anew: the confirmed state, stalls and retreats of one episode.

A plan holds, per state, a ranked list of operators (:mod:`~contactbench.execution.plan`): the
first runs when the state is confirmed, the next when it **stalls**. :class:`Tracker` follows
one episode, sample by sample (the identified or true state, and the sensed pose):

* **confirmation**: a new state is acted on once seen ``confirm`` control periods in a row
  (contacts flicker at a boundary: without it a plan cycled E3 → E0 → E3 every period, measured);
* **decisions**: at the first sample; then, once the last choice has run its ``hold`` periods
  (``min_hold`` by default), when the confirmed state changed, when the choice was made to be
  taken ``again`` (a retreat, a test movement), or at a stall;
* **stall**: the state unchanged *and* the peg moved less than ``motion`` (m, rad: the sensed
  pose, so any method can tell) over ``stall`` periods — pushing into a jam, or against a
  surface that does not give. A peg still moving (falling through free space toward the hole,
  sliding along a wall) has not stalled, however long it stays in one state. The stall count of
  the state rises, up to ``stalls``; past it the state is ``exhausted`` and the chooser
  retreats; a finished retreat (:meth:`Tracker.retreated`) clears the count: retract, then retry.

Examples
--------
>>> t = Tracker(min_hold=1, stall=5, stalls=1, confirm=2, motion=(0.001, 0.01))
>>> still = (0.0, 0.05, -1.57)
>>> due = []
>>> for s in ("E0", "E3", "E0", "E3", "E3"):
...     state, now = t.observe(s, still)
...     if now:
...         t.decide(still)
...     t.tick()
...     due.append(now)
>>> due        # at the start, and once E3 is seen twice in a row
[True, False, False, False, True]
>>> t.state, t.stalled
('E3', 0)
"""

from __future__ import annotations

import numpy as np

__all__ = ["Tracker"]


class Tracker:
    """One episode's confirmed state, stall count and decision times (see the module docstring)."""

    def __init__(self, min_hold: int, stall: int, stalls: int, confirm: int = 1, *, motion: tuple[float, float]):
        """Periods ``min_hold``, ``stall``, ``confirm``; ``motion`` (m, rad): what a stalled peg
        moves less than (the operator file's ``stall_motion`` and ``stall_turn``)."""
        self.min_hold, self.stall, self.stalls = max(1, int(min_hold)), max(1, int(stall)), int(stalls)
        self.confirm = max(1, int(confirm))
        self.motion = (float(motion[0]), float(motion[1]))
        self.reset()

    def reset(self) -> None:
        self.state, self.stalled = None, 0
        self.pending, self.count = None, 0
        self.decided_for, self.held, self.hold, self.again = None, 0, 0, False
        self.anchor = None

    def _confirm(self, state: str) -> None:
        if self.state is None:
            self.state = state
        elif state == self.state:
            self.pending, self.count = None, 0
        else:
            self.count = self.count + 1 if state == self.pending else 1
            self.pending = state
            if self.count >= self.confirm:
                self.state, self.stalled = state, 0
                self.pending, self.count = None, 0

    @property
    def exhausted(self) -> bool:
        """The state's operators have stalled more than ``stalls`` times: retreat."""
        return self.stalled > self.stalls

    @property
    def rank(self) -> int:
        """Which of the state's ranked operators is due (the stall count, at most ``stalls``)."""
        return min(self.stalled, self.stalls)

    def _moved(self, pose: np.ndarray) -> bool:
        d = np.abs(pose - self.anchor)
        return bool(max(d[0], d[1]) >= self.motion[0] or d[2] >= self.motion[1])

    def observe(self, state: str, pose) -> tuple[str, bool]:
        """The confirmed state after this sample (``pose (3,)`` [m, m, rad], sensed) and whether
        a decision is due; call :meth:`decide` (if due) and :meth:`tick` after."""
        pose = np.asarray(pose, dtype=float)[:3]
        self._confirm(state)
        if self.decided_for is None:
            return self.state, True
        if self.held < self.hold:
            return self.state, False
        if self.again or self.state != self.decided_for:
            return self.state, True
        if self.held >= self.stall:
            if self._moved(pose):       # still making way: a new window, the same operator
                self.anchor, self.held = pose, 0
                return self.state, False
            self.stalled += 1
            return self.state, True
        return self.state, False

    def decide(self, pose, hold: int | None = None, again: bool = False) -> None:
        """A choice was made for the confirmed state at ``pose``; it runs at least ``hold``
        periods, and with ``again`` a decision is due once they are over."""
        self.decided_for, self.held, self.hold, self.again = self.state, 0, max(1, int(hold or self.min_hold)), again
        self.anchor = np.asarray(pose, dtype=float)[:3]

    def retreated(self) -> None:
        """A retreat is over: the state's operators may be tried again."""
        self.stalled = 0

    def tick(self) -> None:
        self.held += 1
