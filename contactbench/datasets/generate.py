"""Generation of a contact-episode dataset: parallel, deterministic, atomic and resumable.

* **Seeds**: episode ``i`` draws everything from ``numpy.random.SeedSequence(seed,
  spawn_key=(i,))``, so it does not depend on the number of workers or on which worker ran
  it; every world is built afresh (PyBullet is deterministic on a fresh world) and each
  worker process uses one BLAS thread.
* **Splits**: by episode, a permutation fixed by the seed: ``SPLIT_FRACTIONS`` of the
  episodes (rounded; at least one each of ``val`` and ``test`` from 3 episodes on).
* **Files**: shards of ``episodes_per_shard`` consecutive episodes, each written to a
  temporary name and renamed; ``generate.json`` (the run's arguments) is written first and
  ``dataset.json`` last. A run stopped at any point — SIGKILL included — and restarted with
  the same arguments keeps the complete shards it finds and makes the rest, ending with the
  same ``content_hash``. Different arguments on an existing folder are refused.
* **Episodes**: scripted (:func:`~contactbench.datasets.episodes.run_episode`), or made by a
  ``runner`` a higher layer gives — an :class:`EpisodeRunner`, such as the closed-loop
  executions of a plan (:class:`contactbench.execution.collect.PlanEpisodes`). The runner's
  ``to_dict()`` is part of the run's arguments (so another runner never resumes into the
  folder) and ``dataset.json`` records it as ``policy``.
"""

from __future__ import annotations

import json
import math
import sys
from collections import Counter
from itertools import groupby
from pathlib import Path
from typing import Protocol

import numpy as np

from contactbench.backends import DEFAULT_BACKEND, check_backend, pool
from contactbench.errors import ContactBenchError
from contactbench.files import write_json
from contactbench.outputs import claim_folder
from contactbench.params import Number, OneOf, check_arguments
from contactbench.progress import Progress
from contactbench.task import Task

from contactbench.datasets.conditions import Conditions
from contactbench.datasets.deviations import DEVIATION_MODES
from contactbench.datasets.engines import engine_version
from contactbench.datasets.episodes import run_episode
from contactbench.datasets.labels import FORCE_THRESHOLD, OTHER, TOLERANCE
from contactbench.datasets.store import (COLUMNS, FORMAT_VERSION, SPLITS, Dataset, DatasetError, content_hash,
                                         file_sha256, load, read_shard_meta, shard_name,
                                         write_shard)
from contactbench.threads import one_thread

__all__ = ["generate", "EpisodeRunner", "GENERATOR_VERSION", "EPISODES_PER_SHARD", "SPLIT_FRACTIONS", "DEFAULT_RATE",
           "assign_splits", "transitions"]

GENERATOR_VERSION = "2"   # 2: E0 is "no contact carries force" (labels.FORCE_THRESHOLD 1 µN, was 0.05 N)
EPISODES_PER_SHARD = 25
SPLIT_FRACTIONS = {"train": 0.7, "val": 0.15, "test": 0.15}
DEFAULT_RATE = 50.0   # Hz
_CONSTRAINTS = {"episodes": Number(low=1, integer=True), "seed": Number(low=0, integer=True),
                "rate": Number(low=0, open_low=True), "deviations": OneOf(DEVIATION_MODES),
                "workers": Number(low=1, integer=True), "episodes_per_shard": Number(low=1, integer=True)}


class EpisodeRunner(Protocol):
    """What makes an episode other than a script: called in a worker as
    ``runner(task, episode, seed, settings)`` (``settings``: ``rate``, ``deviations``,
    ``conditions`` as a dict), it returns the episode's columns (``EPISODE_COLUMNS``) and its
    metadata (``episode``, ``deviations``, ``script`` at least), drawing from
    ``SeedSequence(seed, spawn_key=(episode,))`` like a scripted episode. Picklable;
    ``to_dict()`` describes it without a machine's paths."""

    def __call__(self, task: Task, episode: int, seed: int, settings: dict) -> tuple[dict, dict]: ...

    def to_dict(self) -> dict: ...


def assign_splits(seed: int, episodes: int) -> list[str]:
    """The split of each episode ``0..episodes-1``: a permutation fixed by ``seed``."""
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(2**31 - 1,)))
    n_val = round(SPLIT_FRACTIONS["val"] * episodes)
    n_test = round(SPLIT_FRACTIONS["test"] * episodes)
    if episodes >= 3:
        n_val, n_test = max(n_val, 1), max(n_test, 1)
    order = rng.permutation(episodes)
    out = ["train"] * episodes
    for i in order[:n_val]:
        out[i] = "val"
    for i in order[n_val:n_val + n_test]:
        out[i] = "test"
    return out


# ------------------------------------------------------------------ workers
_WORKER: dict = {}


def _init_worker(task_json: str, source: str, states: dict, settings: dict,
                 runner: EpisodeRunner | None = None) -> None:
    """A worker's state: the task rebuilt from its canonical form (replaced bounds included)."""
    _WORKER.update(task=Task.from_json(task_json, source), states=states, settings=settings, runner=runner)


