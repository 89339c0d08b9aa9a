"""What the portable compile mode costs: the 2-h paper scene with ``HUDDLE_PORTABLE=1`` (every kernel compiled
for a generic x86-64 CPU, no ``fastmath``) against the default (the host CPU, ``fastmath`` in the wind kernels).

    python benchmarks/portable.py               # 3 repeats of each mode, interleaved, each a fresh process

Both modes run the same scene and seed (paper, N = 200, 2 h, the default numerics, seed 0) in fresh processes,
alternating, after one untimed run of each that fills its cache (the portable mode keeps its own). Reports the
median wall and CPU time of each mode, their ratio (of CPU times: the machines here are shared, and a
process's CPU time is what another process's load changes least), and each mode's outcome: the portable mode's floating-point operations
are the same on every x86-64 CPU (the default's differ with the CPU's vector width and fastmath's reassociation),
so its outcome is the one to compare across machines.

Writes ``benchmarks/results/portable.md`` and ``.csv``.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
RESULTS = ROOT / "benchmarks" / "results"

from benchmarks._machine import machine  # noqa: E402
from benchmarks._timing import write_rows  # noqa: E402
from benchmarks.two_hour import run_child  # noqa: E402

MODES = {"native": {"HUDDLE_PORTABLE": "0"}, "portable": {"HUDDLE_PORTABLE": "1"}}


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--minutes", type=float, default=120.0)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    if args.repeats < 1 or args.minutes <= 0:
        ap.error("--repeats must be >= 1 and --minutes > 0")
    spec = {"n": 200, "minutes": args.minutes, "seed": args.seed, "numerics": "default", "overrides": {}}
    for env in MODES.values():
        run_child({**spec, "minutes": 1.0}, env)  # fill each mode's cache (not timed)
    load0 = os.getloadavg()[0]
    rows = []
    for k in range(args.repeats):
        for mode, env in MODES.items():
            r = run_child(spec, env)
            rows.append({"mode": mode, "repeat": k, **r})
            print(f"{mode} {k}: wall {r['wall_s']:.1f} s, TNZ {r['tnz_fraction']:.3f}", flush=True)
    load1 = os.getloadavg()[0]
    RESULTS.mkdir(parents=True, exist_ok=True)
    write_rows(RESULTS / "portable.csv", rows)
    med = {m: float(np.median([r["wall_s"] for r in rows if r["mode"] == m])) for m in MODES}
    cpu = {m: float(np.median([r["cpu_s"] for r in rows if r["mode"] == m])) for m in MODES}
    lines = ["# The portable compile mode (`python benchmarks/portable.py`)", "",
             f"Paper scene, N = 200, {args.minutes:g} simulated min, numerics `default`, seed {args.seed}; "
             f"{args.repeats} repeats of each mode, interleaved, each a fresh process, caches warm; {machine()}; load "
             f"average before / after {load0:.1f} / {load1:.1f}.", "",
             "| mode | median CPU (s) | median wall (s) | CPU of each repeat (s) | TNZ | density (birds/m²) | "
             "interior T_exp (°C) |",
             "|---|---|---|---|---|---|---|"]
    for m in MODES:
        mine = [r for r in rows if r["mode"] == m]
        outcome = {(r["tnz_fraction"], r["density"], r["interior_t_exp"]) for r in mine}
        t, d, i = mine[0]["tnz_fraction"], mine[0]["density"], mine[0]["interior_t_exp"]
        cpus = ", ".join(f"{r['cpu_s']:.1f}" for r in mine)
        lines.append(f"| {m} | {cpu[m]:.1f} | {med[m]:.1f} | {cpus} | {t:.3f} | {d:.2f} | "
                     f"{i:.2f}{'' if len(outcome) == 1 else ' (repeats DIFFER)'} |")
    lines += ["", f"Portable / native CPU time: {cpu['portable'] / cpu['native']:.2f}× (medians of the same run)."]
    (RESULTS / "portable.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
