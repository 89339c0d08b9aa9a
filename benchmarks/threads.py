"""Serial against threaded wind kernels (huddle_env.threads), per grid, and a threading layer's hand-off.

    python benchmarks/threads.py                # paper scene grids 0.5 / 0.25 / 0.125 m, every core
    python benchmarks/threads.py --grids 0.25 --batches 60

Per grid (the paper scene's wind after its spin-up, N = 200): the predictor, the divergence, the
correction pass (correct, synchronise, add the pressure), the Poisson solve (threaded: scipy.fft's
workers; the wind keeps one, as this measures) and one whole wind step,
each called in batches of 20, the serial kernel and the threaded one on 1 and on ``--threads``
threads alternating batch by batch (so that a noisy neighbour slows both alike); the median and the
minimum µs per call over the batches. Then the cost of an empty threaded region under each numba
threading layer this machine has (a fresh process each: the layer is fixed per process). The
threaded kernels give the serial result bit for bit (tests/test_threads.py); this measures only
their speed. Writes ``benchmarks/results/threads.md`` and ``.csv``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
RESULTS = ROOT / "benchmarks" / "results"

from benchmarks._machine import machine  # noqa: E402
from benchmarks._timing import write_rows  # noqa: E402

LAYER_CHILD = """
import os, sys, time, json
os.environ["NUMBA_THREADING_LAYER"] = sys.argv[1]
import numba as nb, numpy as np
@nb.njit(parallel=True)
def empty(a):
    for i in nb.prange(a.shape[0]):
        a[i] = i
