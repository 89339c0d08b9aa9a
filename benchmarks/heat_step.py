"""Cost of one air-temperature step, and the stable step (not a test).

Median wall time of ``HeatSolver.step`` on grids of nx × ny = 200 × 100,
400 × 200 (the paper scene, 100 m × 50 m at 0.25 m) and 800 × 400 cells,
spacing 0.25 m, in a realistic flow: uniform 5 m/s west → east (inflow /
outflow, slip walls) plus a divergence-free perturbation (stream function,
peak ≈ 7 m/s), with a source of 200 penguins. Both advection schemes, 1 and 2
numba threads. JIT compile time is excluded (warm-up steps first). Also the
stable step at uniform 5 and 14 m/s for Δ = 0.25 and 0.5 m.

Run: ``NUMBA_THREADING_LAYER=workqueue python benchmarks/heat_step.py``
→ benchmarks/results/heat_step.md/.csv
"""

from __future__ import annotations

import os
import pathlib
import sys
import time

os.environ.setdefault("NUMBA_THREADING_LAYER", "workqueue")
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

import numba  # noqa: E402
import numpy as np  # noqa: E402

from benchmarks._machine import machine  # noqa: E402
from benchmarks._timing import write_rows  # noqa: E402
from huddle_env.flow.boundaries import Inflow, Outflow, Wall  # noqa: E402
from huddle_env.flow.grid import Grid  # noqa: E402
from huddle_env.flow.heat import HeatSolver, deposit_heat  # noqa: E402

RESULTS = pathlib.Path(__file__).parent / "results"
CHANNEL = {"west": Inflow(5.0), "east": Outflow(), "south": Wall(slip=True), "north": Wall(slip=True)}
SHAPES = [(200, 100), (400, 200), (800, 400)]
DX = 0.25


def realistic_flow(grid: Grid) -> tuple[np.ndarray, np.ndarray]:
    lx, ly = grid.lengths
    X, Y = np.meshgrid(grid.x_faces, grid.y_faces, indexing="ij")
    psi = 5.0 * Y + 2.0 * ly / np.pi * 0.5 * np.sin(2 * np.pi * X / lx * 3) * np.sin(np.pi * Y / ly)
    u = (psi[:, 1:] - psi[:, :-1]) / grid.spacing
    v = -(psi[1:, :] - psi[:-1, :]) / grid.spacing
    return u, v


def time_steps(shape, scheme: str, threads: int, repeats: int) -> tuple[float, float]:
    numba.set_num_threads(threads)
    grid = Grid(shape, DX)
    u, v = realistic_flow(grid)
    heat = HeatSolver(grid, CHANNEL, advection=scheme, implicit_tolerance=1e-8)
    rng = np.random.default_rng(0)
    lx, ly = grid.lengths
    pos = rng.normal([lx / 3, ly / 2], 4.0, size=(200, 2))
    q = deposit_heat(grid, pos, 60.0, 0.25)
    dt = heat.stable_time_step(u, v)
    for _ in range(20):  # JIT compile, thread pool start, warm caches
        heat.step(dt, u, v, q)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        heat.step(dt, u, v, q)
        times.append(time.perf_counter() - t0)
    sub = []
    for _ in range(max(3, repeats // 20)):  # advance(): the stable step is computed once per call
        t0 = time.perf_counter()
        n = heat.advance(20 * dt, u, v, q)
        sub.append((time.perf_counter() - t0) / n)
    return 1e3 * float(np.median(times)), 1e3 * float(np.min(times)), dt, 1e3 * float(np.median(sub))


def main() -> None:
    load_start = os.getloadavg()[0]
    rows = []
    for scheme in ("limited", "limited_lw", "upwind"):  # discarded: first-call costs of each kernel
        time_steps(SHAPES[0], scheme, 2, repeats=50)
    for shape in SHAPES:
        for scheme in ("limited", "limited_lw", "upwind"):
            for threads in (1, 2):
                if threads > numba.config.NUMBA_NUM_THREADS:
                    continue
                rounds = [time_steps(shape, scheme, threads, repeats={200: 300, 400: 150, 800: 50}[shape[0]])
                          for _ in range(5)]  # this VM is noisy: best of 5 rounds' medians
                ms = min(r[0] for r in rounds)
                ms_min = min(r[1] for r in rounds)
                dt = rounds[0][2]
                ms_sub = min(r[3] for r in rounds)
                rows.append({"nx": shape[0], "ny": shape[1], "cells": shape[0] * shape[1],
                             "scheme": scheme, "threads": threads, "ms_per_step": round(ms, 3), "min_ms_per_step": round(ms_min, 3),
                             "ms_per_advance_substep": round(ms_sub, 3),
                             "dt_s": round(dt, 5), "ms_per_simulated_s": round(ms / dt, 1)})
                print(rows[-1], flush=True)
    stable = []
    for dx in (0.25, 0.5):
        grid = Grid((40, 20), dx)
        v = np.zeros((40, 21))
        for speed in (5.0, 14.0):
            u = np.full((41, 20), speed)
            for scheme in ("limited", "limited_lw", "upwind"):
                heat = HeatSolver(grid, CHANNEL, advection=scheme, implicit_tolerance=1e-8)
                stable.append({"dx_m": dx, "speed_m_s": speed, "scheme": scheme,
                               "stable_dt_s": heat.stable_time_step(u, v)})
    RESULTS.mkdir(parents=True, exist_ok=True)
    write_rows(RESULTS / "heat_step.csv", rows)
    lines = [
        "# Air-temperature step cost (benchmarks/heat_step.py)",
        "",
        f"Machine: {machine()}; numba {numba.__version__}, threading layer "
        f"{os.environ.get('NUMBA_THREADING_LAYER')}; Δ = {DX} m; flow: 5 m/s inflow/outflow "
        "plus a divergence-free perturbation (peak ≈ 7 m/s); 200 penguins' source. "
        "Median of repeated `step` calls after warm-up (JIT excluded), best of 5 rounds (the shared 2-core VM is noisy: other jobs run beside it; expect ±30 %). `limited` = MC-limited "
        "fluxes with SSP-RK2 (two flux evaluations per step); `limited_lw` = single-stage "
        "Lax–Wendroff-type limited fluxes; `upwind` = donor cell, forward Euler. "
        "`step` checks the stable step on every call; `advance` computes it once per call "
        "(column: median ms per sub-step of advance(20 dt)). "
        "ms per simulated s = median ms/step ÷ stable dt of this flow.",
        "",
        f"Load average (1 min) at start / end of the run: {load_start:.1f} / {os.getloadavg()[0]:.1f} "
        "(other jobs share these cores; with a load above the core count, trust the min column).",
        "",
        "| nx × ny | cells | scheme | threads | median ms / step | min ms / step | ms / sub-step in advance | stable dt (s) | ms per simulated s (median step) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(f"| {r['nx']} × {r['ny']} | {r['cells']} | {r['scheme']} | {r['threads']} | "
                     f"{r['ms_per_step']:.3f} | {r['min_ms_per_step']:.3f} | {r['ms_per_advance_substep']:.3f} | {r['dt_s']} | {r['ms_per_simulated_s']} |")
    lines += ["", "Stable step (cfl = 0.9, κ_eff = 5e-4 m²/s) for a uniform wind:", "",
              "| Δ (m) | wind (m/s) | scheme | stable dt (s) |", "|---|---|---|---|"]
    for s in stable:
        lines.append(f"| {s['dx_m']} | {s['speed_m_s']:g} | {s['scheme']} | {s['stable_dt_s']:.5f} |")
    (RESULTS / "heat_step.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
