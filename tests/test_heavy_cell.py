"""The heavier, less ideal cell: gravity on the peg, and a sensor that is offset, drifts and filters."""

from __future__ import annotations

import argparse

import numpy as np
import pytest

from contactbench.analytic import AnalyticClassifier
from contactbench.datasets import generate
from contactbench.datasets.cell import wrist_wrench
from contactbench.datasets.engines import open_cell
from contactbench.datasets.conditions import Conditions
from contactbench.datasets.payload import Payload, nominal_payload, outline_centroid, weight_wrench
from contactbench.datasets.robotlog import export_log, read_log
from contactbench.datasets.sensor import Sensor

HEAVY = Conditions(peg_mass=0.5)


@pytest.fixture(scope="module")
def heavy(tmp_path_factory):
    return generate(tmp_path_factory.mktemp("heavy") / "ds", 8, 3, conditions=HEAVY, progress=False)


@pytest.mark.parametrize("tilt", [0.0, 0.5, -0.7])
def test_the_wrist_reads_the_pegs_weight_at_every_angle_and_the_controller_holds_its_nominal_load(paper, tilt):
    g = paper.nominal_geometry()
    actual = Payload(0.5, (0.012, 0.003))
    q0 = np.array([0.0, 0.2, -np.pi / 2 + tilt])
    for compensated, still in ((None, False), (actual, True)):
        with open_cell(g, paper.mu, payload=actual, compensated=compensated) as cell:
            cell.reset(q0)
            for _ in range(800):
                _, applied = cell.step([0.0, 0.0, 0.0])
            q = cell.pose()
        # in free space the controller's force balances the weight alone (the damper at its steady sag)
        np.testing.assert_allclose(wrist_wrench(q, applied), actual.wrench(q[2:3])[0], atol=1e-3)
        moved = np.abs(q - q0)
        if still:                  # a controller told the true load holds the pose
            assert moved.max() < 1e-5
        else:                      # otherwise the damper sags at m G / B (about 12 mm/s here)
            assert moved[1] > 0.005


def test_the_sensed_wrench_carries_each_episodes_recorded_weight(heavy, paper):
    f = heavy.frame
    meta = {m["episode"]: m for m in heavy.meta["episodes_meta"]}
    box = np.array([paper.bounds.sensor_force, paper.bounds.sensor_force, paper.bounds.sensor_torque])
    nominal = nominal_payload(paper, HEAVY.peg_mass)
    masses = []
    for k, rows in f.groupby("episode"):
        p = meta[k]["payload"]
        masses.append(p["mass"])
        # drawn within the stated bounds
        assert abs(p["mass"] - HEAVY.peg_mass) <= HEAVY.mass_spread * HEAVY.peg_mass + 1e-12
        assert np.abs(np.subtract(p["com"], nominal.com)).max() <= HEAVY.com_spread + 0.007   # + the grasp's error
        weight = weight_wrench(rows["true_phi"].to_numpy(), p["mass"], p["com"])
        residual = rows[["fx", "fy", "tau"]].to_numpy() - weight - rows[["true_fx", "true_fy", "true_tau"]].to_numpy()
        assert (np.abs(residual) <= box * (1 + 1e-9)).all()       # what is left is the sensor's noise
    assert np.ptp(masses) > 0.01                                  # a mass per episode
    assert heavy.meta["conditions"] == Conditions(peg_mass=0.5).to_dict()     # and the engine, where not PyBullet


def test_weight_compensation_makes_the_analytic_classifier_sound_again(heavy, paper):
    X, y, e = heavy.X(trainable=True), heavy.y(trainable=True), heavy.episode(trainable=True)
    f = heavy.trainable()
    meta = {m["episode"]: m for m in heavy.meta["episodes_meta"]}
    model = AnalyticClassifier(paper).fit(X, y)
    idx = {s: i for i, s in enumerate(model.classes_)}

    def soundness(Z):
        return model.candidates(Z)[np.arange(len(y)), [idx[s] for s in y]].mean()

    exact = X.copy()
    for k in np.unique(e):
        r = e == k
        exact[r, 3:] -= weight_wrench(f["true_phi"].to_numpy()[r], **dict(zip(("peg_mass", "peg_com"),
                                                                             meta[k]["payload"].values())))
    assert soundness(X) < 0.5            # a 0.5 kg peg's weight is 49 sensor boxes
    assert soundness(exact) == 1.0       # the payload and the angle known exactly: the model holds


def test_read_log_with_peg_mass_removes_the_weight_a_simulated_log_carries(heavy, tmp_path):
    """The compensation a user runs on a real log (``classify --peg-mass --peg-com``), on the
    simulation's own weight: one episode exported as a robot log and read back with its payload."""
    k = int(heavy.frame["episode"].iloc[0])
    p = next(m["payload"] for m in heavy.meta["episodes_meta"] if m["episode"] == k)
    log = export_log(heavy, tmp_path / "log.csv")
    read = read_log(log, peg_mass=p["mass"], peg_com=p["com"])
    rows = heavy.frame["episode"].to_numpy() == k
    X = heavy.X()[rows]
    expected = X[:, 3:] - weight_wrench(X[:, 2], p["mass"], p["com"])     # the weight at the sensed angle
    np.testing.assert_allclose(read.sensed[rows, 3:], expected, atol=1e-9)
    np.testing.assert_allclose(read.sensed[rows, :3], X[:, :3], atol=1e-12)


