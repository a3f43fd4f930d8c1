"""How a dataset's simulation departs from the analytic model's assumptions, on purpose.

By default the cell is built to the model (docs/architecture.md §4): F/T noise uniform in exactly the
sensor box, deviations uniform in exactly the bounds, the task's μ, and the sensed wrench the
quasi-static contact wrench. Soundness of the analytic classifier then holds by
construction. :class:`Conditions` breaks one assumption at a time:

* ``noise="gaussian"`` with ``noise_sigma`` (σ as a share of the box's half-width: 0.5 makes
  the box 2σ, 1/3 makes it 3σ) instead of the uniform box;
* ``bias``: a constant sensor offset per episode, uniform in ``±bias ×`` the box on each axis
  (a drifting or badly zeroed sensor);
* ``sensed="wrist"``: the sensed wrench is the wrist reading (the controller's generalized
  force, with the inertial and control effects), not the contact wrench;
* ``deviation_scale``: the geometric and robot deviations drawn in the bounds times this
  (1.5: beyond what the model allows);
* ``mu``: the simulation's friction coefficient, against the task's (the model's);
* ``peg_mass`` [kg] > 0: gravity along the world's −y acts on a peg of about that mass
  (``mass_spread``: the actual mass within ``± mass_spread`` of it, relative; ``com_spread``
  [m]: the centre of mass within that of the outline's centroid on each gripper axis), and the
  sensed wrench carries the peg's weight at every angle (:mod:`~contactbench.datasets.payload`);
* ``drift``: a sensor drift per episode, its rate uniform in ``± drift ×`` the box per second
  on each axis; ``bandwidth`` [Hz]: the sensor's first-order low-pass filter
  (:mod:`~contactbench.datasets.sensor`);
* ``engine``: the physics engine that simulates the cell (:mod:`~contactbench.datasets.engines`:
  ``pybullet``, the reference, or ``mujoco``, another contact solver): the same scripts, controller,
  deviations and geometric labels, other contact physics. Its default is the install's
  (:data:`~contactbench.datasets.engines.DEFAULT_ENGINE`: MuJoCo where pybullet is absent), but
  records count only the reference as a default: :meth:`Conditions.to_dict` names any other
  engine, and a record that names none was made in PyBullet.

The labels stay the geometric truth in every case. Default conditions draw exactly what the
generator drew before they existed (same random numbers, same content hash).

Examples
--------
>>> Conditions(noise="gaussian", noise_sigma=0.3, engine="pybullet").name()
'noise=gaussian,noise_sigma=0.3'
>>> Conditions(peg_mass=0.5, bandwidth=10.0, engine="mujoco").options()
['--peg-mass', '0.5', '--bandwidth', '10.0', '--engine', 'mujoco']
"""

from __future__ import annotations

import dataclasses
from dataclasses import asdict, dataclass

import numpy as np

from contactbench.datasets.engines import DEFAULT_ENGINE, ENGINES, REFERENCE_ENGINE
from contactbench.params import Number, OneOf, check_arguments
from contactbench.task import Task

__all__ = ["Conditions", "NOISE_MODELS", "SENSED_WRENCHES", "OPTIONS"]

NOISE_MODELS = ("uniform", "gaussian")
# the command-line option of each field (``contactbench generate``, ``contactbench execute``)
OPTIONS = {"noise": "--noise", "noise_sigma": "--noise-sigma", "bias": "--bias", "sensed": "--sensed",
           "deviation_scale": "--deviation-scale", "mu": "--sim-mu", "peg_mass": "--peg-mass",
           "mass_spread": "--mass-spread", "com_spread": "--com-spread", "drift": "--drift",
           "bandwidth": "--bandwidth", "engine": "--engine"}
SENSED_WRENCHES = ("contact", "wrist")


