"""A long run: 24 simulated hours of the training scene, watched for drift and memory growth.

    python benchmarks/long_run.py                  # 24 h, training scene, seed 0
    python benchmarks/long_run.py --hours 2

Every ``--chunk`` simulated seconds it records: the heat budget's closure
(|released − stored change − boundary outflow − vertical loss| / largest term),
the heat the air received against the heat the penguins lost, the air
temperature's extremes, finiteness, Python-traced memory and resident memory.
Writes ``benchmarks/results/long_run.md`` / ``.csv``. The slow test
(tests/test_determinism.py) runs the same function for HUDDLE_LONG_RUN_HOURS
(default 2).
"""

from __future__ import annotations

import argparse
import gc
import os
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from benchmarks._models import RULE_ALONE_FAST  # noqa: E402

#: the model and numerics these results were measured on
MEASURED_ON = RULE_ALONE_FAST

from benchmarks._machine import machine  # noqa: E402
from benchmarks._timing import write_rows  # noqa: E402
from huddle_env import Scene, Simulation  # noqa: E402

RESULTS = ROOT / "benchmarks" / "results"


def _rss_bytes() -> int:
    try:
        with open("/proc/self/statm") as fh:
            return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except OSError:  # pragma: no cover - not Linux
        return 0


def long_run(hours: float, chunk_s: float = 600.0, scene: Scene | None = None, seed: int = 0,
             log=None) -> list[dict]:
    """Run the training scene for ``hours`` simulated h; per chunk: budget closure, energy balance, memory."""
    scene = scene or Scene.training(duration=hours * 3600.0, **MEASURED_ON)
    sim = Simulation(scene, seed=seed)
    rows = []
    tracemalloc.start()
    try:
        t0 = time.perf_counter()
        end = hours * 3600.0
        while sim.time < end - 1e-9:
            sim.run(until=min(end, sim.time + chunk_s))
            gc.collect()
            b = sim.heat.budget
            scale = max(abs(b["released"]), abs(b["stored_change"]), abs(b["boundary_outflow"]), 1e-300)
            cur, _ = tracemalloc.get_traced_memory()
            m = sim.metrics()
            row = {"t_h": sim.time / 3600.0, "wall_s": time.perf_counter() - t0,
                   "budget_rel": abs(b["residual"]) / scale,
                   "released_vs_lost": abs(b["released"] + sim.heat_pending - sim.energy_lost.sum()) / max(b["released"], 1e-300),
                   "traced_mb": cur / 2**20, "rss_mb": _rss_bytes() / 2**20,
                   "T_min": float(sim.heat.temperature.min()), "T_max": float(sim.heat.temperature.max()),
                   "tnz_fraction": float(m["tnz_fraction"]), "n_huddles": int(m["n_huddles"]),
                   "finite": bool(np.all(np.isfinite(sim.heat.temperature)) and np.all(np.isfinite(sim.positions)))}
            rows.append(row)
            if log is not None:
                log(row)
    finally:
        tracemalloc.stop()
    return rows


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--hours", type=float, default=24.0)
    ap.add_argument("--chunk", type=float, default=1800.0, help="simulated s between records (default 1800)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    if not args.hours > 0 or not args.chunk > 0:
        ap.error("--hours and --chunk must be > 0")
    load0 = os.getloadavg()[0]
    rows = long_run(args.hours, args.chunk, seed=args.seed,
                    log=lambda r: print(f"t = {r['t_h']:6.2f} h  wall {r['wall_s']:7.0f} s  budget {r['budget_rel']:.1e}  "
                                        f"rss {r['rss_mb']:.0f} MB  traced {r['traced_mb']:.1f} MB  TNZ {r['tnz_fraction']:.2f}",
                                        flush=True))
    RESULTS.mkdir(parents=True, exist_ok=True)
    write_rows(RESULTS / "long_run.csv", rows)
    sc = Scene.training(**MEASURED_ON)
    later = rows[1:] or rows
    lines = ["# Long run (`python benchmarks/long_run.py`)", "",
             f"Training scene ({sc.penguins.n_penguins} penguins, {sc.domain.length_x:g} m × {sc.domain.length_y:g} m at "
             f"Δ = {sc.domain.grid_spacing:g} m; the model `RULE_ALONE_FAST` of benchmarks/_models.py: the article's rule "
             f"alone on the fast preset with the 0.5 m fit), seed {args.seed}, {args.hours:g} simulated h "
             f"in {rows[-1]['wall_s'] / 60:.1f} min wall (load average at the start {load0:.1f}); {machine()}.", "",
             f"- heat budget closure: worst {max(r['budget_rel'] for r in rows):.1e} (relative), "
             f"released vs lost by the penguins: worst {max(r['released_vs_lost'] for r in rows):.1e};",
             f"- air temperature within [{min(r['T_min'] for r in rows):.3f}, {max(r['T_max'] for r in rows):.3f}] °C "
             f"(ambient {sc.air.air_temperature:g} °C, T_b {sc.penguins.body_temperature:g} °C); all fields finite: "
             f"{all(r['finite'] for r in rows)};",
             f"- memory after the first record: traced {min(r['traced_mb'] for r in later):.1f}–"
             f"{max(r['traced_mb'] for r in later):.1f} MB, resident {min(r['rss_mb'] for r in later):.0f}–"
             f"{max(r['rss_mb'] for r in later):.0f} MB.", "",
             "| t (h) | wall (s) | budget closure | released vs lost | T min (°C) | T max (°C) | TNZ | huddles | traced MB | RSS MB |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['t_h']:.2f} | {r['wall_s']:.0f} | {r['budget_rel']:.1e} | {r['released_vs_lost']:.1e} | "
                     f"{r['T_min']:.3f} | {r['T_max']:.2f} | {r['tnz_fraction']:.2f} | {r['n_huddles']} | "
                     f"{r['traced_mb']:.1f} | {r['rss_mb']:.0f} |")
    (RESULTS / "long_run.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
