"""The huddle's dynamics: turnover, flow round the edge, drift and waves, for models side by side.

    python benchmarks/dynamics.py                                   # the three models below, seeds 0 1 2, 2 h
    python benchmarks/dynamics.py --model rule relocation_drive=0 --model walk relocation_drive=0.05 relocation_wait=300
    python benchmarks/dynamics.py --seeds 0 --minutes 120 --tag _quick

A model is a label and scene overrides (FIELD=VALUE, JSON values) on the paper scene with 200
birds. Positions and wind chills are recorded every ``--record-every`` s; the measures of
:mod:`huddle_env.analysis` are taken over the second hour ([60, 120] min by default).

Writes to ``benchmarks/results/``:

- ``dynamics<tag>.md`` / ``.csv``: per model, mean ± sd over seeds (the CSV: one row per run) of
  the turnover (perimeter ↔ interior transitions per bird-hour, perimeter renewed), the share of
  birds with >= 10 min in the TNZ in the hour, the perimeter's flow toward leeward and its
  rotation, the huddle's drift, residence times in the interior and on the windward edge, the
  along-wind wave speed, and the 2-h outcome (TNZ fraction, hull density, interior T_exp, huddles,
  time to 90 % in one huddle), beside the targets;
- ``dynamics_classes<tag>.png``: position classes at four times of the window with the hull
  outline (article Fig. 8 style), one row per model (seed 0);
- ``dynamics_residence<tag>.png``: histograms of the interior and windward stays (all seeds);
- ``dynamics_spacetime<tag>.png``: the along-wind speed inside the huddle against time and the
  along-wind offset from the centroid (seed 0);
- ``dynamics_flow<tag>.png``: the mean velocity of the perimeter birds relative to the centroid,
  by angular sector round the huddle, as arrows on the huddle at the end (seed 0);
- with ``--many``, instead: ``dynamics_many<tag>.md`` / ``.csv`` / ``.png``, the number and sizes of
  the huddles every minute on a scene with the local drive direction and the birds spread over the
  whole field, per model.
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
from benchmarks.paper_reproduction import mean_sd  # noqa: E402
from huddle_env import Scene, Simulation  # noqa: E402
from huddle_env import analysis as M  # noqa: E402

RESULTS = ROOT / "benchmarks" / "results"

#: the models compared by default: the article's rule alone, the rule with relocation, and with cohesion too
RELOCATION = {"relocation_drive": 0.05, "relocation_wait": 300.0, "relocation_push": True, "relocation_inward": 1.0,
              "relocation_margin": 1.0, "relocation_cohesion": 0.0}
DEFAULT_MODELS = [
    ("rule", {"relocation_drive": 0.0}),
    ("relocation", RELOCATION),
    ("relocation+cohesion", {**RELOCATION, "relocation_cohesion": 0.01}),
]

#: targets (docs/model.md, "Calibration targets", and the dynamic huddle's), second hour and 2-h outcome
TARGETS = {"tnz10_share": ">= 0.95", "perimeter_renewed": ">= 0.25", "leeward_flow_mm_s": "> 0",
           "tnz_fraction": "0.70–0.75", "density_per_m2": "2.5–3.5 (≈ 3.0)", "interior_t_exp": "≈ 5",
           "n_huddles": "1", "time_to_form_min": "30–90", "interior_stay_median_min": "~50 (Gilbert et al. 2006)",
           "downwind_drift_mm_s": "> 0 (creeps downwind)", "wave_speed_mm_s": "~120 (Zitterbart et al. 2011)"}

COLUMNS = [
    ("tnz10_share", "birds with >= 10 min in the TNZ in the window"),
    ("perimeter_renewed", "perimeter renewed over the window (share of the end's perimeter)"),
    ("transitions_per_bird_hour", "perimeter ↔ interior transitions per bird-hour (stays >= 60 s)"),
    ("leeward_flow_mm_s", "perimeter flow toward leeward (mm/s, relative to the centroid)"),
    ("rotation_mm_s", "perimeter rotation, counter-clockwise (mm/s)"),
    ("downwind_drift_mm_s", "huddle drift downwind (mm/s)"),
    ("drift_speed_mm_s", "huddle drift speed (mm/s)"),
    ("drift_angle_deg", "drift direction from the wind (°)"),
    ("interior_stay_median_min", "interior stays, median (min; censored ones included)"),
    ("interior_stays_censored", "interior stays censored by the window (share)"),
    ("windward_stay_median_min", "windward stays, median (min)"),
    ("wave_speed_mm_s", "along-wind wave speed (mm/s, > 0 downwind)"),
    ("wave_correlation", "wave peak correlation"),
    ("mean_speed_mm_s", "mean bird speed over the window (mm/s)"),
    ("tnz_fraction", "2-h TNZ fraction"),
    ("density_per_m2", "2-h hull density (birds/m²)"),
    ("interior_t_exp", "2-h interior T_exp (°C)"),
    ("n_huddles", "2-h huddles"),
    ("time_to_form_min", "time to 90 % in one huddle (min)"),
    ("wall_s", "wall time of the run (s)"),
]


def run_one(label: str, overrides: dict, seed: int, minutes: float, every: float) -> dict:
    scene = Scene.paper(n_penguins=200, duration=minutes * 60.0, **overrides)
    sim = Simulation(scene, seed=seed)
    n_steps = int(round(scene.numerics.duration / scene.numerics.coupling_dt))
    stride = max(1, int(round(every / scene.numerics.coupling_dt)))
    times, pos, twc = [sim.time], [sim.positions.copy()], [sim.t_wc.copy()]
    t0 = time.perf_counter()
    for k in range(n_steps):
        sim.step()
        if (k + 1) % stride == 0:
            times.append(sim.time)
            pos.append(sim.positions.copy())
            twc.append(sim.t_wc.copy())
    wall = time.perf_counter() - t0
    return {"label": label, "seed": seed, "times": np.array(times), "positions": np.array(pos),
            "t_wc": np.array(twc), "final": sim.metrics(), "wall_s": wall, "overrides": overrides}


def measure(run: dict, start: float, end: float) -> dict:
    t, x, w = run["times"], run["positions"], run["t_wc"]
    classes, cen = M.class_history(x)
    run["classes"], run["centroids"] = classes, cen
    tv = M.turnover(classes, t, start, end)
    starts, shares, _ = M.tnz_time_by_period(w, t, period=end - start)
    share = float(shares[np.argmin(np.abs(starts - start))]) if start in starts else float("nan")
    if not np.isfinite(share):  # the window does not start a period of the record: take it alone
        sel = (t >= start - 1e-9) & (t <= end + 1e-9)
        share = float(M.tnz_time_by_period(w[sel], t[sel], period=end - start)[1][0])
    flow = M.perimeter_flow(x, t, classes, cen, start=start, end=end)
    drift = M.huddle_drift(cen, t, start=start, end=end)
    di, ci = M.residence_times(classes, t, [M.INTERIOR], start, end)
    dw, _ = M.residence_times(classes, t, [M.WINDWARD], start, end)
    sel = (t >= start - 1e-9) & (t <= end + 1e-9)
    mid, xi, field_ = M.along_wind_speed_field(x[sel], t[sel], classes[sel], cen[sel])
    run["spacetime"] = (mid, xi, field_)
    run["stays"] = (di, dw)
    wave = M.wave_speed(field_, float(np.median(np.diff(mid))), float(xi[1] - xi[0]))
    step = np.diff(x[sel], axis=0)
    speed = np.hypot(step[..., 0], step[..., 1]) / np.diff(t[sel])[:, None]
    f = run["final"]
    formed = M.formation_time(t, [(h[0]["n_members"] / len(xk)) if (h := M.find_huddles(xk)) else 0.0 for xk in x])
    return {
        "model": run["label"], "seed": run["seed"],
        "tnz10_share": share, "perimeter_renewed": tv["perimeter_renewed"],
        "transitions_per_bird_hour": tv["transitions_per_bird_hour"],
        "leeward_flow_mm_s": 1e3 * flow["leeward_flow_m_s"], "rotation_mm_s": 1e3 * flow["rotation_m_s"],
        "downwind_drift_mm_s": 1e3 * drift["downwind_m_s"], "drift_speed_mm_s": 1e3 * drift["speed_m_s"],
        "drift_angle_deg": math.degrees(drift["angle_to_wind_rad"]),
        "interior_stay_median_min": float(np.median(di)) / 60 if di.size else float("nan"),
        "interior_stays_censored": float(ci.mean()) if ci.size else float("nan"),
        "windward_stay_median_min": float(np.median(dw)) / 60 if dw.size else float("nan"),
        "wave_speed_mm_s": 1e3 * wave["speed_m_s"], "wave_correlation": wave["peak_correlation"],
        "mean_speed_mm_s": 1e3 * float(speed.mean()),
        "tnz_fraction": f["tnz_fraction"], "density_per_m2": f["largest_density_per_m2"],
        "interior_t_exp": f["interior_t_exp"], "n_huddles": f["n_huddles"],
        "time_to_form_min": formed / 60.0, "wall_s": run["wall_s"],
    }


def _hull_line(p: np.ndarray) -> np.ndarray:
    from scipy.spatial import ConvexHull

    h = ConvexHull(p)
    v = np.r_[h.vertices, h.vertices[:1]]
    return p[v]


COLOURS = {M.OUTSIDE: "0.75", M.INTERIOR: "tab:orange", M.WINDWARD: "tab:blue", M.LEEWARD: "tab:green",
           M.SIDE: "tab:purple"}


def figures(by_model: dict, start: float, end: float, tag: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    labels = list(by_model)
    # class maps
    marks = np.linspace(start, end, 4)
    fig, axes = plt.subplots(len(labels), 4, figsize=(13, 3.2 * len(labels)), squeeze=False, constrained_layout=True)
    for row, label in enumerate(labels):
        run = by_model[label][0]
        t, x, c, cen = run["times"], run["positions"], run["classes"], run["centroids"]
        for col, mark in enumerate(marks):
            k = int(np.argmin(np.abs(t - mark)))
            ax = axes[row, col]
            inside = c[k] != M.OUTSIDE
            ax.scatter(x[k, :, 0], x[k, :, 1], s=14, c=[COLOURS[int(v)] for v in c[k]], edgecolors="none")
            if inside.sum() >= 3:
                hl = _hull_line(x[k, inside])
                ax.plot(hl[:, 0], hl[:, 1], "k-", lw=0.8)
            first = c[int(np.argmin(np.abs(t - start)))]  # birds on the perimeter at the window's start
            ring = first > M.INTERIOR
            ax.scatter(x[k, ring, 0], x[k, ring, 1], s=34, facecolors="none", edgecolors="k", lw=0.5)
            ax.set_xlim(cen[k, 0] - 8, cen[k, 0] + 8)
            ax.set_ylim(cen[k, 1] - 6, cen[k, 1] + 6)
            ax.set_aspect("equal")
            ax.set_title(f"{label}, {t[k] / 60:.0f} min", fontsize=9)
            ax.tick_params(labelsize=7)
    handles = [Line2D([], [], marker="o", ls="", color=COLOURS[k], label=M.CLASS_NAMES[k]) for k in range(4)]
    handles.append(Line2D([], [], marker="o", ls="", mfc="none", mec="k", label=f"perimeter at {start / 60:.0f} min"))
    axes[0, -1].legend(handles=handles, fontsize=7, loc="upper right")
    fig.suptitle("position classes (article Fig. 8 classes; wind from the left), seed 0; black line: hull", fontsize=10)
    fig.savefig(RESULTS / f"dynamics_classes{tag}.png", dpi=110)
    plt.close(fig)
    # residence times
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.4), constrained_layout=True)
    bins = np.linspace(0, (end - start) / 60, 25)
    for ax, which, name in ((axes[0], 0, "interior"), (axes[1], 1, "windward edge")):
        for label in labels:
            d = np.concatenate([r["stays"][which] for r in by_model[label]]) / 60
            ax.hist(d, bins=bins, histtype="step", lw=1.5, label=f"{label} ({d.size} stays)")
        ax.set_xlabel(f"stay in the {name} (min; window {start / 60:.0f}–{end / 60:.0f} min, all seeds)")
        ax.set_ylabel("stays")
        ax.set_yscale("log")
        ax.legend(fontsize=8)
    fig.savefig(RESULTS / f"dynamics_residence{tag}.png", dpi=110)
    plt.close(fig)
    # space-time
    fig, axes = plt.subplots(1, len(labels), figsize=(5.5 * len(labels), 3.6), squeeze=False, constrained_layout=True)
    for ax, label in zip(axes[0], labels):
        mid, xi, f = by_model[label][0]["spacetime"]
        lim = max(1e-4, float(np.nanpercentile(np.abs(f), 98)))
        im = ax.pcolormesh(xi, mid / 60, 1e3 * f, cmap="RdBu_r", vmin=-1e3 * lim, vmax=1e3 * lim, shading="nearest")
        ax.set_xlabel("along-wind offset from the centroid (m; wind →)")
        ax.set_ylabel("time (min)")
        ax.set_title(f"{label}: along-wind speed inside the huddle (seed 0)", fontsize=9)
        fig.colorbar(im, ax=ax, label="mm/s")
    fig.savefig(RESULTS / f"dynamics_spacetime{tag}.png", dpi=110)
    plt.close(fig)
    # perimeter flow arrows
    fig, axes = plt.subplots(1, len(labels), figsize=(5.5 * len(labels), 4.2), squeeze=False, constrained_layout=True)
    for ax, label in zip(axes[0], labels):
        run = by_model[label][0]
        t, x, c, cen = run["times"], run["positions"], run["classes"], run["centroids"]
        sel = np.flatnonzero((t >= start - 1e-9) & (t <= end + 1e-9))
        rel = x[sel] - cen[sel][:, None, :]
        v = np.diff(rel, axis=0) / np.diff(t[sel])[:, None, None]
        ok = (c[sel][:-1] > M.INTERIOR) & (c[sel][1:] != M.OUTSIDE)
        ang = np.arctan2(rel[:-1, :, 1], rel[:-1, :, 0])[ok]
        sector = ((ang + math.pi) / (2 * math.pi) * 16).astype(int) % 16
        vv, rr = v[ok], rel[:-1][ok]
        k = sel[-1]
        inside = c[k] != M.OUTSIDE
        ax.scatter(rel[-1, inside, 0], rel[-1, inside, 1], s=10, c=[COLOURS[int(q)] for q in c[k, inside]],
                   edgecolors="none", alpha=0.6)
        mean_v = np.array([vv[sector == s].mean(axis=0) if np.any(sector == s) else [0, 0] for s in range(16)])
        mean_r = np.array([rr[sector == s].mean(axis=0) if np.any(sector == s) else [np.nan, np.nan] for s in range(16)])
        scale = 5.0 / max(1e-6, float(np.nanmax(np.hypot(*mean_v.T))))  # the longest arrow 5 m
        ax.quiver(mean_r[:, 0], mean_r[:, 1], mean_v[:, 0], mean_v[:, 1], angles="xy", scale_units="xy",
                  scale=1.0 / scale, width=0.006, color="k")
        ax.set_aspect("equal")
        ax.set_xlim(-9, 9)
        ax.set_ylim(-7, 7)
        vmax = 1e3 * float(np.nanmax(np.hypot(*mean_v.T)))
        ax.set_title(f"{label}: perimeter velocity by sector, relative to the centroid\n"
                     f"(seed 0, {start / 60:.0f}–{end / 60:.0f} min; longest arrow {vmax:.2f} mm/s; wind →)", fontsize=9)
        ax.set_xlabel("x - centroid (m)")
        ax.set_ylabel("y - centroid (m)")
    fig.savefig(RESULTS / f"dynamics_flow{tag}.png", dpi=110)
    plt.close(fig)


#: the many-huddle scene: the local drive direction, birds spread over the whole field
MANY_OVERRIDES = {"direction": "local", "placement_region": (2.0, 98.0, 1.0, 49.0)}


def many_huddles(models: list[tuple[str, dict]], seeds: list[int], minutes: float, tag: str) -> None:
    """Number and sizes of the huddles over time on the many-huddle scene, per model."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows, series = [], {}
    for label, over in models:
        for seed in seeds:
            run = run_one(label, {**over, **MANY_OVERRIDES}, seed, minutes, 60.0)
            counts, sizes = M.huddle_count_history(run["positions"])
            series.setdefault(label, []).append((run["times"], counts, sizes))
            for tk, ck, sk in zip(run["times"], counts, sizes):
                rows.append({"model": label, "seed": seed, "time_min": tk / 60.0, "n_huddles": int(ck),
                             "largest": int(sk[0]) if sk.size else 0,
                             "in_huddles": int(sk.sum()), "sizes": " ".join(str(int(v)) for v in sk)})
            print(f"many huddles, {label} seed {seed}: {counts[-1]} huddles at the end, sizes {sizes[-1].tolist()}",
                  flush=True)
    write_rows(RESULTS / f"dynamics_many{tag}.csv", rows)
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.4), constrained_layout=True)
    for label, runs in series.items():
        for i, (t, counts, sizes) in enumerate(runs):
            kw = {"label": label} if i == 0 else {}
            line = axes[0].plot(t / 60, counts, lw=1.2, **kw)[0]
            axes[1].plot(t / 60, [s[0] if s.size else 0 for s in sizes], lw=1.2, color=line.get_color())
    axes[0].set_ylabel("huddles (>= 3 birds)")
    axes[1].set_ylabel("birds in the largest huddle")
    for ax in axes:
        ax.set_xlabel("time (min)")
    axes[0].legend(fontsize=8)
    fig.suptitle("many huddles: local drive direction, 200 birds spread over the field; one line per seed", fontsize=10)
    fig.savefig(RESULTS / f"dynamics_many{tag}.png", dpi=110)
    plt.close(fig)
    marks = [m for m in (10, 30, 60, 90, 120) if m <= minutes + 1e-9]
    lines = ["# Many huddles (benchmarks/dynamics.py --many)", "",
             f"Machine: {machine()}. Paper scene, 200 birds, overrides {json.dumps(MANY_OVERRIDES)} on each model, "
             f"seeds {seeds}. Huddles: single-linkage groups of >= 3 birds within 1 m (huddle_env.analysis).", "",
             "| model | seed | " + " | ".join(f"{m} min: huddles (largest)" for m in marks) + " | sizes at the end |",
             "|---|---|" + "---|" * (len(marks) + 1)]
    for label, runs in series.items():
        for seed, (t, counts, sizes) in zip(seeds, runs):
            cells = []
            for m in marks:
                k = int(np.argmin(np.abs(t - 60.0 * m)))
                cells.append(f"{counts[k]} ({sizes[k][0] if sizes[k].size else 0})")
            lines.append(f"| {label} | {seed} | " + " | ".join(cells) + f" | {' '.join(map(str, sizes[-1].tolist()))} |")
    lines += ["", f"Figure: `dynamics_many{tag}.png`."]
    (RESULTS / f"dynamics_many{tag}.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


def _parse_model(items: list[str]) -> tuple[str, dict]:
    label, over = items[0], {}
    for item in items[1:]:
        if "=" not in item:
            raise ValueError(f"--model {label}: expected FIELD=VALUE, got {item!r}")
        k, v = item.split("=", 1)
        try:
            over[k] = json.loads(v)
        except json.JSONDecodeError:
            over[k] = v
    return label, over


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--model", action="append", nargs="+", metavar="LABEL [FIELD=VALUE ...]",
                    help="a model: a label and scene overrides; repeat for several (default: rule, relocation, relocation+cohesion)")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--minutes", type=float, default=120.0)
    ap.add_argument("--window", type=float, nargs=2, default=None, metavar=("START", "END"),
                    help="window of the measures, min (default: the second half of the run)")
    ap.add_argument("--record-every", type=float, default=10.0, help="s between recorded frames")
    ap.add_argument("--tag", default="", help="suffix of the output file names")
    ap.add_argument("--many", action="store_true",
                    help="instead: the many-huddle scene (local drive direction, birds over the whole field)")
    args = ap.parse_args(argv)
    try:
        models = [_parse_model(m) for m in args.model] if args.model else DEFAULT_MODELS
        if not (math.isfinite(args.minutes) and args.minutes > 0):
            raise ValueError(f"--minutes must be > 0; got {args.minutes}")
        if not (math.isfinite(args.record_every) and args.record_every > 0):
            raise ValueError(f"--record-every must be > 0 s; got {args.record_every}")
        start, end = ((args.minutes * 30.0, args.minutes * 60.0) if args.window is None
                      else (args.window[0] * 60.0, args.window[1] * 60.0))
        if not 0 <= start < end <= args.minutes * 60.0:
            raise ValueError(f"--window must satisfy 0 <= START < END <= --minutes; got {args.window}")
        for _label, over in models:
            Scene.paper(n_penguins=200, **over)  # validates the overrides before any run
    except ValueError as err:
        print(f"dynamics: {err}", file=sys.stderr)
        return 2
    RESULTS.mkdir(parents=True, exist_ok=True)
    if args.many:
        many_huddles(models, args.seeds, args.minutes, args.tag)
        return 0
    by_model: dict[str, list[dict]] = {}
    rows = []
    for label, over in models:
        for seed in args.seeds:
            run = run_one(label, over, seed, args.minutes, args.record_every)
            row = measure(run, start, end)
            for key in ("t_wc",):  # keep what the figures need
                run.pop(key)
            by_model.setdefault(label, []).append(run)
            rows.append(row)
            print(f"{label} seed {seed}: " + ", ".join(f"{k} {row[k]:.3g}" for k, _ in COLUMNS), flush=True)
    write_rows(RESULTS / f"dynamics{args.tag}.csv", rows)
    figures(by_model, start, end, args.tag)
    labels = list(by_model)
    lines = ["# The huddle's dynamics (benchmarks/dynamics.py)", "",
             f"Machine: {machine()} (shared: wall times are indicative). Paper scene, 200 birds, "
             f"{args.minutes:g} simulated minutes, seeds {args.seeds}, frames every {args.record_every:g} s; "
             f"measures over [{start / 60:g}, {end / 60:g}] min, the 2-h outcome at the end. Mean ± sd over seeds.", "",
             "Models (scene overrides on the defaults):", ""]
    lines += [f"- **{label}**: {json.dumps(over) if over else 'scene defaults'}" for label, over in models]
    lines += ["", "| quantity | target | " + " | ".join(labels) + " |", "|---|---|" + "---|" * len(labels)]
    for key, name in COLUMNS:
        cells = [mean_sd([r[key] for r in rows if r["model"] == label]) for label in labels]
        lines.append(f"| {name} | {TARGETS.get(key, '')} | " + " | ".join(cells) + " |")
    lines += ["", f"Figures: `dynamics_classes{args.tag}.png`, `dynamics_residence{args.tag}.png`, `dynamics_spacetime{args.tag}.png`, "
              f"`dynamics_flow{args.tag}.png`."]
    (RESULTS / f"dynamics{args.tag}.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
