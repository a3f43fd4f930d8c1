"""The MuJoCo cell's contact settings against their alternatives, measured in one run.

    python benchmarks/mujoco_contact_model.py [--episodes 20] [--seed 5]

``contactbench/datasets/engines/mujoco.py`` chose elliptic cones with ``impratio = 100``, a
``solref`` time constant of 0.01 s, MuJoCo's default ``solimp`` and no noslip iterations; its
docstring says why, from this benchmark. Each variant changes one setting of that choice (the MJCF
the cell builds, rewritten before it is compiled) and is measured the same way:

* **creep**: a flat peg pressed on the block's top by a constant 8 N, then pulled sideways by half
  the friction limit (0.5 μ × 8 N) for 1 s: the peg's mean sideways speed [µm/s] (0 for dry
  friction; MuJoCo's regularized friction creeps);
* **slide** (``contactbench.datasets.calibration.press_and_slide``, at the paper's μ and at 0.3):
  the sliding friction/normal ratio, the resting gap [mm] (negative: penetration) and the share of
  the slide's steps with no contact force (chatter);
* **episodes** (``benchmarks/cell_contact.py``'s count, ``--episodes`` scripted episodes of the
  paper task, the same draws for every variant): the share of contact samples labelled ``other``
  (a force that no contact within the labelling tolerance explains) and of one-sample flickers.

Writes ``benchmarks/results/mujoco_contact_model.json`` with each variant's seconds (each variant a
part: a stopped run resumes).
"""

from __future__ import annotations

import argparse
import contextlib
import re
import sys
import time
from pathlib import Path

import numpy as np

from contactbench import Task
from contactbench.benchmarking import Benchmark, invocation
from contactbench.datasets.calibration import press_and_slide
from contactbench.datasets.engines import engine_version, open_cell
from contactbench.datasets.engines import mujoco as engine
from contactbench.datasets.labels import TOLERANCE
from contactbench.geometry import peg_vertices_world

sys.path.insert(0, str(Path(__file__).parent))
from cell_contact import episodes  # noqa: E402  (the same label count as the engines' benchmark)

OUT = Path(__file__).with_name("results") / "mujoco_contact_model.json"
PRESS = 8.0          # N, the constant normal load of the creep test

# name → (what it changes, the MJCF rewrite); "chosen" is the cell as it ships
VARIANTS = {
    "chosen": ("the cell's settings", {}),
    "impratio 1": ("MuJoCo's default impratio", {"impratio": "1"}),
    "impratio 10": ("a tenth of the chosen impratio", {"impratio": "10"}),
    "solref 0.02 s": ("MuJoCo's default time constant", {"solref": "0.02 1.0"}),
    "solref 0.002 s": ("a stiffer contact (2 time steps)", {"solref": "0.002 1.0"}),
    "noslip 10": ("10 noslip iterations after the main solver", {"noslip_iterations": "10"}),
}


def rewrite(xml: str, change: dict) -> str:
    """The MJCF with the ``<option>`` attributes (impratio, noslip_iterations) or the default geom's
    ``solref`` set to ``change``'s values."""
    for key, value in change.items():
        if key == "solref":
            xml, n = re.subn(r'solref="[^"]*"', f'solref="{value}"', xml, count=1)
        elif f'{key}="' in xml:
            xml, n = re.subn(rf'{key}="[^"]*"', f'{key}="{value}"', xml, count=1)
        else:
            xml, n = xml.replace("<option ", f'<option {key}="{value}" ', 1), 1
        assert n == 1, key
    return xml


@contextlib.contextmanager
def variant(change: dict):
    """The MuJoCo cell built with ``change`` (the engine module's MJCF builder wrapped; one process)."""
    original = engine.mjcf
    engine.mjcf = lambda *a, **k: rewrite(original(*a, **k), change)
    try:
        yield
    finally:
        engine.mjcf = original


def creep(task: Task, mu: float) -> float:
    """The pressed peg's mean sideways speed [µm/s] under half its friction limit for 1 s."""
    g = task.nominal_geometry()
    top = g.block[:, 1].max()
    with open_cell(g, mu, engine="mujoco") as cell:
        x0 = g.block[:, 0].min() + 0.06
        low = peg_vertices_world(np.array([x0, 0.0, -np.pi / 2]), g.peg, g.grasp)[:, 1].min()
        cell.reset([x0, top - low + 0.001, -np.pi / 2])
        for _ in range(500):
            cell.step([0.0, -0.02, 0.0])
        data, model, step = cell.data, cell.model, cell._mj.mj_step
        data.qfrc_applied[:] = (0.0, -PRESS, 0.0)
        for _ in range(500):                         # settle under the constant load alone
            step(model, data)
        data.qfrc_applied[:] = (0.5 * mu * PRESS, -PRESS, 0.0)
        x_start = float(data.qpos[0])
        steps = int(round(1.0 / model.opt.timestep))
        for _ in range(steps):
            step(model, data)
        assert cell.contact_points().normal.sum() > 0.0, "the peg left the block"
        return (float(data.qpos[0]) - x_start) / (steps * model.opt.timestep) * 1e6


def measure(task: Task, change: dict, n: int, seed: int) -> dict:
    with variant(change):
        t0 = time.perf_counter()
        slides = {}
        for mu in (task.mu, 0.3):
            m = press_and_slide(task.nominal_geometry(), mu, engine="mujoco")
            slides[str(mu)] = {"friction_ratio": m.friction_ratio, "rest_gap_mm": m.rest_gap * 1e3,
                               "steps_without_force": m.lost}
        r = {"creep_um_per_s": creep(task, task.mu), "slide": slides,
             "episodes": episodes(task, "mujoco", n, seed)}
        r["seconds"] = time.perf_counter() - t0
    return r


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--seed", type=int, default=5)
    ap.add_argument("--out", default=str(OUT))
    args = ap.parse_args()
    task = Task.paper()
    with Benchmark(args.out, invocation(ap, args)) as bench:
        bench.result = variants(task, args, bench)
    print(f"wrote {args.out}")


def variants(task: Task, args: argparse.Namespace, bench: Benchmark) -> dict:
    """Every variant measured, each a part of the benchmark."""
    result = {"mujoco": engine_version("mujoco"), "labelling_tolerance_mm": TOLERANCE * 1e3,
              "chosen": {"solref": list(engine.SOLREF), "solimp": list(engine.SOLIMP), "impratio": engine.IMPRATIO,
                         "solver_tolerance": engine.SOLVER_TOLERANCE},
              "variants": {}}
    print(f"{'variant':16} {'creep um/s':>10} {'ratio mu=0.1':>12} {'gap mm':>8} {'no force 0.1':>12} "
          f"{'no force 0.3':>12} {'other':>7} {'flicker':>7}")
    for name, (what, change) in VARIANTS.items():
        r = bench.part(name, lambda: {**measure(task, change, args.episodes, args.seed), "changes": change, "what": what})
        result["variants"][name] = r
        s, s3, e = r["slide"][str(task.mu)], r["slide"]["0.3"], r["episodes"]
        print(f"{name:16} {r['creep_um_per_s']:10.2f} {s['friction_ratio']:12.5f} {s['rest_gap_mm']:+8.4f} "
              f"{s['steps_without_force']:12.1%} {s3['steps_without_force']:12.1%} {e['other_share']:7.2%} "
              f"{e['flicker_share']:7.2%}  ({r['seconds']:.0f} s)")
    return result


if __name__ == "__main__":
    main()
