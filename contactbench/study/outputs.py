"""What a study folder holds beside its cells, and its copy: ``study.json``, the tables
(:mod:`~contactbench.study.tables`), the figures and ``study.md`` made from the aggregate
(:func:`write_outputs`, :func:`report_study`); this invocation's provenance record among the earlier
ones' (:class:`RunLedger`); and the copy of the results to another folder such as
``benchmarks/results/study`` (:func:`copy_results`), under the file rule of
:mod:`contactbench.outputs`.
"""

from __future__ import annotations

import json
import shutil
import time
from pathlib import Path

from contactbench.errors import ContactBenchError
from contactbench.files import write_json, write_text_atomic
from contactbench.outputs import claim_file, claim_folder, write_files
from contactbench.provenance import Measured
from contactbench.study.aggregate import aggregate
from contactbench.study.config import StudyConfig
from contactbench.study.figures import write_figures
from contactbench.study.report import render_markdown
from contactbench.study.results import StudyResults
from contactbench.study.tables import INTERVALS, SCORES, VERDICTS, write_tables

__all__ = ["report_study", "copy_results", "RunLedger", "write_outputs", "TABLES"]

TABLES = (SCORES, INTERVALS, VERDICTS)


def report_study(out: str | Path) -> dict:
    """Aggregate the finished cells of a study folder (running nothing) and write
    ``study.json`` and ``study.md``; returns the results."""
    out = Path(out)
    if not (out / "config.json").exists():
        raise ContactBenchError(f"no study at {out} (no config.json)")
    claim_folder(out, "study", resume=True, legacy=("config.json",))   # a study's folder, not a look-alike
    ledger = RunLedger(out, Measured())      # before the aggregate: its record times the whole report
    return write_outputs(out, aggregate(out), ledger)


def copy_results(out: str | Path, dest: str | Path, *, tune_only: bool = False, overwrite: bool = False,
                 check: bool = False) -> Path:
    """Copy a study's results to ``dest`` (e.g. ``benchmarks/results``): ``study.json`` (its
    task files recorded relative to ``dest``), ``study.md``, the figures, the tables, the
    provenance record and every validation
    search record (``tuning-TASK.json``; with ``tune_only``, those alone). Returns ``dest``.

    The copies follow the file rule (:func:`contactbench.outputs.write_files`): an earlier copy
    is replaced only with ``overwrite``, and only when this command wrote it and nobody changed it
    since. ``check``: claim ``study.json`` and ``study.md`` and write nothing (before a run).
    """
    out, dest = Path(out), Path(dest)
    inputs = (("--out", out),)
    if check:
        for name in ([] if tune_only else ["study.json", "study.md"]):
            claim_file(dest / name, "study", overwrite=overwrite, inputs=inputs, option="--results")
        return dest

    def copy(source: Path):
        return lambda path: shutil.copyfile(source, path)

    def results(path: Path) -> None:
        values = json.loads((out / "study.json").read_text("utf-8"))
        values["config"] = StudyConfig.from_dict(values["config"], out).to_dict(relative_to=dest)
        write_json(path, values)

    writers = {}
    if not tune_only:
        if (out / "study.json").exists():
            writers["study.json"] = results
        writers.update({f.name: copy(f) for f in [out / "study.md", *sorted(out.glob("study-*.png")),
                                                  *(out / name for name in (*TABLES, "provenance.json"))]
                        if f.exists()})
    if not json.loads((out / "config.json").read_text("utf-8")).get("tuning_from"):
        # a search read from another study's record (tuning_from) is that record: not copied again
        writers.update({f"tuning-{record.name}": copy(record)   # the validation search, every trial
                        for record in sorted((out / "tuning").glob("*.json"))})
    return write_files(dest, writers, "study", overwrite=overwrite, inputs=inputs)


class RunLedger:
    """This invocation's provenance record in ``OUT/provenance.json``, beside the earlier
    invocations': written when the run starts, brought up to date as its cells finish (its wall
    seconds and cells so far, at most once a minute) and marked ``finished`` at the end, so that a
    killed invocation still says what it ran and for how long."""

    EVERY = 60.0     # seconds between two updates of the record while cells finish

    def __init__(self, out: Path, run: Measured):
        self.path, self.run, self.cells, self._written = out / "provenance.json", run, 0, 0.0
        # the earlier invocations' records, read once: nothing else writes the file while this one runs
        self.earlier = json.loads(self.path.read_text("utf-8")) if self.path.exists() else []
        self.note()

    def note(self, finished: bool = False) -> list:
        """Rewrite this invocation's record (``finished``: the whole invocation is done); returns
        every invocation's record, in order."""
        runs = [*self.earlier, {**self.run.provenance(), "cells_run": self.cells, "finished": finished}]
        write_json(self.path, runs)
        self._written = time.perf_counter()
        return runs

    def counting(self, bar):
        """``bar`` (a progress bar) whose every update also counts a cell here."""
        ledger = self

        class Counting:
            def update(self, n: int = 1) -> None:
                bar.update(n)
                ledger.cells += n
                if time.perf_counter() - ledger._written >= ledger.EVERY:
                    ledger.note()

        return Counting()


def write_outputs(out: Path, results: StudyResults, ledger: RunLedger) -> StudyResults:
    """``study.json``, the tables (:mod:`~contactbench.study.tables`), the figures and
    ``study.md`` (which shows them) from the aggregate; this invocation's provenance record
    (``ledger``) is marked finished beside the earlier ones' in ``provenance.json``, and
    ``study.json`` holds them all."""
    runs = ledger.note(finished=True)
    results["provenance"] = runs
    results["tables"] = write_tables(out, results)
    # study.md and its figures show the open-loop groups; the execution groups are on the results
    # page (contactbench report), from the tables
    open_loop = {**results, "tasks": {k: t for k, t in results["tasks"].items() if not t.get("loop")}}
    results["figures"] = open_loop["figures"] = write_figures(open_loop, out)
    write_json(out / "study.json", results)
    write_text_atomic(out / "study.md", render_markdown(open_loop))
    return results
