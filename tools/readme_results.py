"""Write the README's results section from the committed study results.

    python tools/readme_results.py            # rewrites README.md between the markers

The sections are :func:`contactbench.study.readme_section` of
``benchmarks/results/study.json`` and :func:`contactbench.execution.report.readme_section`
of ``benchmarks/results/execution-paper.json`` (the tests check that the README agrees).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from contactbench import study
from contactbench.execution import report as execution_report

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    readme = ROOT / "README.md"
    text = readme.read_text()
    for module, name in ((study, "study.json"), (execution_report, "execution-paper.json")):
        results_file = ROOT / "benchmarks" / "results" / name
        results = json.loads(results_file.read_text()) if results_file.exists() else None
        if module.README_BEGIN not in text or module.README_END not in text:
            print(f"README.md has no {module.README_BEGIN!r} … {module.README_END!r} markers", file=sys.stderr)
            return 1
        head, rest = text.split(module.README_BEGIN, 1)
        _, tail = rest.split(module.README_END, 1)
        text = f"{head}{module.README_BEGIN}\n{module.readme_section(results)}{module.README_END}{tail}"
        print(f"README.md: results section from {results_file if results else 'no ' + name}")
    readme.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
