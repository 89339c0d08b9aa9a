"""Reproduce the article's huddle: paper scenes for N = 100, 200, 800 over 2 h, several seeds.

    python benchmarks/paper_reproduction.py                    # N = 100 200 800, seeds 0 1 2, 120 min
    python benchmarks/paper_reproduction.py --penguins 200 --seeds 0 --minutes 60 --grid 0.5

Writes to ``benchmarks/results/``:

- ``paper_reproduction.md`` / ``.csv``: mean ± sd over seeds of the TNZ
  fraction, hull density, hull area, ellipse axes and area, aspect ratio,
  interior T_exp, windward/leeward T_wc and heat loss, and the time until one
  huddle holds 90 % of the penguins, beside the article's values; and the
  article's Table 1 (mean T_exp of all birds, its range, the share in the TNZ
  and the largest huddle's hull density at 0/30/60/75/90/120 min, seed 0);
- ``paper_timeseries_N<N>.csv``: the metrics every minute of every run;
- ``paper_fig6_N<N>.png``: snapshots at 0/30/60/75/90/120 min (article Fig. 6),
  and ``paper_fig6_N<N>_zoom.png`` the same cropped to the largest huddle;
- ``paper_fig7_N<N>.png``: histogram of T_wc at the end (Fig. 7);
- ``paper_fig8_N<N>.png``: position classes (interior, windward, leeward,
  side) with the huddle's hull at the same times (Fig. 8);
- ``paper_fig9_10_N<N>.png``: T_exp and heat loss of every bird against r/R
  at the end, coloured by class, the huddle edge r/R = 1 marked (Figs. 9–10);
- ``paper_fig11.png``: local density against r/R for every N on one axis
  (Fig. 11).

R is the radius of the disc with the largest huddle's convex-hull area,
R = sqrt(A_hull / π) (``metrics.huddle_radius``); r the distance from the
huddle's centroid.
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
from huddle_env import analysis as M  # noqa: E402
from huddle_env.analysis.rendering import save_snapshot_strip  # noqa: E402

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


#: snapshot times (min): the article's Fig. 6 panels and Table 1 rows
MARKS_MIN = (0.0, 30.0, 60.0, 75.0, 90.0, 120.0)


def _snapshot(sim: Simulation) -> dict:
    x = sim.positions.copy()
    huddles = M.find_huddles(x)
    members = huddles[0]["members"] if huddles else np.zeros(0, dtype=np.int64)
    codes, _ = M.classify_positions(x, members) if len(members) else (np.zeros(0, dtype=np.int8), None)
    hull = None
    if len(members) >= 3:
        try:
            from scipy.spatial import ConvexHull

            hull = x[members][ConvexHull(x[members]).vertices]
        except Exception:  # degenerate (collinear) huddle: no outline
            hull = None
    b = sim.scene.behaviour
    t_exp = sim.t_exp.copy()
    return {"time_s": sim.time, "positions": x, "t_wc": sim.t_wc.copy(), "t_exp": t_exp,
            "heat_loss": sim.heat_loss.copy(), "local_density": sim.local_density.copy(),
            "wind_speed": sim.wind_speed_field(), "members": members, "codes": codes, "hull": hull,
            "tnz": float(M.tnz_fraction(sim.t_wc, b.lower_critical_temperature, b.upper_critical_temperature)),
            "hull_density": (len(members) / M.hull_area(x[members])) if len(members) >= 3 and M.hull_area(x[members]) > 0
            else math.nan}


def run_one(n: int, seed: int, minutes: float, overrides: dict) -> dict:
    scene = Scene.paper(n_penguins=n, duration=minutes * 60.0, **overrides)
    t0 = time.perf_counter()
    sim = Simulation(scene, seed=seed)
    rec = sim.record(every=60.0)
    snaps = [_snapshot(sim)]
    for m in MARKS_MIN[1:]:
        if m * 60.0 > minutes * 60.0 + 1e-9:
            break
        sim.run(until=m * 60.0)
        snaps.append(_snapshot(sim))
    if sim.time < minutes * 60.0 - 1e-9:
        sim.run(until=minutes * 60.0)
        snaps.append(_snapshot(sim))
    wall = time.perf_counter() - t0
    final = sim.metrics()
    final["time_to_form_min"] = M.formation_time(rec.times, [r.get("fraction_in_largest", 0) for r in rec.rows]) / 60.0
    final["wall_s"] = wall
    return {"final": final, "rows": rec.rows, "snaps": snaps, "scene": scene}


def mean_sd(values: list[float]) -> str:
    v = np.array([x for x in values if x is not None and np.isfinite(x)], dtype=float)
    if v.size == 0:
        return "n/a"
    if v.size == 1:
        return f"{v[0]:.3g}"
    return f"{v.mean():.3g} ± {v.std(ddof=1):.2g}"


def _radius(snap: dict) -> tuple[np.ndarray, float]:
    """(r/R of every member, R in m) of a snapshot's largest huddle."""
    x, mem = snap["positions"], snap["members"]
    R = M.huddle_radius(x, mem)
    c = x[mem].mean(axis=0)
    return np.hypot(*(x[mem] - c).T) / R, R


