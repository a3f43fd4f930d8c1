"""Write the README's results section from the committed study results.

    python tools/readme_results.py            # rewrites README.md between the markers

The sections are :func:`contactbench.study.readme_section` of
``benchmarks/results/study.json``, :func:`contactbench.execution.report.readme_section`
of ``benchmarks/results/execution-paper.json`` and
:func:`contactbench.execution.report.training_section` of
``benchmarks/results/closed_loop_training.json`` (the tests check that the README agrees).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from contactbench import study
from contactbench.execution import report as execution_report

ROOT = Path(__file__).resolve().parents[1]


# (begin marker, end marker, the section of a result, the committed result's file)
SECTIONS = ((study.README_BEGIN, study.README_END, study.readme_section, "study.json"),
            (execution_report.README_BEGIN, execution_report.README_END, execution_report.readme_section,
             "execution-paper.json"),
            (execution_report.TRAINING_BEGIN, execution_report.TRAINING_END, execution_report.training_section,
             "closed_loop_training.json"))


def main() -> int:
    readme = ROOT / "README.md"
    text = readme.read_text()
    for begin, end, section, name in SECTIONS:
        results_file = ROOT / "benchmarks" / "results" / name
        results = json.loads(results_file.read_text()) if results_file.exists() else None
        if begin not in text or end not in text:
            print(f"README.md has no {begin!r} … {end!r} markers", file=sys.stderr)
            return 1
        head, rest = text.split(begin, 1)
        _, tail = rest.split(end, 1)
        text = f"{head}{begin}\n{section(results)}{end}{tail}"
        print(f"README.md: results section from {results_file if results else 'no ' + name}")
    readme.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
