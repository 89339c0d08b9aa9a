"""Brinkman leak of the wind through a formed huddle after each wind refresh, against the leak-damping passes.

    python benchmarks/wind_leak.py                         # N = 100 200 800, seed 0, refreshes 60–120 min
    python benchmarks/wind_leak.py --penguins 200 --passes 0 2 3 4 --from-minutes 90 --to-minutes 120
    python benchmarks/wind_leak.py --quick                 # smoke run: N = 100, 40–45 min (writes wind_leak_quick.*)

What it measures. The penalised wind (``WindSolver``, cfl 0.9, refreshed every 30 s and advanced
``wind_settle_time`` = 1.5 s) lets some flow through a dense huddle (the Brinkman leak); each refresh
then applies ``wind_settle_passes`` penalise/project passes at fixed time (``WindSolver.settle``) to
damp it. For each colony size N, one 2-h paper scene (``Scene.paper(n_penguins=N)``, every scene
default, the defaults' passes included) runs with ``--seed``; at every wind refresh between
``--from-minutes`` and ``--to-minutes`` (scheduled refreshes that were skipped because no penguin
had moved more than ``wind_refresh_tolerance`` are not refreshes and are only counted):

1. the wind as the refresh found it is copied (``copy.deepcopy`` just before the step; the main run
   is never touched), given the step's obstacle mask χ (``set_solid``) and advanced
   ``wind_settle_time`` exactly as ``Simulation.step`` does: the post-settle state S;
2. from copies of S: k = 0 (S itself), 1, ..., ``--passes`` passes (``settle(k)``), and, as the
   converged level, S time-marched with the same mask for ``--march-seconds`` (12 s) at cfl
   ``--march-cfl`` (0.5);
3. the leak of each: mean |u| (m/s) over the cell centres within r of the largest huddle's centroid
   (``metrics.find_huddles`` of the positions the mask was built from), from
   ``velocity_at_cells``; r = 2 / 3 / 6 m for N = 100 / 200 / 800 (about 0.6 of the huddle's
   equivalent radius), 0.2 √N m for another N, or ``--radius``.

A check: the copy with the scene's own number of passes must equal the main run's wind after the
refresh bit for bit (reported as the max |Δ| of the faces; it is 0 unless the run is not reproducible).

Tables (leak in 1e-4 m/s): mean ± sample SD over the refreshes per column; the mean over the
refreshes of leak / converged leak; the per-pass factor (median over refreshes and consecutive k of
leak(k) / leak(k − 1)); the costs (main run, one pass, one march). Writes
``benchmarks/results/wind_leak.md`` and ``.csv`` (one row per refresh; ``--out`` another stem).
One process, one run at a time.
"""

from __future__ import annotations

import argparse
import copy
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from benchmarks._models import RULE_ALONE_FAST  # noqa: E402

RESULTS = ROOT / "benchmarks" / "results"

from benchmarks._machine import machine  # noqa: E402
from benchmarks._timing import write_rows  # noqa: E402

#: leak-region radius (m) round the largest huddle's centroid, per colony size (the scene's wind_settle_passes note)
RADIUS = {100: 2.0, 200: 3.0, 800: 6.0}
UNIT = 1e-4  # the tables' unit of speed, m/s


def radius_for(n: int, override: float | None) -> float:
    if override is not None:
        return float(override)
    return RADIUS.get(n, round(0.2 * math.sqrt(n) * 2) / 2)


def leak(wind, region: np.ndarray) -> float:
    """Mean |u| (m/s) over the cells of ``region`` (cell-centred velocity)."""
    vel = wind.velocity_at_cells()
    return float(np.hypot(vel[..., 0], vel[..., 1])[region].mean())


def region_mask(grid, centre, r: float) -> np.ndarray:
    x, y = np.meshgrid(grid.x_centres, grid.y_centres, indexing="ij")
    return (x - centre[0]) ** 2 + (y - centre[1]) ** 2 <= r * r


