"""What the careful user's analytic methods cost on the model's own data, from a finished study.

    python benchmarks/careful_analytic_cost.py --study DIR

The tare (``analytic+tare``), the tare taken again in confirmed free space
(``analytic+online-tare``) and the sensor region matched to Gaussian noise (``analytic-gauss``)
widen the analytic force test; on data that meet the model's assumptions that can only cost.
From the study's per-row predictions (``DIR/cells/<task>/s<seed>/<method>-t0.parquet``, every
dataset seed of every task under the model's conditions): each method's accuracy and its paired
difference to ``analytic``, by :func:`~contactbench.evaluation.statistics.hierarchical_bootstrap`
(dataset seeds, then test episodes; the methods are deterministic). Writes
``benchmarks/results/careful_analytic_cost.json``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pandas as pd

from contactbench.evaluation.statistics import episode_sums, hierarchical_bootstrap
from contactbench.files import write_json
from contactbench.provenance import Measured

RESULTS = Path(__file__).resolve().parents[1] / "benchmarks" / "results" / "careful_analytic_cost.json"
METHODS = ("analytic", "analytic+tare", "analytic+online-tare", "analytic-gauss")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--study", required=True, help="a finished study's folder")
    ap.add_argument("--out", default=str(RESULTS))
    args = ap.parse_args()
    run = Measured()
    study = Path(args.study)
    config = json.loads((study / "config.json").read_text("utf-8"))
    out: dict = {"command": "python benchmarks/careful_analytic_cost.py --study STUDY", "n_boot": 2000, "tasks": {}}
    for task in [Path(t).stem for t in config["tasks"]]:
        sums = {m: [[episode_sums((f["pred"] == f["true"]).to_numpy(), f["episode"].to_numpy())]
                    for f in (pd.read_parquet(study / "cells" / task / f"s{s}" / f"{m}-t0.parquet")
                              for s in config["dataset_seeds"])] for m in METHODS}
        stats = hierarchical_bootstrap(sums, n_boot=2000, reference="analytic")
        out["tasks"][task] = {m: {"accuracy": v["value"], "interval": [v["lo"], v["hi"]],
                                  **({"to_analytic": {"difference": v["diff"], "interval": [v["diff_lo"], v["diff_hi"]],
                                                      "p_holm": v["p_holm"], "significant": v["significant"]}}
                                     if "diff" in v else {})}
                              for m, v in stats["methods"].items()}
        for m, v in out["tasks"][task].items():
            d = v.get("to_analytic")
            print(f"{task:<10} {m:<21} {v['accuracy']:.4f}" + (f"  Δ {d['difference']:+.4f} [{d['interval'][0]:+.4f}, "
                                                            f"{d['interval'][1]:+.4f}]" if d else ""))
    out["provenance"] = run.provenance()   # commit, machine, versions, wall time, peak memory
    write_json(args.out, out)


if __name__ == "__main__":
    main()
