"""The task model: two named polygons, the grasp, friction, uncertainty bounds and workspace.

A task is one TOML file (the paper's ships as package data, ``Task.paper()``); every number
of a task lives in its file and nowhere else. Loading validates the whole file and refuses
a bad one with one :class:`~contactbench.errors.TaskError` that names the field: its keys, types
and ranges by the file's typed model, then the rules a type cannot say (the polygons, the grasp,
the bounds beside the peg, the contacts), both in :mod:`contactbench.taskfile` (``docs/task-keys.md``).

File form (see ``contactbench/tasks/paper.toml``)::

    name, description
    [block]  vertices = [{name, at = [x, y]}, ...]   counter-clockwise, world frame [m]
             edges = {edge = [vertex, vertex], ...}  every side named once
             passive = [feature, ...]                 take part in no basic contact
    [peg]    same, in the peg frame (x_p along the axis, away from the gripper)
    [grasp]  position = [x, y] (P_g in gripper coordinates) [m], angle_deg
    [friction] mu
    [uncertainty] shape, block_position, robot_position, robot_angle_deg,
                  grasp_position, grasp_angle_deg, sensor_force, sensor_torque
    [workspace] x = [lo, hi], y = [lo, hi], phi_deg = [lo, hi]   (sensed gripper pose)
    [insertion] walls = [edge, edge], goal = [contact, ...]       (optional)
    [states]  NAME = [contact, ...]                                (optional names)

Angles are radians everywhere in the API; the file gives them in degrees in keys ending
``_deg``.

**Identity.** A task is its fields, not its file: :meth:`Task.to_json` is the one canonical
serialisation of every field a caller can replace (``dataclasses.replace(task, bounds=...)``,
``mu=``, the polygons, the grasp, the workspace, the named states), :meth:`Task.from_json` its
inverse, and :attr:`Task.digest` its SHA-256. Equality, hashing, the catalogue cache, the
generation workers, a dataset's resume key and saved models all go through them, so a task
with replaced bounds stays itself across processes and files.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import tomllib
from dataclasses import dataclass
from functools import cached_property, lru_cache
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from contactbench.catalogue import Catalogue, StateGraph, catalogue
from contactbench.errors import TaskError
from contactbench.geometry import Geometry, convex_mask, outward_normals
from contactbench.names import resolve, unknown

__all__ = ["Task", "Body", "BasicContact", "Bounds", "Workspace", "builtin_tasks"]

@dataclass(frozen=True, eq=False)
class Body:
    """One rigid polygon with named features.

    ``vertices`` is ``(n, 2)`` [m], counter-clockwise (block: world frame; peg: peg frame);
    side ``i`` runs from vertex ``i`` to vertex ``i+1`` and is named ``edge_names[i]``;
    ``normals[i]`` is its unit outward normal.

    Examples
    --------
    >>> peg = Task.paper().peg
    >>> peg.vertices.shape, peg.vertex_names[peg.vertex_index(peg.vertex_names[1])] == peg.vertex_names[1]
    ((4, 2), True)
    """

    name: str
    vertex_names: tuple[str, ...]
    vertices: NDArray[np.float64]
    edge_names: tuple[str, ...]
    passive: frozenset[str]

    @cached_property
    def convex(self) -> NDArray[np.bool_]:
        """``(n,)`` bool: which vertices are convex."""
        return convex_mask(self.vertices)

    @cached_property
    def normals(self) -> NDArray[np.float64]:
        """``(n, 2)`` unit outward normals of the sides."""
        return outward_normals(self.vertices)

    def vertex_index(self, name: str) -> int:
        """The index of the vertex named ``name`` (a ``ValueError`` if none)."""
        return self.vertex_names.index(name)

    def edge_index(self, name: str) -> int:
        """The index of the side named ``name`` (a ``ValueError`` if none)."""
        return self.edge_names.index(name)

    @property
    def features(self) -> tuple[str, ...]:
        """Every feature name: the vertices', then the sides'."""
        return self.vertex_names + self.edge_names


@dataclass(frozen=True)
class BasicContact:
    """A vertex of one body on an edge of the other, named ``"<vertex>-<edge>"``.

    ``kind`` 1: a convex peg vertex on a block edge; 2: a convex block vertex on a peg edge.
    Indices refer to the vertex's and the edge's own bodies.

    Examples
    --------
    >>> c = Task.paper().contact("pv_1-he_4")
    >>> c.kind, c.vertex, c.edge
    (1, 'pv_1', 'he_4')
    """

    name: str
    kind: int
    vertex: str
    edge: str
    vertex_index: int
    edge_index: int
    passive: bool


@dataclass(frozen=True)
class Bounds:
    """The uncertainty bounds of docs/architecture.md §4 (SI, angles in radians, half-widths).

    Attributes
    ----------
    shape, block_position, robot_position, grasp_position : float, [m]
        The shape error of every vertex, the block's placement, the sensed P_r, P_g.
    robot_angle, grasp_angle : float, [rad]
        The sensed gripper angle's error, the grasp angle's.
    sensor_force : float, [N]
        The F/T sensor's force error on each axis.
    sensor_torque : float, [N·m]
        Its torque error.

    Examples
    --------
    >>> b = Task.paper().bounds
    >>> b.shape, b.sensor_force
    (0.003, 0.1)
    """

    shape: float
    block_position: float
    robot_position: float
    robot_angle: float
    grasp_position: float
    grasp_angle: float
    sensor_force: float
    sensor_torque: float


@dataclass(frozen=True, eq=False)
class Workspace:
    """The box of sensed gripper configurations ``[x, y, phi]`` covered by the task.

    ``low`` and ``high`` are ``(3,)`` [m, m, rad], world frame.

    Examples
    --------
    >>> w = Task.paper().workspace
    >>> w.contains(np.stack([w.low, w.high + 1.0])).tolist()
    [True, False]
    """

    low: NDArray[np.float64]
    high: NDArray[np.float64]

    def contains(self, q: ArrayLike) -> NDArray[np.bool_]:
        """``(...,)`` bool: which poses ``q (..., 3)`` [m, m, rad] lie in the box (closed)."""
        q = np.asarray(q, dtype=float)
        return np.all((q[..., :3] >= self.low) & (q[..., :3] <= self.high), axis=-1)


@dataclass(frozen=True, eq=False)
class Task:
    """An assembly task (docs/architecture.md §3). Build with :meth:`paper`, :meth:`load` or :meth:`from_toml`.

    Two tasks are equal when their :attr:`digest` is: the geometry, μ, the bounds and every
    other field, whatever the file text.

    Examples
    --------
    >>> task = Task.paper()
    >>> task.name, task.state_order[:3]
    ('paper', ('E0', 'E1', 'E2'))
    >>> Task.from_json(task.to_json()) == task
    True
    """

    name: str
    description: str
    block: Body
    peg: Body
    grasp: NDArray[np.float64]
    mu: float
    bounds: Bounds
    workspace: Workspace
    walls: tuple[str, ...]
    goal: frozenset[str]
    state_names: dict[str, frozenset[str]]
    source: str
    text: str

    # ----------------------------------------------------------------- loading
    @classmethod
    def paper(cls) -> "Task":
        """The paper's peg-into-hole task (``contactbench/tasks/paper.toml``)."""
        return cls.builtin("paper")

    @classmethod
    def builtin(cls, name: str) -> "Task":
        """A task shipped with contactbench, by name (see :func:`builtin_tasks`)."""
        return _builtin(name)

    @classmethod
    def from_toml(cls, path: str | Path) -> "Task":
        """Load and validate a task file."""
        path = Path(path)
        try:
            text = path.read_text("utf-8")
        except OSError as exc:
            raise TaskError(str(path), "(file)", f"cannot be read: {exc.strerror or exc}") from None
        return cls.from_text(text, source=str(path))

    @classmethod
    def from_text(cls, text: str, source: str = "<string>") -> "Task":
        """Load and validate a task from the text of a TOML file (parsed once per text: a
        classifier given a task by name or path reloads it on every call)."""
        return _from_text(text, source)

    @classmethod
    def from_dict(cls, data: dict, source: str = "<dict>") -> "Task":
        """Validate a task given as the parsed form of its TOML file (as ``tomllib`` returns it).

        The task's text is the dict's JSON.
        """
        return _parsed(data, source, json.dumps(data, sort_keys=True, default=str))

    @classmethod
    def load(cls, task: "str | Path | Task | None") -> "Task":
        """A task from a path, a built-in name, a Task, ``None`` (the paper's), its
        :meth:`to_json` form, or the text of a task file (a string of several lines)."""
        if task is None:
            return cls.paper()
        if isinstance(task, Task):
            return task
        if isinstance(task, str) and task.lstrip().startswith("{"):
            return cls.from_json(task)
        if isinstance(task, str) and "\n" in task:
            return cls.from_text(task, source="<saved task>")
        p = Path(task)
        if p.suffix == ".toml" or p.exists():
            return cls.from_toml(p)
        return cls.builtin(str(task))

    # ---------------------------------------------------------------- identity
    def to_dict(self) -> dict[str, Any]:
        """Every field of the task as plain JSON values, SI units, angles in radians."""
        def body(b: Body) -> dict:
            return {"name": b.name, "vertex_names": list(b.vertex_names), "vertices": b.vertices.tolist(),
                    "edge_names": list(b.edge_names), "passive": sorted(b.passive)}

        return {"format": TASK_FORMAT, "name": self.name, "description": self.description,
                "block": body(self.block), "peg": body(self.peg), "grasp": self.grasp.tolist(), "mu": self.mu,
                "bounds": dataclasses.asdict(self.bounds),
                "workspace": {"low": self.workspace.low.tolist(), "high": self.workspace.high.tolist()},
                "walls": list(self.walls), "goal": sorted(self.goal),
                "states": {k: sorted(v) for k, v in self.state_names.items()}}

    def to_json(self) -> str:
        """The canonical serialisation (see the module docstring): :meth:`from_json` gives back
        an equal task, bit for bit, in any process."""
        return json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"))

    @classmethod
    def from_json(cls, text: str, source: str | None = None) -> "Task":
        """The task that :meth:`to_json` wrote."""
        return _from_json(text, source)

    @cached_property
    def digest(self) -> str:
        """SHA-256 of :meth:`to_json`: the task's identity (replaced bounds and μ included)."""
        return hashlib.sha256(self.to_json().encode("utf-8")).hexdigest()

    @cached_property
    def sha256(self) -> str:
        """SHA-256 of the task file's text alone (provenance; the identity is :attr:`digest`)."""
        return hashlib.sha256(self.text.encode("utf-8")).hexdigest()

    # ---------------------------------------------------------------- features

    @cached_property
    def all_contacts(self) -> tuple[BasicContact, ...]:
        """Every basic contact of the geometry, passive ones included (type 1, then type 2)."""
        out = []
        for kind, vb, eb in ((1, self.peg, self.block), (2, self.block, self.peg)):
            for vi, vname in enumerate(vb.vertex_names):
                if not vb.convex[vi]:
                    continue
                for ei, ename in enumerate(eb.edge_names):
                    passive = vname in vb.passive or ename in eb.passive
                    out.append(BasicContact(f"{vname}-{ename}", kind, vname, ename, vi, ei, passive))
        return tuple(out)

    @cached_property
    def contacts(self) -> tuple[BasicContact, ...]:
        """The basic contacts that states are made of (no passive feature)."""
        return tuple(c for c in self.all_contacts if not c.passive)

    def contact(self, name: str) -> BasicContact:
        """The basic contact of that name (passive ones included)."""
        for c in self.all_contacts:
            if c.name == name:
                return c
        raise unknown(name, [c.name for c in self.all_contacts], "basic contact")

    def nominal_geometry(self) -> "Geometry":
        """The task's nominal geometry (no deviation)."""
        return Geometry(self.block.vertices.copy(), self.peg.vertices.copy(), self.grasp.copy())

    # ----------------------------------------------------------------- states
    @cached_property
    def catalogue(self) -> Catalogue:
        """The task's contact-state catalogue and G-Nom, computed from its geometry once (in memory
        and on disk: :func:`contactbench.catalogue.catalogue`)."""
        return catalogue(self)

    @property
    def states(self) -> tuple:
        """The contact-state catalogue (G-Nom's nodes), E0 first: a tuple of
        :class:`contactbench.catalogue.State`; see :mod:`contactbench.catalogue`."""
        return self.catalogue.states

    @property
    def graph(self) -> StateGraph:
        """G-Nom: the adjacency of the catalogue's states, computed from the geometry."""
        return self.catalogue.graph

    @property
    def state_order(self) -> tuple[str, ...]:
        """The catalogue's state names, in order (every classifier's ``classes_``)."""
        return tuple(s.name for s in self.states)

    def state(self, name: str) -> Any:
        """The catalogue's state named ``name`` (a :class:`contactbench.catalogue.State`)."""
        for s in self.states:
            if s.name == name:
                return s
        raise unknown(name, self.state_order, "state")

    def __repr__(self) -> str:
        return f"Task({self.name!r}, source={self.source!r})"

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Task):
            return NotImplemented
        return self.digest == other.digest

    def __hash__(self) -> int:
        return hash(self.digest)


