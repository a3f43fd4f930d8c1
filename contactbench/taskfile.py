"""A task file's keys as typed records (pydantic): every key's type, range and one-line
description, checked before the task is built, and the reference of keys generated from them.

:class:`TaskFile` is the file's top level, with its tables (:class:`BodyKeys` for ``[block]`` and
``[peg]``, :class:`GraspKeys`, :class:`FrictionKeys`, :class:`UncertaintyKeys`,
:class:`WorkspaceKeys`, :class:`InsertionKeys`). :func:`read_keys` validates the parsed TOML
against them and turns the first problem into one :class:`~contactbench.errors.TaskError` naming
the file, the key (a dotted path, ``block.vertices[2].at``), the rule and the value. What a
type cannot say — a polygon that is simple and counter-clockwise, the grasp inside the peg, a
position bound below half the peg's shortest edge, contacts that exist — is checked next, with
the same message shape, as :func:`parse` builds the :class:`~contactbench.task.Task`. :func:`reference` is the Markdown of
``docs/task-keys.md`` (``contactbench task keys`` prints it; a test keeps the file equal to it).
"""

from __future__ import annotations

import json
import math
import re
from typing import Annotated, Any

import numpy as np
import shapely
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field, StrictFloat, StrictInt, StrictStr, ValidationError

from contactbench.errors import TaskError
from contactbench.geometry import signed_area
from contactbench.names import suggestion
from contactbench.task import Body, Bounds, Task, Workspace

__all__ = ["TaskFile", "read_keys", "parse", "reference", "MAX_MU", "MAX_ANGLE_DEG", "MAX_SENSOR", "POSITION_BOUNDS"]

MAX_MU = 10.0             # friction.mu at most (a cone of 84°)
MAX_ANGLE_DEG = 90.0      # an angular error bound at most [°]
POSITION_BOUNDS = ("shape", "block_position", "robot_position", "grasp_position")   # [m], below half the peg's shortest edge
MAX_SENSOR = {"sensor_force": 1000.0, "sensor_torque": 100.0}                      # the sensor box at most [N], [N·m]

_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")   # a feature's or a state's name
_FORBID = ConfigDict(extra="forbid", allow_inf_nan=False)
# a number as TOML writes one: an integer or a float, never a bool or a string, finite
Number = Annotated[StrictFloat | StrictInt, Field(allow_inf_nan=False)]
Pair = Annotated[list[Number], Field(min_length=2, max_length=2)]


def _number(low: float | None = None, high: float | None = None, description: str = "", why: str = ""):
    """A finite number in ``[low, high]``; ``why`` says what the upper bound stands for."""
    return Field(ge=low, le=high, description=description, json_schema_extra={"why": why} if why else None)


class VertexKeys(BaseModel):
    """One vertex of a part: its name and its coordinates."""

    model_config = _FORBID
    name: StrictStr = Field(description="the vertex's name (letters, digits, '_'), unique in the task")
    at: Pair = Field(description="its coordinates [m]: world (block) or peg frame (peg)")


class BodyKeys(BaseModel):
    """``[block]``, ``[peg]``: a rigid polygon with named features."""

    model_config = _FORBID
    vertices: Annotated[list[VertexKeys], Field(min_length=3)] = Field(
        description="the polygon's vertices, counter-clockwise (interior on the left)")
    edges: dict[str, list[StrictStr]] = Field(description="each side named once, by its two end vertices (unordered)")
    passive: list[StrictStr] = Field([], description="features that take part in no basic contact")


class GraspKeys(BaseModel):
    """``[grasp]``: the peg frame in the gripper frame."""

    model_config = _FORBID
    position: Pair = Field(description="P_g, the peg frame's origin, in gripper coordinates [m]")
    angle_deg: Number = _number(-360.0, 360.0, "the peg frame's orientation in the gripper [°]")


class FrictionKeys(BaseModel):
    """``[friction]``: Coulomb friction between the parts."""

    model_config = _FORBID
    mu: Number = _number(0.0, MAX_MU, "the friction coefficient", " (a friction cone wider than 84°)")


