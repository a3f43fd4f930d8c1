"""Write the README's results section from the committed study results.

    python tools/readme_results.py            # rewrites README.md between the markers

The section is :func:`contactbench.comparison.study.readme_section` of
``benchmarks/results/study.json`` (tests/test_study.py checks that the README agrees).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from contactbench.comparison.study import README_BEGIN, README_END, readme_section

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    results_file = ROOT / "benchmarks" / "results" / "study.json"
    results = json.loads(results_file.read_text()) if results_file.exists() else None
    readme = ROOT / "README.md"
    text = readme.read_text()
    if README_BEGIN not in text or README_END not in text:
        print(f"README.md has no {README_BEGIN!r} … {README_END!r} markers", file=sys.stderr)
        return 1
    head, rest = text.split(README_BEGIN, 1)
    _, tail = rest.split(README_END, 1)
    readme.write_text(f"{head}{README_BEGIN}\n{readme_section(results)}{README_END}{tail}")
    print(f"README.md: results section from {results_file if results else 'no study results'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
