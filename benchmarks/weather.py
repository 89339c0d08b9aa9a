"""Weather: the rule on open ice under a turning wind, a storm, a thaw, and many huddles.

``python benchmarks/weather.py [--seeds 0 1 2] [--duration 7200] [--scenarios ...] [--many-duration 7200]``
writes ``benchmarks/results/weather.md``, ``weather.csv`` (one row per scenario and seed) and the figures
``benchmarks/results/weather_<scenario>.png``.

Scene.open_ice, N = 200, the rule, default numerics, each scenario over ``--seeds``:

- ``turn90`` / ``turn180``: 5 m/s at -25 °C; the huddle forms; from t = 3600 s the wind turns 90° (180°)
  counter-clockwise over 10 min, then holds;
- ``storm``: 5 → 20 m/s over 10 min from t = 2400 s (the huddle has formed), 45 min of storm, back to 5 m/s
  over 10 min, 15 min of calm to the end;
- ``thaw0`` / ``thaw10``: the air from -25 °C to 0 °C (+10 °C) over the hour from t = 3600 s;
- ``constant``: the control, 5 m/s at -25 °C throughout (its windows: the turn's; its storm window: the storm's peak);
- ``many``: 2000 birds scattered over a 150 m x 75 m open field under constant weather (one seed;
  ``--many-duration``, its cost checked with huddle_env.limits first).

Per frame (every 60 s): the TNZ fraction, the largest huddle's hull density, share of the birds and centroid
(on the ground), the number of huddles. Per run: TNZ and density before the change (its last 10 min), the
lowest TNZ after it and, if it fell more than 0.05 below before, when TNZ is back within 0.05 of before (0: it
never fell); TNZ and density at the end; for the turns and the control the huddle's drift (its centroid's
least-squares velocity, ``huddle_env.analysis.huddle_drift``) over the half hour before the change and the
last half hour, as a speed and an angle from downwind, and how long after the turn ends the drift over the
last 10 min is within 30° of the new wind (``drift_follow_time``; the control: from the same time, its own
scatter); the density during the storm, the time the huddle breaks up (largest huddle below half the birds)
in the thaw, and the wall time.

``--scenarios`` runs some scenarios alone: the rows of the others are kept from ``weather.csv``.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks._machine import machine  # noqa: E402
from huddle_env import Scene, Simulation, limits  # noqa: E402
from huddle_env.analysis import drift_follow_time, find_huddles, huddle_contact_distance, huddle_drift  # noqa: E402
from huddle_env.analysis.trajectory import directions_from_degrees  # noqa: E402

RESULTS = ROOT / "benchmarks" / "results"
CHANGE = 3600.0  # s, when the turn and the thaw begin (the huddle has formed)
STORM = 2400.0  # s, when the storm begins (after the huddle forms, in its first 40 min: docs/weather.md)
STORM_HOLD = 2700.0  # s, the storm at its peak (then back over RAMP, and 15 min of calm to the end)
RAMP = 600.0  # s, the turn's and the storm's ramps

SCENARIOS: dict[str, tuple[tuple[float, float, float, float], ...]] = {
    "constant": ((0.0, 5.0, 0.0, -25.0),),  # the control: the weather of the others before their change
    "turn90": ((0.0, 5.0, 0.0, -25.0), (CHANGE, 5.0, 0.0, -25.0), (CHANGE + RAMP, 5.0, 90.0, -25.0)),
    "turn180": ((0.0, 5.0, 0.0, -25.0), (CHANGE, 5.0, 0.0, -25.0), (CHANGE + RAMP, 5.0, 180.0, -25.0)),
    "storm": ((0.0, 5.0, 0.0, -25.0), (STORM, 5.0, 0.0, -25.0), (STORM + RAMP, 20.0, 0.0, -25.0),
              (STORM + RAMP + STORM_HOLD, 20.0, 0.0, -25.0), (STORM + 2 * RAMP + STORM_HOLD, 5.0, 0.0, -25.0)),
    "thaw0": ((0.0, 5.0, 0.0, -25.0), (CHANGE, 5.0, 0.0, -25.0), (CHANGE + 3600.0, 5.0, 0.0, 0.0)),
    "thaw10": ((0.0, 5.0, 0.0, -25.0), (CHANGE, 5.0, 0.0, -25.0), (CHANGE + 3600.0, 5.0, 0.0, 10.0)),
}
MANY = {"n_penguins": 2000, "length_x": 150.0 + 28.0, "length_y": 75.0, "placement_region": (10.0, 140.0, 10.0, 65.0)}


#: the frame held fixed (the birds kept off the field's limits by the clamp alone), as the committed results were made
FRAME = {"follow_colony": False}


def scene_for(name: str, duration: float) -> Scene:
    if name == "many":
        return Scene.open_ice(duration=duration, **MANY, **FRAME)
    return Scene.open_ice(n_penguins=200, weather=SCENARIOS[name], duration=duration, **FRAME)


def change_window(name: str) -> tuple[float, float]:
    """(start, end) of the weather change, s."""
    if name == "storm":
        return STORM, STORM + RAMP
    if name.startswith("thaw"):
        return CHANGE, CHANGE + 3600.0
    return CHANGE, CHANGE + RAMP


def largest_huddle(sim: Simulation, link: float) -> dict | None:
    """The largest huddle (``find_huddles``'s: members, centroid_m, ...; None without a huddle)."""
    huddles = find_huddles(sim.positions, link, 3)
    return huddles[0] if huddles else None


def run(name: str, seed: int, duration: float) -> tuple[dict, dict]:
    scene = scene_for(name, duration)
    link = huddle_contact_distance(scene.body_radius)
    t0 = time.perf_counter()
    sim = Simulation(scene, seed=seed)
    frames: dict[str, list] = {k: [] for k in ("t", "tnz", "density", "largest", "n_huddles", "centroid", "speed",
                                               "direction", "air", "hull")}
    frames["seed"] = seed  # type: ignore[assignment]
    while True:
        m = sim.metrics()
        huddle = largest_huddle(sim, link)
        members = None if huddle is None else np.asarray(huddle["members"])
        frames["t"].append(sim.time)
        frames["tnz"].append(m["tnz_fraction"])
        frames["density"].append(m["largest_density_per_m2"])
        frames["largest"].append(m["fraction_in_largest"])
        frames["n_huddles"].append(m["n_huddles"])
        frames["centroid"].append([math.nan, math.nan] if huddle is None else  # on the ground
                                  (huddle["centroid_m"] + sim.frame_offset).tolist())
        frames["speed"].append(sim.inflow_speed)
        frames["direction"].append(sim.wind_direction)
        frames["air"].append(sim.heat.ambient)
        frames["hull"].append(None if members is None else sim.positions[members].copy())
        if sim.time >= duration - 1e-9:
            break
        sim.run(until=min(duration, sim.time + 60.0))
    wall = time.perf_counter() - t0
    b = sim.heat.budget
    row = {"scenario": name, "seed": seed, "wall_s": wall,
           "residual_rel": abs(b["residual"]) / max(b["released"], abs(b["ambient_change"]))}
    row.update(summarise(name, frames))
    return row, frames


def summarise(name: str, f: dict) -> dict:
    t = np.array(f["t"])
    tnz, dens, largest = np.array(f["tnz"]), np.array(f["density"]), np.array(f["largest"])
    if name == "many":
        return {"tnz_end": tnz[-1], "n_huddles_end": f["n_huddles"][-1], "largest_end": largest[-1]}
    start, end = change_window(name)
    before = (t >= start - 600.0) & (t < start)
    after = t >= start
    if not (before.any() and after.any()):  # a run shorter than the scenario's change
        return {"tnz_end": float(tnz[-1]), "largest_end": float(largest[-1])}
    out = {"tnz_before": float(tnz[before].mean()), "density_before": float(np.nanmean(dens[before])),
           "tnz_min_after": float(tnz[after].min()),
           "t_tnz_min_s": float(t[after][np.argmin(tnz[after])] - start)}
    back = after & (t > t[after][np.argmin(tnz[after])]) & (tnz >= out["tnz_before"] - 0.05)
    dipped = out["tnz_min_after"] < out["tnz_before"] - 0.05
    out["recovery_s"] = (float(t[back][0] - start) if back.any() else math.nan) if dipped else 0.0
    out["largest_end"] = float(largest[-1])
    out["tnz_end"] = float(tnz[-1])
    out["density_end"] = float(dens[-1])
    if name.startswith("turn") or name == "constant":
        cen, wind = np.array(f["centroid"]), directions_from_degrees(f["direction"])
        for label, lo, hi in (("before", start - 1800.0, start), ("end", t[-1] - 1800.0, t[-1])):
            d = huddle_drift(cen, t, wind, start=lo, end=hi)
            out[f"drift_mm_s_{label}"] = 1e3 * d["speed_m_s"]
            out[f"drift_deg_{label}"] = math.degrees(d["angle_to_wind_rad"])
        out["drift_follows_s"] = drift_follow_time(cen, t, wind, end)
    if name in ("storm", "constant"):  # the storm's peak, and the control's over the same time
        during = (t >= STORM + RAMP) & (t < STORM + RAMP + STORM_HOLD)
        out["tnz_storm"] = float(tnz[during].mean())
        out["density_storm"] = float(np.nanmean(dens[during]))
    if name.startswith("thaw"):
        broken = after & (largest < 0.5)
        out["breakup_s"] = float(t[broken][0] - start) if broken.any() else math.nan
        out["air_at_breakup_c"] = float(np.array(f["air"])[broken][0]) if broken.any() else math.nan
    return out


def figure(name: str, runs: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib import cm
    from scipy.spatial import ConvexHull

    fig = plt.figure(figsize=(11, 5.5))
    ax1 = fig.add_subplot(2, 2, 1)
    ax2 = fig.add_subplot(2, 2, 3, sharex=ax1)
    ax3 = fig.add_subplot(1, 2, 2)
    for k, f in enumerate(runs):
        t = np.array(f["t"]) / 60.0
        ax1.plot(t, f["tnz"], color="C0", alpha=0.9 if k == 0 else 0.4, label="TNZ fraction" if k == 0 else None)
        ax1b = ax1 if k else ax1.twinx()
        if k == 0:
            dens_ax = ax1b
        dens_ax.plot(t, f["density"], color="C1", alpha=0.9 if k == 0 else 0.4)
    ax1.set_ylabel("TNZ fraction", color="C0")
    dens_ax.set_ylabel("hull density (birds/m²)", color="C1")
    f = runs[0]
    t = np.array(f["t"]) / 60.0
    ax2.plot(t, f["speed"], color="C2", label="speed (m/s)")
    ax2.plot(t, f["air"], color="C3", label="air (°C)")
    ax2.plot(t, np.array(f["direction"]) / 10.0, color="C4", label="direction / 10 (°)")
    ax2.set_xlabel("t (min)")
    ax2.legend(fontsize=7, loc="best")
    ax2.set_title("weather", fontsize=9)
    ax1.set_title(f"{name}: seeds {len(runs)} (first dark)", fontsize=9)
    cmap = matplotlib.colormaps["viridis"]
    tmax = f["t"][-1]
    for tt, hull, d in zip(f["t"], f["hull"], f["direction"]):
        if hull is None or len(hull) < 3 or int(round(tt)) % 600:
            continue
        v = ConvexHull(hull).vertices
        loop = np.vstack([hull[v], hull[v[:1]]])
        colour = cmap(tt / tmax)
        ax3.plot(loop[:, 0], loop[:, 1], color=colour, lw=1.0)
        c = hull.mean(axis=0)
        ax3.arrow(c[0], c[1], 2.0 * math.cos(math.radians(d)), 2.0 * math.sin(math.radians(d)), color=colour,
                  width=0.08, head_width=0.6, length_includes_head=True)
    ax3.set_aspect("equal")
    ax3.set_xlabel("x (m)")
    ax3.set_ylabel("y (m)")
    ax3.set_title("largest huddle every 10 min (colour: time) and the wind", fontsize=9)
    sm = cm.ScalarMappable(cmap=cmap, norm=matplotlib.colors.Normalize(0, tmax / 60.0))
    fig.colorbar(sm, ax=ax3, label="t (min)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _fmt(v) -> str:
    if isinstance(v, float):
        return "–" if math.isnan(v) else f"{v:.3g}"
    return str(v)


def write_results(args, argv: list[str] | None, rows: list[dict], runs: dict[str, list[dict]]) -> None:
    """weather.md, weather.csv and the figures of the runs done so far (rewritten as each run ends)."""
    for name, frames in runs.items():
        figure(name, frames, RESULTS / f"weather_{name}.png")
    order = [*SCENARIOS, "many"]
    rows = sorted(rows, key=lambda r: (order.index(r["scenario"]), r["seed"]))
    keys = list(dict.fromkeys(k for r in rows for k in r))
    with open(RESULTS / "weather.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)
    cmd = "python benchmarks/weather.py " + " ".join(argv if argv is not None else sys.argv[1:])
    partial = set(args.scenarios) != {*SCENARIOS, "many"}
    kept = f"; last run `{cmd.strip()}`, the other scenarios' rows kept" if partial else ""
    lines = [f"# Weather on open ice (`python benchmarks/weather.py`{kept})", "",
             f"Scene.open_ice with the frame fixed (follow_colony=False), the rule, default numerics; N = 200 over {args.duration:g} s (seeds "
             f"{', '.join(map(str, args.seeds))}); `many`: N = 2000 on a 150 m x 75 m field over "
             f"{args.many_duration:g} s, seed {args.seeds[0]}. {machine()}. Times after the change begins (s); "
             "drift: the largest huddle's, its angle from downwind in degrees, drift_follows_s after the turn ends; – : never in the run. Figures: `weather_<scenario>.png`.", ""]
    for name in order:
        sel = [r for r in rows if r["scenario"] == name]
        if not sel:
            continue
        cols = [k for k in keys if any(k in r for r in sel) and k != "scenario"]
        lines += [f"## {name}", "", "| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
        for r in sel:
            lines.append("| " + " | ".join(_fmt(r.get(k, math.nan)) for k in cols) + " |")
        lines.append("")
    (RESULTS / "weather.md").write_text("\n".join(lines))


def kept_rows(scenarios: list[str]) -> list[dict]:
    """The rows of ``weather.csv`` of the scenarios not rerun (values as numbers; empty cells NaN)."""
    path = RESULTS / "weather.csv"
    if not path.exists():
        return []
    out = []
    with open(path, newline="") as fh:
        for r in csv.DictReader(fh):
            if r["scenario"] in scenarios:
                continue
            row: dict = {}
            for k, v in r.items():
                if k == "scenario":
                    row[k] = v
                elif v == "":
                    continue
                else:
                    row[k] = int(v) if k == "seed" else float(v)
            out.append(row)
    return out


def _job(job: tuple[str, int, float]) -> tuple[str, dict, dict]:
    name, seed, duration = job
    row, frames = run(name, seed, duration)
    return name, row, frames


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--duration", type=float, default=7200.0)
    ap.add_argument("--many-duration", type=float, default=7200.0)
    ap.add_argument("--scenarios", nargs="+", default=[*SCENARIOS, "many"])
    ap.add_argument("--jobs", type=int, default=1, help="runs at once (processes)")
    args = ap.parse_args(argv)
    if "many" in args.scenarios:
        print(f"many: {limits.estimate(scene_for('many', args.many_duration))}", flush=True)
    jobs = [(name, seed, args.duration) for seed in args.seeds for name in args.scenarios if name != "many"]
    if "many" in args.scenarios:  # after the first seed of the others
        jobs.insert(len(args.scenarios) - 1, ("many", args.seeds[0], args.many_duration))
    rows: list[dict] = kept_rows(args.scenarios)
    runs: dict[str, list[dict]] = {}

    def done(name: str, row: dict, frames: dict) -> None:
        print({k: _fmt(v) for k, v in row.items()}, flush=True)
        rows.append(row)
        runs.setdefault(name, []).append(frames)
        runs[name].sort(key=lambda f: f["seed"])
        write_results(args, argv, rows, {name: runs[name]})

    if args.jobs > 1:
        import multiprocessing

        from huddle_env import threads

        with multiprocessing.get_context("spawn").Pool(args.jobs, initializer=threads.set_threads,
                                                       initargs=(threads.share(args.jobs),)) as pool:
            for name, row, frames in pool.imap_unordered(_job, jobs):
                done(name, row, frames)
    else:
        for job in jobs:
            done(*_job(job))
    print("wrote", RESULTS / "weather.md")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