def table1(n: int, run: dict) -> list[str]:
    """The article's Table 1 for one run: T_exp of all birds, the TNZ share and the hull density over time."""
    lines = [f"| t (min), N = {n}, seed 0 | mean T_exp (°C) | T_exp range (°C) | in the TNZ (%) | hull density (birds/m²) |",
             "|---|---|---|---|---|"]
    for s in run["snaps"]:
        t = s["t_exp"]
        lines.append(f"| {s['time_s'] / 60:.0f} | {t.mean():.1f} | {t.min():.1f} … {t.max():.1f} | "
                     f"{100 * s['tnz']:.0f} | {s['hull_density']:.2f} |")
    return lines


def _crop(snap: dict, scene: Scene, margin: float = 4.0) -> tuple[float, float, float, float]:
    """A window round the largest huddle (its members' bounding box plus ``margin`` m, 2:1 like the field)."""
    x = snap["positions"][snap["members"]] if len(snap["members"]) else snap["positions"]
    (x0, y0), (x1, y1) = x.min(axis=0) - margin, x.max(axis=0) + margin
    cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
    half_y = max(0.5 * (y1 - y0), 0.25 * (x1 - x0))
    half_x = 2.0 * half_y
    return (cx - half_x, cx + half_x, cy - half_y, cy + half_y)


