"""Helpers the benchmarks share: timers wrapped round a solver's entry points, and a CSV of row dicts."""

from __future__ import annotations

import csv
import time
from pathlib import Path
from typing import Any


def time_calls(spent: dict[str, float], owner: Any, name: str, label: str, clock=time.perf_counter) -> None:
    """Replace ``owner.name`` by a wrapper that adds each call's time (s, by ``clock``: wall time by default;
    ``time.process_time`` counts only this process's CPU, what a loaded machine does not inflate) to
    ``spent[label]``."""
    fn = getattr(owner, name)

    def wrapper(*a, **k):
        t = clock()
        try:
            return fn(*a, **k)
        finally:
            spent[label] = spent.get(label, 0.0) + clock() - t
    setattr(owner, name, wrapper)


def write_rows(path: Path | str, rows: list[dict], columns: list[str] | None = None) -> None:
    """``rows`` (dicts) as a CSV with a header: the benchmarks' one CSV writer.

    :param columns: the columns in order (keys of a row not among them are left out); default every
        key of the rows in order of first appearance. A row without a column gets an empty cell.
    """
    cols = list(dict.fromkeys(k for r in rows for k in r)) if columns is None else list(columns)
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=cols, restval="", extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)


def run_child(script: str, spec: dict, cwd=None):
    """Run ``python script --child JSON(spec)`` in a fresh process and return the JSON its last stdout line
    holds (the benchmarks' one-run-per-process pattern); raise with the child's stderr tail if it failed."""
    import json
    import subprocess
    import sys

    out = subprocess.run([sys.executable, script, "--child", json.dumps(spec)], capture_output=True, text=True,
                         cwd=cwd)
    if out.returncode != 0:
        raise RuntimeError(f"run {spec} failed:\n{out.stderr[-2000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])

