"""A real robot's logs, read as they come: HIRO snap-assembly trials (HongminWu/HIRO_SA_DATA, ODbL
1.0; not shipped here — give the folder of your download), converted with contactbench's own
options, classified, calibrated, and their free/contact answer compared with the log's own phase
times.

    python benchmarks/real_logs.py --data PATH/HIRO_SA_DATA/REAL_HIRO_ONE_SA_SUCCESS [--trials 12] [--calibrate 50]

Each trial folder holds ``R_CartPos.dat`` (time, X, Y, Z [m], roll, pitch, yaw [rad] of the end
effector, 200 Hz), ``R_Torques.dat`` (time, Fx, Fy, Fz [N], Mx, My, Mz [N·m] in the end-effector
frame) and ``R_State.dat`` (the start times of the phases: approach, rotation, insertion, mated).
The steps, each a contactbench option:

1. the 3-D pose and wrench onto the paper task's plane (:func:`~contactbench.datasets.projection.project_log`):
   the world's X-Z plane seen from -Y, the tool's z axis as the gripper's symmetry axis (it points
   down in these logs, and the insertion force is along it), ``fx=-Fz, fy=Fx, tau=My`` — a choice of
   axes, not a measurement — and each
   trial registered from its last row, the mated pose, put at the task's seated pose (0, 0, -90°);
2. classified by ``analytic`` (trained on a generated dataset of the paper task), resampled from
   200 Hz to the model's 50 Hz, as ``classify`` does: plain, tared on each trial's first
   ``--calibrate`` samples, and calibrated on them (``--calibrate``);
3. scored per row inside the workspace: the free/contact agreement with the phases (free: the
   approach phase; contact: the others; a row no state is consistent with, ``none``, counts as
   contact), and the share of rows some state is consistent with; 95 % intervals over trials.

The snap fit is not the paper's peg and hole: only the free/contact answer is compared. Writes
``benchmarks/results/real_logs.json``.
"""

from __future__ import annotations

import argparse
import math
import tempfile
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

from contactbench.benchmarking import Benchmark, invocation
from contactbench.cli.main import main as cli
from contactbench.datasets import generate
from contactbench.datasets.projection import project_log
from contactbench.evaluation.intervals import estimate
from contactbench.evaluation.statistics import episode_sums, ratio_bootstrap
from contactbench.serving.classify import classify_log

RESULTS = Path(__file__).resolve().parents[1] / "benchmarks" / "results" / "real_logs.json"
PHASES = ("approach", "rotation", "insertion", "mated")
PLANE = {"normal": (0.0, -1.0, 0.0), "axis": (1.0, 0.0, 0.0), "tool": (0.0, 0.0, 1.0), "columns": "fx=-Fz,fy=Fx,tau=My"}
SEATED = (0.0, 0.0, -math.pi / 2)


def read_trial(folder: Path) -> pd.DataFrame:
    """One trial as a 3-D log: the pose and the wrench on their common time stamps, and its phase."""
    def table(name, columns):
        return pd.read_csv(folder / name, sep=r"\s+", header=None, names=columns, usecols=range(len(columns)))

    pose = table("R_CartPos.dat", ["time", "X", "Y", "Z", "roll", "pitch", "yaw"])
    wrench = table("R_Torques.dat", ["time", "Fx", "Fy", "Fz", "Mx", "My", "Mz"])
    frame = pd.merge_asof(pose.sort_values("time"), wrench.sort_values("time"), on="time", direction="nearest",
                          tolerance=0.0026).dropna()
    starts = np.loadtxt(folder / "R_State.dat").reshape(-1)
    frame["phase"] = np.asarray(PHASES, dtype=object)[np.clip(np.searchsorted(starts, frame["time"], side="right") - 1,
                                                              0, len(PHASES) - 1)]
    frame.insert(1, "trial", folder.name)
    return frame.drop_duplicates("time").reset_index(drop=True)


def agreement(frame: pd.DataFrame) -> dict:
    inside = (frame["state"] != "outside").to_numpy()
    free_ok = ((frame["state"] == "E0") == (frame["phase"] == "approach")).to_numpy()
    trial = pd.factorize(frame["trial"])[0]
    out = {"inside": float(inside.mean())}
    for name, hits in (("free_contact_agreement", free_ok), ("consistent", frame["consistent"].to_numpy(bool))):
        r = ratio_bootstrap({"m": [episode_sums(hits[inside], trial[inside])]}, n_boot=2000, seed=0)["methods"]["m"]
        out[name] = estimate(r)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", required=True, metavar="DIR", help="REAL_HIRO_ONE_SA_SUCCESS of your download")
    ap.add_argument("--trials", type=int, default=12)
    ap.add_argument("--calibrate", type=int, default=50, help="free samples per trial at the model's rate")
    ap.add_argument("--out", default=str(RESULTS))
    args = ap.parse_args()
    folders = sorted(p for p in Path(args.data).iterdir() if (p / "R_CartPos.dat").exists())[:args.trials]
    if not folders:
        raise SystemExit(f"no trial folder (with R_CartPos.dat) in {args.data}")
    with (Benchmark(args.out, invocation(ap, args, placeholders={"data": "DATA"})) as bench,
          tempfile.TemporaryDirectory() as tmp, warnings.catch_warnings(record=True) as said):
        warnings.simplefilter("always")
        planar = pd.concat([project_log(read_trial(f), **PLANE, register=(f.name, SEATED)) for f in folders],
                           ignore_index=True)
        ds = generate(Path(tmp) / "paper", 40, seed=0, workers=2, progress=False)
        assert cli(["train", "--data", str(ds.path), "--method", "analytic", "--out", str(Path(tmp) / "model")]) == 0
        bench.result = result = {
                  "source": "HongminWu/HIRO_SA_DATA, REAL_HIRO_ONE_SA_SUCCESS (ODbL 1.0)",
                  "trials": [f.name for f in folders], "rows": int(len(planar)), "projection": PLANE,
                  "phase_rows": {p: int((planar["phase"] == p).sum()) for p in PHASES}, "arms": {}}
        for name, kw in (("plain", {}), (f"tared on {args.calibrate}", {"bias": args.calibrate}),
                         (f"calibrated on {args.calibrate}", {"calibrate": args.calibrate})):
            frame, _ = classify_log(Path(tmp) / "model", planar, **kw)    # no state consistent: 'none', contact
            result["arms"][name] = {**agreement(frame), **({"calibration": frame.attrs["calibration"]}
                                                          if "calibration" in frame.attrs else {}),
                                    **({"resampled": frame.attrs["resampled"]} if "resampled" in frame.attrs else {})}
            print(name, {k: (round(v["value"], 3) if isinstance(v, dict) and "value" in v else v)
                         for k, v in result["arms"][name].items() if k not in ("calibration", "resampled")})
        result["warnings"] = sorted({str(w.message) for w in said if "contactbench" in str(w.filename)
                                     or w.category.__name__ == "LogWarning"})
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
