"""3-D robot logs onto the task's plane: a real cell logs a 3-D pose (position, and roll-pitch-yaw
or a quaternion) and a 6-axis wrench; the task is planar.

:func:`project_log` maps such a log onto the robot-log schema (:mod:`~contactbench.datasets.robotlog`):

* **the plane**: its ``normal`` and its in-plane ``axis`` (the task's world x) in the log's world
  frame; the task's y is ``normal × axis``. ``x, y`` are the position's coordinates along them,
  less the plane's origin;
* **the gripper's angle**: ``tool`` is the gripper's symmetry axis in the tool frame (the task's
  x_s, toward the part); ``phi`` is the angle of ``R @ tool`` in the plane, from the task's x;
* **the wrench**: a column map with signs, ``fx=-Fz,fy=-Fx,tau=My``: each planar component is
  one logged column, negated or not (the sensor's frame, about its origin, as the schema says);
* **registration**: the plane's origin and the angle's zero measured from one row whose planar
  pose is known (``register=(trial, (x, y, phi))``: the last row of that trial, e.g. the seated
  pose at the end of a successful insertion), instead of guessed.

The other columns (``time``, ``trial``, a ``state`` label, anything else) pass through.

Examples
--------
>>> import pandas as pd
>>> log = pd.DataFrame({"time": [0.0, 0.01], "X": [0.1, 0.1], "Y": [0.5, 0.5], "Z": [0.30, 0.25],
...                     "roll": [0.0, 0.0], "pitch": [0.0, 0.0], "yaw": [0.0, 0.0],
...                     "Fx": [0.0, 1.0], "Fy": [0.0, 0.0], "Fz": [0.0, -2.0], "Mx": [0, 0], "My": [0, 0.01], "Mz": [0, 0]})
>>> # the task's plane is the world's X-Z plane seen from -Y: its x along X, its y up along Z
>>> out = project_log(log, normal=(0, -1, 0), axis=(1, 0, 0), tool=(0, 0, -1), columns="fx=-Fz,fy=Fx,tau=My")
>>> out[["x", "y", "phi", "fx", "fy", "tau"]].round(3).values.tolist()[1]
[0.1, 0.25, -1.571, 2.0, 1.0, 0.01]
"""

from __future__ import annotations

import re

import numpy as np
from numpy.typing import NDArray

from contactbench.datasets.robotlog import LogError

__all__ = ["project_log", "parse_columns", "rotation_matrices", "POSE_COLUMNS"]

POSE_COLUMNS = {"rpy": ("X", "Y", "Z", "roll", "pitch", "yaw"), "quat": ("X", "Y", "Z", "qw", "qx", "qy", "qz")}
_MAP = re.compile(r"^\s*(fx|fy|tau)\s*=\s*([+-]?)\s*([A-Za-z_][\w.]*)\s*$")


def parse_columns(text: str) -> dict[str, tuple[float, str]]:
    """``"fx=-Fz,fy=-Fx,tau=My"`` as ``{"fx": (-1.0, "Fz"), ...}``; each of fx, fy, tau once.

    Parameters
    ----------
    text : str
        The map, comma-separated.

    Returns
    -------
    dict

    Examples
    --------
    >>> parse_columns("fx=-Fz, fy=Fx, tau=+My")
    {'fx': (-1.0, 'Fz'), 'fy': (1.0, 'Fx'), 'tau': (1.0, 'My')}
    """
    out: dict[str, tuple[float, str]] = {}
    for item in (p for p in text.split(",") if p.strip()):
        m = _MAP.match(item)
        if not m:
            raise LogError(f"column map {item.strip()!r}: write it as fx=COLUMN, fy=-COLUMN or tau=COLUMN")
        out[m.group(1)] = (-1.0 if m.group(2) == "-" else 1.0, m.group(3))
    missing = [k for k in ("fx", "fy", "tau") if k not in out]
    if missing:
        raise LogError(f"column map {text!r}: it names no column for {', '.join(missing)}")
    return out


def rotation_matrices(frame, orientation: str) -> NDArray[np.float64]:
    """The tool's rotation in the world ``(N, 3, 3)`` from roll-pitch-yaw [rad] (``R = Rz(yaw)
    Ry(pitch) Rx(roll)``, the usual robot convention) or a unit quaternion ``(qw, qx, qy, qz)``.

    Parameters
    ----------
    frame : DataFrame
        The log, with the orientation's columns (:data:`POSE_COLUMNS`).
    orientation : {"rpy", "quat"}
        Which.

    Returns
    -------
    ndarray of shape (N, 3, 3)
    """
    if orientation == "rpy":
        r, p, y = (frame[c].to_numpy(float) for c in ("roll", "pitch", "yaw"))
        cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
        return np.stack([np.stack([cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr], -1),
                         np.stack([sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr], -1),
                         np.stack([-sp, cp * sr, cp * cr], -1)], 1)
    w, x, y, z = (frame[c].to_numpy(float) for c in ("qw", "qx", "qy", "qz"))
    norm = np.sqrt(w * w + x * x + y * y + z * z)
    if (np.abs(norm - 1.0) > 1e-3).any():
        raise LogError(f"the quaternions are not unit quaternions (norms {norm.min():.3f}–{norm.max():.3f}): "
                       "is the order qw, qx, qy, qz?")
    w, x, y, z = w / norm, x / norm, y / norm, z / norm
    return np.stack([np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
                     np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
                     np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1)], 1)


