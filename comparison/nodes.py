"""The nodes a plan is keyed on, and when a chooser decides anew.

A **node** is ``"STATE|PREVIOUS|STALLS"``: the (identified or true) state, confirmed when seen
``confirm`` control periods in a row (contacts flicker at a boundary: a state seen for one
period does not change the operator), the different confirmed state before it (``""`` at the
start), and how many times its operator has run ``stall`` seconds without the state changing.
The plan itself holds one operator per state (:meth:`~contactbench.comparison.plan.Plan.operator`
reads the state of a node); the confirmation and the stall count are what keep a plan over
states from cycling at a contact boundary (E3 → E0 → E3 every control period, measured) or
pushing forever in one state.

:class:`Tracker` follows one episode: every sample, the node and whether a decision is due —
at the first sample; then, once the last choice has run its ``hold`` periods (``min_hold`` by
default), when the node changed, when the choice was made to be taken ``again`` (a retreat, a
test movement), or when it has run ``stall`` periods (the node's stall count then rises, up to
``stalls``; past it the node is ``exhausted`` and the chooser retreats).

Examples
--------
>>> t = Tracker(min_hold=1, stall=5, stalls=1, confirm=2)
>>> [t.observe(s)[0] for s in ("E0", "E3", "E0", "E3", "E3")]
['E0||0', 'E0||0', 'E0||0', 'E0||0', 'E3|E0|0']
"""

from __future__ import annotations

__all__ = ["node", "state_of", "Tracker"]


def node(state: str, previous: str, stalls: int = 0) -> str:
    """A plan's node (see the module docstring)."""
    return f"{state}|{previous}|{stalls}"


def state_of(key: str) -> str:
    """The state of a node."""
    return key.split("|", 1)[0]


class Tracker:
    """One episode's nodes and decision times (see the module docstring)."""

    def __init__(self, min_hold: int, stall: int, stalls: int, confirm: int = 1):
        self.min_hold, self.stall, self.stalls = max(1, int(min_hold)), max(1, int(stall)), int(stalls)
        self.confirm = max(1, int(confirm))
        self.reset()

    def reset(self) -> None:
        self.state, self.previous, self.stalled = None, "", 0
        self.pending, self.count = None, 0
        self.key, self.held, self.hold, self.again = None, 0, 0, False

    def _confirm(self, state: str) -> None:
        if self.state is None:
            self.state = state
        elif state == self.state:
            self.pending, self.count = None, 0
        else:
            self.count = self.count + 1 if state == self.pending else 1
            self.pending = state
            if self.count >= self.confirm:
                self.previous, self.state, self.stalled = self.state, state, 0
                self.pending, self.count = None, 0

    @property
    def exhausted(self) -> bool:
        return self.stalled > self.stalls

    def observe(self, state: str) -> tuple[str, bool]:
        """The node of this sample and whether a decision is due; call :meth:`tick` after.
        :attr:`state` is then the confirmed state."""
        self._confirm(state)
        if self.key is None:
            return self.current(), True
        if self.held < self.hold:
            return self.current(), False
        key = self.current()
        if self.again or key != self.key:
            return key, True
        if self.held >= self.stall:
            self.stalled += 1
            return self.current(), True
        return key, False

    def current(self) -> str:
        return node(self.state, self.previous, min(self.stalled, self.stalls))

    def decide(self, key: str, hold: int | None = None, again: bool = False) -> None:
        self.key, self.held, self.hold, self.again = key, 0, max(1, int(hold or self.min_hold)), again

    def tick(self) -> None:
        self.held += 1