class UncertaintyKeys(BaseModel):
    """``[uncertainty]``: the paper's §5 bounds (each position bound also below half the peg's
    shortest edge: the task model's check)."""

    model_config = _FORBID
    shape: Number = _number(0.0, None, "a) every vertex of both parts within a disk of this radius [m]")
    block_position: Number = _number(0.0, None, "b) every block vertex within a disk of this radius [m]")
    robot_position: Number = _number(0.0, None, "c) P_r within a disk of this radius [m]")
    robot_angle_deg: Number = _number(0.0, MAX_ANGLE_DEG, "c) the gripper's orientation within ± this [°]", " degrees")
    grasp_position: Number = _number(0.0, None, "d) P_g within a disk of this radius [m]")
    grasp_angle_deg: Number = _number(0.0, MAX_ANGLE_DEG, "d) the peg's orientation in the gripper within ± this [°]",
                                      " degrees")
    sensor_force: Number = _number(0.0, MAX_SENSOR["sensor_force"], "each force component within ± this [N]",
                                   " (more than a 6-axis sensor's whole range)")
    sensor_torque: Number = _number(0.0, MAX_SENSOR["sensor_torque"], "the torque within ± this [N·m]",
                                    " (more than a 6-axis sensor's whole range)")


class WorkspaceKeys(BaseModel):
    """``[workspace]``: the box of sensed gripper configurations the model covers (each ``[low,
    high]`` with low < high)."""

    model_config = _FORBID
    x: Pair = Field(description="x of P_r [m]")
    y: Pair = Field(description="y of P_r [m]")
    phi_deg: Pair = Field(description="the gripper's angle [°]")


class InsertionKeys(BaseModel):
    """``[insertion]``: the hole and the goal of an insertion (optional)."""

    model_config = _FORBID
    walls: list[StrictStr] = Field(description="the two edges of the block the hole lies between")
    goal: list[StrictStr] = Field(description="the basic contacts of the inserted state")


class TaskFile(BaseModel):
    """A task file's top level (see :mod:`contactbench.task`).

    Examples
    --------
    >>> import tomllib
    >>> from importlib import resources
    >>> text = resources.files("contactbench").joinpath("tasks/paper.toml").read_text("utf-8")
    >>> TaskFile.model_validate(tomllib.loads(text)).uncertainty.robot_angle_deg
    2.0
    """

    model_config = _FORBID
    name: StrictStr = Field(description="the task's name")
    description: StrictStr = Field("", description="a sentence on what it is")
    block: BodyKeys = Field(description="the static block, world frame ([block])")
    peg: BodyKeys = Field(description="the moving peg, peg frame: x_p along its axis, away from the gripper ([peg])")
    grasp: GraspKeys = Field(description="the grasp ([grasp])")
    friction: FrictionKeys = Field(description="friction ([friction])")
    uncertainty: UncertaintyKeys = Field(description="the uncertainty bounds ([uncertainty])")
    workspace: WorkspaceKeys = Field(description="the sensed configurations covered ([workspace])")
    insertion: InsertionKeys | None = Field(None, description="the hole and its goal ([insertion])")
    states: dict[str, list[StrictStr]] | None = Field(None, description="names of states: NAME = [contact, ...] ([states])")


_TABLES = {"block": BodyKeys, "peg": BodyKeys, "grasp": GraspKeys, "friction": FrictionKeys,
           "uncertainty": UncertaintyKeys, "workspace": WorkspaceKeys, "insertion": InsertionKeys}


def _path(loc: tuple) -> str:
    out = ""
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


def _model_at(loc: tuple) -> type[BaseModel]:
    """The record a key path ``loc`` (its last part the key) stands in."""
    if len(loc) == 1:
        return TaskFile
    if len(loc) >= 3 and loc[1] == "vertices":
        return VertexKeys
    return _TABLES.get(loc[0], TaskFile)


def _field_of(loc: tuple):
    """The pydantic field a key path ends at (None past a list's or a table's own items)."""
    model = _model_at(loc)
    key = next((p for p in reversed(loc) if isinstance(p, str)), None)
    return model.model_fields.get(key) if key is not None else None


def _is_pair(f) -> bool:
    """Whether a field is a :data:`Pair` (a list of exactly two numbers)."""
    return {(type(m).__name__, getattr(m, "min_length", getattr(m, "max_length", None))) for m in f.metadata} >= \
        {("MinLen", 2), ("MaxLen", 2)}


def _loc(error: dict) -> tuple:
    """An error's key path, without pydantic's names of the union's branches (``int``, ``float``)."""
    return tuple(p for p in error["loc"] if not (isinstance(p, str) and ("[" in p or p in ("int", "float"))))


