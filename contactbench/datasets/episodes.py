"""Contact episodes: a script of the paper's operators run in the cell, sampled and labelled.

An episode is drawn from its own random generator (seeded per episode, see
:mod:`contactbench.datasets.generate`), always in the same order: the deviations
(:func:`~contactbench.datasets.deviations.draw_deviations`), then the script, then the sensor
noise of each sample. A **script** is a start pose above the block and a few *segments*,
each a commanded generalized velocity ``(vx, vy, ω)`` in C held for a duration, executed by
the cell's damping controller (the paper's operators: approach, push down, slide, rotate,
push sideways). Scripts come in four kinds, drawn with ``KIND_WEIGHTS``:

* ``tilted``: a tilted peg brought down over the hole toward one wall, pushed, slid against
  the wall and straightened (E1, E2, E5, E6, the goal);
* ``jam``: a peg tilted 20°–36° pushed into the hole toward one wall while the turn holds
  its tilt (E4, E1, the two-point jam E5), then straightened;
* ``miss``: the peg lands on a top surface beside the hole and is slid into it (E3, E4, E5);
* ``straight``: a nearly upright peg pushed to the bottom, then sideways and turned.

Motions stay inside the workspace less the robot's error: a commanded component that would
carry the actual pose within ``WORKSPACE_MARGIN`` of a face of the box is dropped.
Every ``stride`` steps a sample is stored: the sensed pose (actual + the robot's error), the
sensed wrench (the quasi-static contact wrench on the peg in the actual gripper frame about
P_r, plus uniform sensor noise; under other conditions, the reading of
:class:`~contactbench.datasets.sensor.Sensor`), the noise-free contact wrench, the wrist wrench (the controller's
generalized force, negated and expressed in the gripper frame: what a wrist sensor reads,
with the controller's and inertial effects), the geometric label and the command.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from contactbench.geometry import Geometry
from contactbench.geometry import gripper_pose, peg_vertices_world
from contactbench.task import Task

from contactbench.datasets.cell import TIME_STEP, Cell, wrist_wrench
from contactbench.datasets.engines import DEFAULT_ENGINE, open_cell
from contactbench.datasets.conditions import Conditions
from contactbench.datasets.deviations import Deviations, draw_deviations
from contactbench.datasets.labels import Labeller, contact_wrench
from contactbench.datasets.payload import Payload, draw_payload, nominal_payload
from contactbench.datasets.sensor import Sensor
from contactbench.datasets.store import COLUMNS

__all__ = ["Segment", "Script", "EpisodeSetup", "set_up_episode", "draw_script", "run_episode", "steps_per_sample", "observe", "Observation", "draw_bias", "draw_drift", "noise_box",
           "physical_wrench", "track_sensor",
           "inner_box", "EPISODE_COLUMNS", "KIND_WEIGHTS", "WORKSPACE_MARGIN"]

KIND_WEIGHTS = {"tilted": 0.35, "jam": 0.2, "miss": 0.3, "straight": 0.15}
SPEED = (0.02, 0.05)                     # m/s: commanded speeds (contact forces B·v: 8–20 N)
APPROACH_SPEED = (0.04, 0.08)            # m/s: through free space
TURN = (0.15, 0.4)                       # rad/s: commanded rotation speeds
CLEARANCE = (0.004, 0.02)                # m: the peg's start height above the block's top
WORKSPACE_MARGIN = np.array([0.002, 0.002, np.radians(1.0)])  # beyond the robot's error

EPISODE_COLUMNS = tuple(c for c in COLUMNS if c != "split")   # the split is the generator's to assign


@dataclass(frozen=True)
class Segment:
    """A commanded velocity ``(vx, vy, ω)`` [m/s, m/s, rad/s] held for ``duration`` [s]."""

    operator: str
    command: tuple[float, float, float]
    duration: float


@dataclass(frozen=True)
class Script:
    kind: str
    start: NDArray[np.float64]        # actual gripper pose at the start (x_r, y_r, φ_r)
    segments: tuple[Segment, ...]

    def to_dict(self) -> dict:
        return {"kind": self.kind, "start": self.start.tolist(),
                "segments": [[s.operator, list(s.command), s.duration] for s in self.segments]}


@dataclass(frozen=True)
class _Hole:
    left: float
    right: float
    top: float
    bottom: float


@lru_cache(maxsize=16)
def _hole(task: Task) -> _Hole:
    """The pocket of the nominal block (its convex hull less itself, the largest part)."""
    import shapely

    block = shapely.Polygon(task.block.vertices)
    pocket = max(shapely.get_parts(block.convex_hull.difference(block)), key=lambda p: p.area)
    x0, y0, x1, y1 = pocket.bounds
    return _Hole(x0, x1, y1, y0)


def _start_pose(task: Task, geometry: Geometry, tip_x: float, tilt: float, clearance: float) -> NDArray:
    """Gripper pose with the peg tilted by ``tilt`` from pointing down, the centre of its
    tip at ``tip_x``, and its lowest vertex ``clearance`` above the block's highest one."""
    theta = -np.pi / 2 + tilt
    q = gripper_pose(np.array([tip_x, 0.0]), theta, geometry.grasp)
    low = peg_vertices_world(q, geometry.peg, geometry.grasp)[:, 1].min()
    q[1] += geometry.block[:, 1].max() - low + clearance
    return q