def _episode(args: tuple[int, int]) -> tuple[dict, dict]:
    seed, episode = args
    w = _WORKER
    if w["runner"] is not None:
        return w["runner"](w["task"], episode, seed, w["settings"])
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(episode,)))
    return run_episode(w["task"], episode, rng, states=w["states"], **w["settings"])


# --------------------------------------------------------------- generation
def generate(out: str | Path, episodes: int, seed: int = 0, *, workers: int = 1, task: "str | Path | Task | None" = None,
             rate: float = DEFAULT_RATE, deviations: str = "rigid", episodes_per_shard: int = EPISODES_PER_SHARD,
             conditions: Conditions | None = None, runner: EpisodeRunner | None = None,
             progress: bool = True, backend: str = DEFAULT_BACKEND, address: str | None = None) -> Dataset:
    """Generate (or resume, or reopen) a dataset of ``episodes`` episodes in folder ``out``.

    ``task``: a task file, a built-in name or a :class:`~contactbench.Task` (default: the
    paper's); ``rate`` [Hz]: samples per second of simulated time; ``deviations``:
    ``"rigid"`` or ``"per-vertex"`` (see :mod:`~contactbench.datasets.deviations`);
    ``workers``: processes; ``conditions``: the simulation's departures from the model
    (:class:`~contactbench.datasets.conditions.Conditions`; default: none); ``runner``: what
    makes each episode (an :class:`EpisodeRunner`; default: a drawn script); ``backend`` and
    ``address``: where the episodes run (:func:`contactbench.backends.pool`; a Ray task per
    episode, the shards written here). Returns the loaded
    :class:`~contactbench.datasets.store.Dataset`; the backend is not among the run's
    arguments, so a run resumes on either.
    """
    task = Task.load(task)
    check_arguments("generate", _CONSTRAINTS, episodes=episodes, seed=seed, rate=rate, deviations=deviations,
                    workers=workers, episodes_per_shard=episodes_per_shard)
    episodes, seed, workers = int(episodes), int(seed), int(workers)
    check_backend(backend, address)
    conditions = conditions or Conditions()
    engine_version(conditions.engine)   # the engine's extra (an error naming it), before anything is written
    out = Path(out)
    args = {"episodes": episodes, "seed": seed, "rate": float(rate), "deviations": deviations,
            "episodes_per_shard": int(episodes_per_shard), "task_digest": task.digest,
            "generator_version": GENERATOR_VERSION, "format_version": FORMAT_VERSION}
    if not conditions.is_default():   # absent for the model's conditions: older datasets still resume
        args["conditions"] = conditions.to_dict()
    if runner is not None:            # absent for scripts, likewise
        args["policy"] = runner.to_dict()
    run_key = json.dumps(args, sort_keys=True)
    _claim(out, args)
    recorded = _recorded_shards(out)
    if recorded is not None:
        try:
            return load(out)
        except DatasetError as exc:  # a damaged or missing shard: rebuild it, keep the others
            if progress:
                print(f"{exc}; rebuilding", file=sys.stderr)
            (out / "dataset.json").unlink()

    splits = assign_splits(seed, episodes)
    n_shards = math.ceil(episodes / episodes_per_shard)
    ranges = [range(k * episodes_per_shard, min((k + 1) * episodes_per_shard, episodes)) for k in range(n_shards)]
    data = out / "data"
    done = {}
    for k in range(n_shards):
        f = data / shard_name(k)
        if f.exists():
            got = read_shard_meta(f)
            intact = recorded is None or recorded.get(f.name) == file_sha256(f)
            if got is not None and got[0] == run_key and intact:
                done[k] = got[1]
    todo = [e for k, r in enumerate(ranges) if k not in done for e in r]
    states = {s.contacts: s.name for s in task.states}
    settings = {"rate": float(rate), "deviations": deviations, "conditions": conditions.to_dict()}
    pending: dict[int, dict[int, tuple[dict, dict]]] = {}
    shard_of = {e: k for k, r in enumerate(ranges) for e in r}
    initial = episodes - len(todo)
    if initial and progress:
        print(f"resuming {out}: {len(done)} of {n_shards} shards already complete", file=sys.stderr)

    def take(episode: int, result: tuple[dict, dict]) -> None:
        k = shard_of[episode]
        pending.setdefault(k, {})[episode] = result
        if len(pending[k]) == len(ranges[k]):
            got = pending.pop(k)
            results = [got[e] for e in ranges[k]]
            cols = {c: np.concatenate([r[0][c] for r in results]) for c in results[0][0]}
            cols["split"] = np.concatenate([[splits[r[1]["episode"]]] * len(r[0]["step"]) for r in results])
            metas = [dict(r[1], split=splits[r[1]["episode"]]) for r in results]
            write_shard(data / shard_name(k), cols, metas, run_key)
            done[k] = metas

    with Progress(episodes, "episodes", enabled=progress, initial=initial) as bar:
        jobs = [(seed, e) for e in todo]
        setup_args = (task.to_json(), task.source, states, settings, runner)
        if backend == "local" and (workers == 1 or len(todo) <= 1):
            _init_worker(*setup_args)
            with one_thread():   # the caller's process: only while generating
                for job in jobs:
                    take(job[1], _episode(job))
                    bar.update()
        else:
            # fork where there is one: spawn would make every caller's script need a __main__ guard
            with pool(workers, backend=backend, address=address, setup=_init_worker, setup_args=setup_args,
                      start="fork") as jobs_pool:
                for job, result in zip(jobs, jobs_pool.map(_episode, jobs, chunksize=1)):
                    take(job[1], result)
                    bar.update()
    return _finish(out, task, args, ranges, done)


