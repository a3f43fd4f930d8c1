"""Robot logs: the schema a real cell writes, read into the sensed columns, and written back.

**The schema** (CSV or Parquet; extra columns pass through):

* ``time`` [s], increasing within a trial; ``trial`` (optional: one trial when absent);
* ``x``, ``y`` [m], ``phi`` [rad] (or degrees with ``angles="deg"``): the gripper pose P_r in
  the task's world frame;
* ``fx``, ``fy`` [N], ``tau`` [N·m]: the wrench the environment exerts on the peg as the sensor
  reports it, **in the sensor's frame, about the sensor's origin**.

The sensor frame sits at ``sensor_pose = (dx, dy, dphi)`` in the gripper frame (metres,
metres, radians; default: at P_r, aligned). contactbench's sensed wrench is in the gripper
frame about P_r (docs/architecture.md §2), so with ``p = (dx, dy)``::

    f_gripper = R(dphi) f_sensor,      tau_P_r = tau_sensor + p × f_gripper

(the moment of a force about P_r is its moment about the sensor's origin plus ``p × f``).
``peg_mass=m`` with ``peg_com=(cx, cy)`` (the peg's centre of mass in the gripper frame [m])
removes the peg's weight, which the sensor reports with the contact wrench: gravity
``g = (0, -m G)`` along the world's -y is ``R(-phi) g`` in the gripper frame, with the moment
``c × R(-phi) g`` about P_r, and it changes with the gripper's angle. ``bias=K`` then
subtracts each trial's mean remaining wrench over its first ``K`` samples, taken as free
space — a sensor that was not zeroed (a constant offset in the sensor frame is a constant in
the gripper frame too, the sensor being fixed to the gripper).

Examples
--------
>>> import pandas as pd
>>> log = pd.DataFrame({"time": [0.0, 0.02], "x": [0.0, 0.0], "y": [0.1, 0.1], "phi": [-1.57, -1.57],
...                     "fx": [1.0, 1.0], "fy": [0.0, 0.0], "tau": [0.0, 0.0]})
>>> X = read_log(log, sensor_pose=(0.0, 0.05, 0.0)).sensed
>>> X[0, 3:].round(3).tolist()          # 1 N along x_s at 5 cm along y_s: -0.05 N·m about P_r
[1.0, 0.0, -0.05]
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from contactbench.errors import ContactBenchError
from contactbench.files import atomic_write
from contactbench.geometry import rotate
from contactbench.params import OneOf, check_arguments
from contactbench.schema import SENSED
from contactbench.taring import OnlineTare, tare

from contactbench.datasets.payload import weight_wrench

__all__ = ["LOG_COLUMNS", "RobotLog", "read_log", "weight_wrench", "LiveConverter", "to_sensor_frame", "from_sensor_frame", "export_log", "LogError"]

LOG_COLUMNS = ("time", "x", "y", "phi", "fx", "fy", "tau")   # and "trial", optional


class LogError(ContactBenchError):
    """A robot log that cannot be read: the message names the column or the rows."""


@dataclass
class RobotLog:
    """A read log: the original frame (extra columns kept), the sensed samples in
    contactbench's frames ``(N, 6)``, each row's trial, and the rows dropped as bad."""

    frame: object
    sensed: NDArray[np.float64]
    trial: NDArray
    dropped: int = 0


def from_sensor_frame(wrench: NDArray, sensor_pose) -> NDArray[np.float64]:
    """Wrenches ``(N, 3)`` in the sensor frame about its origin → gripper frame about P_r."""
    dx, dy, dphi = (float(v) for v in sensor_pose)
    f = rotate(dphi, np.asarray(wrench, dtype=float)[:, :2])
    tau = wrench[:, 2] + dx * f[:, 1] - dy * f[:, 0]
    return np.c_[f, tau]


def to_sensor_frame(wrench: NDArray, sensor_pose) -> NDArray[np.float64]:
    """The inverse of :func:`from_sensor_frame`."""
    dx, dy, dphi = (float(v) for v in sensor_pose)
    w = np.asarray(wrench, dtype=float)
    tau = w[:, 2] - (dx * w[:, 1] - dy * w[:, 0])
    return np.c_[rotate(-dphi, w[:, :2]), tau]


def _frame_of(log):
    import pandas as pd

    if isinstance(log, pd.DataFrame):
        return log.copy()
    path = Path(log)
    if not path.exists():
        raise LogError(f"no log at {path}")
    if path.is_dir():
        raise LogError(f"{path} is a folder; a log is a .csv or .parquet file")
    if path.suffix.lower() not in (".parquet", ".pq", ".csv", ".txt"):
        raise LogError(f"{path}: a log is a .csv or .parquet file, got {path.suffix!r}")
    try:
        if path.suffix.lower() in (".parquet", ".pq"):
            return pd.read_parquet(path)
        return pd.read_csv(path)
    except pd.errors.EmptyDataError:
        raise LogError(f"{path} is empty: a log needs a header ({', '.join(LOG_COLUMNS)}) and rows") from None
    except (pd.errors.ParserError, UnicodeDecodeError, OSError, ValueError) as exc:   # pyarrow's errors are ValueErrors
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise LogError(f"{path} cannot be read as a {path.suffix.lstrip('.').lower()} log: {first}") from None


def _numbers(f) -> NDArray[np.float64]:
    """The schema's columns of frame ``f`` as float64 ``(n, 7)``; a cell that is not a number
    (NaN and inf are numbers here, refused later) is an error naming its column, row and value."""
    import pandas as pd

    out = np.empty((len(f), len(LOG_COLUMNS)))
    for j, c in enumerate(LOG_COLUMNS):
        column = f[c]
        numeric = pd.to_numeric(column, errors="coerce")
        wrong = numeric.isna() & column.notna() & ~column.astype(str).str.strip().str.lower().isin(
            ("nan", "inf", "-inf", "+inf", ""))
        if wrong.any():
            row = int(np.flatnonzero(wrong.to_numpy())[0])
            raise LogError(f"column {c!r}, row {row} (line {row + 2} of a CSV file): {column.iloc[row]!r} is not a "
                           f"number ({int(wrong.sum())} such cell{'s' if wrong.sum() > 1 else ''} in that column)")
        out[:, j] = numeric.astype(float)
    return out


def read_log(log, *, sensor_pose=(0.0, 0.0, 0.0), bias: int = 0, angles: str = "rad",
             skip_bad: bool = False, peg_mass: float = 0.0, peg_com=(0.0, 0.0)) -> RobotLog:
    """Read a robot log (a path or a pandas DataFrame) into the sensed columns.

    Parameters
    ----------
    log : str, Path or DataFrame
        The log, in the schema of the module docstring.
    sensor_pose : (float, float, float)
        The sensor frame in the gripper frame [m, m, rad].
    bias : int
        Subtract each trial's mean wrench over its first ``bias`` samples (0: none), causally
        (:func:`~contactbench.taring.tare`: a row among them uses the mean up to itself, as the live
        converter does).
    angles : {"rad", "deg"}
        The unit of ``phi``.
    skip_bad : bool
        Drop rows with NaN or inf (and say how many) instead of refusing the log.
    peg_mass : float, [kg]
        The peg's mass, whose weight is removed from the wrench (0: none).
    peg_com : (float, float), [m]
        The peg's centre of mass in the gripper frame.

    Returns
    -------
    RobotLog

    Raises
    ------
    LogError
        A missing column, NaN/inf rows (listed), time not increasing within a trial, angles
        that look like degrees while ``angles="rad"``.
    """
    check_arguments("read_log", {"angles": OneOf(("rad", "deg"))}, angles=angles)
    f = _frame_of(log)
    missing = [c for c in LOG_COLUMNS if c not in f.columns]
    if missing:
        raise LogError(f"the log has no column {', '.join(repr(c) for c in missing)}; the schema's columns are "
                       f"{', '.join(LOG_COLUMNS)} (and trial, optional)")
    if not len(f):
        raise LogError(f"the log has a header but no rows; the schema's columns are {', '.join(LOG_COLUMNS)}")
    values = _numbers(f)
    bad = ~np.isfinite(values).all(axis=1)
    dropped = int(bad.sum())
    if dropped and not skip_bad:
        rows = np.flatnonzero(bad)
        raise LogError(f"{dropped} rows have NaN or inf values (rows {rows[:10].tolist()}"
                       f"{' …' if dropped > 10 else ''}); fix them or drop them (skip_bad / --skip-bad)")
    f, values = f[~bad].reset_index(drop=True), values[~bad]
    trial = f["trial"].to_numpy() if "trial" in f.columns else np.zeros(len(f), dtype=np.int64)
    time = values[:, 0]
    same = trial[1:] == trial[:-1]
    back = np.flatnonzero(same & (np.diff(time) <= 0))
    if len(back):
        raise LogError(f"time does not increase within a trial at rows {(back + 1)[:10].tolist()} "
                       "(sort each trial by time, or give each trial its own 'trial' value)")
    phi = values[:, 3]
    if angles == "rad" and len(phi) and np.abs(phi).max() > 2 * np.pi:
        raise LogError(f"phi runs from {phi.min():.1f} to {phi.max():.1f}, beyond ±2π: it looks like degrees; "
                       "say so (angles='deg' / --angles deg)")
    if angles == "deg":
        phi = np.radians(phi)
    if peg_mass < 0:
        raise LogError(f"peg_mass must be >= 0 kg, got {peg_mass}")
    wrench = from_sensor_frame(values[:, 4:7], sensor_pose)
    if peg_mass:
        wrench = wrench - weight_wrench(phi, peg_mass, peg_com)
    if bias:   # causal, as LiveConverter zeroes one row at a time
        wrench = tare(wrench, trial, int(bias))
    sensed = np.c_[values[:, 1:3], phi, wrench]
    return RobotLog(f, sensed, trial, dropped)


class LiveConverter:
    """One log row at a time into the sensed columns, as :func:`read_log` converts a whole log:
    the same frames, units, weight and per-trial bias (over a trial's first ``bias`` samples;
    until it has them, the mean of those it has). For streams (``contactbench stream``).

    ``convert(row)`` takes a mapping with the schema's columns (``trial`` optional) and returns
    ``(trial, sensed (6,))``; a row that :func:`read_log` would refuse raises :class:`LogError`
    naming the value.
    """

    def __init__(self, *, sensor_pose=(0.0, 0.0, 0.0), bias: int = 0, angles: str = "rad", peg_mass: float = 0.0,
                 peg_com=(0.0, 0.0)):
        check_arguments("LiveConverter", {"angles": OneOf(("rad", "deg"))}, angles=angles)
        if peg_mass < 0:
            raise LogError(f"peg_mass must be >= 0 kg, got {peg_mass}")
        self.sensor_pose, self.bias, self.angles = sensor_pose, int(bias), angles
        self.peg_mass, self.peg_com = float(peg_mass), peg_com
        self._trial, self._time = None, None
        self._tare = OnlineTare(self.bias) if self.bias else None
        # from_sensor_frame's numbers, computed once: a row is then a few float operations, in
        # the same order and with the same cos and sin as the batch conversion (the same bits)
        dx, dy, dphi = (float(v) for v in sensor_pose)
        theta = np.asarray(dphi, dtype=float)[..., None]
        self._frame = (dx, dy, float(np.cos(theta)[0]), float(np.sin(theta)[0]))

    def untared(self) -> "LiveConverter":
        """The same conversion with no per-trial bias: for a stream that tares later, after
        resampling the trial to the model's rate."""
        return LiveConverter(sensor_pose=self.sensor_pose, angles=self.angles, peg_mass=self.peg_mass,
                             peg_com=self.peg_com)

    def convert(self, row) -> tuple[object, NDArray[np.float64]]:
        missing = [c for c in LOG_COLUMNS if c not in row]
        if missing:
            raise LogError(f"the row has no {', '.join(repr(c) for c in missing)}")
        try:
            t, x, y, phi, fx, fy, tau = (float(row[c]) for c in LOG_COLUMNS)
        except (TypeError, ValueError):
            raise LogError(f"a value of the row is not a number: {dict(row)}") from None
        if not all(map(math.isfinite, (t, x, y, phi, fx, fy, tau))):
            raise LogError(f"the row has NaN or inf values: {dict(row)}")
        trial = row.get("trial", 0)
        if trial != self._trial:
            self._trial, self._time = trial, None
            if self._tare is not None:
                self._tare.reset()
        if self._time is not None and t <= self._time:
            raise LogError(f"time {t} does not increase within trial {trial} (the previous row's was {self._time})")
        self._time = t
        if self.angles == "rad" and abs(phi) > 2 * np.pi:
            raise LogError(f"phi = {phi} is more than 2π: it looks like degrees (--angles deg)")
        if self.angles == "deg":
            phi = float(np.radians(phi))
        dx, dy, c, s = self._frame
        fx, fy = c * fx - s * fy, s * fx + c * fy             # from_sensor_frame of one wrench
        tau = tau + dx * fy - dy * fx
        if not self.peg_mass and self._tare is None:
            return trial, np.array([x, y, phi, fx, fy, tau])
        w = np.array([fx, fy, tau])
        if self.peg_mass:
            w = w - weight_wrench(np.array([phi]), self.peg_mass, self.peg_com)[0]
        if self._tare is not None:
            w = self._tare(w)
        return trial, np.array([x, y, phi, *w])


