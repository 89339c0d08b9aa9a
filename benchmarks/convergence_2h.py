"""Grid convergence of the 2-h outcome: the paper scene on Δ = 1, 0.5, 0.25, 0.125 m.

    python benchmarks/convergence_2h.py --model rule --set relocation_drive=0    # N = 200, seeds 0 1 2, all grids
    python benchmarks/convergence_2h.py --model relocation --set relocation_drive=0.05 --grids 0.125 --seeds 0
    python benchmarks/convergence_2h.py --model cells --set relocation_drive=0 --set solid_reach=0 \
        --set exposure_offset=0
    python benchmarks/convergence_2h.py --report                         # only rewrite the .md and figure
    python benchmarks/convergence_2h.py --plot-only                      # only redraw the figure

Each cell (model, N, Δ, seed) is one 2-h run of ``Scene.paper(n_penguins=N, grid_spacing=Δ, **overrides)``
in a fresh process; every 15 simulated minutes it records the TNZ fraction, the largest huddle's hull
density and area, the interior birds' mean T_exp, the mean heat loss per bird, the fraction in the
largest huddle and the heat budget (released, stored, carried out through the domain's sides); the
formation time is the first minute at which one huddle holds 90 % of the birds (sampled every minute).
Rows go to ``benchmarks/results/convergence_2h.csv`` as each cell finishes; a cell already there is
skipped, so an interrupted sweep resumes. ``--model NAME`` labels a configuration given by ``--set``
overrides (scene field names), so the same script measures a model change on the same footing; a
model's overrides name every field that defines it (``rule``: relocation_drive=0, the article's rule
alone; ``relocation``: relocation_drive=0.05), so its label holds whatever the scene defaults are.
Without ``--model`` the run is labelled ``default``: the scene defaults of the code that ran it.
``--state-dir`` keeps each run's 60-min state (positions, air temperature) for warm restarts.

The report (``convergence_2h.md``) gives per model, N and time the
seed mean of each outcome on each grid, the change per halving of Δ, the observed order
p = log2(|f(2Δ) − f(Δ)| / |f(Δ) − f(Δ/2)|) on the three finest grids and, where the changes shrink
(p > 0), the Richardson estimate of the limit f(Δ/2) + (f(Δ/2) − f(Δ)) / (2^p − 1). The figure
(``convergence_2h.png``) draws each outcome at 120 min against Δ for N = 200, one colour and marker per model.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
RESULTS = ROOT / "benchmarks" / "results"
CSV = RESULTS / "convergence_2h.csv"

#: outcomes reported: CSV column -> (label, unit)
OUTCOMES = {"tnz_fraction": ("TNZ fraction", "-"), "largest_density_per_m2": ("hull density", "birds/m²"),
            "largest_area_m2": ("hull area", "m²"), "interior_t_exp": ("interior T_exp", "°C"),
            "mean_heat_loss_w": ("heat loss per bird", "W"), "formation_min": ("formation time", "min")}
FIELDS = ["model", "overrides", "n", "grid", "seed", "time_min", "tnz_fraction", "largest_density_per_m2",
          "largest_area_m2", "interior_t_exp", "mean_heat_loss_w", "fraction_in_largest", "formation_min",
          "released_mj", "stored_mj", "outflow_mj", "excess_6m_kkm2", "wall_s"]
RECORD_EVERY_MIN = 15
#: models reported first, in this order; the rest follow by name
MODEL_ORDER = ("default", "default_fine", "fast", "quick", "accurate", "refit_k4e-4_ring2", "rule", "relocation")


def parse_value(text: str):
    for conv in (int, float):
        try:
            return conv(text)
        except ValueError:
            pass
    return {"true": True, "false": False, "inf": math.inf}.get(text.lower(), text)


def parse_sets(items: list[str]) -> dict:
    out = {}
    for item in items:
        if "=" not in item:
            raise ValueError(f"--set: {item!r} is not key=value")
        k, v = item.split("=", 1)
        out[k.strip()] = parse_value(v.strip())
    return out


def excess_near(sim, centre, radius: float = 6.0) -> float:
    """∫ (T − T_a) dA within ``radius`` of ``centre``, K·m²."""
    g = sim.grid
    xc, yc = np.meshgrid(g.x_centres, g.y_centres, indexing="ij")
    near = (xc - centre[0]) ** 2 + (yc - centre[1]) ** 2 <= radius ** 2
    return float(np.sum(sim.heat.temperature[near] - sim.scene.air.air_temperature) * g.spacing ** 2)


def child(spec: dict) -> list[dict]:
    """One 2-h run in this process: the rows of its 15-min records."""
    from huddle_env import Scene, Simulation
    from huddle_env import analysis as M

    t0 = time.perf_counter()
    scene = Scene.paper(n_penguins=spec["n"], grid_spacing=spec["grid"], duration=spec["minutes"] * 60.0,
                        **spec["overrides"])
    sim = Simulation(scene, seed=spec["seed"])
    rows, formation = [], math.nan
    per_joule = 1e-6
    budget0 = dict(sim.heat.budget)
    for minute in range(0, int(round(spec["minutes"])) + 1):
        sim.run(until=minute * 60.0)
        m = sim.metrics()
        if math.isnan(formation):
            formation = M.formation_time([float(minute)], [m.get("fraction_in_largest", 0.0)])
        if minute % RECORD_EVERY_MIN == 0:
            b = dict(sim.heat.budget)
            centre = (m["largest_centroid_x_m"], m["largest_centroid_y_m"])
            rows.append({"time_min": minute, **{k: float(m.get(k, math.nan)) for k in
                                                ("tnz_fraction", "largest_density_per_m2", "largest_area_m2",
                                                 "interior_t_exp", "mean_heat_loss_w", "fraction_in_largest")},
                         "released_mj": (b["released"] - budget0["released"]) * per_joule,
                         "stored_mj": (b["stored_change"] - budget0["stored_change"]) * per_joule,
                         "outflow_mj": (b["boundary_outflow"] - budget0["boundary_outflow"]) * per_joule,
                         "excess_6m_kkm2": excess_near(sim, centre) * 1e-3 if np.isfinite(centre[0]) else math.nan,
                         "wall_s": time.perf_counter() - t0})
        if spec.get("state_dir") and minute == 60:
            d = Path(spec["state_dir"])
            d.mkdir(parents=True, exist_ok=True)
            np.savez_compressed(d / state_name(spec), positions=sim.positions, air_temperature=sim.heat.temperature,
                                grid=spec["grid"])
    for r in rows:
        r["formation_min"] = formation if r["time_min"] >= (formation if np.isfinite(formation) else math.inf) else math.nan
    return rows


def state_name(spec: dict) -> str:
    return f"{spec['model']}_N{spec['n']}_d{spec['grid']:g}_s{spec['seed']}_60min.npz"


def run_child(spec: dict) -> list[dict]:
    from benchmarks._timing import run_child as child

    return child(__file__, spec, cwd=ROOT)


def read_rows(path: Path = CSV) -> list[dict]:
    if not path.exists():
        return []
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    for r in rows:
        for k in FIELDS:
            if k in ("model", "overrides"):
                continue
            r[k] = float(r[k]) if r.get(k, "") not in ("", None) else math.nan
    return rows


def append_rows(rows: list[dict], path: Path = CSV) -> None:
    new = not path.exists()
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=FIELDS)
        if new:
            w.writeheader()
        for r in rows:
            w.writerow({k: (f"{r[k]:.6g}" if isinstance(r[k], float) else r[k]) for k in FIELDS})


# ------------------------------------------------------------------ report
def cell_means(rows: list[dict]) -> dict:
    """(model, n, time) -> {grid: {outcome: (mean, sd, count)}}."""
    acc: dict = {}
    for r in rows:
        key = (r["model"], int(r["n"]), int(r["time_min"]))
        acc.setdefault(key, {}).setdefault(r["grid"], []).append(r)
    out = {}
    for key, grids in acc.items():
        out[key] = {}
        for g, rs in grids.items():
            out[key][g] = {}
            for k in OUTCOMES:
                vals = np.array([x[k] for x in rs], dtype=float)
                vals = vals[np.isfinite(vals)]
                out[key][g][k] = ((float(vals.mean()), float(vals.std(ddof=1)) if vals.size > 1 else math.nan, len(rs))
                                  if vals.size else (math.nan, math.nan, len(rs)))
            walls = np.array([x.get("wall_s", math.nan) for x in rs], dtype=float)
            walls = walls[np.isfinite(walls)]  # the wall time: its median, not a mean (one slow run on a shared machine)
            out[key][g]["wall_s"] = (float(np.median(walls)) if walls.size else math.nan, math.nan, len(rs))
    return out


def observed_order(f_coarse: float, f_mid: float, f_fine: float) -> tuple[float, float]:
    """(p, Richardson limit) from three grids halving Δ; (nan, nan) unless the changes shrink."""
    d1, d2 = f_coarse - f_mid, f_mid - f_fine
    if not (np.isfinite(d1) and np.isfinite(d2)) or d2 == 0 or d1 == 0 or d1 * d2 < 0:
        return math.nan, math.nan
    ratio = abs(d1 / d2)
    if ratio <= 1.0:
        return math.log2(ratio), math.nan
    p = math.log2(ratio)
    return p, f_fine - d2 / (2.0 ** p - 1.0)


def fmt(v: float, k: str) -> str:
    if not np.isfinite(v):
        return "–"
    if k == "tnz_fraction":
        return f"{v:.3f}"
    return f"{v:.1f}" if k in ("largest_area_m2", "formation_min") else f"{v:.2f}"


def _row(label_cells: list[str], f: list[float], k: str) -> str:
    steps = [f[i + 1] - f[i] for i in range(len(f) - 1)]
    p, lim = observed_order(*f[-3:]) if len(f) >= 3 else (math.nan, math.nan)
    st = ", ".join("–" if not np.isfinite(x) else (f"{x:+.3f}" if k == "tnz_fraction" else f"{x:+.2f}") for x in steps)
    return " | ".join(label_cells) + f" | {st} | {'–' if not np.isfinite(p) else f'{p:.2f}'} | {fmt(lim, k)} |"


def _cell_text(cell: dict, grids: list[float], k: str) -> tuple[list[str], list[float]]:
    txt, f = [], []
    for g in grids:
        mu, sd, cnt = cell.get(g, {}).get(k, (math.nan, math.nan, 0))
        s = fmt(mu, k)
        if np.isfinite(sd) and s != "–":
            s += f" ± {fmt(sd, k)}"
        if cnt and cnt < 3 and s != "–":
            s += f" ({cnt})"
        txt.append(s)
        f.append(mu)
    return txt, f


def _model_key(model: str) -> tuple:
    return (MODEL_ORDER.index(model) if model in MODEL_ORDER else len(MODEL_ORDER), model)


def report(rows: list[dict]) -> str:
    means = cell_means(rows)
    models = sorted({r["model"] for r in rows}, key=_model_key)
    over = {r["model"]: r["overrides"] for r in rows}
    lines = ["# Grid convergence of the 2-h outcome (`python benchmarks/convergence_2h.py`)", "",
             "Paper scene (100 m × 50 m, T_a = −25 °C, U = 5 m/s, random start), the scene defaults with each "
             "model's overrides (named under its heading; `numerics=fast`: the fast preset's stepping), on the "
             "grid spacing Δ of each column; each value the mean ± sd over the seeds run (their count in brackets where fewer "
             "than 3). Per model and outcome: the value on each grid, the change per halving of Δ, the observed "
             "order p on the three finest grids run and, where the changes shrink (p > 0), the Richardson limit. "
             "Formation time: first minute at which one huddle holds 90 % of the birds. Rows of every run "
             "(every 15 min, with the heat budget): `convergence_2h.csv`; figure: `convergence_2h.png`.", ""]
    for model in models:
        lines += [f"## model `{model}`" + (f" (`{over[model]}`)" if over[model] else " (the scene defaults)"), ""]
        for n in sorted({int(r["n"]) for r in rows if r["model"] == model}):
            times = sorted({t for (m, nn, t) in means if m == model and nn == n and t > 0})
            grids = sorted({g for (m, nn, t) in means if m == model and nn == n for g in means[(m, nn, t)]},
                           reverse=True)
            head = " | ".join(f"Δ = {g:g} m" for g in grids)
            sep = "|---|" + "---|" * len(grids) + "---|---|---|"
            last = times[-1]
            lines += [f"### N = {n}: at {last} min", "", f"| outcome | {head} | changes per halving | p | limit |", sep]
            for k, (label, unit) in OUTCOMES.items():
                txt, f = _cell_text(means[(model, n, last)], grids, k)
                lines.append(_row([f"| {label} ({unit})"] + txt, f, k))
            seeds = sorted({int(r["seed"]) for r in rows if r["model"] == model and int(r["n"]) == n})
            lines += ["", f"### N = {n}: at {last} min, each seed on every grid (paired: the same start)", "",
                      f"| outcome | seed | {head} | changes per halving | p | limit |",
                      "|---|---|" + "---|" * len(grids) + "---|---|---|"]
            for k, (label, unit) in OUTCOMES.items():
                for sd in seeds:
                    by_grid = {r["grid"]: r[k] for r in rows if r["model"] == model and int(r["n"]) == n
                               and int(r["seed"]) == sd and int(r["time_min"]) == last}
                    f = [by_grid.get(g, math.nan) for g in grids]
                    lines.append(_row([f"| {label} ({unit})", str(sd)] + [fmt(x, k) for x in f], f, k))
            lines += ["", f"### N = {n}: over time", "", f"| outcome | t (min) | {head} | changes per halving | p | limit |",
                      "|---|---|" + "---|" * len(grids) + "---|---|---|"]
            for k, (label, unit) in OUTCOMES.items():
                if k == "formation_min":
                    continue
                for t in times:
                    txt, f = _cell_text(means[(model, n, t)], grids, k)
                    lines.append(_row([f"| {label} ({unit})", str(t)] + txt, f, k))
            lines.append("")
    lines += targets(means, models)
    return "\n".join(lines) + "\n"


#: the 2-h targets: the last halving of Δ (TNZ points, interior °C) and a fast grid against the finest
#: (TNZ points, hull density %, interior °C)
TARGETS = {"last_tnz": 1.0, "last_interior": 0.5, "tnz": 2.0, "density": 5.0, "interior": 1.0}
#: the grids a default could run on, each compared with the finest grid run
FAST_GRIDS = (0.5, 0.25)
#: shortcut models (cheaper stepping on a grid, or a numerics preset) -> the model whose finest grid they are
#: measured against: the presets ``fast``, ``quick`` and ``accurate`` and ``default_fine`` (the fast preset's
#: stepping, on the finest grid) against ``default`` (the scene defaults: numerics="default" on each grid)
SHORTCUTS = {"relocation_quick": "relocation", "default": "default", "fast": "default", "quick": "default",
             "accurate": "default", "default_fine": "default"}


def targets(means: dict, models: list[str]) -> list[str]:
    """Lines of the table of each model's 2-h seed means against the convergence targets."""
    def cell(v: float, target: float, digits: int) -> str:
        return f"{v:+.{digits}f}, {'met' if abs(v) <= target else 'not met'}"

    t = TARGETS
    lines = ["## Against the targets, at 120 min", "",
             "Seed means (seeds per grid in brackets). The last halving: the change from the second finest to "
             f"the finest grid run (targets: TNZ within {t['last_tnz']:g} point, interior T_exp within "
             f"{t['last_interior']:g} °C). A fast grid against the finest: TNZ within {t['tnz']:g} points, "
             f"hull density within {t['density']:g} %, interior T_exp within {t['interior']:g} °C.", "",
             "| model | N | grids (seeds) | last halving: TNZ (points) | last halving: interior (°C) | fast grid "
             "| fast − finest: TNZ (points) | fast / finest: density (%) | fast − finest: interior (°C) |",
             "|---|---|---|---|---|---|---|---|---|"]
    tnz = lambda c: 100.0 * c["tnz_fraction"][0]
    ti = lambda c: c["interior_t_exp"][0]
    for model in models:
        for n in sorted({nn for (m, nn, _t) in means if m == model}):
            cells = means.get((model, n, 120), {})
            grids = sorted((g for g in cells if g <= max(FAST_GRIDS)), reverse=True)
            if len(grids) < 2:
                continue
            fine, mid = cells[grids[-1]], cells[grids[-2]]
            used = " / ".join(f"{g:g} ({cells[g]['tnz_fraction'][2]})" for g in grids)
            last = f"{cell(tnz(fine) - tnz(mid), t['last_tnz'], 1)} | {cell(ti(fine) - ti(mid), t['last_interior'], 2)}"
            for g in (g for g in FAST_GRIDS if g in cells and g > grids[-1]):
                fast = cells[g]
                dens = 100.0 * (fast["largest_density_per_m2"][0] / fine["largest_density_per_m2"][0] - 1.0)
                lines.append(f"| `{model}` | {n} | {used} | {last} | {g:g} m "
                             f"| {cell(tnz(fast) - tnz(fine), t['tnz'], 1)} | {cell(dens, t['density'], 1)} "
                             f"| {cell(ti(fast) - ti(fine), t['interior'], 2)} |")
    short = [(m, b) for m, b in SHORTCUTS.items() if m in models and b in models]
    if short:
        lines += ["", "Shortcuts: a model with cheaper stepping on one grid (a numerics preset; `default`: the scene "
                  "defaults on each coarser grid) against the finest grid of the model it shortens (same targets). "
                  "Wall: the median wall time of the run with its records, measured while other jobs shared the "
                  "2 cores (an upper bound; `two_hour.md` times the default on a quiet machine).", "",
                  "| shortcut | against | N | grid (seeds) | − finest: TNZ (points) | / finest: density (%) "
                  "| − finest: interior (°C) | wall of a 2-h run (s, median) |", "|---|---|---|---|---|---|---|---|"]
        for model, base in short:
            for n in sorted({nn for (m, nn, _t) in means if m == model}):
                cells, bcells = means.get((model, n, 120), {}), means.get((base, n, 120), {})
                if not cells or not bcells:
                    continue
                fine = bcells[min(bcells)]
                for g in sorted((g for g in cells if model != base or g != min(bcells)), reverse=True):
                    c = cells[g]
                    dens = 100.0 * (c["largest_density_per_m2"][0] / fine["largest_density_per_m2"][0] - 1.0)
                    lines.append(f"| `{model}` | `{base}` at {min(bcells):g} m | {n} | {g:g} m ({c['tnz_fraction'][2]}) "
                                 f"| {cell(tnz(c) - tnz(fine), t['tnz'], 1)} | {cell(dens, t['density'], 1)} "
                                 f"| {cell(ti(c) - ti(fine), t['interior'], 2)} | {c['wall_s'][0]:.1f} |")
    return lines + [""]


