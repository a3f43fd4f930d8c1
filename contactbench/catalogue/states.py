"""The catalogue's records: states, their witnesses, and G-Nom (the states' adjacency)."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from contactbench.geometry import Geometry

__all__ = ["Witness", "State", "StateGraph", "Catalogue", "state_key"]


class TaskModel(Protocol):
    """What the catalogue reads of a task: its parts, contacts, bounds, workspace and named states
    (:class:`contactbench.Task` is one; the catalogue stands below the task model and imports none
    of it, so that ``Task.states`` calls the catalogue directly)."""

    source: str
    block: Any
    peg: Any
    grasp: NDArray[np.float64]
    bounds: Any
    workspace: Any
    goal: frozenset[str]
    state_names: dict[str, frozenset[str]]

    @property
    def all_contacts(self) -> tuple: ...

    def nominal_geometry(self) -> Geometry: ...

    def to_dict(self) -> dict[str, Any]: ...


@dataclass(frozen=True, eq=False)
class Witness:
    """A geometry and a gripper pose ``(x, y, phi)`` [m, m, rad] (world) where a state holds.

    Examples
    --------
    >>> from contactbench import Task
    >>> w = Task.paper().state("E1").witness
    >>> w.pose.shape, w.geometry.block.shape[1]
    ((3,), 2)
    """

    geometry: Geometry
    pose: NDArray[np.float64]


@dataclass(frozen=True)
class State:
    """A contact state: its name, its basic contacts and a witness (``None`` for none).

    Examples
    --------
    >>> s = State("E5", frozenset({"pv_1-he_4", "bv_2-pe_1"}))
    >>> s.key
    'bv_2-pe_1+pv_1-he_4'
    """

    name: str
    contacts: frozenset[str]
    witness: Witness | None = field(default=None, compare=False, repr=False)

    @property
    def key(self) -> str:
        """The generated name: sorted contact names joined with ``+`` (``""`` for E0)."""
        return state_key(self.contacts)


def state_key(contacts: Iterable[str]) -> str:
    """Stable name of a contact set.

    Parameters
    ----------
    contacts : iterable of str
        Basic-contact names.

    Returns
    -------
    str
        The sorted names joined with ``+`` (``""`` for free space).

    Examples
    --------
    >>> state_key(["pv_1-he_4", "bv_2-pe_1"])
    'bv_2-pe_1+pv_1-he_4'
    """
    return "+".join(sorted(contacts))


@dataclass(frozen=True)
class StateGraph:
    """G-Nom: undirected adjacency between the catalogue's states.

    Examples
    --------
    >>> g = StateGraph(("E0", "E1", "E5"), frozenset({frozenset(("E0", "E1")), frozenset(("E1", "E5"))}))
    >>> g.neighbours("E1"), g.adjacent("E0", "E5")
    (('E0', 'E5'), False)
    """

    states: tuple[str, ...]
    edges: frozenset[frozenset[str]]

    def adjacent(self, a: str, b: str) -> bool:
        """Whether states ``a`` and ``b`` (names) are joined by an arc of G-Nom."""
        return frozenset((a, b)) in self.edges

    def neighbours(self, name: str) -> tuple[str, ...]:
        """The states adjacent to ``name``, in catalogue order."""
        return tuple(s for s in self.states if s != name and self.adjacent(name, s))

    def matrix(self) -> NDArray[np.bool_]:
        """``(S, S)`` bool adjacency in catalogue order (diagonal False)."""
        index = {s: i for i, s in enumerate(self.states)}
        m = np.zeros((len(self.states),) * 2, dtype=bool)
        for e in self.edges:
            a, b = sorted(e, key=index.__getitem__)
            m[index[a], index[b]] = m[index[b], index[a]] = True
        return m


@dataclass(frozen=True)
class Catalogue:
    """A task's states (E0 first) and G-Nom over them.

    Examples
    --------
    >>> from contactbench import Task
    >>> from contactbench.catalogue import catalogue
    >>> cat = catalogue(Task.paper())
    >>> cat.states[0].name, len(cat.states), cat.graph.adjacent("E0", "E1")
    ('E0', 45, True)
    """

    states: tuple[State, ...]
    graph: StateGraph