def measure_colony(n: int, args) -> tuple[list[dict], dict]:
    """One main run of N penguins; a row per refresh in the window, and the run's totals."""
    from huddle_env import Scene, Simulation
    from huddle_env import analysis as M

    scene = Scene.paper(n_penguins=n, **RULE_ALONE_FAST)  # the fast preset, its leak-damping passes
    nm = scene.numerics
    if scene.air.wind_speed <= 0 or nm.wind_refresh_interval <= 0:
        raise SystemExit("wind_leak: needs a scene with wind and a refresh interval > 0")
    r = radius_for(n, args.radius)
    t_from, t_to = args.from_minutes * 60.0, args.to_minutes * 60.0
    dt = nm.coupling_dt
    t0 = time.perf_counter()
    sim = Simulation(scene, seed=args.seed)
    rows: list[dict] = []
    skipped = no_huddle = 0
    t_measure = t_pass = t_march = 0.0
    n_pass = n_march = 0
    while sim.time < t_to - 1e-9:
        in_window = sim.time + dt >= t_from - 1e-9
        due = in_window and sim.time + dt >= sim._next_refresh - 1e-9  # this step's refresh is scheduled
        ts = time.perf_counter()
        before = copy.deepcopy(sim.wind) if due else None
        t_measure += time.perf_counter() - ts
        refreshes, skips = sim.wind_refreshes, sim.wind_refreshes_skipped
        sim.step()
        if not due:
            continue
        if sim.wind_refreshes == refreshes:
            skipped += sim.wind_refreshes_skipped - skips
            continue
        ts = time.perf_counter()
        huddles = M.find_huddles(sim.positions)
        if not huddles:
            no_huddle += 1
            t_measure += time.perf_counter() - ts
            continue
        big = huddles[0]
        region = region_mask(sim.grid, big["centroid_m"], r)
        w = before  # the refresh of Simulation.step, on the copy
        w.set_solid(np.array(sim.solid, copy=True))
        if nm.wind_settle_time > 0:
            w.advance(nm.wind_settle_time)
        row = {"n_penguins": n, "seed": args.seed, "time_min": sim.time / 60.0, "radius_m": r,
               "cells": int(region.sum()), "fraction_in_largest": big["n_members"] / n,
               "centroid_x_m": float(big["centroid_m"][0]), "centroid_y_m": float(big["centroid_m"][1])}
        match = float("nan")
        for k in args.passes:
            wk = copy.deepcopy(w)
            if k > 0:
                tp = time.perf_counter()
                wk.settle(k)
                t_pass += time.perf_counter() - tp
                n_pass += k
            row[f"leak_p{k}"] = leak(wk, region)
            if k == nm.wind_settle_passes:
                match = max(float(np.abs(wk.u - sim.wind.u).max()), float(np.abs(wk.v - sim.wind.v).max()))
        row["leak_main"] = leak(sim.wind, region)
        row["main_vs_copy_max_abs"] = match
        wc = copy.deepcopy(w)
        wc.cfl = args.march_cfl
        tm = time.perf_counter()
        row["march_steps"] = wc.advance(args.march_seconds)
        t_march += time.perf_counter() - tm
        n_march += 1
        row["leak_march"] = leak(wc, region)
        rows.append(row)
        t_measure += time.perf_counter() - ts
        if args.verbose:
            print(f"  N={n} t={row['time_min']:.1f} min: " + " ".join(
                f"p{k}={row[f'leak_p{k}'] / UNIT:.2f}" for k in args.passes) +
                f" march={row['leak_march'] / UNIT:.2f}", flush=True)
    wall = time.perf_counter() - t0
    totals = {"n": n, "radius_m": r, "refreshes": len(rows), "skipped": skipped, "no_huddle": no_huddle,
              "wall_s": wall, "measure_s": t_measure, "main_s": wall - t_measure,
              "ms_per_pass": 1e3 * t_pass / n_pass if n_pass else float("nan"),
              "s_per_march": t_march / n_march if n_march else float("nan"),
              "march_steps": float(np.mean([x["march_steps"] for x in rows])) if rows else float("nan"),
              "match_max": max((x["main_vs_copy_max_abs"] for x in rows), default=float("nan")),
              "settle_passes": nm.wind_settle_passes, "tnz_fraction": sim.tnz_fraction()}
    return rows, totals


