"""What a robot log may have wrong that reading it cannot refuse: the signs of a wrong unit, a wrong
frame or a sensor and clock that are not what the task assumes. Each check gives one line naming the
likely cause and the option that fixes it; ``classify`` warns with them, or with ``--strict``
refuses the log.

* **positions in millimetres**, or another frame: most rows outside the task's workspace, and the
  same rows inside it once divided by 1000 (a large share outside is said on its own too);
* **forces in millinewtons**, or a large offset: even the quietest tenth of the rows (free space,
  in any assembly) reads far above the sensor's error box, or a force above what a cell exerts;
* **gaps** in the time stamps longer than a few periods, and **jitter** of the period;
* **a rate other than the model's**: a tare of K samples and a history filter count samples;
* **pose jumps** between consecutive samples larger than the task's positional uncertainty (a
  teleport of the pose changes every state after it).
"""

from __future__ import annotations

import numpy as np

from contactbench.datasets.robotlog import RobotLog
from contactbench.task import Task

__all__ = ["log_warnings", "GAP_PERIODS", "JITTER", "OUTSIDE_SHARE", "QUIET_BOXES", "MAX_FORCE", "RATE_MISMATCH"]

GAP_PERIODS = 5        # a step longer than this many median periods is a gap
JITTER = 0.2           # the period's spread (std / median) above which the clock is said to jitter
OUTSIDE_SHARE = 0.2    # the share of rows outside the workspace above which it is said
QUIET_BOXES = 20       # the quietest tenth's force, in sensor boxes, above which forces look scaled
MAX_FORCE = 500.0      # N: a force no planar insertion cell exerts (a sign of mN)
RATE_MISMATCH = 0.2    # the relative difference of the log's rate to the model's that is said


def _steps(time: np.ndarray, trial: np.ndarray) -> np.ndarray:
    same = trial[1:] == trial[:-1]
    return np.diff(time)[same]


def log_warnings(read: RobotLog, task: Task, rate: float | None = None) -> list[str]:
    """The warnings of the module docstring for a read log, each one line.

    Parameters
    ----------
    read : RobotLog
        The log as :func:`~contactbench.datasets.robotlog.read_log` read it (sensed columns in
        the task's frames).
    task : Task
        The cell's task: its workspace and bounds.
    rate : float, optional
        The model's training rate [Hz] (None: not checked).

    Returns
    -------
    list of str
    """
    out: list[str] = []
    X, trial = read.sensed, read.trial
    if not len(X):
        return out
    inside = task.workspace.contains(X[:, :3])
    outside = 1.0 - inside.mean()
    if outside > OUTSIDE_SHARE:
        scaled = X[:, :3].copy()
        scaled[:, :2] /= 1000.0
        spread = float(np.max(np.quantile(X[:, :2], 0.99, axis=0) - np.quantile(X[:, :2], 0.01, axis=0)))
        if spread > 1.0 and task.workspace.contains(scaled).mean() > 0.5:   # a planar cell spans no metre
            out.append(f"{outside:.0%} of the rows lie outside the task's workspace and {task.workspace.contains(scaled).mean():.0%} "
                       "lie inside it once divided by 1000: the positions look like millimetres; give them in metres")
        else:
            out.append(f"{outside:.0%} of the rows lie outside the task's workspace: the positions' unit, the frame "
                       "(the cell's origin and axes) or the sensor pose is not the task's; check x and y in metres in "
                       "the task's world frame")
    force = np.hypot(X[:, 3], X[:, 4])
    quiet = float(np.quantile(force, 0.1))
    box = task.bounds.sensor_force
    if force.max() > MAX_FORCE:
        out.append(f"a force of {force.max():,.0f} N, beyond what an insertion cell exerts: the forces look like "
                   "millinewtons; give them in newtons (and torques in N·m)")
    elif quiet > QUIET_BOXES * box:
        out.append(f"even the quietest tenth of the rows reads {quiet:.2f} N or more, {quiet / box:.0f} times the "
                   f"sensor's error box ({box:g} N): the forces are in another unit (mN?) or carry an offset; give "
                   "newtons, and tare an offset on each trial's first free samples (--tare K)")
    time = read.frame["time"].to_numpy(dtype=float)
    steps = _steps(time, trial)
    if len(steps) >= 3:
        period = float(np.median(steps))
        gaps = steps > GAP_PERIODS * period
        if gaps.any():
            out.append(f"{int(gaps.sum())} gap(s) in the time stamps longer than {GAP_PERIODS} periods (the longest "
                       f"{steps.max():.3g} s, the period {period:.3g} s): samples were lost; a history method and the "
                       "tare carry on across them as if not (split the trial there, or give each part its own trial)")
        spread = float(np.std(steps[~gaps]) / period) if (~gaps).sum() > 1 else 0.0
        if spread > JITTER:
            out.append(f"the sample period jitters by {spread:.0%} (std / median of {period * 1000:.2g} ms): the "
                       "time stamps are not the sensor's clock, or the logger drops and doubles samples")
        if rate is not None and abs(1.0 / period - rate) > RATE_MISMATCH * rate:
            out.append(f"the log runs at {1.0 / period:.0f} Hz and the model was trained at {rate:g} Hz: a tare of K "
                       "samples (--tare K) and a history method's memory count samples, so they span another time; "
                       "resample the log to the model's rate")
    b = task.bounds
    reach = 2 * b.shape + b.block_position + b.grasp_position + b.robot_position
    same = trial[1:] == trial[:-1]
    jumps = np.hypot(*np.diff(X[:, :2], axis=0).T)[same]
    if len(jumps) and jumps.max() > reach:
        out.append(f"{int((jumps > reach).sum())} jump(s) of the pose between consecutive samples larger than the "
                   f"task's positional uncertainty ({reach * 1000:.1f} mm; the largest {jumps.max() * 1000:.1f} mm): "
                   "the pose is not the gripper's at the sensor's time (a lost or late sample), and every state after "
                   "a jump may change")
    return out
