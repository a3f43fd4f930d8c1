"""The analytic classifier in the heavier cell: gravity on the peg, and a sensor that is offset,
drifts and filters — its soundness and accuracy after each compensation a user can run.

    python benchmarks/heavy_cell.py [--episodes 200] [--seed 13] [--masses 0.05,0.5] [--workers 2]

For each peg mass (kg) two datasets of the paper's task are generated (the same seed):

* ``gravity``: ``--peg-mass M`` with the default spreads (mass within ±10 %, centre of mass within
  ±2 mm per axis of the actual outline's centroid), the sensor otherwise ideal;
* ``gravity+sensor``: also ``--offset 2 --drift 0.2 --bandwidth 10``: an offset up to twice the
  sensor box, a drift up to 0.2 boxes per second (0.02 N/s and 0.2 mN·m/s for the paper's box:
  about one box over a 5 s episode, so a tare at the start cannot hold it), and a 10 Hz
  first-order filter (a 16 ms lag, about one sample at 50 Hz).

The plain analytic classifier (``analytic``, the task's box) is fitted on the training split and
scored on the test split after each compensation:

* ``none``: the raw reading;
* ``nominal weight``: ``read_log(peg_mass=M, peg_com=nominal)`` — what ``classify --peg-mass M
  --peg-com CX CY`` runs, with the nominal payload at the sensed angle;
* ``nominal weight + tare``: that, then ``analytic+tare`` (a free-space tare over the first 3
  samples, its doubled box);
* ``actual weight``: each episode's own payload (from ``dataset.json``) at the sensed angle: a
  payload identified perfectly, the sensed angle still off by the robot's error;
* ``actual weight, true angle``: the simulation's own check (the model holds: soundness 1 on the
  gravity data);
* ``actual weight, true angle + tare``: that, tared: what is left is the sensor's drift after the
  tare and its filter's lag.

Soundness (the true state among the candidates) and accuracy, with percentile intervals over
test episodes (2000 draws); ``residual_p99`` is the 99th percentile of ``|sensed − contact
wrench|`` per axis after the compensation, the tare included (the sensor box a model would need
to stay sound).
Writes ``benchmarks/results/heavy_cell.json``; each dataset's scores are a part (a stopped run
resumes).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from contactbench import Task
from contactbench.analytic import AnalyticClassifier
from contactbench.analytic.tare import DEFAULT_TARE_SAMPLES, TaredClassifier
from contactbench.datasets import generate
from contactbench.datasets.conditions import Conditions
from contactbench.datasets.payload import nominal_payload, weight_wrench
from contactbench.datasets.robotlog import export_log, read_log
from contactbench.benchmarking import Benchmark, invocation
from contactbench.evaluation.intervals import difference, estimate
from contactbench.evaluation.statistics import episode_sums, ratio_bootstrap
from contactbench.taring import tare

RESULTS = Path(__file__).resolve().parents[1] / "benchmarks" / "results" / "heavy_cell.json"
SENSOR = {"bias": 2.0, "drift": 0.2, "bandwidth": 10.0}
COMPENSATIONS = ("none", "nominal weight", "nominal weight + tare", "actual weight", "actual weight, true angle",
                 "actual weight, true angle + tare")


def _compensated(ds, split: str, mass: float) -> dict[str, np.ndarray]:
    """The split's sensed rows under each compensation but the tare (which is the classifier's)."""
    rows = ds.trainable(split)
    X, e = ds.X(split, trainable=True), ds.episode(split, trainable=True)
    nominal = nominal_payload(ds.task, mass)
    with tempfile.TemporaryDirectory() as tmp:
        log = export_log(ds, Path(tmp) / "log.parquet", split=split)
        read = read_log(log, peg_mass=nominal.mass, peg_com=nominal.com)
    # the log holds every row of the split, the classifier only the trainable ones
    every = ds.rows(split)
    keep = every.index.isin(rows.index)
    nominal_rows = read.sensed[keep]
    assert np.allclose(nominal_rows[:, :3], X[:, :3])
    payloads = {m["episode"]: m["payload"] for m in ds.meta["episodes_meta"]}
    actual, true_angle = X.copy(), X.copy()
    phi_true = rows["true_phi"].to_numpy()
    for k in np.unique(e):
        r, p = e == k, payloads[k]
        actual[r, 3:] -= weight_wrench(X[r, 2], p["mass"], p["com"])
        true_angle[r, 3:] -= weight_wrench(phi_true[r], p["mass"], p["com"])
    return {"none": X, "nominal weight": nominal_rows, "nominal weight + tare": nominal_rows,
            "actual weight": actual, "actual weight, true angle": true_angle,
            "actual weight, true angle + tare": true_angle}


def _score(ds, mass: float) -> dict:
    task = ds.task
    train, test = _compensated(ds, "train", mass), _compensated(ds, "test", mass)
    y, e = ds.y("train", trainable=True), ds.episode("train", trainable=True)
    yt, et = ds.y("test", trainable=True), ds.episode("test", trainable=True)
    truth = ds.trainable("test")[["true_fx", "true_fy", "true_tau"]].to_numpy()
    eps = np.unique(et)
    sound, right, residual = {}, {}, {}
    for name in COMPENSATIONS:
        tared = name.endswith("tare")
        model = (TaredClassifier(task=task).fit(train[name], y, episode=e) if tared
                 else AnalyticClassifier(task).fit(train[name], y))
        kw = {"episode": et} if tared else {}
        cand = model.candidates(test[name], **kw)
        idx = {s: i for i, s in enumerate(model.classes_)}
        sound[name] = [episode_sums(cand[np.arange(len(yt)), [idx[s] for s in yt]], et, episodes=eps)]
        right[name] = [episode_sums(model.predict(test[name], **kw) == yt, et, episodes=eps)]
        seen = tare(test[name][:, 3:], et, DEFAULT_TARE_SAMPLES) if tared else test[name][:, 3:]
        residual[name] = np.percentile(np.abs(seen - truth), 99, axis=0).tolist()
    out: dict = {}
    for metric, sums in (("soundness", sound), ("accuracy", right)):
        stats = ratio_bootstrap(sums, n_boot=2000, reference="none")
        for name, v in stats["methods"].items():
            out.setdefault(name, {})[metric] = {**estimate(v), **({"to_none": difference(v)} if "diff" in v else {})}
    for name in COMPENSATIONS:
        out[name]["residual_p99"] = residual[name]
    return {"test_rows": int(len(yt)), "test_episodes": int(len(eps)), "compensations": out}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--episodes", type=int, default=200)
    ap.add_argument("--seed", type=int, default=13)
    ap.add_argument("--masses", default="0.05,0.5", help="peg masses [kg], comma-separated")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default=str(RESULTS))
    args = ap.parse_args()
    box = Task.paper().bounds
    with Benchmark(args.out, invocation(ap, args)) as bench:
        runs: dict = {}
        for mass in (float(m) for m in args.masses.split(",")):
            for label, extra in (("gravity", {}), ("gravity+sensor", SENSOR)):
                runs.setdefault(f"{mass:g} kg", {})[label] = bench.part(
                    f"{label} {mass:g} kg", lambda: _dataset_scores(args, mass, label, Conditions(peg_mass=mass, **extra)))
        bench.result = {"sensor_box": [box.sensor_force, box.sensor_force, box.sensor_torque],
                        "robot_angle_bound_rad": box.robot_angle,
                        "spreads": {k: getattr(Conditions(), k) for k in ("mass_spread", "com_spread")}, "sensor": SENSOR,
                        "runs": runs}


def _dataset_scores(args: argparse.Namespace, mass: float, label: str, cond: Conditions) -> dict:
    """One dataset generated and scored after each compensation."""
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        ds = generate(Path(tmp) / "ds", args.episodes, args.seed, workers=args.workers, conditions=cond, progress=False)
        seconds = time.perf_counter() - t0
        scores = {"conditions": cond.to_dict(), "generation_seconds": seconds, **_score(ds, mass)}
    for name, v in scores["compensations"].items():
        print(f"{mass:g} kg {label:<15} {name:<26} sound {v['soundness']['value']:.3f} "
              f"acc {v['accuracy']['value']:.3f}  residual p99 " + " ".join(f"{r:.4f}" for r in v["residual_p99"]))
    return scores


if __name__ == "__main__":
    main()