def test_the_sensor_filters_at_its_bandwidth_and_drifts_linearly():
    dt = 1e-3
    sensor = Sensor(Conditions(noise="gaussian", noise_sigma=1e-12, bandwidth=10.0), np.ones(3), np.zeros(3),
                    np.array([0.5, -0.25, 0.01]), dt)
    rng = np.random.default_rng(0)
    sensor.track(np.zeros(3))
    tau = 1.0 / (2 * np.pi * 10.0)                 # the first-order filter's time constant
    for _ in range(int(round(tau / dt))):
        sensor.track(np.array([1.0, 2.0, 0.0]))
    # one time constant after a step the output has covered 1 - 1/e of it
    np.testing.assert_allclose(sensor.read(np.zeros(3), 0.0, rng)[:2], [0.632, 1.264], rtol=0.01)
    plain = Sensor(Conditions(noise="gaussian", noise_sigma=1e-12), np.ones(3), np.array([0.1, 0.0, 0.0]),
                   np.array([0.5, -0.25, 0.01]), dt)
    w = np.array([3.0, 1.0, 0.02])
    np.testing.assert_allclose(plain.read(w, 2.0, rng), w + [0.1, 0.0, 0.0] + 2.0 * np.array([0.5, -0.25, 0.01]),
                               atol=1e-9)


def test_a_drifting_filtered_sensor_is_recorded_and_lags(tmp_path, paper):
    cond = Conditions(drift=1.0, bandwidth=5.0)
    ds = generate(tmp_path / "ds", 3, 5, conditions=cond, progress=False)
    f = ds.frame
    box = np.array([paper.bounds.sensor_force, paper.bounds.sensor_force, paper.bounds.sensor_torque])
    for m in ds.meta["episodes_meta"]:
        drift = np.asarray(m["drift"])
        assert (np.abs(drift) <= box * cond.drift).all() and np.abs(drift).max() > 0
        rows = f[f["episode"] == m["episode"]]
        t = rows["time"].to_numpy()
        residual = rows[["fx", "fy", "tau"]].to_numpy() - np.outer(t, drift) - rows[["true_fx", "true_fy", "true_tau"]].to_numpy()
        # a 5 Hz filter lags the contact wrench: beyond the noise at the contacts' changes...
        assert (np.abs(residual) > box * 1.5).any()
        # ...and within it where the wrench holds still (free space at the start)
        assert (np.abs(residual[:3]) <= box * (1 + 1e-9)).all()


def test_the_heavy_cell_options_round_trip_through_the_command_line():
    from contactbench.cli.dataset import add_condition_arguments, conditions_from

    c = Conditions(noise="gaussian", noise_sigma=0.3, bias=2.0, sensed="wrist", deviation_scale=1.5, mu=0.2,
                   peg_mass=0.4, mass_spread=0.2, com_spread=0.003, drift=0.5, bandwidth=20.0, engine="mujoco")
    assert set(c.to_dict()) == set(Conditions.__dataclass_fields__)     # every field differs from its default
    parser = argparse.ArgumentParser()
    add_condition_arguments(parser)
    assert conditions_from(parser.parse_args(c.options())) == c
    assert Conditions(engine="pybullet").options() == [] and conditions_from(parser.parse_args([])) == Conditions()


def test_bad_heavy_cell_options_are_refused():
    with pytest.raises(ValueError, match="peg_mass"):
        Conditions(peg_mass=-0.1)
    with pytest.raises(ValueError, match="bandwidth"):
        Conditions(bandwidth=0.0)
    with pytest.raises(ValueError, match="mass_spread"):
        Conditions(mass_spread=1.0)


def test_an_execution_runs_in_the_heavy_cell(paper):
    from contactbench.execution.control import run_control
    from contactbench.execution.operators import OperatorSet

    class Down:
        def reset(self):
            pass

        def choose(self, obs):
            return ("down", obs.state, "plan", True, obs.state, 0)

    ops = OperatorSet.load()
    trace = run_control(paper, 0, 7, Down(), ops, conditions=Conditions(peg_mass=0.5))
    p = trace.setup.payload
    box = np.array([paper.bounds.sensor_force, paper.bounds.sensor_force, paper.bounds.sensor_torque])
    assert trace.periods > 20 and any(o.contacts for o in trace.observed)
    for o in trace.observed:     # the sensor reads the contact wrench, the weight and its noise
        assert (np.abs(o.sensed[3:] - o.wrench - p.wrench(o.pose[2:3])[0]) <= box * (1 + 1e-9)).all()
    assert trace.setup.compensated == nominal_payload(paper, 0.5)
    assert np.allclose(outline_centroid(paper.nominal_geometry()), nominal_payload(paper, 1.0).com)