@dataclass(frozen=True)
class Conditions:
    """A dataset's departures from the model (see the module docstring).

    Attributes
    ----------
    noise : {"uniform", "gaussian"}
        The F/T noise: uniform in the sensor box (the model's), or Gaussian.
    noise_sigma : float
        Gaussian σ as a share of the sensor box's half-widths.
    bias : float
        Per-episode sensor offset, as a multiple of the box (0: none).
    sensed : {"contact", "wrist"}
        The sensed wrench: the quasi-static contact wrench (the model's), or the wrist reading.
    deviation_scale : float
        Multiplies every deviation bound used to draw the episode's geometry and robot error.
    mu : float or None
        The simulation's μ (None: the task's).
    peg_mass : float
        The nominal payload [kg]; 0: no gravity.
    mass_spread : float
        The actual mass within ``peg_mass · (1 ± mass_spread)``.
    com_spread : float
        The centre of mass within ``± com_spread`` [m] of the outline's centroid per gripper axis.
    drift : float
        The drift rate's bound per axis, in sensor boxes per second (0: none).
    bandwidth : float or None
        The sensor filter's cutoff [Hz] (None: unfiltered).
    engine : str
        The physics engine (:data:`~contactbench.datasets.engines.ENGINES`).
    """

    noise: str = "uniform"
    noise_sigma: float = 0.5
    bias: float = 0.0
    sensed: str = "contact"
    deviation_scale: float = 1.0
    mu: float | None = None
    peg_mass: float = 0.0
    mass_spread: float = 0.1
    com_spread: float = 0.002
    drift: float = 0.0
    bandwidth: float | None = None
    engine: str = DEFAULT_ENGINE

    def __post_init__(self):
        check_arguments("Conditions", {"noise": OneOf(NOISE_MODELS), "noise_sigma": Number(low=0, open_low=True),
                                       "bias": Number(low=0), "sensed": OneOf(SENSED_WRENCHES),
                                       "deviation_scale": Number(low=0), "mu": (None, Number(low=0)),
                                       "peg_mass": Number(low=0), "mass_spread": Number(low=0, high=0.9),
                                       "com_spread": Number(low=0), "drift": Number(low=0),
                                       "bandwidth": (None, Number(low=0, open_low=True)), "engine": OneOf(ENGINES)},
                        **asdict(self))

    def is_default(self) -> bool:
        """Whether these are the model's own assumptions, in the reference engine (what a record
        leaves out)."""
        return not self.to_dict()

    def to_dict(self) -> dict:
        """The fields that differ from the defaults, the engine from the reference (plain data)."""
        default = Conditions(engine=REFERENCE_ENGINE)
        return {k: v for k, v in asdict(self).items() if v != getattr(default, k)}

    @classmethod
    def from_dict(cls, d: dict | None) -> "Conditions":
        """The inverse of :meth:`to_dict` (``None``: the defaults in the reference engine)."""
        return cls(**{"engine": REFERENCE_ENGINE, **(d or {})})

    def options(self) -> list[str]:
        """The command-line words that ask for these conditions (none for the defaults)."""
        return [w for k, v in self.to_dict().items() for w in (OPTIONS[k], str(v))]

    def name(self) -> str:
        """A short label, e.g. ``noise=gaussian,noise_sigma=0.5`` (``model`` for the defaults)."""
        return ",".join(f"{k}={v}" for k, v in self.to_dict().items()) or "model"

    def drawing_task(self, task: Task) -> Task:
        """The task whose bounds the episode's deviations are drawn in."""
        if self.deviation_scale == 1.0:
            return task
        b = task.bounds
        scaled = dataclasses.replace(b, **{k: getattr(b, k) * self.deviation_scale for k in (
            "shape", "block_position", "robot_position", "robot_angle", "grasp_position", "grasp_angle")})
        return dataclasses.replace(task, bounds=scaled)

    def noise_draw(self, rng: np.random.Generator, box: np.ndarray) -> np.ndarray:
        """One sample's sensor error ``(3,)`` [N, N, N·m] for the box half-widths ``box``."""
        if self.noise == "uniform":
            return rng.uniform(-1.0, 1.0, 3) * box
        return rng.normal(size=3) * box * self.noise_sigma