#: each model's colour and marker in the figure (one colour per model, none repeated)
MODEL_STYLE = {"default": ("tab:red", "o"), "default_fine": ("tab:pink", "h"), "fast": ("tab:orange", "^"),
               "quick": ("tab:olive", "v"), "accurate": ("tab:purple", "P"), "refit_k4e-4_ring2": ("tab:brown", "X"),
               "rule": ("tab:blue", "s"), "relocation": ("tab:green", "D"), "relocation_quick": ("tab:cyan", "d"),
               "cells": ("tab:gray", "p")}
FIGURE_N = 200


def figure(rows: list[dict], path: Path) -> None:
    """One panel per outcome at 120 min against Δ, N = FIGURE_N: a model on several grids is a line, a model on
    one grid (a preset) a point; one colour and marker per model, the legend outside the axes."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    means = cell_means(rows)
    models = [m for m in sorted({r["model"] for r in rows}, key=_model_key) if (m, FIGURE_N, 120) in means]
    spare = iter(c for c in ("tab:blue", "tab:green", "tab:gray", "k", "gold", "navy") if c not in
                 {MODEL_STYLE[m][0] for m in models if m in MODEL_STYLE})
    style = {m: MODEL_STYLE.get(m) or (next(spare, "k"), "*") for m in models}
    single = [m for m in models if len(means[(m, FIGURE_N, 120)]) == 1]
    fig, axes = plt.subplots(2, 3, figsize=(14.5, 7.5))
    for ax, (k, (label, unit)) in zip(axes.ravel(), OUTCOMES.items()):
        for model in models:
            cell = means[(model, FIGURE_N, 120)]
            gs = sorted(cell)
            mu = [cell[g][k][0] for g in gs]
            sd = [0.0 if not np.isfinite(cell[g][k][1]) else cell[g][k][1] for g in gs]
            # a preset on one grid is nudged sideways (by its rank) so that points on the same grid do not overlap
            nudge = 1.0 if len(gs) > 1 else 2.0 ** (-0.07 * (single.index(model) + 1))
            colour, marker = style[model]
            ax.errorbar([g * nudge for g in gs], mu, yerr=sd, color=colour, marker=marker, ms=6 if len(gs) > 1 else 8,
                        ls="-" if len(gs) > 1 else "none", lw=1.3, capsize=2, zorder=3 if model == "default" else 2)
        ax.set_xscale("log", base=2)
        ax.set_xticks([1.0, 0.5, 0.25, 0.125], ["1", "0.5", "0.25", "0.125"])
        ax.invert_xaxis()
        ax.set_xlabel("grid spacing Δ (m; finer to the right)")
        ax.set_ylabel(f"{label} ({unit})")
        ax.set_title(label, fontsize=10)
        ax.grid(alpha=0.3)
    handles = [Line2D([], [], color=style[m][0], marker=style[m][1], ls="-" if len(means[(m, FIGURE_N, 120)]) > 1
                      else "none", label=m + ("" if len(means[(m, FIGURE_N, 120)]) > 1 else " (one grid)"))
               for m in models]
    fig.legend(handles=handles, loc="center left", bbox_to_anchor=(0.815, 0.5), fontsize=9, frameon=False,
               title="model (convergence_2h.md)", title_fontsize=9)
    fig.suptitle(f"Paper scene, N = {FIGURE_N}: the 2-h outcome against the grid spacing (mean ± sd over seeds; "
                 "other N and times: convergence_2h.md)", fontsize=11)
    fig.tight_layout(rect=(0, 0, 0.81, 0.96))
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_report(rows: list[dict]) -> None:
    text = report(rows)
    (RESULTS / "convergence_2h.md").write_text(text)
    figure(rows, RESULTS / "convergence_2h.png")


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--grids", type=float, nargs="+", default=[1.0, 0.5, 0.25, 0.125])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--penguins", type=int, nargs="+", default=[200])
    ap.add_argument("--minutes", type=float, default=120.0)
    ap.add_argument("--model", default="default", help="label of the configuration given by --set")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="scene override (repeatable)")
    ap.add_argument("--state-dir", default="", help="keep each run's 60-min state here (npz)")
    ap.add_argument("--csv", default=str(CSV), help="rows file (default benchmarks/results/convergence_2h.csv)")
    ap.add_argument("--report", action="store_true", help="only rewrite the report and the figure from the CSV")
    ap.add_argument("--plot-only", action="store_true", help="only redraw the figure from the CSV")
    ap.add_argument("--child", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child is not None:
        print(json.dumps(child(json.loads(args.child))))
        return
    try:
        overrides = parse_sets(args.set)
        from huddle_env import Scene
        for g in args.grids:
            Scene.paper(grid_spacing=g, **overrides)
    except ValueError as err:
        print(f"convergence_2h: {err}", file=sys.stderr)
        raise SystemExit(2) from None
    if args.model == "default" and overrides:
        print("convergence_2h: --set needs a --model name other than 'default'", file=sys.stderr)
        raise SystemExit(2)
    path = Path(args.csv)
    rows = read_rows(path)
    if args.plot_only:
        figure(rows, RESULTS / "convergence_2h.png" if path == CSV else path.with_suffix(".png"))
        return
    if not args.report:
        over_txt = " ".join(f"{k}={v}" for k, v in sorted(overrides.items()))
        for other in {r["overrides"] for r in rows if r["model"] == args.model}:
            if other != over_txt:
                print(f"convergence_2h: model {args.model!r} was run with '{other}', not '{over_txt}'", file=sys.stderr)
                raise SystemExit(2)
        done = {(r["model"], int(r["n"]), r["grid"], int(r["seed"])) for r in rows}
        for n in args.penguins:
            for g in args.grids:
                for s in args.seeds:
                    if (args.model, n, g, s) in done:
                        continue
                    spec = {"model": args.model, "overrides": overrides, "n": n, "grid": g, "seed": s,
                            "minutes": args.minutes, "state_dir": args.state_dir}
                    t0 = time.perf_counter()
                    new = run_child(spec)
                    for r in new:
                        r.update(model=args.model, overrides=over_txt, n=n, grid=g, seed=s)
                    append_rows(new, path)
                    last = new[-1]
                    print(f"{args.model} N={n} Δ={g:g} seed {s}: TNZ {last['tnz_fraction']:.3f}, interior "
                          f"{last['interior_t_exp']:.2f} °C, density {last['largest_density_per_m2']:.2f} "
                          f"({time.perf_counter() - t0:.0f} s, load {os.getloadavg()[0]:.1f})", flush=True)
        rows = read_rows(path)
    if path == CSV:
        write_report(rows)
    else:
        print(report(rows))


if __name__ == "__main__":
    main()