def _reason(error: dict) -> str:
    """One pydantic error as the task file's rules say it."""
    kind, value, ctx = error["type"], error.get("input"), error.get("ctx") or {}
    shown = f"{type(value).__name__} {value!r}"
    loc = _loc(error)
    if kind == "extra_forbidden":
        known = sorted(_model_at(loc).model_fields)
        return f"unknown key; expected one of {known}{suggestion(str(loc[-1]), known)}"
    if kind == "missing":
        return "is missing"
    if kind in ("greater_than_equal", "less_than_equal"):
        f = _field_of(loc)
        why = ((f.json_schema_extra or {}).get("why", "") if f is not None else "") if kind == "less_than_equal" else ""
        sign, bound = (">=", ctx["ge"]) if kind == "greater_than_equal" else ("<=", ctx["le"])
        return f"must be {sign} {bound:g}{why}, got {value!r}"
    if kind == "finite_number":
        return f"expected a finite number, got {value!r}"
    if kind in ("float_type", "int_type", "int_from_float", "float_parsing", "int_parsing"):
        return f"expected a number, got {shown}"
    if kind == "string_type":
        return f"expected a string, got {shown}"
    if kind in ("model_type", "dict_type", "model_attributes_type"):
        return f"expected a table, got {shown}"
    f = _field_of(loc)
    if kind in ("list_type", "too_short", "too_long") and f is not None and _is_pair(f) and isinstance(loc[-1], str):
        return f"expected a list of two numbers, got {value!r}"
    if kind == "too_short" and loc[-1] == "vertices":
        return f"expected a list of at least 3 vertices, got {value!r}"
    if kind == "list_type" and loc[-1] == "vertices":
        return f"expected a list of at least 3 vertices, got {value!r}"
    if kind == "list_type":
        return f"expected a list of strings, got {shown}"
    return f"{error['msg'][0].lower()}{error['msg'][1:]}, got {value!r}"


def read_keys(data: Any, source: str) -> TaskFile:
    """``data`` (a task file's parsed TOML) as :class:`TaskFile`; the first problem raises
    :class:`~contactbench.errors.TaskError` naming ``source``, the key and the rule.

    Parameters
    ----------
    data : dict
        The parsed file.
    source : str
        Where it came from (a path), for the message.

    Returns
    -------
    TaskFile

    Examples
    --------
    >>> read_keys({"name": "x"}, "my.toml")
    Traceback (most recent call last):
    ...
    contactbench.errors.TaskError: task my.toml: block: is missing
    """
    if not isinstance(data, dict):
        raise TaskError(source, "(top level)", f"expected a table, got {type(data).__name__} {data!r}")
    try:
        return TaskFile.model_validate(data)
    except ValidationError as exc:
        error = exc.errors()[0]
        raise TaskError(source, _path(_loc(error)) or "(top level)", _reason(error)) from None


def _kind(model: type[BaseModel], f) -> str:
    """A key's type as a TOML user reads it."""
    text = repr(f.annotation)
    if _is_pair(f):
        return "[low, high]" if model is WorkspaceKeys else "[x, y]"
    if "VertexKeys" in text:
        return "list of vertices (below)"
    if "Keys" in text:
        return "table (below)"
    if text.startswith("dict"):
        return "table of lists of strings"
    if text.startswith("list"):
        return "list of strings"
    return "number" if "float" in text.lower() or "int" in text.lower() else "string"


def _rows(model: type[BaseModel]) -> list[str]:
    rows = ["| key | type | default | description |", "|---|---|---|---|"]
    for name, f in model.model_fields.items():
        low = next((m.ge for m in f.metadata if getattr(m, "ge", None) is not None), None)
        high = next((m.le for m in f.metadata if getattr(m, "le", None) is not None), None)
        kind = _kind(model, f)
        if low is not None or high is not None:
            kind += f" in [{low:g}, {high:g}]" if high is not None else f" >= {low:g}"
        shown = "required" if f.is_required() else ("unset" if f.default is None else f"`{json.dumps(f.default)}`")
        rows.append(f"| `{name}` | {kind} | {shown} | {f.description or ''} |")
    return rows