def export_log(ds, out: str | Path, *, sensor_pose=(0.0, 0.0, 0.0), bias=(0.0, 0.0, 0.0), split: str | None = None,
               angles: str = "rad") -> Path:
    """Write a dataset in the robot-log schema (the inverse of :func:`read_log`).

    Parameters
    ----------
    ds : Dataset
        A contactbench dataset.
    out : str or Path
        A ``.csv`` or ``.parquet`` file.
    sensor_pose : (float, float, float)
        The sensor frame in the gripper frame [m, m, rad] the log is written in.
    bias : (float, float, float)
        A constant offset [N, N, N·m] added to every wrench, in the sensor frame (an unzeroed
        sensor).
    split : str, optional
        Only that split's episodes.
    angles : {"rad", "deg"}

    Returns
    -------
    Path
        ``out``. Beside the schema's columns it keeps ``state`` (the label) and ``step``.
    """
    import pandas as pd

    rows = ds.rows(split)
    w = to_sensor_frame(rows[list(SENSED[3:])].to_numpy(dtype=float), sensor_pose) + np.asarray(bias, dtype=float)
    phi = rows["phi"].to_numpy(dtype=float)
    log = pd.DataFrame({"trial": rows["episode"].to_numpy(), "time": rows["time"].to_numpy(dtype=float),
                        "x": rows["x"].to_numpy(dtype=float), "y": rows["y"].to_numpy(dtype=float),
                        "phi": np.degrees(phi) if angles == "deg" else phi,
                        "fx": w[:, 0], "fy": w[:, 1], "tau": w[:, 2],
                        "state": rows["state"].to_numpy(dtype=object), "step": rows["step"].to_numpy()})
    out = Path(out)
    if out.suffix.lower() in (".parquet", ".pq"):
        return atomic_write(out, lambda tmp: log.to_parquet(tmp, index=False))
    if out.suffix.lower() == ".csv":
        return atomic_write(out, lambda tmp: log.to_csv(tmp, index=False, float_format="%.17g"))
    raise LogError(f"{out}: export writes .csv or .parquet, got {out.suffix!r}")