def _unit(v, name: str) -> NDArray[np.float64]:
    v = np.asarray(v, dtype=float)
    n = np.linalg.norm(v)
    if v.shape != (3,) or not n:
        raise LogError(f"{name} must be a 3-D direction, got {v.tolist()}")
    return v / n


def project_log(frame, *, normal=(0.0, 0.0, 1.0), axis=(1.0, 0.0, 0.0), tool=(0.0, 0.0, 1.0),
                columns: str = "fx=Fx,fy=Fy,tau=Mz", orientation: str = "rpy", origin=(0.0, 0.0, 0.0),
                register: tuple | None = None):
    """A 3-D log as the planar robot-log schema (see the module docstring).

    Parameters
    ----------
    frame : DataFrame
        The 3-D log: ``time``, optional ``trial``, the position ``X, Y, Z`` [m], the orientation
        (``roll, pitch, yaw`` [rad] or ``qw, qx, qy, qz``) and the wrench's columns.
    normal, axis : 3-vectors
        The task plane's normal and its x axis, in the log's world frame (``axis`` is made
        orthogonal to ``normal``).
    tool : 3-vector
        The gripper's symmetry axis (the task's x_s) in the tool frame.
    columns : str
        The wrench's column map (:func:`parse_columns`).
    orientation : {"rpy", "quat"}
        How the orientation is logged.
    origin : 3-vector
        The plane's origin in the log's world [m] (replaced by ``register``'s measure).
    register : (trial, (x, y, phi)), optional
        The planar pose [m, m, rad] of the last row of ``trial``: the origin and the angle's zero
        are set so that this row has it.

    Returns
    -------
    DataFrame
        ``time``, ``trial`` (when logged), ``x, y, phi, fx, fy, tau`` and the log's other
        columns; ``attrs["projection"]`` records the plane, the map and the registration.
    """
    if orientation not in POSE_COLUMNS:
        raise LogError(f"orientation must be one of {', '.join(POSE_COLUMNS)}, got {orientation!r}")
    mapping = parse_columns(columns)
    need = ["time", *POSE_COLUMNS[orientation], *(c for _, c in mapping.values())]
    missing = [c for c in need if c not in frame.columns]
    if missing:
        raise LogError(f"the 3-D log has no column {', '.join(repr(c) for c in missing)} (it needs time, "
                       f"{', '.join(POSE_COLUMNS[orientation])} and the wrench map's columns)")
    n = _unit(normal, "normal")
    a = _unit(np.asarray(axis, float) - np.dot(axis, n) * n, "axis (its part in the plane)")
    b = np.cross(n, a)
    p = frame[["X", "Y", "Z"]].to_numpy(float)
    d = np.einsum("nij,j->ni", rotation_matrices(frame, orientation), _unit(tool, "tool"))
    x, y = (p - np.asarray(origin, float)) @ a, (p - np.asarray(origin, float)) @ b
    phi = np.arctan2(d @ b, d @ a)
    shift = np.zeros(3)
    if register is not None:
        trial, (rx, ry, rphi) = register
        trials = frame["trial"].astype(str).to_numpy() if "trial" in frame.columns else np.zeros(len(frame)).astype(str)
        rows = np.flatnonzero(trials == str(trial))
        if not len(rows):
            raise LogError(f"register: no trial {trial!r} in the log")
        k = rows[-1]
        shift = np.array([rx - x[k], ry - y[k], rphi - phi[k]])
        x, y, phi = x + shift[0], y + shift[1], np.angle(np.exp(1j * (phi + shift[2])))
    out = frame[[c for c in frame.columns if c not in need or c == "time"]].copy()
    out["x"], out["y"], out["phi"] = x, y, phi
    for name, (sign, column) in mapping.items():
        out[name] = sign * frame[column].to_numpy(float)
    out.attrs["projection"] = {"normal": n.tolist(), "axis": a.tolist(), "tool": list(map(float, tool)),
                               "columns": columns, "orientation": orientation,
                               "origin": (np.asarray(origin, float) - shift[0] * a - shift[1] * b).tolist(),
                               "angle_offset": float(shift[2])}
    return out