def draw_script(task: Task, geometry: Geometry, rng: np.random.Generator) -> Script:
    """A random script of operators for one episode (see the module docstring)."""
    h = _hole(task)
    width = h.right - h.left
    centre = 0.5 * (h.left + h.right)
    peg_width = float(np.ptp(task.peg.vertices[:, 1]))
    kinds = list(KIND_WEIGHTS)
    kind = kinds[rng.choice(len(kinds), p=np.array(list(KIND_WEIGHTS.values())))]
    side = 1.0 if rng.uniform() < 0.8 else -1.0   # which wall; mostly the paper's (its E1–E6)
    v = rng.uniform(*SPEED)
    w = rng.uniform(*TURN)
    clearance = rng.uniform(*CLEARANCE)
    depth = h.top - h.bottom
    segs: list[Segment] = []
    fast = rng.uniform(*APPROACH_SPEED)
    if kind == "tilted":
        tilt = side * np.radians(rng.uniform(5.0, 40.0))
        room = max(0.5 * width - 0.5 * peg_width * np.cos(tilt) - 0.004, 0.001)
        tip_x = centre + side * rng.uniform(-0.5, 1.0) * room
        start = _start_pose(task, geometry, tip_x, tilt, clearance)
        segs += [Segment("approach", (0.0, -fast, 0.0), (clearance + rng.uniform(0.2, 0.6) * depth) / fast),
                 Segment("slide", (side * v, -0.5 * v, 0.0), rng.uniform(0.3, 0.8)),
                 # turning against the wall's torque keeps the tilt: the way into a two-point jam
                 Segment("push down", (0.3 * side * v, -v, np.sign(tilt) * rng.uniform(0.0, 0.6) * w),
                         rng.uniform(0.3, 0.8)),
                 Segment("rotate", (0.0, -0.3 * v, -np.sign(tilt) * w), abs(tilt) / w * rng.uniform(0.5, 1.3)),
                 Segment("push down", (0.0, -v, 0.0), rng.uniform(0.2, 0.6))]
    elif kind == "jam":
        # tilted enough for the two-point jam (E5 needs about 19°–37° nominally) and pushed
        # down and toward the wall while the turn holds the tilt
        tilt = side * np.radians(rng.uniform(20.0, 36.0))
        room = max(0.5 * width - 0.5 * peg_width * np.cos(tilt) - 0.004, 0.001)
        tip_x = centre + side * rng.uniform(-0.3, 0.7) * room
        start = _start_pose(task, geometry, tip_x, tilt, clearance)
        segs += [Segment("approach", (0.0, -fast, 0.0), (clearance + rng.uniform(0.05, 0.3) * depth) / fast),
                 Segment("push down", (0.3 * side * v, -v, np.sign(tilt) * rng.uniform(0.0, 0.15)),
                         rng.uniform(1.0, 2.0)),
                 Segment("rotate", (0.0, -0.3 * v, -np.sign(tilt) * w), abs(tilt) / w * rng.uniform(0.5, 1.2)),
                 Segment("push down", (0.0, -v, 0.0), rng.uniform(0.2, 0.6))]
    elif kind == "miss":
        tilt = side * np.radians(rng.uniform(5.0, 30.0))
        # the tip lands beside the hole, its centre outside the entrance by up to 0.6 peg widths
        edge = h.left if side > 0 else h.right
        tip_x = edge - side * rng.uniform(0.1, 0.6) * peg_width
        start = _start_pose(task, geometry, tip_x, tilt, clearance)
        segs += [Segment("approach", (0.0, -fast, 0.0), clearance / fast + rng.uniform(0.05, 0.2)),
                 Segment("push down", (0.0, -v, 0.0), rng.uniform(0.1, 0.3)),
                 Segment("slide", (side * v, -0.5 * v, 0.0), rng.uniform(0.6, 1.6)),
                 Segment("push down", (0.3 * side * v, -v, 0.0), rng.uniform(0.3, 1.0)),
                 Segment("rotate", (0.0, -0.3 * v, -np.sign(tilt) * w), abs(tilt) / w * rng.uniform(0.3, 1.2)),
                 Segment("push down", (0.0, -v, 0.0), rng.uniform(0.2, 0.5))]
    else:
        tilt = np.radians(rng.uniform(-3.0, 3.0))
        room = max(0.5 * (width - peg_width) - 0.004, 0.001)
        tip_x = centre + rng.uniform(-1.0, 1.0) * room
        start = _start_pose(task, geometry, tip_x, tilt, clearance)
        turn = rng.choice([-1.0, 1.0]) * w
        segs += [Segment("approach", (0.0, -fast, 0.0), (clearance + depth) / fast + rng.uniform(0.05, 0.2)),
                 Segment("push sideways", (side * v, -0.3 * v, 0.0), rng.uniform(0.2, 0.6)),
                 Segment("rotate", (0.0, -0.3 * v, turn), rng.uniform(0.1, 0.4)),
                 Segment("push down", (0.0, -v, 0.0), rng.uniform(0.2, 0.5))]
    return Script(kind, start, tuple(segs))


