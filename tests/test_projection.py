"""3-D logs onto the task's plane (issue 46 §4): a planar log lifted into 3-D (a plane at an angle,
a tool axis, a wrench in other axes with signs, an unknown origin) comes back as it was."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from contactbench.cli.main import main
from contactbench.datasets.projection import parse_columns, project_log, rotation_matrices
from contactbench.datasets.robotlog import LogError, export_log


def _lift(planar: pd.DataFrame, orientation: str) -> pd.DataFrame:
    """The planar log as a 3-D cell would log it: the task plane is the world's X-Z plane seen from
    -Y, shifted by an origin; the tool's z axis is the gripper's symmetry axis; the sensor reports
    the planar fx along -Fz, fy along -Fx and tau about My."""
    origin = np.array([0.4, -0.2, 0.7])
    a, n = np.array([1.0, 0, 0]), np.array([0, -1.0, 0])
    b = np.cross(n, a)
    p = origin + np.outer(planar["x"], a) + np.outer(planar["y"], b)
    phi = planar["phi"].to_numpy()
    # the tool's z axis along (cos phi) a + (sin phi) b: a rotation about the plane's normal (-Y)
    # of a tool whose z points along a when phi = 0: pitch = pi/2 - phi about Y, seen from -Y
    pitch = np.pi / 2 - phi
    out = pd.DataFrame({"time": planar["time"], "trial": planar["trial"], "X": p[:, 0], "Y": p[:, 1], "Z": p[:, 2]})
    if orientation == "rpy":
        out["roll"], out["pitch"], out["yaw"] = 0.0, pitch, 0.0
    else:
        out["qw"], out["qx"], out["qy"], out["qz"] = np.cos(pitch / 2), 0.0, np.sin(pitch / 2), 0.0
    out["Fz"], out["Fx"], out["My"] = -planar["fx"], -planar["fy"], planar["tau"]
    out["Fy"], out["Mx"], out["Mz"] = 0.0, 0.0, 0.0
    out["label"] = planar["state"]
    return out, origin


@pytest.mark.parametrize("orientation", ["rpy", "quat"])
def test_a_lifted_log_projects_back_onto_the_plane(tiny_dataset, tmp_path, orientation):
    path = tmp_path / "planar.csv"
    export_log(tiny_dataset, path, split="test")
    planar = pd.read_csv(path)
    lifted, origin = _lift(planar, orientation)
    back = project_log(lifted, normal=(0, -1, 0), axis=(1, 0, 0), tool=(0, 0, 1), columns="fx=-Fz,fy=-Fx,tau=My",
                       orientation=orientation, origin=origin)
    for c in ("x", "y", "fx", "fy", "tau"):
        np.testing.assert_allclose(back[c], planar[c], atol=1e-9, err_msg=c)
    np.testing.assert_allclose(np.angle(np.exp(1j * (back["phi"] - planar["phi"]))), 0, atol=1e-9)
    assert (back["label"] == planar["state"]).all()                 # other columns pass through
    # the origin unknown: registered from the last row of a trial whose planar pose is known
    trial = planar["trial"].iloc[-1]
    last = planar[planar["trial"] == trial].iloc[-1]
    registered = project_log(lifted, normal=(0, -1, 0), axis=(1, 0, 0), tool=(0, 0, 1), columns="fx=-Fz,fy=-Fx,tau=My",
                             orientation=orientation, register=(trial, (last["x"], last["y"], last["phi"])))
    np.testing.assert_allclose(registered["x"], planar["x"], atol=1e-9)
    np.testing.assert_allclose(registered["y"], planar["y"], atol=1e-9)
    # the origin is measured in the plane (its offset along the normal changes no planar pose)
    moved = np.asarray(registered.attrs["projection"]["origin"]) - origin
    np.testing.assert_allclose([moved @ [1, 0, 0], moved @ [0, 0, 1]], 0, atol=1e-9)


def test_the_command_writes_a_log_classify_reads(tiny_dataset, trained, tmp_path):
    path = tmp_path / "planar.csv"
    export_log(tiny_dataset, path, split="test")
    planar = pd.read_csv(path)
    lifted, origin = _lift(planar, "rpy")
    lifted.to_csv(tmp_path / "3d.csv", index=False)
    out = tmp_path / "projected.csv"
    assert main(["project-log", str(tmp_path / "3d.csv"), "--out", str(out), "--normal", "0,-1,0", "--axis", "1,0,0",
                 "--columns", "fx=-Fz,fy=-Fx,tau=My", "--origin", ",".join(map(str, origin))]) == 0
    assert main(["classify", "--model", str(trained), "--log", str(out), "--out", str(tmp_path / "states.csv")]) == 0
    mine = pd.read_csv(tmp_path / "states.csv")
    direct = tmp_path / "direct.csv"
    planar.drop(columns=["state"]).to_csv(direct, index=False)
    assert main(["classify", "--model", str(trained), "--log", str(direct), "--out", str(tmp_path / "d.csv")]) == 0
    assert (mine["state"] == pd.read_csv(tmp_path / "d.csv")["state"]).mean() > 0.999
    assert main(["project-log", str(tmp_path / "3d.csv"), "--out", str(out)]) == 2     # not again: its own file


def test_bad_maps_and_orientations_are_one_line():
    with pytest.raises(LogError, match="fx=COLUMN"):
        parse_columns("fx:Fz,fy=Fx,tau=My")
    with pytest.raises(LogError, match="no column for tau"):
        parse_columns("fx=Fz,fy=Fx")
    frame = pd.DataFrame({"qw": [2.0], "qx": [0.0], "qy": [0.0], "qz": [0.0]})
    with pytest.raises(LogError, match="unit quaternions"):
        rotation_matrices(frame, "quat")
