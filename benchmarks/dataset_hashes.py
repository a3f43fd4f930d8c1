"""Whether a dataset is the same to the bit on another machine: each engine's ``content_hash`` of
the same episodes, recorded per machine.

    python benchmarks/dataset_hashes.py [--episodes 100] [--seed 0] [--engines pybullet,mujoco]
                                        [--out benchmarks/results/dataset_hashes.json]

On one machine a seed gives the same dataset whatever the workers, the backend or a resume
(tested). Across machines it need not: the engines and the Python around them run the CPU's own
floating-point paths (vector widths, fused multiply-adds, the C library's ``sin``), and a last bit
that differs in one step grows over an episode. This generates ``--episodes`` episodes of seed
``--seed`` (the paper task, nominal conditions, one worker: what ``datasets_speed.py`` times) in
each engine and records, under this machine's CPU, the ``content_hash`` and a hash per column
(so that two machines' entries say which columns part: the engine's poses and wrenches, or only
what is computed from them). Rerunning on the same CPU replaces its entry; another CPU adds one.
The hash ``datasets_speed.json`` recorded for the same episodes (on the machine that ran it) is
given beside, when its episodes and seed are these.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import platform
import tempfile
import time
from pathlib import Path

import numpy as np

from contactbench.benchmarking import Benchmark, invocation
from contactbench.datasets import generate
from contactbench.datasets.conditions import Conditions
from contactbench.datasets.engines import installed_engines
from contactbench.datasets.store import COLUMNS, column_bytes
from contactbench.provenance import provenance

HERE = Path(__file__).resolve().parent
SPEED = HERE / "results" / "datasets_speed.json"


def cpu() -> dict:
    """This machine's CPU: its model name and the vector extensions numpy found on it."""
    model = provenance()["cpu"]
    try:
        from numpy._core._multiarray_umath import __cpu_features__
        features = sorted(k for k, on in __cpu_features__.items() if on and k.startswith(("AVX", "FMA")))
    except ImportError:     # another numpy's layout: the model name alone
        features = []
    return {"model": model, "features": features, "platform": platform.platform(),
            "python": platform.python_version(), "numpy": np.__version__}


def column_hashes(frame) -> dict[str, str]:
    """The first 16 hex digits of each column's SHA-256, in (episode, step) order, as
    ``content_hash`` reads the columns."""
    frame = frame.sort_values(["episode", "step"], kind="stable")
    return {name: hashlib.sha256(column_bytes(name, frame[name])).hexdigest()[:16] for name in COLUMNS}


def measure(engine: str, episodes: int, seed: int) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        ds = generate(Path(tmp) / "ds", episodes, seed, workers=1, progress=False, conditions=Conditions(engine=engine))
        return {"content_hash": ds.content_hash, "columns": column_hashes(ds.frame), "rows": len(ds.frame),
                "seconds": time.perf_counter() - t0}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--engines", default=",".join(installed_engines()),
                    help="comma-separated engines (default: every installed one)")
    ap.add_argument("--out", default=str(HERE / "results" / "dataset_hashes.json"))
    args = ap.parse_args()
    with Benchmark(args.out, invocation(ap, args)) as bench:
        bench.result = hashes(args)
    print(f"wrote {bench.out}")


def hashes(args: argparse.Namespace) -> dict:
    """This machine's entry added to (or replacing, on the same CPU) those the result file holds."""
    engines = [e for e in args.engines.split(",") if e]
    out = Path(args.out)
    result = json.loads(out.read_text()) if out.exists() else {}
    if (result.get("episodes"), result.get("seed")) not in ((None, None), (args.episodes, args.seed)):
        raise SystemExit(f"{out} holds {result['episodes']} episodes of seed {result['seed']}; "
                         "give those, or another --out")
    here = cpu()
    entry = {"cpu": here, "engines": {e: measure(e, args.episodes, args.seed) for e in engines}}
    machines = [m for m in result.get("machines", []) if m["cpu"]["model"] != here["model"]
                or m["cpu"]["features"] != here["features"]] + [entry]
    speed = json.loads(SPEED.read_text()) if SPEED.exists() else {}
    reference = ({e: r["generation_1_worker"]["content_hash"] for e, r in speed.get("engines", {}).items()}
                 if speed.get("command", "").startswith(f"python benchmarks/datasets_speed.py --episodes {args.episodes} ")
                 and args.seed == 0 else {})
    result = {"episodes": args.episodes, "seed": args.seed, "machines": machines,
              "datasets_speed": {"platform": speed.get("provenance", {}).get("platform"), "content_hash": reference},
              "same_everywhere": {e: len({m["engines"][e]["content_hash"] for m in machines if e in m["engines"]}
                                         | ({reference[e]} if e in reference else set())) == 1
                                  for e in engines}}
    for e in engines:
        mine = entry["engines"][e]["content_hash"]
        print(f"[{e}] {here['model']}: {mine[:16]}…" + (f"; datasets_speed.json's run: {reference[e][:16]}… "
                                                        f"({'the same' if reference[e] == mine else 'another'})"
                                                        if e in reference else ""))
    return result


if __name__ == "__main__":
    main()