@dataclass(frozen=True)
class Observation:
    """One sample of the cell: ``pose (3,)`` the actual gripper pose, ``wrench (3,)`` the
    quasi-static contact wrench on the peg (gripper frame, about P_r), ``wrist (3,)`` the wrist
    reading, ``sensed (6,)`` what the robot senses (pose plus its error, wrench plus the sensor's),
    and the geometric label (``contacts`` text, ``state`` name)."""

    pose: NDArray[np.float64]
    wrench: NDArray[np.float64]
    wrist: NDArray[np.float64]
    sensed: NDArray[np.float64]
    contacts: str
    state: str


def noise_box(task: Task) -> NDArray[np.float64]:
    """The F/T sensor box's half-widths ``(3,)`` [N, N, N·m]."""
    b = task.bounds
    return np.array([b.sensor_force, b.sensor_force, b.sensor_torque])


def draw_bias(task: Task, conditions: Conditions, rng: np.random.Generator) -> NDArray[np.float64]:
    """An episode's constant sensor offset ``(3,)`` (zero, and nothing drawn, by default)."""
    return rng.uniform(-1.0, 1.0, 3) * noise_box(task) * conditions.bias if conditions.bias else np.zeros(3)


def draw_drift(task: Task, conditions: Conditions, rng: np.random.Generator) -> NDArray[np.float64]:
    """An episode's sensor drift rate ``(3,)`` [N/s, N/s, N·m/s] (zero, and nothing drawn, by default)."""
    return rng.uniform(-1.0, 1.0, 3) * noise_box(task) * conditions.drift if conditions.drift else np.zeros(3)