def reference() -> str:
    """The Markdown reference of every key of a task file (``docs/task-keys.md``).

    Returns
    -------
    str
    """
    lines = ["# The task file's keys", "",
             "Generated from the typed model (`contactbench/taskfile.py`) by `contactbench task keys`; a test keeps "
             "this file equal to it. A task is a TOML file (`contactbench/tasks/paper.toml` is the paper's); an "
             "unknown, missing, ill-typed or out-of-range key is one error naming the file, the key, the rule and the "
             "value. The rules a type cannot say (simple counter-clockwise polygons, the grasp inside the peg, position "
             "bounds below half the peg's shortest edge, contacts that exist and are not passive) are checked after, "
             "with the same message.", "", "## The top level", "", *_rows(TaskFile)]
    for title, model in (("`[block]`, `[peg]`", BodyKeys), ("a vertex (`vertices = [{name, at}, ...]`)", VertexKeys),
                         ("`[grasp]`", GraspKeys), ("`[friction]`", FrictionKeys), ("`[uncertainty]`", UncertaintyKeys),
                         ("`[workspace]`", WorkspaceKeys), ("`[insertion]`", InsertionKeys)):
        lines += ["", f"## {title}", "", " ".join((model.__doc__ or "").split()).replace("``", "`"), "", *_rows(model)]
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------------- the rules a type cannot say
class _Reader:
    """The one error shape of a task file's rules: ``task SRC: FIELD: REASON``."""

    def __init__(self, source: str):
        self.source = source

    def fail(self, field: str, reason: str) -> TaskError:
        return TaskError(self.source, field, reason)


def _body(r: _Reader, data: dict, field: str, taken: set[str]) -> Body:
    """A part of a validated file (:class:`~contactbench.taskfile.BodyKeys`): its names unique and
    usable, its polygon simple and counter-clockwise, every side named once by two consecutive
    vertices, its passive features its own."""
    names, coords = [], []
    for i, v in enumerate(data["vertices"]):
        names.append(_feature_name(r, v["name"], f"{field}.vertices[{i}].name", taken))
        coords.append(tuple(float(c) for c in v["at"]))
    xy = np.array(coords, dtype=float)
    _check_polygon(r, xy, f"{field}.vertices")
    n = len(names)
    sides = {frozenset((names[i], names[(i + 1) % n])): i for i in range(n)}
    edge_names: list[str | None] = [None] * n
    for ename, ends in data["edges"].items():
        efield = f"{field}.edges.{ename}"
        ename = _feature_name(r, ename, efield, taken)
        key = frozenset(ends)
        if len(ends) != 2 or key not in sides:
            raise r.fail(efield, f"expected two consecutive vertices of {field}, got {ends!r}")
        if edge_names[sides[key]] is not None:
            raise r.fail(efield, f"names the same side as {edge_names[sides[key]]!r}")
        edge_names[sides[key]] = ename
    for i, e in enumerate(edge_names):
        if e is None:
            raise r.fail(f"{field}.edges",
                         f"the side {names[i]}–{names[(i + 1) % n]} has no name")
    passive = list(data.get("passive", []))
    for i, p in enumerate(passive):
        if p not in names and p not in edge_names:
            raise r.fail(f"{field}.passive[{i}]", f"{p!r} is not a feature of {field}")
    return Body(field, tuple(names), xy, tuple(edge_names), frozenset(passive))  # type: ignore[arg-type]


def _feature_name(r: _Reader, name: str, field: str, taken: set[str]) -> str:
    if not _NAME.match(name):
        raise r.fail(field, f"{name!r} is not a valid feature name (letters, digits, '_'; "
                            "no '-', '+' or ',', which separate contact and state names)")
    if name in taken:
        raise r.fail(field, f"the name {name!r} is used twice")
    taken.add(name)
    return name


def _check_polygon(r: _Reader, xy: NDArray[np.float64], field: str) -> None:
    ring = shapely.LinearRing(xy)
    if len(np.unique(xy, axis=0)) != len(xy):
        raise r.fail(field, "two vertices coincide")
    if not ring.is_simple:
        raise r.fail(field, "the polygon intersects itself")
    if signed_area(xy) <= 0:
        raise r.fail(field, "the vertices are clockwise; list them counter-clockwise "
                            "(interior on the left)")


