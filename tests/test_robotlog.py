"""Robot logs: the schema, the frames, bad logs, and train → classify end to end."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from contactbench.analytic import AnalyticClassifier
from contactbench.cli.main import main
from contactbench.serving.classify import classify_log
from contactbench.datasets.robotlog import LogError, export_log, from_sensor_frame, read_log, to_sensor_frame

POSE = (0.01, 0.12, math.radians(20.0))     # a sensor 12 cm up the fingers, 1 cm aside, turned 20°


def test_the_frame_conversion_is_a_rigid_change_of_frame():
    rng = np.random.default_rng(0)
    w = rng.normal(size=(50, 3))
    np.testing.assert_allclose(from_sensor_frame(to_sensor_frame(w, POSE), POSE), w, atol=1e-12)
    # a pure force through the sensor's origin has no torque there, and p × f about P_r
    f = np.array([[0.0, 2.0, 0.0]])
    got = from_sensor_frame(f, (0.05, 0.0, 0.0))
    assert got[0, 2] == pytest.approx(0.05 * 2.0)


def test_classify_an_exported_log_gives_the_classifier_s_answers(tiny_dataset, trained, tmp_path, paper, drawn):
    log = tmp_path / "log.csv"
    assert main(["export", "--data", str(tiny_dataset.path), "--out", str(log), "--split", "test",
                 "--sensor-pose", "0.01,0.12,20"]) == 0
    out = tmp_path / "states.csv"
    # the exported log carries the true state: classify refuses to overwrite it, naming --prefix
    with pytest.raises(LogError, match=r"already has the column\(s\) 'state'.*--prefix"):
        classify_log(trained, log, sensor_pose=POSE)
    assert main(["classify", "--model", str(trained), "--log", str(log), "--out", str(out),
                 "--sensor-pose", "0.01,0.12,20"]) == 2
    assert not out.exists()
    assert main(["classify", "--model", str(trained), "--log", str(log), "--out", str(out),
                 "--sensor-pose", "0.01,0.12,20", "--prefix", "pred_", "--plot", str(tmp_path / "t.png")]) == 0
    got = pd.read_csv(out)
    rows = tiny_dataset.rows("test")
    X, y = tiny_dataset.X("train", trainable=True), tiny_dataset.y("train", trainable=True)
    expected = AnalyticClassifier(paper).fit(X, y).predict(rows[["x", "y", "phi", "fx", "fy", "tau"]].to_numpy())
    assert (got["pred_state"].to_numpy() == expected).all()
    assert (got["state"].to_numpy() == rows["state"].to_numpy()).all()            # the truth is kept
    assert (got["state"] != got["pred_state"]).any()                               # and it is not the answer
    assert {"pred_top1", "pred_p1", "pred_candidates", "step", "trial"} <= set(got.columns)   # extra columns pass
    # the timeline: the first trial's estimated states, in the order they first occur, over its wrench
    (fig,) = drawn
    first = got[got["trial"] == got["trial"].iloc[0]]
    states_axis, wrench_axis = fig.axes
    assert [t.get_text() for t in states_axis.get_yticklabels()] == list(dict.fromkeys(first["pred_state"]))
    assert len(states_axis.collections[0].get_offsets()) == len(first)
    assert np.allclose(wrench_axis.lines[0].get_ydata(), first["fx"])
    assert (tmp_path / "t.png").read_bytes()[:4] == b"\x89PNG"


def test_a_biased_sensor_is_zeroed_on_each_trial_s_free_start(tiny_dataset, trained, tmp_path):
    log = tmp_path / "biased.parquet"
    export_log(tiny_dataset, log, sensor_pose=POSE, bias=(0.8, -0.5, 0.02), split="test")
    plain = read_log(pd.read_parquet(log).assign(fx=lambda f: f.fx - 0.8, fy=lambda f: f.fy + 0.5,
                                                 tau=lambda f: f.tau - 0.02), sensor_pose=POSE).sensed
    zeroed = read_log(log, sensor_pose=POSE, bias=5).sensed
    # the first samples are free space: the bias comes out up to the noise's mean over 5 samples
    assert np.abs(zeroed[:, 3:5] - plain[:, 3:5]).max() < 0.1
    raw = read_log(log, sensor_pose=POSE).sensed
    assert np.abs(raw[:, 3:5] - plain[:, 3:5]).max() > 0.4
    # one row at a time, the live converter zeroes every row as the whole log is zeroed
    from contactbench.datasets.robotlog import LiveConverter

    live = LiveConverter(sensor_pose=POSE, bias=5)
    rows = pd.read_parquet(log)
    one_by_one = np.array([live.convert(r)[1] for r in rows.to_dict("records")])
    assert np.allclose(one_by_one, zeroed, atol=1e-12)
    assert np.allclose(zeroed[0, 3:6], 0.0)        # a trial's first row is its own offset
    # without the bias, row by row is the batch conversion to the bit
    live = LiveConverter(sensor_pose=POSE)
    assert np.array_equal(np.array([live.convert(r)[1] for r in rows.to_dict("records")]), raw)
    # and the tared converter's untared twin is that conversion too (the stream tares after resampling)
    untared = LiveConverter(sensor_pose=POSE, bias=5).untared()
    assert np.array_equal(np.array([untared.convert(r)[1] for r in rows.to_dict("records")]), raw)


def test_bad_logs_are_named_and_nothing_is_written(tmp_path, trained):
    good = pd.DataFrame({"time": [0.0, 0.02, 0.04], "x": [0.0] * 3, "y": [0.1] * 3, "phi": [-1.5] * 3,
                         "fx": [0.0] * 3, "fy": [0.0] * 3, "tau": [0.0] * 3})
    with pytest.raises(LogError, match="no column 'tau'"):
        read_log(good.drop(columns="tau"))
    with pytest.raises(LogError, match=r"1 rows have NaN or inf values \(rows \[1\]"):
        read_log(good.assign(fx=[0.0, np.nan, 0.0]))
    assert read_log(good.assign(fx=[0.0, np.inf, 0.0]), skip_bad=True).dropped == 1
    with pytest.raises(LogError, match="time does not increase within a trial at rows \\[2\\]"):
        read_log(good.assign(time=[0.0, 0.02, 0.01]))
    with pytest.raises(LogError, match="looks like degrees"):
        read_log(good.assign(phi=[-90.0] * 3))
    assert read_log(good.assign(phi=[-90.0] * 3), angles="deg").sensed[0, 2] == pytest.approx(-math.pi / 2)
    path = tmp_path / "bad.csv"
    good.assign(fx=[0.0, np.nan, 0.0]).to_csv(path, index=False)
    assert main(["classify", "--model", str(trained), "--log", str(path)]) == 2
    assert not (tmp_path / "bad.states.csv").exists()
    # a model trained for another task than the cell's
    good.to_csv(path, index=False)
    assert main(["classify", "--model", str(trained), "--log", str(path), "--task", "chamfered"]) == 2
    assert not (tmp_path / "bad.states.csv").exists()
    assert main(["classify", "--model", str(trained), "--log", str(path), "--task", "paper"]) == 0


def test_the_peg_s_weight_is_removed_at_every_gripper_angle():
    """A 0.5 kg peg whose centre of mass is 6 cm out along the gripper's x axis: the logged
    wrench is the contact wrench plus its weight, which turns with phi; --peg-mass removes it."""
    from contactbench.datasets.robotlog import weight_wrench

    phi = np.radians([-90.0, -60.0, -120.0, -45.0])
    contact = np.array([[0.0, 0.0, 0.0], [1.0, -0.5, 0.01], [0.3, 0.2, -0.02], [0.0, 0.0, 0.0]])
    w = weight_wrench(phi, 0.5, (0.06, 0.0))
    # at phi = -90° the gripper's x axis points down: the weight pulls along +x, no moment
    assert w[0] == pytest.approx([0.5 * 9.81, 0.0, 0.0], abs=1e-12)
    assert np.linalg.norm(w[:, :2], axis=1) == pytest.approx([0.5 * 9.81] * 4)
    log = pd.DataFrame({"time": np.arange(4) * 0.02, "x": 0.0, "y": 0.1, "phi": phi,
                        "fx": (contact + w)[:, 0], "fy": (contact + w)[:, 1], "tau": (contact + w)[:, 2]})
    read = read_log(log, peg_mass=0.5, peg_com=(0.06, 0.0))
    assert read.sensed[:, 3:] == pytest.approx(contact, abs=1e-12)
    assert not np.allclose(read_log(log).sensed[:, 3:], contact)
    with pytest.raises(LogError, match="peg_mass"):
        read_log(log, peg_mass=-1.0)


def test_the_reference_log_converts_back_to_the_simulator_s_wrench():
    """tests/data/reference-log.csv: four simulated episodes written in the robot-log schema with
    the sensor 12 cm up the fingers, 1 cm aside, turned 20°, and a different bias per trial
    (columns gripper_* and bias_* keep what the conversion must undo)."""
    from pathlib import Path

    path = Path(__file__).parent / "data" / "reference-log.csv"
    log = pd.read_csv(path)
    truth = log[["gripper_fx", "gripper_fy", "gripper_tau"]].to_numpy()
    # with the biases known, the conversion is exact
    known = log.assign(fx=log.fx - log.bias_fx, fy=log.fy - log.bias_fy, tau=log.tau - log.bias_tau)
    np.testing.assert_allclose(read_log(known, sensor_pose=POSE).sensed[:, 3:], truth, atol=1e-12)
    # zeroed on each trial's first 5 samples (free space): the bias comes out up to the noise's mean
    read = read_log(path, sensor_pose=POSE, bias=5)
    assert (log.groupby("trial").head(5)["state"] == "E0").all()
    assert np.abs(read.sensed[:, 3:5] - truth[:, :2]).max() < 0.1
    assert np.abs(read_log(path, sensor_pose=POSE).sensed[:, 3:5] - truth[:, :2]).max() > 0.3   # the bias is real
    assert {"state", "gripper_fx"} <= set(read.frame.columns)                                 # extra columns pass


@pytest.mark.slow
def test_a_stream_gives_classify_s_states_row_by_row(tiny_dataset, tmp_path):
    """stdin: the exported log's rows through the model's online form give the batch states
    (a history method: the filter restarts at each trial); UDP on 127.0.0.1 gives the same."""
    import io
    import socket
    import subprocess
    import sys
    import time

    from contactbench.serving.stream import classify_stream, stdin_rows
    from contactbench.datasets.robotlog import LiveConverter

    model = tmp_path / "hmm"
    assert main(["train", "--data", str(tiny_dataset.path), "--method", "analytic+hmm", "--out", str(model)]) == 0
    log = tmp_path / "log.csv"
    assert main(["export", "--data", str(tiny_dataset.path), "--out", str(log), "--split", "test",
                 "--sensor-pose", "0.01,0.12,20"]) == 0
    batch = tmp_path / "batch.csv"
    assert main(["classify", "--model", str(model), "--log", str(log), "--out", str(batch),
                 "--sensor-pose", "0.01,0.12,20", "--prefix", "pred_"]) == 0
    expected = pd.read_csv(batch)["pred_state"].tolist()
    answers = list(classify_stream(model, stdin_rows(io.StringIO(log.read_text())),
                                   LiveConverter(sensor_pose=POSE)))
    assert [a["state"] for a in answers] == expected
    assert all(a["latency_us"] > 0 for a in answers)
    # a bad row is answered 'bad' and the stream goes on
    rows = list(stdin_rows(io.StringIO(log.read_text())))[:3]
    rows[1] = {**rows[1], "fx": "nan"}
    out = list(classify_stream(model, rows, LiveConverter(sensor_pose=POSE)))
    assert [a["state"] == "bad" for a in out] == [False, True, False] and "NaN" in out[1]["error"]

    # UDP: the command in a subprocess, datagrams from here
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    proc = subprocess.Popen([sys.executable, "-m", "contactbench.cli.main", "stream", "--model", str(model),
                             "--udp", f"127.0.0.1:{port}", "--sensor-pose", "0.01,0.12,20"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        listening = ""
        while "listening" not in listening and time.monotonic() < deadline:
            listening = proc.stderr.readline()
        assert "listening" in listening
        frame = pd.read_csv(log).head(60)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as udp:
            for row in frame[["time", "trial", "x", "y", "phi", "fx", "fy", "tau"]].itertuples(index=False):
                udp.sendto(",".join(repr(float(v)) if not isinstance(v, (int, np.integer)) else str(v)
                                    for v in row).encode(), ("127.0.0.1", port))
                time.sleep(0.002)
            udp.sendto(b"END", ("127.0.0.1", port))
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        proc.kill()
    lines = stdout.strip().splitlines()
    assert lines[0] == "time,trial,state,p,latency_us" and len(lines) == 61
    assert [line.split(",")[2] for line in lines[1:]] == expected[:60]
    assert "rows/s at the 99th percentile" in stderr


def test_negative_offsets_are_taken_as_values_not_options():
    """A sensor mounted left of P_r has a negative offset: ``--sensor-pose -0.012,0.008,15``
    (argparse alone reads it as an unknown option) and the ``=`` form give the same value."""
    from contactbench.cli.main import _joined_number_lists, build_parser

    base = ["classify", "--model", "m", "--log", "l.csv"]
    for argv in (base + ["--sensor-pose", "-0.012,0.008,15", "--peg-com", "-0.01,-0.02", "--tare", "5"],
                 base + ["--sensor-pose=-0.012,0.008,15", "--peg-com=-0.01,-0.02", "--tare", "5"]):
        args = build_parser().parse_args(_joined_number_lists(argv))
        assert args.sensor_pose == pytest.approx((-0.012, 0.008, math.radians(15.0)))
        assert args.peg_com == pytest.approx((-0.01, -0.02)) and args.bias == 5
    with pytest.raises(SystemExit):       # without the joining, argparse refuses it
        build_parser().parse_args(base + ["--sensor-pose", "-0.012,0.008,15"])


def test_the_degrees_message_gives_the_range_with_its_sign():
    log = pd.DataFrame({"time": [0.0, 0.02], "x": 0.0, "y": 0.1, "phi": [-103.3, -71.6], "fx": 0.0, "fy": 0.0,
                        "tau": 0.0})
    with pytest.raises(LogError, match=r"phi runs from -103\.3 to -71\.6"):
        read_log(log)