def figures(n: int, runs: list[dict], tag: str = "") -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from huddle_env.analysis import CLASS_NAMES
    from huddle_env.analysis.rendering import CLASS_COLOURS, save_class_map

    r0 = runs[0]
    sc = r0["scene"]
    crop = _crop(r0["snaps"][-1], sc)
    save_snapshot_strip(RESULTS / f"paper_fig6_N{n}{tag}.png", r0["snaps"], sc.domain.grid_spacing, sc.penguins.body_radius,
                        crop=None, title=f"paper scene, N = {n}, seed 0 (article Fig. 6)")
    save_snapshot_strip(RESULTS / f"paper_fig6_N{n}_zoom{tag}.png", r0["snaps"], sc.domain.grid_spacing,
                        sc.penguins.body_radius, crop=crop, title=f"paper scene, N = {n}, seed 0, the huddle")
    later = [s for s in r0["snaps"] if s["time_s"] >= 1800.0 - 1e-9] or r0["snaps"][-1:]
    save_class_map(RESULTS / f"paper_fig8_N{n}{tag}.png", later, crop=crop,
                   title=f"position classes, N = {n}, seed 0\n(article Fig. 8; line: convex hull)")
    fig, ax = plt.subplots(figsize=(4.5, 3.2), constrained_layout=True)
    allt = np.concatenate([r["snaps"][-1]["t_wc"] for r in runs])
    ax.hist(allt, bins=30, color="0.4")
    for edge in (sc.behaviour.lower_critical_temperature, sc.behaviour.upper_critical_temperature):
        ax.axvline(edge, color="r", ls="--", lw=1)
    ax.set_xlabel("T_wc at the end (°C)")
    ax.set_ylabel("penguins (all seeds)")
    ax.set_title(f"N = {n} (article Fig. 7); dashed: TNZ", fontsize=9)
    fig.savefig(RESULTS / f"paper_fig7_N{n}{tag}.png", dpi=130)
    plt.close(fig)
    fig, axes = plt.subplots(1, 2, figsize=(8.5, 3.3), constrained_layout=True)
    for ax, key, label in zip(axes, ("t_exp", "heat_loss"), ("T_exp (°C)", "heat loss (W)")):
        for r in runs:
            s = r["snaps"][-1]
            if not len(s["members"]):
                continue
            q, _ = _radius(s)
            vals = s[key][s["members"]]
            for code, (name, colour) in enumerate(zip(CLASS_NAMES, CLASS_COLOURS)):
                sel = s["codes"] == code
                ax.scatter(q[sel], vals[sel], s=6, c=colour, linewidths=0, label=name if r is runs[0] else None)
        ax.axvline(1.0, color="k", ls=":", lw=1)
        ax.set_xlabel("r / R  (R = sqrt(hull area / π); dotted: the huddle edge)")
        ax.set_ylabel(label)
    axes[0].legend(fontsize=7, markerscale=2)
    fig.suptitle(f"every bird of the largest huddle at the end, N = {n}, all seeds (article Figs. 9–10)", fontsize=9)
    fig.savefig(RESULTS / f"paper_fig9_10_N{n}{tag}.png", dpi=130)
    plt.close(fig)


def figure11(table: list[tuple[int, list[dict]]], tag: str = "") -> None:
    """Local density against r/R for every colony size on one axis (article Fig. 11)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.0, 3.4), constrained_layout=True)
    for n, runs in table:
        cs, ms = [], []
        for r in runs:
            s = r["snaps"][-1]
            if not len(s["members"]):
                continue
            q, R = _radius(s)
            c, mean, _ = M.radial_profile(s["positions"][s["members"]], s["local_density"][s["members"]],
                                          s["positions"][s["members"]].mean(axis=0), R, bins=8, extent=1.2)
            cs.append(c)
            ms.append(mean)
        if ms:
            ax.plot(cs[0], np.nanmean(ms, axis=0), "o-", ms=3, label=f"N = {n}")
    ax.axvline(1.0, color="k", ls=":", lw=1)
    ax.set_xlabel("r / R  (R = sqrt(hull area / π))")
    ax.set_ylabel("local density (birds/m², h = 10 m)")
    ax.set_title("density across the huddle, mean over seeds (article Fig. 11)", fontsize=9)
    ax.legend(fontsize=8)
    fig.savefig(RESULTS / f"paper_fig11{tag}.png", dpi=130)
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
        figures(n, runs, args.tag)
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
    lines += ["", "The article's Table 1 (seed 0; T_exp of all birds; hull density of the largest huddle):", ""]
    for n, runs in table:
        lines += table1(n, runs[0]) + [""]
    figure11(table, args.tag)
    (RESULTS / f"paper_reproduction{args.tag}.md").write_text("\n".join(lines).rstrip() + "\n")
    write_rows(RESULTS / f"paper_reproduction{args.tag}.csv",
               [{"n_penguins": n, "seed": seed, **r["final"]} for n, runs in table for seed, r in zip(args.seeds, runs)],
               ["n_penguins", "seed"] + [k for k, _ in COLUMNS])
    print("\n".join(lines))


if __name__ == "__main__":
    main()
