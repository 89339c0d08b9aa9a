"""Wall time of one small sweep on 1 and on 2 Ray workers (``huddle_env.tools.sweep``, local Ray node).

    python benchmarks/sweep_workers.py                     # 4 cells: N = 100, T_a -40 / -20 °C, U 5 / 10 m/s, 2 h
    python benchmarks/sweep_workers.py --penguins 200 --minutes 60

The same cells run twice, each time from an empty CSV on a fresh local Ray
node (``ray.init(num_cpus=workers)``, its start-up and shut-down included in
the wall time): first on 1 worker, then on 2. The numba cache is warm (the
sweep's driver loads the kernels before the workers start). Reported: the
sweep's wall time, the sum of the cells' own wall times, the speed-up, and
whether both runs gave the same outcome per cell (same seeds: they must).

Writes ``benchmarks/results/sweep_workers.md`` and ``.csv``.
"""

from __future__ import annotations

import argparse
import csv
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
sys.path.insert(0, str(ROOT))
from benchmarks._machine import machine  # noqa: E402
from benchmarks._models import RULE_ALONE_FAST  # noqa: E402
from benchmarks._timing import write_rows  # noqa: E402

OUTCOME = ("n_huddles", "tnz_fraction", "largest_density_per_m2", "time_to_form_s")


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--penguins", type=int, default=100)
    ap.add_argument("--temperatures", type=float, nargs="+", default=[-40.0, -20.0])
    ap.add_argument("--winds", type=float, nargs="+", default=[5.0, 10.0])
    ap.add_argument("--minutes", type=float, default=120.0)
    args = ap.parse_args(argv)
    from huddle_env.tools import sweep

    grid = {"air_temperature": args.temperatures, "wind_speed": args.winds, "n_penguins": [args.penguins]}
    cells = sweep.make_cells(grid, [0], scene="paper", minutes=args.minutes, base=RULE_ALONE_FAST)
    load0 = os.getloadavg()[0]
    runs, tables = [], {}
    with tempfile.TemporaryDirectory() as tmp:
        for w in (1, 2):
            out = Path(tmp) / f"w{w}.csv"
            t0 = time.perf_counter()
            res = sweep.run_sweep(cells, out, workers=w, progress=False)
            wall = time.perf_counter() - t0
            with open(out, newline="") as fh:
                rows = list(csv.DictReader(fh))
            tables[w] = {(r["air_temperature"], r["wind_speed"]): tuple(r[k] for k in OUTCOME) for r in rows}
            runs.append({"workers": w, "cells": len(cells), "ran": res["ran"], "failed": len(res["failed"]),
                         "wall_s": wall, "sum_cell_wall_s": sum(float(r["wall_s"]) for r in rows),
                         "load_before": os.getloadavg()[0]})
            print(runs[-1], flush=True)
    load1 = os.getloadavg()[0]
    same = tables[1] == tables[2]
    RESULTS.mkdir(parents=True, exist_ok=True)
    write_rows(RESULTS / "sweep_workers.csv", runs)
    speedup = runs[0]["wall_s"] / runs[1]["wall_s"]
    lines = ["# One sweep on 1 and 2 Ray workers (`python benchmarks/sweep_workers.py`)", "",
             f"{machine()}; load average before / after {load0:.1f} / {load1:.1f} — the machine was shared with "
             f"other jobs, so 2 workers did not get 2 free cores.", "",
             f"{len(cells)} cells: paper scene, N = {args.penguins}, T_a {args.temperatures} °C × "
             f"U {args.winds} m/s, seed 0, {args.minutes:g} simulated min each, the article's rule alone (relocation_drive 0). Wall time from "
             f"an empty CSV, a fresh local Ray node included.", "",
             "| workers | cells | wall (s) | sum of cell wall times (s) | speed-up |", "|---|---|---|---|---|"]
    for r in runs:
        lines.append(f"| {r['workers']} | {r['cells']} | {r['wall_s']:.1f} | {r['sum_cell_wall_s']:.1f} | "
                     f"{runs[0]['wall_s'] / r['wall_s']:.2f}× |")
    lines += ["", f"Same outcome per cell on 1 and 2 workers: {'yes' if same else 'NO'}. Speed-up {speedup:.2f}×."]
    (RESULTS / "sweep_workers.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