def _claim(out: Path, args: dict) -> None:
    """Record the run's arguments in ``out/generate.json``, refusing a folder of another run and
    any folder the write rule refuses (:func:`contactbench.outputs.claim_folder`: a folder of the
    user's, or of another command)."""
    folder = claim_folder(out, "generate", resume=True, legacy=("generate.json",))
    marker = out / "generate.json"
    if marker.exists():
        try:
            old = json.loads(marker.read_text("utf-8"))
        except (OSError, json.JSONDecodeError):
            old = None
        if old != args:
            diff = sorted(k for k in args if old is None or old.get(k) != args[k])
            raise ContactBenchError(f"{out} holds a dataset generated with other arguments ({', '.join(diff)} "
                                    "differ); choose another output folder")
    with folder:
        if not marker.exists():
            write_json(marker, args)


def _recorded_shards(out: Path) -> dict[str, str] | None:
    """The shard hashes a finished run recorded in ``dataset.json`` (``None``: no such file)."""
    try:
        meta = json.loads((out / "dataset.json").read_text("utf-8"))
        return {s["file"]: s["sha256"] for s in meta["shards"]}
    except FileNotFoundError:
        return None
    except (OSError, ValueError, KeyError, TypeError):
        return {}


def transitions(frame) -> Counter:
    """Counts of state changes ``(from, to)`` between consecutive samples of an episode."""
    out: Counter = Counter()
    for _, g in frame.groupby("episode", sort=True):
        seq = [k for k, _ in groupby(g["state"].tolist())]
        out.update(zip(seq[:-1], seq[1:]))
    return out


def _finish(out: Path, task: Task, args: dict, ranges: list[range], done: dict[int, list[dict]]) -> Dataset:
    import pandas as pd
    import pyarrow.parquet as pq

    data = out / "data"
    engine = Conditions.from_dict(args.get("conditions")).engine
    shards, frames, episodes_meta = [], [], []
    for k, r in enumerate(ranges):
        f = data / shard_name(k)
        frame = pq.read_table(f).to_pandas()
        frames.append(frame)
        shards.append({"file": f.name, "episodes": [r.start, r.stop], "rows": len(frame), "sha256": file_sha256(f)})
        episodes_meta += done[k]
    frame = pd.concat(frames, ignore_index=True)
    states = frame["state"].to_numpy(dtype=object)
    contact = states != "E0"
    per_state = Counter(states.tolist())
    per_split = Counter(frame["split"].tolist())
    per_state_split = {s: dict(Counter(frame.loc[frame["split"] == s, "state"].tolist())) for s in SPLITS}
    other = int(np.sum(states == OTHER))
    b = task.bounds
    meta = {
        "format_version": FORMAT_VERSION,
        "generator_version": GENERATOR_VERSION,
        "task": {"name": task.name, "source": task.source, "digest": task.digest, "sha256": task.sha256,
                 "text": task.text, "json": task.to_json()},
        "bounds": {**{k: getattr(b, k) for k in b.__dataclass_fields__}, "mu": task.mu},
        "seed": args["seed"], "episodes": args["episodes"], "rate": args["rate"], "deviations": args["deviations"],
        "conditions": args.get("conditions", {}),
        "engine": {"name": engine, "version": engine_version(engine)},
        **({"policy": args["policy"]} if "policy" in args else {}),
        "episodes_per_shard": args["episodes_per_shard"],
        "labels": {"tolerance": TOLERANCE, "force_threshold": FORCE_THRESHOLD},
        "columns": list(COLUMNS),
        "rows": len(frame),
        "counts": {"per_state": dict(sorted(per_state.items())), "per_split": dict(per_split),
                   "per_state_split": per_state_split,
                   "transitions": {f"{a} -> {c}": n for (a, c), n in sorted(transitions(frame).items())},
                   "other_share_of_contact_samples": other / max(int(contact.sum()), 1)},
        "content_hash": content_hash(frame),
        "shards": shards,
        "episodes_meta": episodes_meta,
    }
    write_json(out / "dataset.json", meta)
    return load(out)