def physical_wrench(cell: Cell, conditions: Conditions, applied, q: NDArray | None = None,
                    contact: NDArray | None = None, wrist: NDArray | None = None) -> NDArray[np.float64]:
    """``(3,)`` the wrench the sensor's gauges feel after a step (gripper frame about P_r): the
    contact wrench plus the peg's weight, or the wrist reading under ``sensed="wrist"``. The pose
    ``q``, the ``contact`` wrench and the ``wrist`` reading are computed here unless given."""
    q = cell.pose() if q is None else q
    if conditions.sensed == "wrist":
        return wrist_wrench(q, applied) if wrist is None else wrist
    if contact is None:
        pts = cell.contact_points()
        contact = contact_wrench(q, pts.position, pts.force)
    return contact + cell.payload.wrench(q[2:3])[0] if cell.payload is not None else contact


def observe(cell: Cell, setup: "EpisodeSetup", conditions: Conditions, rng: np.random.Generator,
            applied, time: float) -> Observation:
    """Sense and label the cell after a step (``applied``: the joints' force that step, as
    :meth:`Cell.step` returns it; ``time`` [s] since the episode's start); draws the sample's
    sensor noise from ``rng``."""
    q = cell.pose()
    pts = cell.contact_points()
    true_w = contact_wrench(q, pts.position, pts.force)
    wrist = wrist_wrench(q, applied)
    contacts, state = setup.labeller.label(q, pts.position, pts.direction, pts.normal)
    sensed_w = setup.sensor.read(physical_wrench(cell, conditions, applied, q, true_w, wrist), time, rng)
    return Observation(q, true_w, wrist, np.concatenate([q + setup.deviations.robot, sensed_w]), contacts, state)


def track_sensor(cell: Cell, setup: "EpisodeSetup", conditions: Conditions, applied) -> None:
    """Feed a filtered sensor the step's physical wrench (nothing to do for an unfiltered one);
    call after every step."""
    if setup.sensor.filtered:
        setup.sensor.track(physical_wrench(cell, conditions, applied))


def inner_box(task: Task) -> tuple[list[float], list[float]]:
    """The workspace less the robot's error and ``WORKSPACE_MARGIN``: where motions stay."""
    b = task.bounds
    margin = WORKSPACE_MARGIN + np.array([b.robot_position, b.robot_position, b.robot_angle])
    return (task.workspace.low + margin).tolist(), (task.workspace.high - margin).tolist()


def steps_per_sample(rate: float) -> int:
    """Simulation steps per sample (or per control period) at ``rate`` [Hz]:
    ``round(1 / (rate · TIME_STEP))``, at least 1."""
    return max(1, int(round(1.0 / (rate * TIME_STEP))))


@dataclass(frozen=True)
class EpisodeSetup:
    """What an episode starts from, drawn in one fixed order from its generator: the actual
    geometry and errors (``deviations``), the motion ``script`` (its start pose), the
    ``labeller`` of that geometry, the sensor ``bias`` of the conditions (zeros under the model's
    own), the simulated friction ``mu``, the actual ``payload`` and the one the controller
    compensates (``None`` without gravity), the episode's ``sensor`` (its offset and drift), and
    the physics ``engine`` that simulates it.
    Generation and the closed loop both start here, so a condition reaches an execution as it
    reaches a dataset."""

    deviations: Deviations
    script: Script
    labeller: Labeller
    bias: NDArray[np.float64]
    mu: float
    sensor: Sensor
    payload: Payload | None = None
    compensated: Payload | None = None
    engine: str = DEFAULT_ENGINE

    def cell(self) -> Cell:
        """The episode's world (a context manager), reset to the script's start."""
        cell = open_cell(self.deviations.geometry, self.mu, engine=self.engine, payload=self.payload,
                         compensated=self.compensated)
        cell.reset(self.script.start)
        return cell

    def meta(self) -> dict:
        """What the conditions drew, for the episode's metadata (empty under the model's own)."""
        out = {}
        if np.any(self.bias):
            out["bias"] = self.bias.tolist()
        if np.any(self.sensor.drift):
            out["drift"] = self.sensor.drift.tolist()
        if self.payload is not None:
            out["payload"] = self.payload.to_dict()
        return out


