"""A robot log that reads but looks wrong is said, with its likely cause and the option that fixes
it, or refused with --strict; a row no state is consistent with is said too (issue 46 §1-2)."""

from __future__ import annotations

import warnings

import numpy as np
import pandas as pd
import pytest

from contactbench.cli.main import main
from contactbench.datasets.robotlog import LogError, export_log
from contactbench.serving.classify import NONE, LogWarning, classify_log


@pytest.fixture(scope="module")
def log(tiny_dataset, tmp_path_factory):
    """The tiny dataset's test split as a robot log, its true state renamed (the log's own column)."""
    path = tmp_path_factory.mktemp("log") / "log.csv"
    export_log(tiny_dataset, path, split="test")
    return pd.read_csv(path).rename(columns={"state": "true_state"})


def _said(trained, frame, **kw) -> list[str]:
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        classify_log(trained, frame, **kw)
    return [str(w.message) for w in seen if issubclass(w.category, LogWarning)]


def _first_trial(frame):
    return frame[frame["trial"] == frame["trial"].iloc[0]].copy()


def test_a_clean_log_says_nothing(trained, log):
    assert _said(trained, log) == []


@pytest.mark.parametrize("case, said", [
    ("millimetres", "look like millimetres; give them in metres"),
    ("millinewtons", "look like millinewtons"),
    ("offset", "--tare K"),
    ("gap", "gap(s) in the time stamps"),
    ("jitter", "jitters"),
    ("jump", "jump(s) of the pose"),
    ("frame", "outside the task's workspace: the positions' unit, the frame"),
])
def test_a_log_that_looks_wrong_is_said_and_refused_when_strict(trained, log, case, said, tmp_path):
    f = log.copy()
    rng = np.random.default_rng(0)
    if case == "millimetres":
        f[["x", "y"]] *= 1000.0
    elif case == "millinewtons":
        f[["fx", "fy", "tau"]] *= 1000.0
    elif case == "offset":
        f["fx"] += 3.0
    elif case == "gap":
        later = f["trial"] == f["trial"].iloc[0]
        f.loc[later & (f.index >= f.index[later][len(f[later]) // 2]), "time"] += 1.0
    elif case == "jitter":
        f["time"] += rng.uniform(-0.006, 0.006, len(f)) * (f.groupby("trial").cumcount() > 0)
        f = f.sort_values(["trial", "time"], kind="stable")
    elif case == "jump":
        first = f.index[f["trial"] == f["trial"].iloc[0]]
        f.loc[first[len(first) // 2]:first[-1], "x"] += 0.05
    elif case == "frame":
        f["y"] += 0.5
    lines = _said(trained, f)
    assert any(said in line for line in lines), lines
    with pytest.raises(LogError, match="--strict"):
        classify_log(trained, f, strict=True)
    path = tmp_path / "log.csv"
    f.to_csv(path, index=False)
    assert main(["classify", "--model", str(trained), "--log", str(path), "--strict"]) == 2
    assert not (tmp_path / "log.states.csv").exists()


def test_a_row_no_state_is_consistent_with_says_so(trained, log):
    f = log.copy()
    f["fx"] += 0.5                          # five sensor boxes of offset: the force test fails in free space
    frame, _ = classify_log(trained, f)
    bad = ~frame["consistent"].to_numpy(bool)
    assert bad.mean() > 0.3
    assert (frame["state"][bad] == NONE).all() and NONE not in set(frame["state"][~bad])
    assert set(frame["top1"][bad]) <= set(trained_states(trained))       # the fallback is still there
    kept, _ = classify_log(trained, f, fallback=True)
    assert (kept["state"][bad] == frame["top1"][bad]).all()


def trained_states(trained):
    from contactbench.serving.models import load_trained

    return load_trained(trained)[0].classes_


@pytest.mark.slow
def test_a_labelled_log_is_a_test_set_and_training_data_for_compare(tiny_dataset, log, tmp_path):
    """A real cell's labelled log (the schema plus state): scored beside the generated test split
    (--ood LOG), and trained on, split by trial (--data LOG --task); a state outside the catalogue
    is refused by name."""
    import json

    labelled = tmp_path / "labelled.csv"
    log.rename(columns={"true_state": "state"}).to_csv(labelled, index=False)
    out = tmp_path / "cmp"
    assert main(["compare", "--data", str(tiny_dataset.path), "--ood", str(labelled), "--methods", "analytic",
                 "--out", str(out), "--no-efficiency", "--tracking-uri", f"sqlite:///{tmp_path / 'm.db'}"]) == 0
    results = json.loads((out / "results.json").read_text())
    assert results["ood"]["deviations"] == "log" and results["ood"]["rows"] > 0
    # the log's rows are the test split's own rows: the same accuracy as the generated test split
    m = results["methods"]["analytic"]["metrics"]
    assert m["ood_accuracy"] == pytest.approx(m["accuracy"], abs=1e-9)
    out2 = tmp_path / "cmp2"
    assert main(["compare", "--data", str(labelled), "--task", "paper", "--methods", "analytic", "--out", str(out2),
                 "--no-efficiency", "--tracking-uri", f"sqlite:///{tmp_path / 'm.db'}"]) == 0
    rows = json.loads((out2 / "results.json").read_text())["rows"]
    assert rows["train"] > 0 and rows["test"] > 0
    wrong = tmp_path / "wrong.csv"
    log.rename(columns={"true_state": "state"}).assign(state="E99").to_csv(wrong, index=False)
    from contactbench.datasets.labelled import labelled_log
    from contactbench.task import Task

    with pytest.raises(LogError, match="E99"):
        labelled_log(wrong, Task.paper())


def test_a_log_at_another_rate_is_classified_at_the_model_s(trained, log):
    """A log at 200 Hz (the 50 Hz rows with three interpolated rows between each two) answers each
    logged row with the model's answer at 50 Hz: the rows at the 50 Hz times as the 50 Hz log does,
    the others as the last 50 Hz sample before them; --bias counts samples at 50 Hz."""
    f = _first_trial(log).reset_index(drop=True)
    t = f["time"].to_numpy()
    fine = np.linspace(t[0], t[-1], 4 * (len(t) - 1) + 1)
    dense = pd.DataFrame({c: np.interp(fine, t, f[c].to_numpy()) for c in ("time", "x", "y", "phi", "fx", "fy", "tau")})
    dense["trial"] = f["trial"].iloc[0]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LogWarning)
        coarse, _ = classify_log(trained, f, bias=3)
        answered, _ = classify_log(trained, dense, bias=3)
        own, _ = classify_log(trained, dense, bias=3, rate=0)
    assert answered.attrs["resampled"]["to_hz"] == pytest.approx(50.0)
    expected = np.repeat(coarse["state"].to_numpy(), 4)[:len(dense)]
    assert (answered["state"].to_numpy() == expected).all()
    assert "resampled" not in own.attrs and (own["state"].to_numpy() != expected).any()   # the tare's 3 samples at 200 Hz


def test_a_labelled_log_at_another_rate_is_read_at_the_study_s(log, tmp_path):
    """A labelled log at 200 Hz read at 50 Hz gives the 50 Hz log's rows: the sensed rows at the
    50 Hz times, each labelled with the state logged at or before it, tared over 50 Hz samples."""
    from contactbench.datasets.labelled import labelled_log
    from contactbench.task import Task

    f = _first_trial(log).reset_index(drop=True).rename(columns={"true_state": "state"})
    t = f["time"].to_numpy()
    fine = np.linspace(t[0], t[-1], 4 * (len(t) - 1) + 1)
    dense = pd.DataFrame({c: np.interp(fine, t, f[c].to_numpy()) for c in ("time", "x", "y", "phi", "fx", "fy", "tau")})
    dense["trial"], dense["state"] = f["trial"].iloc[0], np.repeat(f["state"].to_numpy(), 4)[:len(fine)]
    coarse, fast = tmp_path / "coarse.csv", tmp_path / "fast.csv"
    f.to_csv(coarse, index=False)
    dense.to_csv(fast, index=False)
    task = Task.paper()
    want = labelled_log(coarse, task, reading={"bias": 3}, rate=50.0)
    got = labelled_log(fast, task, reading={"bias": 3}, rate=50.0)
    assert "resampled" not in want.meta and got.meta["resampled"]["to_hz"] == pytest.approx(50.0)
    assert got.meta["rate"] == pytest.approx(50.0) and got.meta["resampled"]["from_hz"] == pytest.approx(200.0)
    cols = ["time", "x", "y", "phi", "fx", "fy", "tau"]
    np.testing.assert_allclose(got.frame[cols].to_numpy(), want.frame[cols].to_numpy(), atol=1e-9)
    assert (got.frame["state"].to_numpy() == want.frame["state"].to_numpy()).all()
    own = labelled_log(fast, task, reading={"bias": 3})                  # at its own rate: every logged row
    assert len(own.frame) == len(dense) and own.meta["rate"] == pytest.approx(200.0)


def _noisy(log, seed=0):
    """The log with a sensor noisier than the task's box (real-sized: ±0.5 N, ±10 mN·m, ten boxes)
    and an offset of 0.3 N, as a real F/T sensor in free motion."""
    f = log.copy()
    rng = np.random.default_rng(seed)
    f[["fx", "fy"]] += rng.uniform(-0.5, 0.5, (len(f), 2)) + 0.3
    f["tau"] += rng.uniform(-0.01, 0.01, len(f))
    return f


def free_contact_agreement(frame) -> float:
    inside = frame["state"] != "outside"
    return float(np.mean((frame["state"][inside] == "E0") == (frame["true_state"][inside] == "E0")))


def test_calibration_measures_the_sensor_and_restores_the_free_contact_answer(trained, log):
    f = _noisy(log)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LogWarning)
        plain, _ = classify_log(trained, f, fallback=True)
        tared, _ = classify_log(trained, f, bias=5, fallback=True)
        calibrated, _ = classify_log(trained, f, calibrate=5, fallback=True)
    c = calibrated.attrs["calibration"]
    assert c["samples"] == 5 and c["sensor_force"] > 0.3 and c["sensor_torque"] > 0.005   # the noise, measured
    agree = {name: free_contact_agreement(frame) for name, frame in
             (("plain", plain), ("tared", tared), ("calibrated", calibrated))}
    assert agree["calibrated"] > agree["tared"] and agree["calibrated"] > agree["plain"] and agree["calibrated"] > 0.9, agree
    assert calibrated["consistent"].mean() > plain["consistent"].mean()


def test_the_stream_answers_as_classify_at_another_rate_and_calibrated(trained, log):
    """One row at a time, a 200 Hz trial is resampled online to the model's 50 Hz and tared there,
    and calibrated on its first samples: the states classify gives the whole log (a trial at the
    model's own rate goes through as it is)."""
    from contactbench.datasets.robotlog import LiveConverter
    from contactbench.serving.stream import classify_stream

    f = _first_trial(log).reset_index(drop=True)
    t = f["time"].to_numpy()
    fine = np.linspace(t[0], t[-1], 4 * (len(t) - 1) + 1)
    dense = pd.DataFrame({c: np.interp(fine, t, f[c].to_numpy()) for c in ("time", "x", "y", "phi", "fx", "fy", "tau")})
    dense["trial"] = f["trial"].iloc[0]
    noisy = _noisy(dense)

    def streamed(frame, **kw):
        rows = ({k: str(v) for k, v in r.items()} for r in frame.to_dict("records"))
        return [a["state"] for a in classify_stream(trained, rows, LiveConverter(), **kw)]

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LogWarning)
        for frame, kw in ((f, {"tare": 3}), (dense, {"tare": 3}), (noisy, {"calibrate": 5})):
            batch, _ = classify_log(trained, frame, fallback=True, **({"bias": 3} if "tare" in kw else kw))
            online = streamed(frame, **kw)
            agree = np.mean(np.asarray(online) == batch["state"].to_numpy())
            # calibrated: the rows before the box is measured are answered with the task's box
            assert agree > (0.9 if "calibrate" in kw else 0.999), (kw, agree)
