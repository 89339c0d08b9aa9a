"""Speed of one WindSolver.step on the paper domain, beside two floors measured in the same run.

Scene: 100 m x 50 m (x the long side), U = 5 m/s inflow west, outflow east,
free-slip walls south/north, 200 penguin discs (r = 0.25 m) in a loose hex
cluster (spacing 0.9 m) round (30 m, 25 m). Sizes: dx = 0.5, 0.25, 0.125 m.

Floors: (a) one pressure solve of that size (the transform Poisson solve the
step uses); (b) streaming ten arrays of that size: a numpy triad
``a = b + s*c`` with ``out=`` (two ufunc passes, 5 arrays of traffic), timed
and scaled by 10/5.
Ratio = step / (a + b). Medians of several repeats, after a warm-up (JIT
compile excluded). Run with NUMBA_THREADING_LAYER=workqueue. Both advection
schemes (``--advection``): their stable step after the warm-up and the cost
of a simulated second (step / dt) beside the step time.

    python benchmarks/wind_step.py [--repeats 30] [--advection limited,hybrid] [--out benchmarks/results/wind_step]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("NUMBA_THREADING_LAYER", "workqueue")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from benchmarks._machine import machine  # noqa: E402
from benchmarks._timing import write_rows  # noqa: E402
from huddle_env.colony.placement import hex_lattice  # noqa: E402
from huddle_env.coupling import solid_fraction  # noqa: E402
from huddle_env.flow.wind import Inflow, Outflow, Wall, WindSolver  # noqa: E402

LENGTHS = (100.0, 50.0)
RADIUS = 0.25


def scene(dx: float, **kw) -> WindSolver:
    nx, ny = int(round(LENGTHS[0] / dx)), int(round(LENGTHS[1] / dx))
    s = WindSolver((nx, ny), dx, viscosity=kw.pop("viscosity", 0.02), density=1.4224,
                   boundaries={"west": Inflow(5.0), "east": Outflow(), "south": Wall(slip=True),
                               "north": Wall(slip=True)}, **kw)
    s.set_solid(solid_fraction(s.grid, hex_lattice(0.9, (30.0, 25.0), n=200), RADIUS))
    return s


def median_time(fn, repeats: int, inner: int = 1, clock=time.perf_counter) -> float:
    ts = []
    for _ in range(repeats):
        t0 = clock()
        for _ in range(inner):
            fn()
        ts.append((clock() - t0) / inner)
    return float(np.median(ts))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=30)
    ap.add_argument("--out", default=str(Path(__file__).parent / "results" / "wind_step"))
    ap.add_argument("--sizes", default="0.5,0.25,0.125")
    ap.add_argument("--advection", default="limited,hybrid")
    args = ap.parse_args()
    rows = []
    workers = None
    cases = [(float(x), a) for x in args.sizes.split(",") for a in args.advection.split(",")]
    for dx, advection in cases:
        s = scene(dx, advection=advection, cfl=0.5)
        workers = s._poisson.workers
        s.advance(2.0)  # warm-up: JIT compile and a developed flow round the cluster
        dt = s.stable_time_step()
        nx, ny = s.grid.shape
        inner = max(1, int(2e5 // (nx * ny)))
        rhs = np.random.default_rng(0).standard_normal((nx, ny))
        buf = np.empty_like(rhs)
        a, b, c = (np.random.default_rng(1).standard_normal((nx, ny)) for _ in range(3))

        def solve():
            np.copyto(buf, rhs)
            s._poisson.solve(buf)

        def triad():  # a = b + s*c as two ufunc passes with out=: 5 arrays of traffic
            np.add(b, np.multiply(c, 1.5, out=a), out=a)

        # interleaved batches, so that a change of machine load hits all three alike
        ts = {(k, kind): [] for k in ("step", "solve", "copy", "triad") for kind in ("wall", "cpu")}
        for _ in range(args.repeats):
            for kind, clock in (("wall", time.perf_counter), ("cpu", time.process_time)):
                ts["step", kind].append(median_time(lambda: s.step(min(dt, s.stable_time_step())), 1, inner, clock))
                ts["solve", kind].append(median_time(solve, 1, inner, clock))
                ts["copy", kind].append(median_time(lambda: np.copyto(buf, rhs), 1, inner, clock))
                ts["triad", kind].append(median_time(triad, 1, 10 * inner, clock))
        med = {key: float(np.median(v)) for key, v in ts.items()}
        t_step = med["step", "wall"]
        t_solve = max(med["solve", "wall"] - med["copy", "wall"], 0.0)
        t_stream = med["triad", "wall"] * 10.0 / 5.0
        cpu_ratio = med["step", "cpu"] / (max(med["solve", "cpu"] - med["copy", "cpu"], 0.0)
                                          + med["triad", "cpu"] * 2.0)
        ratio = t_step / (t_solve + t_stream)
        rows.append({"cells": f"{nx}x{ny}", "dx_m": dx, "advection": advection, "dt_s": dt,
                     "ms_per_simulated_s": 1e3 * t_step / dt, "step_ms": 1e3 * t_step, "pressure_solve_ms": 1e3 * t_solve,
                     "stream10_ms": 1e3 * t_stream, "ratio": ratio, "ratio_cpu_time": cpu_ratio})
        print(f"{nx}x{ny} dx={dx} {advection}: dt {dt:.4g} s, step {1e3*t_step:.3f} ms, solve {1e3*t_solve:.3f} ms, "
              f"stream10 {1e3*t_stream:.3f} ms, ratio {ratio:.2f} (CPU-time ratio {cpu_ratio:.2f})", flush=True)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    write_rows(out.with_suffix(".csv"), [{k: (f"{v:.4f}" if isinstance(v, float) else v) for k, v in r.items()}
                                         for r in rows])
    lines = ["# WindSolver.step speed", "",
             f"Machine: {machine()}; NUMBA_THREADING_LAYER={os.environ.get('NUMBA_THREADING_LAYER')}; "
             "numba kernels serial (a prange version measured slower on this shared 2-core machine); "
             f"scipy.fft workers = {workers}; projection_iterations = 1; cells = nx x ny.", "",
             "Scene: 100 m x 50 m, U = 5 m/s west inflow, east outflow, free-slip south/north, "
             "200 discs r = 0.25 m in a hex cluster (0.9 m) round (30, 25) m. Medians of "
             f"{args.repeats} interleaved repeats after a 2 s warm-up (JIT compile excluded). Load average "
             f"at the end of the run: {os.getloadavg()[0]:.1f} (a shared 2-core machine: absolute times are "
             "noisy; the ratio is measured in the same batches).", "",
             "Floors: one transform pressure solve of the grid; streaming ten arrays "
             "(numpy `a = b + s*c` with `out=`: two ufunc passes = 5 arrays of traffic, scaled to 10 arrays). "
             "ratio = step / (solve + stream10), wall-clock medians; target <= 1.5 at 200x400. The same ratio from "
             "process CPU time (all threads of the process; less sensitive to other jobs on the machine) beside it.",
             "dt: the stable step (cfl 0.5) after the warm-up; ms per simulated second = step / dt. The limited "
             "scheme (TVD MUSCL + Heun) does two explicit stages per step (one pressure solve) at about half the "
             "hybrid's step (module docstring of huddle_env.flow.wind).",
             "", "| cells | dx (m) | advection | dt (s) | step (ms) | ms per simulated s | pressure solve (ms) | "
             "stream 10 arrays (ms) | ratio | ratio (CPU time) |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['cells']} | {r['dx_m']} | {r['advection']} | {r['dt_s']:.4f} | {r['step_ms']:.3f} | "
                     f"{r['ms_per_simulated_s']:.0f} | {r['pressure_solve_ms']:.3f} | "
                     f"{r['stream10_ms']:.3f} | {r['ratio']:.2f} | {r['ratio_cpu_time']:.2f} |")
    lines += ["", "Generated by `python benchmarks/wind_step.py`."]
    out.with_suffix(".md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
