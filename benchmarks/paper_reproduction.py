"""Reproduce the article's huddle: paper scenes for N = 100, 200, 800 over 2 h, several seeds.

    python benchmarks/paper_reproduction.py                    # N = 100 200 800, seeds 0 1 2, 120 min
    python benchmarks/paper_reproduction.py --penguins 200 --seeds 0 --minutes 60 --grid 0.5

Writes to ``benchmarks/results/``:

- ``paper_reproduction.md`` / ``.csv``: mean ± sd over seeds of the TNZ
  fraction, hull density, hull area, ellipse axes and area, aspect ratio,
  interior T_exp, windward/leeward T_wc and heat loss, and the time until one
  huddle holds 90 % of the penguins, beside the article's values;
- ``paper_timeseries_N<N>.csv``: the metrics every minute of every run;
- ``paper_fig6_N<N>.png``: snapshots at 0/30/60/90/120 min (article Fig. 6);
- ``paper_fig7_N<N>.png``: histogram of T_wc at the end (Fig. 7);
- ``paper_fig9_11_N<N>.png``: radial profiles of T_exp, heat loss and local
  density against r/R (Figs. 9–11).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks._machine import machine  # noqa: E402
from benchmarks._timing import write_rows  # noqa: E402
from huddle_env import Scene, Simulation  # noqa: E402
from huddle_env import metrics as M  # noqa: E402
from huddle_env.rendering import save_snapshot_strip  # noqa: E402

RESULTS = ROOT / "benchmarks" / "results"

#: the article's values (docs/model.md, "Calibration targets"), for 200 penguins after 2 h
ARTICLE = {"tnz_fraction": "0.70–0.75", "largest_density_per_m2": "≈ 3.0 (field 2.8)", "largest_area_m2": "≈ 65 (hull)",
           "largest_ellipse_major_m": "≈ 9", "largest_ellipse_minor_m": "≈ 7.25", "largest_ellipse_area_m2": "≈ 51",
           "largest_aspect_ratio": "≈ 1.24", "interior_t_exp": "≈ 5", "time_to_form_min": "30–90",
           "windward_t_wc": "< leeward", "leeward_t_wc": "> windward"}

COLUMNS = [("tnz_fraction", "TNZ fraction"), ("largest_density_per_m2", "density (birds/m², hull)"),
           ("largest_area_m2", "hull area (m²)"), ("largest_ellipse_major_m", "ellipse major (m)"),
           ("largest_ellipse_minor_m", "ellipse minor (m)"), ("largest_ellipse_area_m2", "ellipse area (m²)"),
           ("largest_aspect_ratio", "aspect ratio"), ("interior_t_exp", "interior T_exp (°C)"),
           ("windward_t_wc", "windward T_wc (°C)"), ("leeward_t_wc", "leeward T_wc (°C)"),
           ("windward_heat_loss_w", "windward heat loss (W)"), ("leeward_heat_loss_w", "leeward heat loss (W)"),
           ("fraction_in_largest", "fraction in largest huddle"), ("time_to_form_min", "time to 90 % in one huddle (min)"),
           ("wall_s", "wall time (s)")]


def run_one(n: int, seed: int, minutes: float, overrides: dict) -> dict:
    scene = Scene.paper(n_penguins=n, duration=minutes * 60.0, **overrides)
    t0 = time.perf_counter()
    sim = Simulation(scene, seed=seed)
    rec = sim.record(every=60.0)
    snaps = []
    marks = [0.0, 1800.0, 3600.0, 5400.0, 7200.0]
    marks = [m for m in marks if m <= minutes * 60.0 + 1e-9]

    def snap():
        snaps.append({"time_s": sim.time, "positions": sim.positions.copy(), "t_wc": sim.t_wc.copy(),
                      "wind_speed": sim.wind_speed_field()})

    snap()
    for m in marks[1:]:
        sim.run(until=m)
        snap()
    if sim.time < minutes * 60.0 - 1e-9:
        sim.run(until=minutes * 60.0)
    wall = time.perf_counter() - t0
    final = sim.metrics()
    formed = next((t for t, r in zip(rec.times, rec.rows) if r.get("fraction_in_largest", 0) >= 0.9), None)
    final["time_to_form_min"] = math.nan if formed is None else formed / 60.0
    final["wall_s"] = wall
    # radial profiles of the largest huddle
    huddles = M.find_huddles(sim.positions)
    prof = None
    if huddles:
        h = huddles[0]
        mem = h["members"]
        R = M.huddle_radius(sim.positions, mem)
        rho = sim.local_density
        prof = {}
        for key, vals in (("t_exp", sim.t_exp), ("heat_loss", sim.heat_loss), ("density", rho)):
            c, mean, cnt = M.radial_profile(sim.positions[mem], vals[mem], h["centroid_m"], R, bins=8, extent=1.2)
            prof[key] = (c, mean)
    return {"final": final, "rows": rec.rows, "snaps": snaps, "t_wc": sim.t_wc.copy(), "profile": prof,
            "scene": scene}


def mean_sd(values: list[float]) -> str:
    v = np.array([x for x in values if x is not None and np.isfinite(x)], dtype=float)
    if v.size == 0:
        return "n/a"
    if v.size == 1:
        return f"{v[0]:.3g}"
    return f"{v.mean():.3g} ± {v.std(ddof=1):.2g}"


def figures(n: int, runs: list[dict]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    r0 = runs[0]
    sc = r0["scene"]
    pos = r0["snaps"][-1]["positions"]
    cx, cy = pos.mean(axis=0)
    half = max(8.0, 1.6 * np.sqrt(n / 3.0))
    crop = (max(0, cx - 2 * half), min(sc.domain.length_x, cx + 2 * half), max(0, cy - half), min(sc.domain.length_y, cy + half))
    save_snapshot_strip(RESULTS / f"paper_fig6_N{n}.png", r0["snaps"], sc.domain.grid_spacing, sc.penguins.body_radius,
                        crop=None, title=f"paper scene, N = {n}, seed 0 (article Fig. 6)")
    save_snapshot_strip(RESULTS / f"paper_fig6_N{n}_zoom.png", r0["snaps"], sc.domain.grid_spacing,
                        sc.penguins.body_radius, crop=crop, title=f"paper scene, N = {n}, seed 0, zoomed")
    fig, ax = plt.subplots(figsize=(4.5, 3.2), constrained_layout=True)
    allt = np.concatenate([r["t_wc"] for r in runs])
    ax.hist(allt, bins=30, color="0.4")
    for edge in (sc.behaviour.lower_critical_temperature, sc.behaviour.upper_critical_temperature):
        ax.axvline(edge, color="r", ls="--", lw=1)
    ax.set_xlabel("T_wc at the end (°C)")
    ax.set_ylabel("penguins (all seeds)")
    ax.set_title(f"N = {n} (article Fig. 7); dashed: TNZ")
    fig.savefig(RESULTS / f"paper_fig7_N{n}.png", dpi=130)
    plt.close(fig)
    fig, axes = plt.subplots(1, 3, figsize=(11, 3.2), constrained_layout=True)
    for ax, key, label in zip(axes, ("t_exp", "heat_loss", "density"),
                              ("T_exp (°C)", "heat loss (W)", "local density (birds/m², h = 10 m)")):
        for r in runs:
            if r["profile"] is not None:
                c, mean = r["profile"][key]
                ax.plot(c, mean, "o-", ms=3)
        ax.set_xlabel("r / R")
        ax.set_ylabel(label)
    fig.suptitle(f"radial profiles, N = {n} (article Figs. 9–11), one line per seed", fontsize=10)
    fig.savefig(RESULTS / f"paper_fig9_11_N{n}.png", dpi=130)
    plt.close(fig)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--penguins", type=int, nargs="+", default=[100, 200, 800])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--minutes", type=float, default=120.0)
    ap.add_argument("--grid", type=float, default=None, help="grid spacing override, m")
    ap.add_argument("--set", nargs="*", default=[], metavar="FIELD=VALUE")
    ap.add_argument("--tag", default="", help="suffix of the output file names")
    args = ap.parse_args(argv)
    overrides = {}
    for item in args.set:
        k, v = item.split("=", 1)
        overrides[k] = json.loads(v)
    if args.grid is not None:
        overrides["grid_spacing"] = args.grid
    RESULTS.mkdir(parents=True, exist_ok=True)
    table = []
    for n in args.penguins:
        runs = []
        for seed in args.seeds:
            r = run_one(n, seed, args.minutes, overrides)
            f = r["final"]
            print(f"N={n} seed={seed}: TNZ {f['tnz_fraction']:.2f} density {f['largest_density_per_m2']:.2f} "
                  f"area {f['largest_area_m2']:.1f} interior {f['interior_t_exp']:.1f} °C wall {f['wall_s']:.0f} s",
                  flush=True)
            runs.append(r)
        cols = sorted({k for r in runs for row in r["rows"] for k in row})
        write_rows(RESULTS / f"paper_timeseries_N{n}{args.tag}.csv",
                   [{"seed": seed, **row} for seed, r in zip(args.seeds, runs) for row in r["rows"]], ["seed"] + cols)
        figures(n, runs)
        table.append((n, runs))
    lines = ["# Paper reproduction (benchmarks/paper_reproduction.py)", "",
             f"Machine: {machine()}. {args.minutes:g} simulated minutes, seeds {args.seeds}, "
             f"overrides {overrides or 'none'} (scene defaults otherwise: see README's parameter table). "
             "Mean ± sd over seeds at the end of the run.", "",
             "| quantity | article (N = 200) | " + " | ".join(f"N = {n}" for n, _ in table) + " |",
             "|---|---|" + "---|" * len(table)]
    for key, label in COLUMNS:
        cells = [mean_sd([r["final"].get(key) for r in runs]) for _, runs in table]
        lines.append(f"| {label} | {ARTICLE.get(key, '')} | " + " | ".join(cells) + " |")
    (RESULTS / f"paper_reproduction{args.tag}.md").write_text("\n".join(lines) + "\n")
    write_rows(RESULTS / f"paper_reproduction{args.tag}.csv",
               [{"n_penguins": n, "seed": seed, **r["final"]} for n, runs in table for seed, r in zip(args.seeds, runs)],
               ["n_penguins", "seed"] + [k for k, _ in COLUMNS])
    print("\n".join(lines))


if __name__ == "__main__":
    main()
