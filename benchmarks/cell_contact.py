"""The cell's contact physics in each engine, measured: friction, penetration, chatter, labels.

    python benchmarks/cell_contact.py [--engines pybullet,mujoco] [--episodes 20] [--seed 5]

For each engine (``contactbench.datasets.engines``):

* a flat peg pressed on the block's top and slid at 20 mm/s (``contactbench.datasets.calibration``,
  which ``tests/test_cell.py`` asserts on), for the paper's μ and for μ = 0.3: the sliding
  friction/normal ratio (of the force averaged over the slide's last 0.2 s: it should be μ), the
  resting gap (positive: above the block; what the labelling tolerance, 0.15 mm, must cover) and
  the share of the slide's steps with no contact force at all (a chattering contact);
* ``--episodes`` scripted episodes of the paper task (the same draws in every engine): the share
  of contact samples labelled ``other`` (a force no contact within the tolerance explains) and of
  one-sample flickers (a sample whose state differs from both neighbours, which agree), and the
  samples per state beside the other engines' for the same draws.

Writes ``benchmarks/results/cell_contact.json`` with the seconds each engine took (each engine a part:
a stopped run resumes).
"""

from __future__ import annotations

import argparse
import time
from collections import Counter
from pathlib import Path

import numpy as np

from contactbench import Task
from contactbench.benchmarking import Benchmark, invocation
from contactbench.datasets.calibration import press_and_slide
from contactbench.datasets.conditions import Conditions
from contactbench.datasets.engines import ENGINES, engine_version
from contactbench.datasets.episodes import run_episode
from contactbench.datasets.labels import OTHER, TOLERANCE

OUT = Path(__file__).with_name("results") / "cell_contact.json"


def episodes(task: Task, engine: str, n: int, seed: int) -> dict:
    """Label artefacts over ``n`` scripted episodes of ``seed`` in ``engine``."""
    contact = other = flickers = 0
    per_state: Counter = Counter()
    for k in range(n):
        cols, _ = run_episode(task, k, np.random.default_rng([seed, k]), conditions=Conditions(engine=engine))
        st = cols["state"]
        per_state.update(st.tolist())
        contact += int(np.sum(st != "E0"))
        other += int(np.sum(st == OTHER))
        flickers += sum(1 for i in range(1, len(st) - 1) if st[i] != st[i - 1] and st[i - 1] == st[i + 1])
    return {"episodes": n, "seed": seed, "contact_samples": contact, "other_share": other / max(contact, 1),
            "flicker_share": flickers / max(contact, 1), "per_state": dict(per_state.most_common())}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--engines", default=",".join(ENGINES))
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--seed", type=int, default=5)
    ap.add_argument("--out", default=str(OUT))
    args = ap.parse_args()
    task = Task.paper()
    with Benchmark(args.out, invocation(ap, args)) as bench:
        bench.result = {"labelling_tolerance_mm": TOLERANCE * 1e3,
                        "engines": {e: bench.part(e, lambda: engine_contact(task, e, args)) for e in args.engines.split(",")}}
    print(f"wrote {args.out}")


def engine_contact(task: Task, engine: str, args: argparse.Namespace) -> dict:
    """One engine's slides and label artefacts."""
    t0 = time.perf_counter()
    slides = {}
    for mu in (task.mu, 0.3):
        m = press_and_slide(task.nominal_geometry(), mu, engine=engine)
        slides[str(mu)] = {"friction_ratio": m.friction_ratio, "rest_gap_mm": m.rest_gap * 1e3,
                           "steps_without_force": m.lost}
        print(f"{engine}: mu = {mu}: sliding friction/normal = {m.friction_ratio:.5f}, resting gap = "
              f"{m.rest_gap * 1e3:+.4f} mm (labelling tolerance {TOLERANCE * 1e3:.2f} mm), "
              f"slide steps without force {m.lost:.1%}")
    labels = episodes(task, engine, args.episodes, args.seed)
    print(f"{engine}: {labels['episodes']} episodes: 'other' {labels['other_share']:.2%} and one-sample "
          f"flickers {labels['flicker_share']:.2%} of {labels['contact_samples']} contact samples")
    return {"version": engine_version(engine), "slide": slides, "episodes": labels, "seconds": time.perf_counter() - t0}


if __name__ == "__main__":
    main()