TASK_FORMAT = 1   # the version of to_json's form


@lru_cache(maxsize=32)
def _from_json(text: str, source: str | None) -> Task:
    try:
        d = json.loads(text)
        if d.get("format") != TASK_FORMAT:
            raise TaskError(source or "<json>", "format", f"expected {TASK_FORMAT}, got {d.get('format')!r}")

        def body(b: dict) -> Body:
            return Body(b["name"], tuple(b["vertex_names"]), np.array(b["vertices"], dtype=float),
                        tuple(b["edge_names"]), frozenset(b["passive"]))

        w = d["workspace"]
        return Task(d["name"], d["description"], body(d["block"]), body(d["peg"]), np.array(d["grasp"], dtype=float),
                    float(d["mu"]), Bounds(**d["bounds"]), Workspace(np.array(w["low"], float), np.array(w["high"], float)),
                    tuple(d["walls"]), frozenset(d["goal"]), {k: frozenset(v) for k, v in d["states"].items()},
                    source or f"<task {d['name']}>", text)
    except (ValueError, KeyError, TypeError, AttributeError) as exc:
        if isinstance(exc, TaskError):
            raise
        raise TaskError(source or "<json>", "(file)", f"is not a task's JSON form: {exc!r}") from None


@lru_cache(maxsize=None)
def _builtin(name: str) -> "Task":
    name = resolve(name, builtin_tasks(), "task")
    text = resources.files("contactbench").joinpath(f"tasks/{name}.toml").read_text("utf-8")
    return Task.from_text(text, source=f"{name}.toml")


@lru_cache(maxsize=32)
def _from_text(text: str, source: str) -> "Task":
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise TaskError(source, "(file)", f"is not valid TOML: {exc}") from None
    return _parsed(data, source, text)


def builtin_tasks() -> tuple[str, ...]:
    """Names of the task files shipped with contactbench.

    Returns
    -------
    tuple of str
        Each accepted by :meth:`Task.load` / :meth:`Task.builtin`.

    Examples
    --------
    >>> "paper" in builtin_tasks()
    True
    """
    folder = resources.files("contactbench").joinpath("tasks")
    return tuple(sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml")))


def _parsed(data: dict, source: str, text: str) -> Task:
    # imported here, not above: pydantic and the schema's models are a fifth of a short log's
    # start-up, and a served model's task is read from its JSON (Task.from_json), not parsed;
    # the task file's module builds its Task from this one's classes
    from contactbench.taskfile import parse

    return parse(data, source, text)