def parse(data: dict, source: str, text: str) -> Task:
    """The task of a parsed file: its keys typed and in range (:func:`read_keys`), then the rules a
    type cannot say, each refused with the field it is about.

    Parameters
    ----------
    data : dict
        The file as ``tomllib`` parses it.
    source : str
        Its name in messages.
    text : str
        Its text, kept by the task.

    Returns
    -------
    Task
    """
    read_keys(data, source)          # every key known, typed and in range: what follows may index it
    r = _Reader(source)
    name, description = data["name"], data.get("description", "")
    taken: set[str] = set()
    block = _body(r, data["block"], "block", taken)
    peg = _body(r, data["peg"], "peg", taken)

    g = data["grasp"]
    gx, gy = (float(v) for v in g["position"])
    grasp = np.array([gx, gy, math.radians(float(g["angle_deg"]))])
    # P_r (the fingers' end) must hold the peg: it lies inside the peg, in peg coordinates.
    c, s = math.cos(grasp[2]), math.sin(grasp[2])
    pr = np.array([-(c * gx + s * gy), s * gx - c * gy])
    if not shapely.Polygon(peg.vertices).buffer(1e-12).contains(shapely.Point(pr)):
        raise r.fail("grasp.position", f"the gripper point P_r lies outside the peg (at {pr.round(4).tolist()} "
                                       "in peg coordinates); the grasp must hold the peg")

    mu = float(data["friction"]["mu"])
    u = {k: float(v) for k, v in data["uncertainty"].items()}
    # an error bound is small beside the parts (a placement error as large as the peg leaves no
    # contact state to tell apart); the angles' and the sensor's limits are the schema's
    edges = np.linalg.norm(np.diff(np.vstack([peg.vertices, peg.vertices[:1]]), axis=0), axis=1)
    for k in POSITION_BOUNDS:
        if u[k] > float(edges.min()) / 2:
            raise r.fail(f"uncertainty.{k}", f"must be <= {float(edges.min()) / 2:g} m, half the peg's shortest "
                                             f"edge, got {data['uncertainty'][k]!r}")
    bounds = Bounds(
        shape=u["shape"], block_position=u["block_position"],
        robot_position=u["robot_position"], robot_angle=math.radians(u["robot_angle_deg"]),
        grasp_position=u["grasp_position"], grasp_angle=math.radians(u["grasp_angle_deg"]),
        sensor_force=u["sensor_force"], sensor_torque=u["sensor_torque"],
    )
    w = data["workspace"]
    for key in ("x", "y", "phi_deg"):
        lo, hi = w[key]
        if not lo < hi:
            raise r.fail(f"workspace.{key}", f"expected [low, high] with low < high, got {w[key]!r}")
    xs, ys, ph = ([float(v) for v in w[key]] for key in ("x", "y", "phi_deg"))
    workspace = Workspace(np.array([xs[0], ys[0], math.radians(ph[0])]),
                          np.array([xs[1], ys[1], math.radians(ph[1])]))

    task = Task(name, description, block, peg, grasp, mu, bounds, workspace, (), frozenset(), {},
                source, text)
    known = {c.name: c for c in task.all_contacts}

    def contact_list(names: list[str], field: str) -> frozenset[str]:
        for i, cname in enumerate(names):
            if cname not in known:
                raise r.fail(f"{field}[{i}]", f"{cname!r} is not a basic contact of this task"
                                              f"{suggestion(cname, known)}")
            if known[cname].passive:
                raise r.fail(f"{field}[{i}]", f"{cname!r} touches a passive feature")
        if len(set(names)) != len(names):
            raise r.fail(field, "a contact is listed twice")
        return frozenset(names)

    walls: tuple[str, ...] = ()
    goal: frozenset[str] = frozenset()
    if "insertion" in data:
        ins = data["insertion"]
        walls = tuple(ins["walls"])
        if len(walls) != 2 or any(wn not in block.edge_names for wn in walls):
            raise r.fail("insertion.walls", f"expected two edges of the block, got {walls!r}")
        goal = contact_list(ins["goal"], "insertion.goal")
        if not goal:
            raise r.fail("insertion.goal", "expected the goal's contacts, got none")
        a, b = (shapely.LineString(block.vertices[[block.edge_index(wn), (block.edge_index(wn) + 1)
                                                   % len(block.vertex_names)]]) for wn in walls)
        hole = float(a.distance(b))
        peg_width = float(np.ptp(peg.vertices[:, 1]))
        if peg_width >= hole:
            raise r.fail("insertion.walls", f"the peg ({peg_width * 1e3:.1f} mm wide) is not narrower "
                                            f"than the hole between {walls[0]} and {walls[1]} "
                                            f"({hole * 1e3:.1f} mm)")
    names: dict[str, frozenset[str]] = {}
    if "states" in data:
        st = data["states"]
        seen: dict[frozenset[str], str] = {}
        for sname, contacts in st.items():
            field = f"states.{sname}"
            if not _NAME.match(sname) or sname == "E0":
                raise r.fail(field, f"{sname!r} is not a usable state name (letters, digits, '_'; "
                                    "'E0' is free space)")
            cs = contact_list(contacts, field)
            if not cs:
                raise r.fail(field, "lists no contact (free space is E0)")
            if cs in seen:
                raise r.fail(field, f"names the same contacts as {seen[cs]!r}")
            seen[cs] = sname
            names[sname] = cs
    object.__setattr__(task, "walls", walls)
    object.__setattr__(task, "goal", goal)
    object.__setattr__(task, "state_names", names)
    return task
