"""Run time against error: every numerical shortcut measured against the fully coupled reference.

    python benchmarks/runtime_vs_error.py                       # N = 200, 5 simulated min, seeds 0 1 2
    python benchmarks/runtime_vs_error.py --configs fast article --seeds 0 --minutes 2

The **reference** (``REFERENCE_NUMERICS`` on the paper scene at the article's
Δ = 0.25 m): penguins, heat and wind all on the article's 0.02 s step, the
wind time-marched every step with the TVD-limited scheme (its own stable
sub-steps, ~0.003 s). Every other configuration starts from the same seed
(same initial positions) and is compared with it on

- **outcomes** at the end of the horizon — TNZ fraction, hull density and area
  of the largest huddle, time until one huddle holds 90 % of the birds —
  as *ensemble means over the seeds* (the coupled system is chaotic: single
  paths part after a few tens of seconds, so outcome errors are differences of
  ensemble means, with the seed-to-seed spread beside them);
- **trajectories** — RMS over penguins and over 0–60 s of position and of
  T_wc against the reference's path from the same seed (the window in which
  paths are still comparable), and the time at which the RMS position error
  first exceeds one body diameter (0.5 m): the divergence time.

The horizon is 5 simulated minutes, not the article's 2 h: the reference runs
~0.26 simulated s per wall s here (2 h would take ~8 h per seed). The huddle
forms within the first 1–2 minutes in every configuration, so the window
covers the formation and the first minutes of the huddle.

Writes ``benchmarks/results/runtime_vs_error.md`` / ``.csv`` (a row per
configuration) and ``runtime_vs_error.png`` (the Pareto plot: wall time
against each error). Each run executes in its own worker process
(``--workers``, default 2: one per core, numba limited to one thread each).
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from benchmarks._models import RULE_ALONE_FAST  # noqa: E402

RESULTS = ROOT / "benchmarks" / "results"

from benchmarks._machine import machine  # noqa: E402
from benchmarks._timing import write_rows  # noqa: E402

#: name -> (description, scene overrides). The reference first. ``_SLOW_STEP`` pins the article presets'
#: stepping (heat every coupling step at 1e-8 K, wind cfl 0.5, 3 s settle, no passes) for the rows that
#: vary the grid and the coupling step; the ``fast*`` rows are the defaults and variants of them.
_ACC = {"grid_spacing": 0.25, "wind_advection": "limited"}
_SLOW_STEP_REF = {"heat_every": 1, "heat_tolerance": 1e-8, "wind_cfl": 0.5, "wind_settle_time": 3.0}
_SLOW_STEP = {**_SLOW_STEP_REF, "wind_settle_passes": 0}  # (the reference re-solves the wind every step: no settle, no passes)
_H05 = {"grid_spacing": 0.5, "wind_advection": "hybrid", "coupling_dt": 0.5, "body_dt": 0.1}
CONFIGS: dict[str, tuple[str, dict]] = {
    "reference": ("Δ 0.25 m, all fields 0.02 s, wind every step (limited)",
                  {**_SLOW_STEP_REF, **_ACC, "coupling_dt": 0.02, "body_dt": 0.02, "wind_refresh_interval": 0.0}),
    "article": ("Δ 0.25 m, 0.02 s, wind re-solved every 30 s (article's scheme)",
                {**_SLOW_STEP, **_ACC, "coupling_dt": 0.02, "body_dt": 0.02, "wind_refresh_interval": 30.0}),
    "multirate_0.25": ("Δ 0.25 m, coupling 0.5 s / bodies 0.1 s, wind every 30 s (limited; preset accurate)",
                       {**_SLOW_STEP, **_ACC, "coupling_dt": 0.5, "body_dt": 0.1}),
    "multirate_0.25_hybrid": ("as multirate_0.25, hybrid wind advection",
                              {**_SLOW_STEP, "grid_spacing": 0.25, "wind_advection": "hybrid", "coupling_dt": 0.5, "body_dt": 0.1}),
    "multirate_0.5": ("Δ 0.5 m, coupling 0.5 s / bodies 0.1 s, wind every 30 s (limited)",
                      {**_SLOW_STEP, "grid_spacing": 0.5, "wind_advection": "limited", "coupling_dt": 0.5, "body_dt": 0.1}),
    "multirate_0.5_hybrid": ("Δ 0.5 m, hybrid wind, coupling 0.5 s (article-preset stepping: heat every step, wind cfl 0.5, 3 s settle)", {**_SLOW_STEP, **_H05}),
    "multirate_0.5_hybrid_c1": ("Δ 0.5 m, hybrid wind, coupling 1 s", {**_SLOW_STEP, **_H05, "coupling_dt": 1.0}),
    "multirate_0.5_hybrid_r60": ("Δ 0.5 m, hybrid wind, wind every 60 s", {**_SLOW_STEP, **_H05, "wind_refresh_interval": 60.0}),
    "multirate_1.0": ("Δ 1 m, coupling 0.5 s (limited)",
                      {**_SLOW_STEP, "grid_spacing": 1.0, "wind_advection": "limited", "coupling_dt": 0.5, "body_dt": 0.1}),
    "fast": ("Δ 0.5 m hybrid, coupling 1 s / bodies 0.1 s, heat every 5 s at 1e-5 K, wind cfl 0.9 with a 1.5 s settle "
             "+ 3 leak-damping passes every 30 s (the fast preset)", {}),
    "fast_p0": ("fast without the 3 passes after a refresh", {"wind_settle_passes": 0}),
    "fast_p2": ("fast with 2 passes", {"wind_settle_passes": 2}),
    "fast_heat1": ("fast with the heat advanced every coupling step (1 s)", {"heat_every": 1}),
    "fast_c05": ("fast with coupling 0.5 s (heat still every 5 s)", {"coupling_dt": 0.5, "heat_every": 10}),
    "fast_settle3": ("fast with the article presets' wind stepping (cfl 0.5, 3 s settle, no passes)",
                     {"wind_cfl": 0.5, "wind_settle_time": 3.0, "wind_settle_passes": 0}),
}

#: the cold start pins a strong drive (0.02, 50x the calibrated slope (m/s²)/°C: every bird walks at the cap and the
#: huddle forms within the first minute, inside the horizon) - the hardest case for the numerics
COLD_BASE = {"drive_slope": 0.02}
WARM_FROM_MINUTES = 60.0  # warm start: the state of a fast run from the same seed after this long
#: the warm state's numerics, pinned (not the moving defaults) so that cached reference runs and new
#: configurations start from the same state: the fast preset as it stood when the reference ran
WARM_STATE = {"wind_spinup_time": 40.0, "wind_settle_passes": 0}

RECORD_EVERY = 5.0      # s between recorded positions / T_wc
TRAJ_WINDOW = 60.0      # s: trajectories compared over [0, TRAJ_WINDOW]
DIVERGED_AT = 0.5       # m: RMS position error of one body diameter
TARGET_TNZ_PP = 2.0     # targets: TNZ within 2 percentage points ...
TARGET_DENSITY = 0.05   # ... and hull density within 5 %
TARGET_SPEEDUP = 50.0   # ... at >= 50x the reference's speed


def warm_state(task: tuple[int, int]) -> dict:
    """The warm start of one seed: a fast-preset run after WARM_FROM_MINUTES (the Simulation itself:
    each configuration takes its bodies and regrids its air with ``heat.sample``)."""
    seed, n = task
    from huddle_env import Scene, Simulation

    sim = Simulation(Scene.paper(n_penguins=n, **{**RULE_ALONE_FAST, **WARM_STATE}), seed=seed)
    sim.run(until=WARM_FROM_MINUTES * 60.0)
    return {"seed": seed, "sim": sim, "tnz_fraction": sim.tnz_fraction()}


def _cache_path(cache: str | None, name: str, seed: int, n: int, minutes: float, warm) -> Path | None:
    if not cache or name != "reference":  # only the (expensive, unchanged) reference is kept
        return None
    import hashlib

    key = repr((name, sorted(CONFIGS[name][1].items()), seed, n, minutes, "cold" if warm is None else "warm",
                COLD_BASE, WARM_FROM_MINUTES))
    return Path(cache) / f"{name}_s{seed}_{hashlib.sha256(key.encode()).hexdigest()[:12]}.npz"


#: a cached run: its recorded path as arrays, its outcomes as JSON (member ``meta``); read without pickle
_CACHE_ARRAYS = ("times", "positions", "t_wc")
_CACHE_SCALARS = {"config": str, "seed": int, "wall_s": float, "cpu_s": float, "init_s": float, "tnz_fraction": float,
                  "density": float, "area": float, "time_to_form_s": float, "wind_refreshes": int}


def _write_cached(path: Path, out: dict) -> None:
    import json

    path.parent.mkdir(parents=True, exist_ok=True)
    meta = json.dumps({k: kind(out[k]) for k, kind in _CACHE_SCALARS.items()})
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as fh:
        np.savez(fh, meta=np.array(meta), **{k: np.asarray(out[k], dtype=np.float64) for k in _CACHE_ARRAYS})
    os.replace(tmp, path)


def _read_cached(path: Path) -> dict:
    """A run written by :func:`_write_cached`: ``np.load(allow_pickle=False)``, names, types and shapes checked."""
    import json

    def bad(why: str) -> ValueError:
        return ValueError(f"--cache: {path} is not a cached run ({why}); delete it to run it again")

    try:
        with np.load(path, allow_pickle=False) as z:
            members = {k: z[k] for k in z.files}
        meta = json.loads(str(members.pop("meta")[()])) if "meta" in members else None
    except (ValueError, OSError, EOFError) as err:  # an object array, a damaged archive, ...
        raise bad(f"{type(err).__name__}: {err}") from None
    if sorted(members) != sorted(_CACHE_ARRAYS):
        raise bad(f"members {sorted(members)}")
    arrays = members
    if not isinstance(meta, dict) or meta.keys() != _CACHE_SCALARS.keys():
        raise bad("its meta is not the outcome record")
    for k, kind in _CACHE_SCALARS.items():
        v = meta[k]
        if not isinstance(v, kind) or isinstance(v, bool) or (kind is float and not isinstance(v, float)):
            raise bad(f"{k} = {v!r} is not a {kind.__name__}")
    t, x, twc = (arrays[k] for k in _CACHE_ARRAYS)
    if any(a.dtype != np.float64 for a in (t, x, twc)) or t.ndim != 1 or x.ndim != 3 or x.shape[0] != t.size \
            or x.shape[2] != 2 or twc.shape != x.shape[:2]:
        raise bad(f"array shapes {t.shape}, {x.shape}, {twc.shape}")
    return {**meta, **arrays}


def _load_kernels() -> None:
    """Pool initializer: run a tiny scene with each wind scheme past a refresh, so every numba kernel is
    loaded from its on-disk cache before any timed run (a first call costs ~1 s, as much as a whole
    3-min run of the fast preset, and would fall on whichever configuration a worker runs first)."""
    from huddle_env import Scene, Simulation

    for scheme in ("hybrid", "limited"):
        scene = Scene.training(n_penguins=4, length_x=10.0, length_y=6.0, placement_region=(2.0, 7.0, 1.0, 5.0),
                               wind_spinup_time=1.0, wind_advection=scheme, wind_refresh_interval=2.0, heat_every=2)
        sim = Simulation(scene, seed=0)
        sim.run(until=4.0)
        ref = Simulation(Scene.training(n_penguins=4, length_x=10.0, length_y=6.0, placement_region=(2.0, 7.0, 1.0, 5.0),
                                        wind_spinup_time=0.1, numerics="reference", duration=1.0), seed=0)
        ref.run(until=0.1)


def run_one(task: tuple) -> dict:
    """One configuration and seed (read from ``--cache`` if that run is there); returns outcomes, the recorded
    path and the wall and CPU time."""
    name, seed, n, minutes, warm, cache = task
    path = _cache_path(cache, name, seed, n, minutes, warm)
    if path is not None and path.exists():
        out = _read_cached(path)
        out["cached"] = True
        return out
    out = _run_one(name, seed, n, minutes, warm)
    if path is not None:
        _write_cached(path, out)
    return out


def _run_one(name: str, seed: int, n: int, minutes: float, warm) -> dict:
    from huddle_env import Scene, Simulation

    overrides = CONFIGS[name][1] if warm is not None else {**COLD_BASE, **CONFIGS[name][1]}
    horizon = minutes * 60.0
    scene = Scene.paper(n_penguins=n, duration=horizon, **{**RULE_ALONE_FAST, **overrides})
    t0 = time.perf_counter()
    c0 = time.process_time()
    if warm is None:
        sim = Simulation(scene, seed=seed)
    else:
        src = warm["sim"]
        sim = Simulation(scene, seed=seed, positions=src.positions, air_temperature=src.heat.sample)
    t_init = time.perf_counter() - t0
    times, pos, twc, frac = [0.0], [sim.positions.copy()], [sim.t_wc.copy()], []
    from huddle_env import analysis as M

    def largest_fraction() -> float:
        h = M.find_huddles(sim.positions)
        return h[0]["n_members"] / sim.n_penguins if h else 0.0

    frac.append(largest_fraction())
    k = 1
    while k * RECORD_EVERY <= horizon + 1e-9:
        sim.run(until=k * RECORD_EVERY)
        times.append(sim.time)
        pos.append(sim.positions.copy())
        twc.append(sim.t_wc.copy())
        frac.append(largest_fraction())
        k += 1
    wall = time.perf_counter() - t0
    cpu = time.process_time() - c0
    m = sim.metrics()
    formed = M.formation_time(times, frac)
    return {"config": name, "seed": seed, "wall_s": wall, "cpu_s": cpu, "init_s": t_init, "times": np.array(times),
            "positions": np.array(pos), "t_wc": np.array(twc), "tnz_fraction": m["tnz_fraction"],
            "density": m.get("largest_density_per_m2", math.nan), "area": m.get("largest_area_m2", math.nan),
            "time_to_form_s": formed, "wind_refreshes": sim.wind_refreshes}


def trajectory_errors(run: dict, ref: dict) -> tuple[float, float, float]:
    """(RMS position error over [0, 60 s], RMS T_wc error over [0, 60 s], divergence time) against ref."""
    common = [t for t in run["times"] if t <= TRAJ_WINDOW + 1e-9]
    ia = [int(np.argmin(np.abs(run["times"] - t))) for t in common]
    ib = [int(np.argmin(np.abs(ref["times"] - t))) for t in common]
    dp = run["positions"][ia] - ref["positions"][ib]
    dt_wc = run["t_wc"][ia] - ref["t_wc"][ib]
    pos_rms = float(np.sqrt(np.mean(np.sum(dp ** 2, axis=-1))))
    twc_rms = float(np.sqrt(np.mean(dt_wc ** 2)))
    n = min(len(run["times"]), len(ref["times"]))
    per_t = np.sqrt(np.mean(np.sum((run["positions"][:n] - ref["positions"][:n]) ** 2, axis=-1), axis=-1))
    over = np.nonzero(per_t > DIVERGED_AT)[0]
    diverged = float(run["times"][over[0]]) if over.size else math.inf
    return pos_rms, twc_rms, diverged


def summarise(runs: list[dict], names: list[str]) -> list[dict]:
    by = {(r["config"], r["seed"]): r for r in runs}
    seeds = sorted({r["seed"] for r in runs})
    ref_runs = [by[("reference", s)] for s in seeds]
    ref_mean = {k: float(np.nanmean([r[k] for r in ref_runs])) for k in ("tnz_fraction", "density", "area", "time_to_form_s")}
    ref_cpu = float(np.median([r["cpu_s"] for r in ref_runs]))
    rows = []
    for name in names:
        rs = [by[(name, s)] for s in seeds]
        row = {"config": name, "description": CONFIGS[name][0], "seeds": len(rs),
               "wall_s": float(np.median([r["wall_s"] for r in rs])),
               "cpu_s": float(np.median([r["cpu_s"] for r in rs])),
               "init_s": float(np.median([r["init_s"] for r in rs])),
               "cached": any(r.get("cached", False) for r in rs)}
        row["speedup"] = ref_cpu / row["cpu_s"]  # CPU time: robust to other load on a shared machine
        for k in ("tnz_fraction", "density", "area", "time_to_form_s"):
            v = np.array([r[k] for r in rs], dtype=float)
            row[k] = float(np.nanmean(v))
            row[k + "_sd"] = float(np.nanstd(v, ddof=1)) if len(v) > 1 else math.nan
        row["d_tnz_pp"] = 100.0 * (row["tnz_fraction"] - ref_mean["tnz_fraction"])
        row["d_density_pct"] = 100.0 * (row["density"] / ref_mean["density"] - 1.0)
        row["d_area_pct"] = 100.0 * (row["area"] / ref_mean["area"] - 1.0)
        row["d_form_s"] = row["time_to_form_s"] - ref_mean["time_to_form_s"]
        errs = [trajectory_errors(r, by[("reference", r["seed"])]) if "positions" in by[("reference", r["seed"])]
                else (math.nan, math.nan, math.nan) for r in rs]  # a reference read from --reference-runs: outcomes only
        row["pos_rms_m"] = float(np.mean([e[0] for e in errs]))
        row["twc_rms_c"] = float(np.mean([e[1] for e in errs]))
        row["diverged_s"] = float(np.median([e[2] for e in errs]))
        row["meets_targets"] = bool(abs(row["d_tnz_pp"]) <= TARGET_TNZ_PP and abs(row["d_density_pct"]) <= 100 * TARGET_DENSITY
                                    and row["speedup"] >= TARGET_SPEEDUP)
        rows.append(row)
    return rows


def pareto(rows: list[dict], key: str) -> set[str]:
    """Configurations not beaten on both CPU time and |error key| by another."""
    front = set()
    for a in rows:
        beaten = any(b is not a and b["cpu_s"] <= a["cpu_s"] and abs(b[key]) <= abs(a[key])
                     and (b["cpu_s"] < a["cpu_s"] or abs(b[key]) < abs(a[key])) for b in rows)
        if not beaten:
            front.add(a["config"])
    return front


def write(rows: list[dict], args, wall_total: float, load: tuple) -> None:
    RESULTS.mkdir(parents=True, exist_ok=True)
    stem = RESULTS / args.stem
    cols = ["config", "description", "seeds", "wall_s", "cpu_s", "init_s", "speedup", "tnz_fraction", "tnz_fraction_sd",
            "d_tnz_pp", "density", "density_sd", "d_density_pct", "area", "area_sd", "d_area_pct", "time_to_form_s",
            "time_to_form_s_sd", "d_form_s", "pos_rms_m", "twc_rms_c", "diverged_s", "meets_targets"]
    write_rows(stem.with_suffix(".csv"), rows, cols)
    fronts = {k: pareto(rows, k) for k in ("d_tnz_pp", "d_density_pct", "twc_rms_c")}
    ok = [r for r in rows if r["meets_targets"] and r["config"] != "reference"]
    fast = max(ok, key=lambda r: r["speedup"]) if ok else None
    lines = ["# Run time against error (`python benchmarks/runtime_vs_error.py`)", "",
             (f"**Cold start**: random placement, drive_slope pinned at {COLD_BASE['drive_slope']} (m/s²)/°C (the "
              "a strong drive, 50x the calibrated slope: the huddle forms inside the horizon). " if args.start == "cold" else
              f"**Warm start**: every configuration continues, on its own grid, the bodies and the (regridded) air "
              f"temperature of a fast-preset run of the same seed after {WARM_FROM_MINUTES:g} min (TNZ there "
              f"{', '.join(f'{t:.3f}' for t in args.warm_tnz)}), wind spun up on its grid; scene defaults. ") +
             f"Paper scene, N = {args.penguins}, {args.minutes:g} simulated min, seeds {' '.join(map(str, args.seeds))}; "
             f"{args.workers} worker process(es), one numba thread each; {machine()}; load average before / after "
             f"{load[0]:.1f} / {load[1]:.1f}; whole benchmark {wall_total / 60:.1f} min.", "",
             "Wall and CPU time: medians over seeds of one run (set-up with the wind spin-up included); the speed-up is "
             "the ratio of CPU times (one thread per run, so CPU ≈ wall on an idle core; CPU time does not count waiting "
             "for a core on a shared machine). Time to form: NaN if one huddle never held 90 % within the horizon. "
             "Outcome errors: "
             "ensemble mean over seeds minus the reference's ensemble mean (± = seed-to-seed sd of the configuration). "
             f"Trajectory errors: RMS over penguins and over 0–{TRAJ_WINDOW:g} s against the reference path of the same "
             f"seed, mean over seeds; 'parts at' = first time the RMS position error exceeds {DIVERGED_AT} m (median). "
             "P = on the Pareto front of CPU time against that error.", "",
             "| config | what | wall (s) | CPU (s) | speed-up | TNZ | ΔTNZ (pp) | density (birds/m²) | Δdensity | area (m²) | Δarea "
             "| time to form (s) | pos RMS 0–60 s (m) | T_wc RMS 0–60 s (°C) | parts at (s) | targets |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]

    def pm(r, k, fmt):
        sd = r[k + "_sd"]
        return (fmt % r[k]) + ("" if not np.isfinite(sd) else " ± " + (fmt % sd))

    for r in rows:
        p = lambda k: " P" if r["config"] in fronts[k] else ""  # noqa: E731
        lines.append(
            f"| {r['config']} | {r['description']}{(' (outcomes and CPU times read from ' + (args.reference_runs or '--cache') + ', same machine)') if r['cached'] else ''} | {r['wall_s']:.1f} | {r['cpu_s']:.1f} | {r['speedup']:.1f}× | {pm(r, 'tnz_fraction', '%.3f')} "
            f"| {r['d_tnz_pp']:+.1f}{p('d_tnz_pp')} | {pm(r, 'density', '%.2f')} | {r['d_density_pct']:+.1f} %{p('d_density_pct')} "
            f"| {pm(r, 'area', '%.1f')} | {r['d_area_pct']:+.1f} % | {pm(r, 'time_to_form_s', '%.0f')} | {r['pos_rms_m']:.3f} "
            f"| {r['twc_rms_c']:.2f}{p('twc_rms_c')} | {r['diverged_s']:.0f} | {'yes' if r['meets_targets'] else 'no'} |")
    lines += ["", f"Targets: ≥ {TARGET_SPEEDUP:g}× the reference's speed with |ΔTNZ| ≤ {TARGET_TNZ_PP:g} pp and "
              f"|Δdensity| ≤ {100 * TARGET_DENSITY:g} %."]
    if fast is not None:
        lines.append(f"Fastest configuration within the targets: **{fast['config']}** ({fast['speedup']:.0f}×, "
                     f"ΔTNZ {fast['d_tnz_pp']:+.1f} pp, Δdensity {fast['d_density_pct']:+.1f} %).")
    else:
        lines.append("No configuration meets all three targets in this run.")
    stem.with_suffix(".md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    plot(rows, fronts, stem.with_suffix(".png"))


def plot(rows: list[dict], fronts: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(13, 4), constrained_layout=True)
    panels = (("d_tnz_pp", "|ΔTNZ| (percentage points)", TARGET_TNZ_PP), ("d_density_pct", "|Δ hull density| (%)",
              100 * TARGET_DENSITY), ("twc_rms_c", "T_wc RMS over 0–60 s (°C)", None))
    for ax, (key, label, target) in zip(axes, panels):
        for r in rows:
            if not np.isfinite(r[key]):  # e.g. no huddle to measure a density on
                continue
            on = r["config"] in fronts[key]
            ax.scatter(r["cpu_s"], abs(r[key]) + 1e-3, color="C3" if on else "0.5", zorder=3)
            ax.annotate(r["config"], (r["cpu_s"], abs(r[key]) + 1e-3), fontsize=7, xytext=(3, 3), textcoords="offset points")
        pts = sorted((r["cpu_s"], abs(r[key]) + 1e-3) for r in rows if r["config"] in fronts[key] and np.isfinite(r[key]))
        if pts:
            ax.plot(*zip(*pts), color="C3", lw=1, ls="--")
        if target is not None:
            ax.axhline(target, color="C0", lw=1, ls=":", label="target")
            ax.legend(fontsize=7)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("CPU time of one run (s)")
        ax.set_ylabel(label)
    fig.suptitle("run time against error vs the fully coupled reference (red: Pareto front)")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--penguins", type=int, default=200)
    ap.add_argument("--minutes", type=float, default=5.0, help="simulated minutes per run (default 5)")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--configs", nargs="+", default=list(CONFIGS), choices=list(CONFIGS),
                    help="configurations (the reference is always run)")
    ap.add_argument("--workers", type=int, default=2, help="parallel worker processes (default 2)")
    ap.add_argument("--start", choices=["cold", "warm"], default="cold",
                    help="cold: random start (huddle forms in the horizon); warm: every configuration continues the "
                         f"state of a fast run after {WARM_FROM_MINUTES:g} min (a formed huddle in warmed air)")
    ap.add_argument("--stem", default=None, help="output file stem under benchmarks/results/")
    ap.add_argument("--cache", default=None,
                    help="directory to keep the reference runs in and reuse them from (same machine and settings: "
                         "their CPU time stands in the speed-up; the table says which rows came from it)")
    ap.add_argument("--reference-runs", default=None, metavar="CSV",
                    help="read the reference's outcomes and CPU times from another run's *_runs.csv (same machine, "
                         "same start; its numerics do not move with the defaults) instead of running it: outcome errors "
                         "and speed-ups only, no trajectory errors")
    args = ap.parse_args(argv)
    if args.stem is None:
        args.stem = "runtime_vs_error" if args.start == "cold" else "runtime_vs_error_warm"
    if args.penguins < 1 or args.minutes <= 0 or args.workers < 1:
        ap.error("--penguins and --workers must be >= 1 and --minutes > 0")
    names = ["reference"] + [c for c in args.configs if c != "reference"]
    # expensive runs first so the pool stays busy
    os.environ["NUMBA_NUM_THREADS"] = "1"
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    runs = []
    with ProcessPoolExecutor(max_workers=args.workers, initializer=_load_kernels) as pool:
        warm = {s: None for s in args.seeds}
        if args.start == "warm":
            for st in pool.map(warm_state, [(s, args.penguins) for s in args.seeds]):
                warm[st["seed"]] = st
                print(f"warm state seed {st['seed']}: TNZ {st['tnz_fraction']:.3f} after {WARM_FROM_MINUTES:g} min",
                      flush=True)
        args.warm_tnz = [warm[s]["tnz_fraction"] for s in args.seeds] if args.start == "warm" else None
        run_names = names
        if args.reference_runs:
            with open(args.reference_runs, newline="") as fh:
                ref_rows = {int(r["seed"]): r for r in csv.DictReader(fh) if r["config"] == "reference"}
            missing = [s for s in args.seeds if s not in ref_rows]
            if missing:
                ap.error(f"--reference-runs {args.reference_runs}: no reference row for seed(s) {missing}")
            for s in args.seeds:
                r = ref_rows[s]
                runs.append({"config": "reference", "seed": s, "cached": True,
                             **{k: float(r[k]) for k in ("wall_s", "cpu_s", "init_s", "tnz_fraction", "density", "area",
                                                         "time_to_form_s")}, "wind_refreshes": int(r["wind_refreshes"])})
            run_names = [c for c in names if c != "reference"]
        tasks = [(c, s, args.penguins, args.minutes, warm[s], args.cache) for c in run_names for s in args.seeds]
        for r in pool.map(run_one, tasks):
            print(f"{r['config']:28s} seed {r['seed']}  wall {r['wall_s']:7.1f} s  cpu {r['cpu_s']:7.1f} s  TNZ {r['tnz_fraction']:.3f}  "
                  f"density {r['density']:.2f}  form {r['time_to_form_s']:.0f} s", flush=True)
            runs.append(r)
    RESULTS.mkdir(parents=True, exist_ok=True)
    keys = ["config", "seed", "wall_s", "cpu_s", "init_s", "tnz_fraction", "density", "area", "time_to_form_s",
            "wind_refreshes"]
    write_rows(RESULTS / f"{args.stem}_runs.csv", runs, keys)  # one row per run
    write(summarise(runs, names), args, time.perf_counter() - t0, (load0, os.getloadavg()[0]))


if __name__ == "__main__":
    main()