a = np.zeros(2)
empty(a)
out = {}
for n in (1, nb.config.NUMBA_NUM_THREADS):
    nb.set_num_threads(n)
    ts = []
    for _ in range(30):
        t = time.perf_counter()
        for _ in range(200):
            empty(a)
        ts.append((time.perf_counter() - t) / 200 * 1e6)
    out[n] = sorted(ts)[len(ts) // 2]
print(json.dumps({"layer": nb.threading_layer(), "us": out}))
"""


def layer_costs() -> list[dict]:
    rows = []
    for layer in ("omp", "workqueue", "tbb"):
        out = subprocess.run([sys.executable, "-c", LAYER_CHILD, layer], capture_output=True, text=True)
        if out.returncode != 0:
            rows.append({"layer": layer, "available": False})
            continue
        res = json.loads(out.stdout.strip().splitlines()[-1])
        rows.append({"layer": layer, "available": True,
                     **{f"empty_region_us_{n}_threads": v for n, v in res["us"].items()}})
    return rows


def kernel_rows(grid: float, n_threads: int, batches: int) -> list[dict]:
    from huddle_env import Scene, Simulation, threads
    from huddle_env.flow.wind import advection as A
    from huddle_env.flow.wind import projection as P

    threads.set_threads(1)
    sim = Simulation(Scene.paper(grid_spacing=grid), seed=0)
    w = sim.wind
    nx, ny = w.grid.nx, w.grid.ny
    h = w.grid.spacing
    dt = 0.5 * w.stable_time_step()
    args = (dt, w.viscosity, h, 0.0, 0.0, w.density, w._ilo, w._ihi, w._jlo, w._jhi)
    rhs = np.random.default_rng(0).standard_normal((nx, ny))
    phi = w._poisson.solve(rhs.copy())
    from huddle_env.flow.pressure import PoissonSolver

    solvers = {th: PoissonSolver((nx, ny), h, w._poisson.kinds, workers=th) for th in (1, n_threads)}
    cw, ce, cs, cn = w._code_ints
    up, vp, pp = w._up.copy(), w._vp.copy(), w._pp.copy()
    us, vs = np.zeros_like(up), np.zeros_like(vp)

    def kernels(par: bool, th: int):
        pred = A.predictor_parallel if par else A.predictor
        div = P.divergence_parallel if par else P.divergence
        fin = P.finish_pass_parallel if par else P.finish_pass
        return {
            "predictor": lambda: pred(up, vp, pp, us, vs, *args),
            "divergence": lambda: div(up, vp, h, w._rhs),
            "correction pass": lambda: fin(us, vs, phi, h, w._ilo, w._ihi, w._jlo, w._jhi, cw, ce, cs, cn,
                                           w._px, w._py, pp, 1e-9, w._codes),
            "Poisson solve": lambda: solvers[th if par else 1].solve(rhs.copy()),  # scipy.fft workers
            "wind step": lambda: w._step(dt),
        }

    variants = [("serial", False, 1), ("threaded, 1 thread", True, 1), (f"threaded, {n_threads} threads", True, n_threads)]
    times: dict[tuple[str, str], list[float]] = {}
    for _name, par, th in variants:  # compile and warm
        threads.set_threads(th if par else 1)
        threads.parallel(10 ** 12)
        for f in kernels(par, th).values():
            f()
    for _ in range(batches):
        for name, par, th in variants:
            threads.set_threads(th if par else 1)
            if par:
                threads.parallel(10 ** 12)  # numba's pool sized
                import numba

                numba.set_num_threads(th)
            saved = threads.PARALLEL_MIN_CELLS
            threads.PARALLEL_MIN_CELLS = 1 if par else 10 ** 12  # the wind step takes the variant's kernels
            try:
                for kname, f in kernels(par, th).items():
                    t = time.perf_counter()
                    for _ in range(20):
                        f()
                    times.setdefault((kname, name), []).append((time.perf_counter() - t) / 20 * 1e6)
            finally:
                threads.PARALLEL_MIN_CELLS = saved
    rows = []
    for (kname, name), ts in times.items():
        rows.append({"grid_m": grid, "cells": nx * ny, "kernel": kname, "variant": name,
                     "median_us": float(np.median(ts)), "min_us": float(np.min(ts)), "batches": len(ts)})
    return rows


def main(argv: list[str] | None = None) -> None:
    from huddle_env import threads

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--grids", type=float, nargs="+", default=[0.5, 0.25, 0.125])
    ap.add_argument("--threads", type=int, default=threads.available())
    ap.add_argument("--batches", type=int, default=40)
    args = ap.parse_args(argv)
    if not 2 <= args.threads <= threads.available():
        ap.error(f"--threads must be in [2, {threads.available()}]; got {args.threads}")
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    rows = []
    for g in args.grids:
        rows += kernel_rows(g, args.threads, args.batches)
        print(f"grid {g} m done", flush=True)
    layers = layer_costs()
    load1 = os.getloadavg()[0]
    RESULTS.mkdir(parents=True, exist_ok=True)
    write_rows(RESULTS / "threads.csv", rows)
    lines = ["# Serial against threaded wind kernels (`python benchmarks/threads.py`)", "",
             f"Paper scene, N = 200, the wind after its spin-up; {machine()}; load average before / after "
             f"{load0:.1f} / {load1:.1f}; {args.batches} batches of 20 calls per kernel and variant, the variants "
             f"alternating batch by batch; whole benchmark {(time.perf_counter() - t0) / 60:.1f} min. µs per call: "
             "median (min) over the batches; speed-up: the serial median over the threaded one.", "",
             f"| grid (m) | cells | kernel | serial (µs) | threaded, 1 thread (µs) | threaded, {args.threads} threads (µs) "
             f"| speed-up on {args.threads} threads |", "|---|---|---|---|---|---|---|"]
    by = {(r["grid_m"], r["kernel"], r["variant"]): r for r in rows}
    for g in args.grids:
        for k in ("predictor", "divergence", "correction pass", "Poisson solve", "wind step"):
            s = by[(g, k, "serial")]
            one = by[(g, k, "threaded, 1 thread")]
            many = by[(g, k, f"threaded, {args.threads} threads")]
            lines.append(f"| {g:g} | {s['cells']} | {k} | {s['median_us']:.1f} ({s['min_us']:.1f}) | "
                         f"{one['median_us']:.1f} ({one['min_us']:.1f}) | {many['median_us']:.1f} ({many['min_us']:.1f}) "
                         f"| {s['median_us'] / many['median_us']:.2f}x |")
    lines += ["", "An empty threaded region (one `prange` over 2 items), median µs per call, a fresh process per layer:",
              "", "| threading layer | 1 thread (µs) | every core (µs) |", "|---|---|---|"]
    for r in layers:
        if not r["available"]:
            lines.append(f"| {r['layer']} | not on this machine | |")
            continue
        vals = [v for k, v in r.items() if k.startswith("empty_region_us_")]
        lines.append(f"| {r['layer']} | {vals[0]:.1f} | {vals[-1]:.1f} |")
    lines += ["", f"Threads are used from `PARALLEL_MIN_CELLS` = {threads.PARALLEL_MIN_CELLS} cells "
              "(huddle_env.threads); the layer order the package sets: omp, workqueue, tbb."]
    (RESULTS / "threads.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
