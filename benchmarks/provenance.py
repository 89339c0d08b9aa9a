"""Where each committed results file came from: the commit that last wrote it, its date, and the machine line it
records, as a table in benchmarks/README.md (between ``<!-- provenance:begin -->`` and ``<!-- provenance:end -->``).

    python benchmarks/provenance.py           # rewrite the table from git's history of benchmarks/results/

The results files name their command, their model and preset in their own header; new runs also name the package's
commit there (``benchmarks/_machine.py``). This table adds, for every file, the commit that last changed it (the
commit its rows landed in) from ``git log``.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
INDEX = ROOT / "benchmarks" / "README.md"
BEGIN, END = "<!-- provenance:begin -->", "<!-- provenance:end -->"
#: machine lines as the scripts write them
MACHINE = re.compile(r"(Intel\(R\) Xeon\(R\)[^;,|]*|AMD EPYC[^;,|]*|x86_64)")


def last_commit(path: Path) -> tuple[str, str]:
    """(short hash, ISO date) of the last commit that changed ``path``; ('uncommitted', '') if none."""
    out = subprocess.run(["git", "log", "-1", "--format=%h %ad", "--date=short", "--", str(path.relative_to(ROOT))],
                         cwd=ROOT, capture_output=True, text=True).stdout.split()
    return (out[0], out[1]) if len(out) == 2 else ("uncommitted", "")


def table() -> str:
    rows = ["| results file | last changed in commit | date | machine it records |", "|---|---|---|---|"]
    for path in sorted(RESULTS.glob("*.md")):
        commit, date = last_commit(path)
        m = MACHINE.search(path.read_text())
        rows.append(f"| `{path.name}` | `{commit}` | {date} | {m.group(1).strip() if m else 'not recorded'} |")
    return "\n".join(rows)


def main() -> int:
    text = INDEX.read_text()
    if BEGIN not in text or END not in text:
        print(f"provenance: {INDEX} has no {BEGIN} … {END} block", file=sys.stderr)
        return 2
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    INDEX.write_text(head + BEGIN + "\n" + table() + "\n" + END + tail)
    print(f"provenance: {INDEX.relative_to(ROOT)} updated")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
