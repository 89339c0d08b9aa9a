"""Scaling: cost and memory against the number of penguins and the number of grid cells; env throughput.

    python benchmarks/scaling.py                 # N = 100 ... 10 000, grids 1 / 0.5 / 0.25 m, env throughput
    python benchmarks/scaling.py --penguins 100 200 800 --minutes 0.5

Three series, each point in its own fresh process (its peak resident memory is
that process's ``ru_maxrss``; numba limited to one thread):

1. **colony**: the paper scene scaled to the colony — N = 100, 200, 800, 2 000,
   5 000, 10 000 with the domain (100 m × 50 m at N = 200) and the placement
   region scaled by √(N/200) per side (cell counts rounded up to fast FFT
   lengths), so the grid cells grow ∝ N at a fixed spacing. Simulated s per wall s over ``--minutes`` after set-up (a wind
   refresh every 30 s included), the set-up time (wind spin-up) and the peak
   memory.
2. **grid**: N = 200 on the paper domain at Δ = 1, 0.5 and 0.25 m (cells ×4 per
   halving).
3. **env**: agent-steps per second of ``HuddleParallelEnv`` with random actions
   on the training scene (30 penguins) and on the paper scene (200), decision
   interval 5 s, after 7 untimed decisions (past the first wind refresh). The
   vectorised env and worker processes: ``benchmarks/env_throughput.py``.

The growth exponents are least-squares slopes of log(CPU s per simulated s)
against log N (series 1) and log cells (series 2). Writes
``benchmarks/results/scaling.md`` / ``.csv`` and ``scaling.png`` (``--tag T``: ``scaling_T.md`` …).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
sys.path.insert(0, str(ROOT))
from benchmarks._machine import machine  # noqa: E402
from benchmarks._models import RULE_ALONE_FAST  # noqa: E402
from benchmarks._timing import write_rows  # noqa: E402


def colony_overrides(n: int) -> dict:
    """The paper scene scaled so that N penguins meet the same initial crowding (√(N/200) per side).

    The cell counts are rounded up to lengths the FFT handles fast (``scipy.fft.next_fast_len``): the
    pressure solve transforms along y, and a length with a large prime factor costs several times
    more (measured: 1414 × 707 cells, 707 = 7 · 101: 37 ms a transform against 9.5 ms at 720), which
    would put the cost of one grid, not of the colony, into the growth exponent."""
    from scipy.fft import next_fast_len

    s = math.sqrt(n / 200.0)
    dx = 0.5
    lx = next_fast_len(max(20, round(100.0 * s / dx)), real=True) * dx
    ly = next_fast_len(max(10, round(50.0 * s / dx)), real=True) * dx
    return {"length_x": lx, "length_y": ly, "placement_region": (0.2 * lx, 0.6 * lx, 0.2 * ly, 0.8 * ly)}


def one_sim(spec: dict) -> dict:
    """Child process: build the scene, time set-up and ``minutes`` of simulated time."""
    import resource

    from huddle_env import Scene, Simulation

    scene = Scene.paper(n_penguins=spec["n"], **{**RULE_ALONE_FAST, **spec["overrides"]})
    t0 = time.perf_counter()
    sim = Simulation(scene, seed=0)
    t_init = time.perf_counter() - t0
    until = spec["minutes"] * 60.0
    t1 = time.perf_counter()
    c1 = time.process_time()
    sim.run(until=until)
    wall = time.perf_counter() - t1
    cpu = time.process_time() - c1
    return {"n": spec["n"], "cells": scene.domain.shape[0] * scene.domain.shape[1], "shape": scene.domain.shape,
            "spacing": scene.domain.grid_spacing, "init_s": t_init, "wall_s": wall, "cpu_s": cpu,
            "sim_per_wall": until / wall, "sim_per_cpu": until / cpu, "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
            "wind_refreshes": sim.wind_refreshes}


def one_env(spec: dict) -> dict:
    """Child process: env throughput with random actions (agent-steps per wall second)."""
    import resource

    from huddle_env.envs.parallel import HuddleParallelEnv

    env = HuddleParallelEnv(scene=spec["scene"], n_penguins=spec["n"], decision_interval=5.0,
                            max_cycles=10 ** 6, **spec.get("overrides", {}))
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    steps = spec["steps"]
    for _ in range(7):  # warm-up: 35 s, past the first wind refresh (every kernel loaded from numba's cache)
        env.step({a: rng.uniform(-1, 1, 2).astype(np.float32) for a in env.agents})
    t0 = time.perf_counter()
    c0 = time.process_time()
    for _ in range(steps):
        env.step({a: rng.uniform(-1, 1, 2).astype(np.float32) for a in env.agents})
    wall = time.perf_counter() - t0
    cpu = time.process_time() - c0
    return {"scene": spec["scene"], "n": spec["n"], "env_steps": steps, "wall_s": wall, "cpu_s": cpu,
            "agent_steps_per_s": steps * spec["n"] / cpu, "env_steps_per_s": steps / cpu,
            "agent_steps_per_wall_s": steps * spec["n"] / wall,
            "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0}


def child(kind: str, spec: dict) -> dict:
    env = dict(os.environ, NUMBA_NUM_THREADS="1")
    out = subprocess.run([sys.executable, __file__, "--child", kind, json.dumps(spec)], capture_output=True, text=True,
                         env=env, cwd=ROOT)
    if out.returncode != 0:
        raise RuntimeError(f"{kind} {spec} failed:\n{out.stderr[-2000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def _median_run(rs: list[dict], key: str) -> dict:
    """The run whose ``key`` is the median of the repeats (the lower middle one of an even count), with
    the repeats' range of ``key`` as ``<key>_min`` / ``<key>_max``."""
    ordered = sorted(rs, key=lambda r: r[key])
    out = dict(ordered[(len(ordered) - 1) // 2])
    out[key + "_min"], out[key + "_max"], out["repeats"] = ordered[0][key], ordered[-1][key], len(rs)
    return out


def slope(x, y) -> float:
    return float(np.polyfit(np.log(np.asarray(x, float)), np.log(np.asarray(y, float)), 1)[0])


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--penguins", type=int, nargs="+", default=[100, 200, 800, 2000, 5000, 10000])
    ap.add_argument("--grids", type=float, nargs="+", default=[1.0, 0.5, 0.25])
    ap.add_argument("--minutes", type=float, default=1.0, help="simulated minutes timed per point (default 1)")
    ap.add_argument("--env-steps", type=int, default=40, help="env steps timed per env scene (default 40)")
    ap.add_argument("--numerics", default=None, help="numerics preset of the scenes (default: fast, the preset the committed scaling.md was measured on)")
    ap.add_argument("--repeats", type=int, default=3, help="fresh processes per point, interleaved; medians (default 3)")
    ap.add_argument("--tag", default="", help="suffix of the output file names (scaling<TAG>.md, .csv, .png)")
    ap.add_argument("--child", nargs=2, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        kind, spec = args.child[0], json.loads(args.child[1])
        print(json.dumps(one_sim(spec) if kind == "sim" else one_env(spec)))
        return
    base = {} if args.numerics is None else {"numerics": args.numerics}
    t_start = time.perf_counter()
    load0 = os.getloadavg()[0]
    runs: dict[tuple, list[dict]] = {}
    for rep in range(args.repeats):  # interleaved: a slow drift of a shared machine hits every point alike
        for n in args.penguins:
            r = child("sim", {"n": n, "overrides": {**base, **colony_overrides(n)}, "minutes": args.minutes})
            runs.setdefault(("colony", n), []).append(r)
            print(f"[{rep}] colony N={n:6d} cells={r['cells']:8d}  {r['sim_per_cpu']:8.2f} sim-s/cpu-s  "
                  f"set-up {r['init_s']:6.1f} s  peak {r['peak_mb']:7.0f} MB", flush=True)
        for dx in args.grids:
            r = child("sim", {"n": 200, "overrides": {**base, "grid_spacing": dx}, "minutes": args.minutes})
            runs.setdefault(("grid", dx), []).append(r)
            print(f"[{rep}] grid dx={dx:5.2f} cells={r['cells']:8d}  {r['sim_per_cpu']:8.2f} sim-s/cpu-s  "
                  f"set-up {r['init_s']:6.1f} s", flush=True)
        for scene, n in (("training", 30), ("paper", 200)):
            r = child("env", {"scene": scene, "n": n, "steps": args.env_steps, "overrides": base})
            runs.setdefault(("env", scene), []).append(r)
            print(f"[{rep}] env {scene} N={n}: {r['agent_steps_per_s']:.0f} agent-steps/CPU-s", flush=True)
    colony = [_median_run(runs[("colony", n)], "sim_per_cpu") for n in args.penguins]
    grid = [_median_run(runs[("grid", dx)], "sim_per_cpu") for dx in args.grids]
    envs = [_median_run(runs[("env", sc)], "agent_steps_per_s") for sc in ("training", "paper")]
    wall_total = time.perf_counter() - t_start
    write(colony, grid, envs, args, wall_total, (load0, os.getloadavg()[0]))


def write(colony, grid, envs, args, wall_total, load) -> None:
    RESULTS.mkdir(parents=True, exist_ok=True)
    cost = lambda r: 1.0 / r["sim_per_cpu"]  # noqa: E731  CPU s per simulated s (robust to other load)
    k_n = slope([r["n"] for r in colony], [cost(r) for r in colony]) if len(colony) > 1 else math.nan
    k_n_big = (slope([r["n"] for r in colony if r["n"] >= 800], [cost(r) for r in colony if r["n"] >= 800])
               if sum(r["n"] >= 800 for r in colony) > 1 else math.nan)
    k_c = slope([r["cells"] for r in grid], [cost(r) for r in grid]) if len(grid) > 1 else math.nan
    k_mem = slope([r["n"] for r in colony], [r["peak_mb"] for r in colony]) if len(colony) > 1 else math.nan
    cols = ["series", "n_penguins", "cells", "spacing_m", "sim_s_per_cpu_s", "sim_s_per_wall_s", "init_s",
            "peak_mb", "agent_steps_per_cpu_s"]
    write_rows(RESULTS / f"scaling{args.tag}.csv",
               [{"series": s, "n_penguins": r["n"], "cells": r["cells"], "spacing_m": r["spacing"],
                 "sim_s_per_cpu_s": r["sim_per_cpu"], "sim_s_per_wall_s": r["sim_per_wall"], "init_s": r["init_s"],
                 "peak_mb": r["peak_mb"]} for s, series in (("colony", colony), ("grid", grid)) for r in series]
               + [{"series": f"env_{r['scene']}", "n_penguins": r["n"], "peak_mb": r["peak_mb"],
                   "agent_steps_per_cpu_s": r["agent_steps_per_s"]} for r in envs], cols)
    lines = ["# Scaling (`python benchmarks/scaling.py`)", "",
             f"{machine()}; one numba thread per point, each point a fresh process, {args.repeats} repeats interleaved (medians); load average before / after "
             f"{load[0]:.1f} / {load[1]:.1f}; whole benchmark {wall_total / 60:.1f} min; "
             f"numerics: {args.numerics or 'fast'}; {args.minutes:g} simulated min timed per point after set-up.", "",
             "## Penguins (domain scaled with the colony: cells ∝ N, Δ = 0.5 m)", "",
             "| N | domain (m) | cells | simulated s / CPU s (median, range) | CPU s / simulated s | simulated s / wall s | set-up (s) | peak memory (MB) |",
             "|---|---|---|---|---|---|---|---|"]
    for r in colony:
        lines.append(f"| {r['n']} | {r['shape'][0] * r['spacing']:g} × {r['shape'][1] * r['spacing']:g} | {r['cells']} "
                     f"| {r['sim_per_cpu']:.2f} ({r['sim_per_cpu_min']:.2f}–{r['sim_per_cpu_max']:.2f}) | {cost(r):.3f} "
                     f"| {r['sim_per_wall']:.2f} | {r['init_s']:.1f} | {r['peak_mb']:.0f} |")
    lines += ["", f"Growth of the cost (CPU s per simulated s) with N: exponent **{k_n:.2f}** over all N, "
              f"{k_n_big:.2f} for N ≥ 800 (N log N would read ≈ 1.1 over this range; cells grow ∝ N here, so this is "
              f"the cost of penguins and grid together); peak memory exponent {k_mem:.2f}.", "",
              "## Grid cells (N = 200, paper domain 100 m × 50 m)", "",
              "| Δ (m) | cells | simulated s / CPU s | CPU s / simulated s | set-up (s) | peak memory (MB) |",
              "|---|---|---|---|---|---|"]
    for r in grid:
        lines.append(f"| {r['spacing']:g} | {r['cells']} | {r['sim_per_cpu']:.2f} | {cost(r):.3f} | {r['init_s']:.1f} "
                     f"| {r['peak_mb']:.0f} |")
    lines += ["", f"Growth with cells: exponent **{k_c:.2f}** (the wind's stable step also shrinks ∝ Δ, so the wind "
              "part grows ∝ cells^1.5 at a fixed simulated time).", "",
              "## Environment throughput (random actions, decision interval 5 s)", "",
              "| scene | penguins | env steps / CPU s | agent-steps / CPU s | agent-steps / wall s | peak memory (MB) |",
              "|---|---|---|---|---|---|"]
    for r in envs:
        lines.append(f"| {r['scene']} | {r['n']} | {r['env_steps_per_s']:.2f} | {r['agent_steps_per_s']:.0f} "
                     f"| {r['agent_steps_per_wall_s']:.0f} | {r['peak_mb']:.0f} |")
    text = "\n".join(lines) + "\n"
    (RESULTS / f"scaling{args.tag}.md").write_text(text)
    print(text)
    plot(colony, grid, RESULTS / f"scaling{args.tag}.png")


def plot(colony, grid, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6), constrained_layout=True)
    n = np.array([r["n"] for r in colony], float)
    c = np.array([1.0 / r["sim_per_cpu"] for r in colony])
    axes[0].loglog(n, c, "o-", label="measured")
    if len(n):
        ref = c[0] * (n * np.log(n)) / (n[0] * np.log(n[0]))
        axes[0].loglog(n, ref, "k--", lw=1, label="∝ N log N")
    axes[0].set_xlabel("penguins N (cells ∝ N)")
    axes[0].set_ylabel("CPU s per simulated s")
    axes[0].legend(fontsize=8)
    axes[1].loglog(n, [r["peak_mb"] for r in colony], "o-")
    axes[1].set_xlabel("penguins N")
    axes[1].set_ylabel("peak memory (MB)")
    cells = np.array([r["cells"] for r in grid], float)
    axes[2].loglog(cells, [1.0 / r["sim_per_cpu"] for r in grid], "o-")
    axes[2].set_xlabel("grid cells (N = 200)")
    axes[2].set_ylabel("CPU s per simulated s")
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