def set_up_episode(task: Task, rng: np.random.Generator, *, deviations: str = "rigid",
                   conditions: Conditions | None = None,
                   states: dict[frozenset[str], str] | None = None) -> EpisodeSetup:
    """Draw an episode's :class:`EpisodeSetup` (deviations, then script, then — only when the
    conditions ask for them — the bias, the payload and the drift; ``states``: the catalogue's
    contact sets by name)."""
    conditions = conditions or Conditions()
    dev = draw_deviations(conditions.drawing_task(task), rng, deviations)
    script = draw_script(task, dev.geometry, rng)
    # drawn only when asked for, so that the model's own conditions draw what they always drew
    bias = draw_bias(task, conditions, rng)
    payload = compensated = None
    if conditions.peg_mass:
        payload = draw_payload(dev.geometry, conditions.peg_mass, conditions.mass_spread, conditions.com_spread, rng)
        compensated = nominal_payload(task, conditions.peg_mass)
    drift = draw_drift(task, conditions, rng)
    sensor = Sensor(conditions, noise_box(task), bias, drift, TIME_STEP)
    return EpisodeSetup(dev, script, Labeller(task, dev.geometry, states=states), bias,
                        task.mu if conditions.mu is None else conditions.mu, sensor, payload, compensated,
                        conditions.engine)


def run_episode(task: Task, episode: int, rng: np.random.Generator, *, deviations: str = "rigid",
                rate: float = 50.0, states: dict[frozenset[str], str] | None = None,
                conditions: Conditions | dict | None = None) -> tuple[dict[str, NDArray], dict]:
    """Simulate and label one episode.

    Returns its columns (``EPISODE_COLUMNS`` but ``split``, one entry per stored sample) and
    its metadata (the deviations drawn and the script run). ``rate`` [Hz] is the sampling
    rate (a sample every ``round(1 / (rate · TIME_STEP))`` steps); ``states`` the catalogue's
    contact sets by name, when the caller holds them; ``conditions`` the departures from the
    model (:mod:`~contactbench.datasets.conditions`; default: none).
    """
    # None: this install's defaults; a dict: a record's (one that names no engine was made in PyBullet)
    conditions = (Conditions() if conditions is None else conditions if isinstance(conditions, Conditions)
                  else Conditions.from_dict(conditions))
    setup = set_up_episode(task, rng, deviations=deviations, conditions=conditions, states=states)
    script = setup.script
    stride = steps_per_sample(rate)
    rows: dict[str, list] = {c: [] for c in EPISODE_COLUMNS}
    with setup.cell() as cell:
        step = 0
        low, high = inner_box(task)
        for seg in script.segments:
            command = [float(v) for v in seg.command]
            for _ in range(int(round(seg.duration / TIME_STEP))):
                cmd, applied = cell.step(command, low, high)
                step += 1
                track_sensor(cell, setup, conditions, applied)
                if step % stride:
                    continue
                o = observe(cell, setup, conditions, rng, applied, step * TIME_STEP)
                for name, value in zip(EPISODE_COLUMNS, (
                        episode, step, step * TIME_STEP, *o.sensed[:3], *o.sensed[3:], *o.pose, *o.wrench,
                        *o.wrist, o.contacts, o.state, *cmd)):
                    rows[name].append(value)
    columns = {k: np.asarray(v, dtype=object if k in ("contacts", "state") else None) for k, v in rows.items()}
    meta = {"episode": episode, "deviations": setup.deviations.to_dict(), "script": script.to_dict()}
    if not conditions.is_default():
        meta.update(setup.meta())
        meta.setdefault("bias", setup.bias.tolist())
    return columns, meta