def mean_sd(a) -> str:
    a = np.asarray(a, dtype=float)
    if a.size == 0:
        return "–"
    if a.size == 1:
        return f"{a[0]:.2f}"
    return f"{a.mean():.2f} ± {a.std(ddof=1):.2f}"


def tables(rows: list[dict], totals: list[dict], args) -> list[str]:
    ks = args.passes
    conv = f"cfl {args.march_cfl:g}, {args.march_seconds:g} s"
    label = [f"{k} pass" if k == 1 else f"{k} passes" for k in ks]
    head = "| N | r (m) | cells | refreshes (skipped) | " + " | ".join(label) + f" | {conv} |"
    sep = "|---" * (5 + len(ks)) + "|"
    out = ["## Leak (1e-4 m/s): mean ± SD over the refreshes", "", head, sep]
    ratio = ["## Leak ÷ the converged leak (mean over the refreshes of the per-refresh ratio)", "",
             "| N | " + " | ".join(label) + " | per-pass factor |", "|---" * (2 + len(ks)) + "|"]
    cost = ["## Costs and check", "",
            "| N | main run (s) | measurement (s) | ms / pass | s / march (steps) | default passes | "
            "main wind vs its copy, max abs diff (m/s) | TNZ at --to-minutes |",
            "|---|---|---|---|---|---|---|---|"]
    for tot in totals:
        g = [x for x in rows if x["n_penguins"] == tot["n"]]
        cells = f"{np.mean([x['cells'] for x in g]):.0f}" if g else "–"
        out.append(f"| {tot['n']} | {tot['radius_m']:g} | {cells} | {tot['refreshes']} ({tot['skipped']}) | " +
                   " | ".join(mean_sd([x[f"leak_p{k}"] / UNIT for x in g]) for k in ks) +
                   f" | {mean_sd([x['leak_march'] / UNIT for x in g])} |")
        fac = [x[f"leak_p{k}"] / x[f"leak_p{k - 1}"] for x in g for k in ks
               if k - 1 in ks and x[f"leak_p{k - 1}"] > 0]
        ratio.append(f"| {tot['n']} | " + " | ".join(
            f"{np.mean([x[f'leak_p{k}'] / x['leak_march'] for x in g]):.2f}" if g else "–" for k in ks) +
            f" | {np.median(fac):.2f} |" if fac else f"| {tot['n']} | " + " | ".join("–" for _ in ks) + " | – |")
        cost.append(f"| {tot['n']} | {tot['main_s']:.1f} | {tot['measure_s']:.1f} | {tot['ms_per_pass']:.2f} | "
                    f"{tot['s_per_march']:.2f} ({tot['march_steps']:.0f}) | {tot['settle_passes']} | "
                    f"{tot['match_max']:.3g} | {tot['tnz_fraction']:.3f} |")
    notes = []
    for tot in totals:
        if tot["no_huddle"]:
            notes.append(f"N = {tot['n']}: {tot['no_huddle']} refreshes without a huddle (left out).")
        if tot["settle_passes"] not in ks:
            notes.append(f"N = {tot['n']}: the scene's {tot['settle_passes']} passes are not in --passes (no check).")
        elif tot["refreshes"] and tot["match_max"] != 0.0:
            notes.append(f"N = {tot['n']}: the copy with {tot['settle_passes']} passes DIFFERS from the main run's "
                         f"wind (max {tot['match_max']:.3g} m/s): the measurement does not reproduce the refresh.")
    return out + [""] + ratio + [""] + cost + ([""] + notes if notes else [])


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--penguins", type=int, nargs="+", default=[100, 200, 800])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--passes", type=int, nargs="+", default=[0, 1, 2, 3, 4, 5])
    ap.add_argument("--from-minutes", type=float, default=60.0)
    ap.add_argument("--to-minutes", type=float, default=120.0)
    ap.add_argument("--march-seconds", type=float, default=12.0, help="converged level: time-marched this long (s)")
    ap.add_argument("--march-cfl", type=float, default=0.5, help="converged level: at this cfl")
    ap.add_argument("--radius", type=float, default=None, help="leak-region radius, m (default per N)")
    ap.add_argument("--quick", action="store_true", help="smoke run: N = 100, 40–45 min, to wind_leak_quick.*")
    ap.add_argument("--out", default=None, help="output stem (default benchmarks/results/wind_leak)")
    ap.add_argument("--verbose", action="store_true", help="a line per refresh")
    args = ap.parse_args(argv)
    if args.quick:
        args.penguins, args.from_minutes, args.to_minutes = [100], 40.0, 45.0
    out = Path(args.out) if args.out else RESULTS / ("wind_leak_quick" if args.quick else "wind_leak")
    args.passes = sorted(set(args.passes))
    if min(args.penguins) < 1 or args.passes[0] < 0 or args.seed < 0:
        ap.error("--penguins must be >= 1, --passes >= 0, --seed >= 0")
    if not 0 <= args.from_minutes < args.to_minutes:
        ap.error("need 0 <= --from-minutes < --to-minutes")
    if args.march_seconds <= 0 or not 0 < args.march_cfl <= 1:
        ap.error("need --march-seconds > 0 and 0 < --march-cfl <= 1")
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    rows, totals = [], []
    for n in args.penguins:
        r, tot = measure_colony(n, args)
        rows += r
        totals.append(tot)
        g = r
        print(f"N = {n}: {tot['refreshes']} refreshes ({tot['skipped']} skipped) in {tot['wall_s']:.0f} s; leak "
              + " ".join(f"{k}:{np.mean([x[f'leak_p{k}'] for x in g]) / UNIT:.2f}" for k in args.passes)
              + f" march:{np.mean([x['leak_march'] for x in g]) / UNIT:.2f}" if g else f"N = {n}: no refresh measured",
              flush=True)
    wall = time.perf_counter() - t0
    load1 = os.getloadavg()[0]
    out.parent.mkdir(parents=True, exist_ok=True)
    keys = (["n_penguins", "seed", "time_min", "radius_m", "cells", "fraction_in_largest", "centroid_x_m",
             "centroid_y_m"] + [f"leak_p{k}" for k in args.passes] +
            ["leak_march", "march_steps", "leak_main", "main_vs_copy_max_abs"])
    write_rows(out.with_suffix(".csv"), rows, keys)
    cmd = "python benchmarks/wind_leak.py" + (" " + " ".join(argv if argv is not None else sys.argv[1:])).rstrip()
    lines = [f"# Brinkman leak through a formed huddle after each wind refresh (`{cmd}`)", "",
             f"Paper scene, the fast preset (wind cfl 0.9, settle "
             f"{totals[0]['settle_passes'] if totals else '?'} passes after each refresh), N = "
             f"{' '.join(map(str, args.penguins))}, seed {args.seed}; every wind refresh from {args.from_minutes:g} "
             f"to {args.to_minutes:g} min. Leak: mean |u| at the cell centres within r of the largest huddle's "
             f"centroid, on copies of the post-settle wind after k passes, and after {args.march_seconds:g} s of "
             f"time-marching at cfl {args.march_cfl:g} from the same state (the converged level; method in the "
             f"script's docstring). Total wall {wall:.0f} s; NUMBA_NUM_THREADS="
             f"{os.environ.get('NUMBA_NUM_THREADS', 'default')}; {machine()}; load average before / after "
             f"{load0:.1f} / {load1:.1f}.", ""]
    lines += tables(rows, totals, args)
    out.with_suffix(".md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    print(f"wrote {out.with_suffix('.md')} and {out.with_suffix('.csv')}")


if __name__ == "__main__":
    main()
