"""Run time against error over the article's 2 h: every preset and grid against the default on the finest grid.

    python benchmarks/runtime_vs_error.py                           # table, CSV, figure; times the reference preset
    python benchmarks/runtime_vs_error.py --reference-seconds 0     # the same, reusing the stored reference timing

Configurations (paper scene, 100 m × 50 m, N = 200, the article's 120 min, the scene defaults of the
code that ran them): the default on Δ = 0.5, 0.25 (**the default**) and 0.125 m, and the presets
``fast`` and ``quick`` (0.5 m), ``accurate`` (0.25 m, the article's stepping with the limited wind) and
``default_fine`` (the fast preset's stepping on 0.125 m). The baseline every error is measured against
is the default on the finest grid, 0.125 m (3 seeds). Each configuration's outcome at 120 min, as the
mean over its seeds minus the baseline's mean (the spread: the configuration's seed sd):

- TNZ fraction, in percentage points;
- hull density of the largest huddle, in % of the baseline's;
- interior birds' mean T_exp, °C;
- formation time (first minute at which one huddle holds 90 % of the birds), min.

The 2-h runs are not made here: they are the rows of ``benchmarks/results/convergence_2h.csv``
(each one fresh process, its wall time from set-up to 120 min with the 15-min records), made with

    python benchmarks/convergence_2h.py --grids 0.5 0.25 0.125                               # default
    python benchmarks/convergence_2h.py --model fast --set numerics=fast --grids 0.5
    python benchmarks/convergence_2h.py --model quick --set numerics=quick --grids 0.5
    python benchmarks/convergence_2h.py --model accurate --set numerics=accurate --grids 0.25 --seeds 0
    python benchmarks/convergence_2h.py --model default_fine --set numerics=fast --grids 0.125 --seeds 0

and they were measured while other jobs shared the machine's cores; where ``two_hour.py`` timed the
same configuration alone (``two_hour.csv``: the default; ``two_hour_fast.csv``: the fast
preset) that median is the time plotted and the shared-machine one is kept beside it.

The article's fully coupled stepping (``numerics="reference"``: every field on 0.02 s, the wind
time-marched every step) is timed here over ``--reference-seconds`` simulated seconds after its
set-up (one fresh process): its speed says what a 2-h reference run, or one long enough to reach the
formation (about half an hour in), would cost. Writes ``benchmarks/results/runtime_vs_error.md``,
``.csv`` (a row per configuration, then the reference's timing) and ``.png``.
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
from benchmarks import convergence_2h as C  # noqa: E402
from benchmarks._machine import machine  # noqa: E402
from benchmarks._timing import write_rows  # noqa: E402

RESULTS = ROOT / "benchmarks" / "results"
STEM = RESULTS / "runtime_vs_error"
N_PENGUINS = 200
AT_MIN = 120
#: the baseline: (model, grid) of convergence_2h.csv
BASELINE = ("default", 0.125)
#: name -> (model in convergence_2h.csv, grid (m), what, quiet-machine timing file or None)
CONFIGS: dict[str, tuple[str, float, str, str | None]] = {
    "default 0.5 m": ("default", 0.5, "the default stepping on 0.5 m", None),
    "default 0.25 m": ("default", 0.25, "the default (numerics='default')", "two_hour.csv"),
    "default 0.125 m": ("default", 0.125, "the default stepping on 0.125 m: the baseline", None),
    "fast": ("fast", 0.5, "numerics='fast' (0.5 m)", "two_hour_fast.csv"),
    "quick": ("quick", 0.5, "numerics='quick' (0.5 m; Scene.training's)", None),
    "accurate": ("accurate", 0.25, "numerics='accurate' (0.25 m, limited wind, the article's stepping, 0.5 s coupling)", None),
    "default_fine": ("default_fine", 0.125, "numerics='fast' stepping on 0.125 m", None),
}
DEFAULT = "default 0.25 m"
#: outcome -> (convergence_2h column, error label, unit, target or None)
ERRORS = {"tnz": ("tnz_fraction", "TNZ fraction", "points", C.TARGETS["tnz"]),
          "density": ("largest_density_per_m2", "hull density", "%", C.TARGETS["density"]),
          "interior": ("interior_t_exp", "interior T_exp", "°C", C.TARGETS["interior"]),
          "formation": ("formation_min", "formation time", "min", None)}
#: marker, colour of each configuration in the figure
STYLE = {"default 0.5 m": ("s", "tab:blue"), "default 0.25 m": ("*", "tab:red"), "default 0.125 m": ("D", "black"),
         "fast": ("^", "tab:orange"), "quick": ("v", "tab:green"), "accurate": ("P", "tab:purple"),
         "default_fine": ("h", "tab:brown")}


# ------------------------------------------------------------------ the reference's timing
def child(spec: dict) -> dict:
    """Time ``numerics=spec['numerics']`` on the paper scene: set-up, then ``spec['seconds']`` simulated s."""
    from huddle_env import Scene, Simulation

    c0, t0 = time.process_time(), time.perf_counter()
    sim = Simulation(Scene.paper(n_penguins=spec["n"], numerics=spec["numerics"], duration=7200.0), seed=spec["seed"])
    c1, t1 = time.process_time(), time.perf_counter()
    sim.run(until=spec["seconds"])
    c2, t2 = time.process_time(), time.perf_counter()
    return {"setup_cpu_s": c1 - c0, "setup_wall_s": t1 - t0, "run_cpu_s": c2 - c1, "run_wall_s": t2 - t1,
            "simulated_s": float(sim.time)}


def time_reference(seconds: float) -> dict:
    from benchmarks._timing import run_child

    load0 = os.getloadavg()[0]
    out = run_child(__file__, {"numerics": "reference", "n": N_PENGUINS, "seed": 0, "seconds": seconds}, cwd=ROOT)
    out["load"] = f"{load0:.1f} / {os.getloadavg()[0]:.1f}"
    out["machine"] = machine()
    return out


#: configurations rerun (seed 0) at the current commit and compared with their committed 2-h rows
CHECKS = {"default 0.25 m": {}, "fast": {"numerics": "fast"}}


def check_rows(rows: list[dict]) -> list[dict]:
    """Seed 0 of each of CHECKS over the 2 h at this commit (one fresh process each), beside its committed row."""
    out = []
    for name, overrides in CHECKS.items():
        model, grid = CONFIGS[name][0], CONFIGS[name][1]
        old = next(r for r in rows if r["model"] == model and r["grid"] == grid and int(r["seed"]) == 0
                   and int(r["n"]) == N_PENGUINS and int(r["time_min"]) == AT_MIN)
        new = C.run_child({"model": model, "overrides": overrides, "n": N_PENGUINS, "grid": grid, "seed": 0,
                           "minutes": float(AT_MIN), "state_dir": ""})[-1]
        row = {"config": "check: " + name, "model": model, "grid_m": grid, "what": "seed 0 rerun at this commit",
               "seeds": 1, "wall_shared_s": new["wall_s"]}
        for k, (col, *_r) in ERRORS.items():
            row[k], row["committed_" + k] = float(new[col]), float(old[col])
        print(f"{row['config']}: TNZ {row['tnz']:.3f} (committed {row['committed_tnz']:.3f}), interior "
              f"{row['interior']:.2f} (committed {row['committed_interior']:.2f}) °C", flush=True)
        out.append(row)
    return out


# ------------------------------------------------------------------ the 2-h rows
def quiet_wall(name: str | None) -> float:
    """Median wall time of a committed two_hour.py results file on one thread (as the 2-h rows ran), s (nan
    without one)."""
    if name is None or not (RESULTS / name).exists():
        return math.nan
    with open(RESULTS / name, newline="") as fh:
        walls = [float(r["wall_s"]) for r in csv.DictReader(fh) if r.get("threads", "1") == "1"]
    return float(np.median(walls)) if walls else math.nan


def summarise(rows: list[dict]) -> list[dict]:
    """A row per configuration: outcomes, errors against the baseline, wall times."""
    at = [r for r in rows if int(r["n"]) == N_PENGUINS and int(r["time_min"]) == AT_MIN]

    def runs(model: str, grid: float) -> list[dict]:
        return [r for r in at if r["model"] == model and r["grid"] == grid]

    base = runs(*BASELINE)
    if not base:
        raise SystemExit(f"runtime_vs_error: no 2-h rows of {BASELINE} in {C.CSV}")
    base_mean = {k: float(np.nanmean([r[col] for r in base])) for k, (col, *_r) in ERRORS.items()}
    out = []
    for name, (model, grid, what, quiet) in CONFIGS.items():
        rs = runs(model, grid)
        if not rs:
            print(f"runtime_vs_error: no 2-h rows of {model} on {grid:g} m; left out", file=sys.stderr)
            continue
        row = {"config": name, "model": model, "grid_m": grid, "what": what, "seeds": len(rs),
               "wall_shared_s": float(np.median([r["wall_s"] for r in rs])), "wall_quiet_s": quiet_wall(quiet)}
        row["wall_s"] = row["wall_quiet_s"] if np.isfinite(row["wall_quiet_s"]) else row["wall_shared_s"]
        for k, (col, *_r) in ERRORS.items():
            v = np.array([r[col] for r in rs], dtype=float)
            mean = float(np.nanmean(v))
            sd = float(np.nanstd(v, ddof=1)) if np.isfinite(v).sum() > 1 else math.nan
            row[k], row[k + "_sd"] = mean, sd
            if k == "tnz":
                err, spread = 100.0 * (mean - base_mean[k]), 100.0 * sd
            elif k == "density":
                err, spread = 100.0 * (mean / base_mean[k] - 1.0), 100.0 * sd / base_mean[k]
            else:
                err, spread = mean - base_mean[k], sd
            row["d_" + k], row["d_" + k + "_sd"] = err, spread
        row["meets_targets"] = all(abs(row["d_" + k]) <= t for k, (*_r, t) in ERRORS.items() if t is not None)
        out.append(row)
    for k in ERRORS:
        front = pareto(out, "d_" + k)
        for r in out:
            r["pareto_" + k] = r["config"] in front
    return out


def pareto(rows: list[dict], key: str) -> set[str]:
    """Configurations that no other beats on both the wall time and |error|."""
    front = set()
    for a in rows:
        if not any(b is not a and b["wall_s"] <= a["wall_s"] and abs(b[key]) <= abs(a[key])
                   and (b["wall_s"] < a["wall_s"] or abs(b[key]) < abs(a[key])) for b in rows):
            front.add(a["config"])
    return front


# ------------------------------------------------------------------ report
COLUMNS = ["config", "model", "grid_m", "what", "seeds", "wall_s", "wall_quiet_s", "wall_shared_s", "tnz", "tnz_sd",
           "d_tnz", "d_tnz_sd", "density", "density_sd", "d_density", "d_density_sd", "interior", "interior_sd",
           "d_interior", "d_interior_sd", "formation", "formation_sd", "d_formation", "d_formation_sd",
           "meets_targets", "pareto_tnz", "pareto_density", "pareto_interior", "pareto_formation"]
CHECK_COLUMNS = ["committed_tnz", "committed_density", "committed_interior", "committed_formation"]
REF_COLUMNS = ["config", "what", "simulated_s", "setup_cpu_s", "setup_wall_s", "run_cpu_s", "run_wall_s", "load",
               "machine"]


def _pm(v: float, sd: float, digits: int, sign: bool = True) -> str:
    if not np.isfinite(v):
        return "–"
    s = f"{v:+.{digits}f}" if sign else f"{v:.{digits}f}"
    return s + (f" ± {sd:.{digits}f}" if np.isfinite(sd) else "")


def report(rows: list[dict], ref: dict | None, checks: list[dict], here: str = "") -> str:
    """The Markdown report; ``here``: the machine line of the run that writes it."""
    t = C.TARGETS
    base = next(r for r in rows if (r["model"], r["grid_m"]) == BASELINE)
    lines = ["# Run time against error over the article's 2 h (`python benchmarks/runtime_vs_error.py`)", "",
             f"Paper scene (100 m × 50 m, T_a = −25 °C, U = 5 m/s, random start), N = {N_PENGUINS}, {AT_MIN} simulated "
             f"min, the scene defaults with each preset; every configuration against the default on the finest grid, "
             f"Δ = {BASELINE[1]:g} m ({base['seeds']} seeds: TNZ {base['tnz']:.3f} ± {base['tnz_sd']:.3f}, hull density "
             f"{base['density']:.2f} ± {base['density_sd']:.2f} birds/m², interior T_exp {base['interior']:.2f} ± "
             f"{base['interior_sd']:.2f} °C, formation {base['formation']:.1f} ± {base['formation_sd']:.1f} min). "
             "The runs: the 2-h rows of `convergence_2h.csv` (one fresh process each; the commands are in this script's "
             "docstring). Error: the configuration's seed mean minus the baseline's (± the configuration's seed sd); "
             "TNZ in percentage points, hull density in % of the baseline's. "
             f"Targets: TNZ within {t['tnz']:g} points, hull density within {t['density']:g} %, interior T_exp within "
             f"{t['interior']:g} °C (formation: none; the baseline's own seed sd is "
             f"{base['formation_sd']:.1f} min). P: on the Pareto front of wall time against that error.", "",
             "Wall time of one 2-h run (set-up included): the median over seeds. The 2-h rows were run while other "
             "jobs shared the 2 cores (an upper bound; column *shared*); the default and the fast preset were also "
             "timed alone, nothing else of the project running (`two_hour.md`, `two_hour_fast.md`: 3 fresh processes, seed 0, one thread, median; column "
             "*alone*), and the time used (plotted, and for the Pareto front) is that one where there is one. "
             "`convergence_2h.csv` records no machine; `two_hour.md` names its own. This report: "
             f"{here or machine()}.", "",
             "| config | what | grid (m) | seeds | wall used (s) | alone (s) | shared (s) | TNZ (points) | hull density (%) "
             "| interior T_exp (°C) | formation (min) | targets |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        p = lambda k: " P" if r["pareto_" + k] else ""  # noqa: E731
        quiet = f"{r['wall_quiet_s']:.1f}" if np.isfinite(r["wall_quiet_s"]) else "–"
        lines.append(
            f"| {'**' + r['config'] + '**' if r['config'] == DEFAULT else r['config']} | {r['what']} | {r['grid_m']:g} "
            f"| {r['seeds']} | {r['wall_s']:.1f} | {quiet} | {r['wall_shared_s']:.1f} "
            f"| {_pm(r['d_tnz'], r['d_tnz_sd'], 1)}{p('tnz')} | {_pm(r['d_density'], r['d_density_sd'], 1)}{p('density')} "
            f"| {_pm(r['d_interior'], r['d_interior_sd'], 2)}{p('interior')} "
            f"| {_pm(r['d_formation'], r['d_formation_sd'], 1)}{p('formation')} "
            f"| {'baseline' if r is base else ('met' if r['meets_targets'] else 'not met')} |")
    ok = [r for r in rows if r["meets_targets"] and r is not base]
    fastest = min(ok, key=lambda r: r["wall_s"]) if ok else None
    lines += [""]
    if fastest is not None:
        lines.append(f"Fastest configuration within every target: **{fastest['config']}** ({fastest['wall_s']:.1f} s "
                     f"for the 2 h; TNZ {fastest['d_tnz']:+.1f} points, hull density {fastest['d_density']:+.1f} %, "
                     f"interior {fastest['d_interior']:+.2f} °C). Faster configurations miss the TNZ and interior "
                     "targets: " + ", ".join(f"{r['config']} ({r['wall_s']:.1f} s: {r['d_tnz']:+.1f} points, "
                                             f"{r['d_interior']:+.2f} °C)" for r in rows
                                             if r["wall_s"] < fastest["wall_s"] and not r["meets_targets"]) + ".")
    if ref is not None:
        speed = ref["simulated_s"] / ref["run_cpu_s"]
        two_h = (ref["setup_cpu_s"] + AT_MIN * 60.0 / speed) / 3600.0
        to_form = (ref["setup_cpu_s"] + base["formation"] * 60.0 / speed) / 3600.0
        lines += ["", "## The article's fully coupled stepping", "",
                  f"`numerics=\"reference\"` (Δ = 0.25 m, the limited wind time-marched every 0.02 s step, every field "
                  f"on 0.02 s), the same scene, seed 0, one fresh process: set-up {ref['setup_cpu_s']:.1f} s of CPU, "
                  f"then {ref['simulated_s']:g} simulated s in {ref['run_cpu_s']:.1f} s of CPU "
                  f"({speed:.3f} simulated s per CPU s; wall {ref['run_wall_s']:.1f} s; load average before / after "
                  f"{ref['load']}; {ref['machine']}). At that speed the 2 h would take {two_h:.1f} h of CPU per seed, "
                  f"and reaching the formation ({base['formation']:.0f} min on the finest grid) {to_form:.1f} h: "
                  "the reference is not in the comparison, at 2 h or over the formation phase; the baseline is the "
                  "default's finest grid, whose stepping (`default_fine`: the fast preset's, coarser still) moves no "
                  "outcome past its targets.", ""]
    if checks:
        same = all(all(c[k] == c["committed_" + k] or (np.isnan(c[k]) and np.isnan(c["committed_" + k]))
                       for k in ERRORS) for c in checks)
        lines += ["## The committed rows rerun on this machine", "",
                  f"Seed 0 of the default and of the fast preset rerun over the 2 h at this commit ({checks[0].get('machine', '')}; "
                  "one fresh process each), beside its row in `convergence_2h.csv` (its machine not recorded; the "
                  "quiet-machine timings of the same runs, `two_hour.md`, `two_hour_fast.md`, give the same outcomes "
                  "on an Intel(R) Xeon(R) Processor):", "",
                  "| config | TNZ: committed | TNZ: here | density: committed | density: here | interior (°C): committed "
                  "| interior (°C): here | formation (min): committed | formation (min): here | wall here (s) |",
                  "|---|---|---|---|---|---|---|---|---|---|"]
        for c in checks:
            lines.append(f"| {c['config'][7:]} | {c['committed_tnz']:.3f} | {c['tnz']:.3f} | {c['committed_density']:.2f} "
                         f"| {c['density']:.2f} | {c['committed_interior']:.2f} | {c['interior']:.2f} "
                         f"| {c['committed_formation']:.0f} | {c['formation']:.0f} | {c['wall_shared_s']:.1f} |")
        by = {r["config"]: r for r in rows}
        lines += ["", "The rows reproduce here, bit for bit." if same else
                  "The same seed gives another 2-h outcome here: numba compiles the kernels for the host CPU, with "
                  "`fastmath` on the wind's, so on another CPU kind the rounding and then the path differ "
                  "(`rollout_cross_cpu.md`). The differences, against the configuration's seed sd on the committed "
                  "machine: " + "; ".join(
                      f"{c['config'][7:]} TNZ {100 * (c['tnz'] - c['committed_tnz']):+.1f} points "
                      f"(sd {by[c['config'][7:]]['d_tnz_sd']:.1f}), interior {c['interior'] - c['committed_interior']:+.2f} °C "
                      f"(sd {by[c['config'][7:]]['d_interior_sd']:.2f})" for c in checks)
                  + ". The errors above are of one machine's runs; a CPU kind moves an outcome by about this much.", ""]
    lines += ["Figure: `runtime_vs_error.png` (one panel per error against the wall time, log axis; the targets as "
              "lines). Rows: `runtime_vs_error.csv`.", ""]
    return "\n".join(lines)


def figure(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    fig, axes = plt.subplots(2, 2, figsize=(12.5, 8.0))
    base = next(r for r in rows if (r["model"], r["grid_m"]) == BASELINE)
    for ax, (k, (_col, label, unit, target)) in zip(axes.ravel(), ERRORS.items()):
        front = sorted((r["wall_s"], abs(r["d_" + k])) for r in rows if r["pareto_" + k])
        if front:  # the staircase of the best error at each wall time
            xs, ys = [front[0][0]], [front[0][1]]
            for x, y in front[1:]:
                xs += [x, x]
                ys += [ys[-1], y]
            xs.append(max(r["wall_shared_s"] for r in rows) * 1.6)
            ys.append(ys[-1])
            ax.plot(xs, ys, color="0.6", lw=1.2, ls="--", zorder=1)
        if target is not None:
            ax.axhline(target, color="tab:red", lw=1.2, ls=":", zorder=1)
            ax.text(0.01, target, f" target {target:g} {unit}", color="tab:red", fontsize=8, va="bottom",
                    transform=ax.get_yaxis_transform())
        else:
            sd = base["formation_sd"]
            ax.axhline(sd, color="0.4", lw=1.0, ls=":", zorder=1)
            ax.text(0.01, sd, f" the baseline's seed sd ({sd:.1f} min)", color="0.3", fontsize=8, va="bottom",
                    transform=ax.get_yaxis_transform())
        for r in rows:
            marker, colour = STYLE[r["config"]]
            big = r["config"] == DEFAULT
            y = abs(r["d_" + k])
            spread = r["d_" + k + "_sd"]
            if np.isfinite(r["wall_quiet_s"]):  # the shared-machine time of the same runs, joined to the quiet one
                ax.plot([r["wall_quiet_s"], r["wall_shared_s"]], [y, y], color=colour, lw=0.8, alpha=0.6, zorder=2)
                ax.scatter([r["wall_shared_s"]], [y], marker=marker, s=60, facecolors="none", edgecolors=colour,
                           zorder=3)
            ax.errorbar([r["wall_s"]], [y], yerr=[[min(spread, y)], [spread]] if np.isfinite(spread) else None,
                        fmt=marker, color=colour, ms=17 if big else 9, mec="black" if big else colour, capsize=3,
                        zorder=4)
        ax.set_xscale("log")
        ax.set_ylim(bottom=-0.03 * ax.get_ylim()[1])
        ax.set_xlabel("wall time of one 2-h run (s, log)")
        ax.set_ylabel(f"|{label} − finest grid| ({unit})")
        ax.set_title(f"{label}: error against run time", fontsize=10)
        ax.grid(alpha=0.3, which="both")
    handles = [Line2D([], [], marker=STYLE[r["config"]][0], color=STYLE[r["config"]][1], ls="none",
                      ms=13 if r["config"] == DEFAULT else 8, mec="black" if r["config"] == DEFAULT else None,
                      label=r["config"] + (" (the default)" if r["config"] == DEFAULT else " (baseline)" if r is base
                                           else "" if r["model"] == "default" else f", {r['grid_m']:g} m")
                      + ("" if r["seeds"] > 1 else ", 1 seed"))
               for r in rows]
    handles += [Line2D([], [], marker="o", ls="-", lw=0.8, color="0.3", mfc="none", label="open: the same runs on\nthe shared machine\n(filled: quiet machine)"),
                Line2D([], [], color="0.6", ls="--", label="Pareto front"),
                Line2D([], [], color="tab:red", ls=":", label="target")]
    fig.legend(handles=handles, loc="center left", bbox_to_anchor=(0.775, 0.5), fontsize=8.5, frameon=False)
    fig.suptitle(f"Paper scene, N = {N_PENGUINS}, {AT_MIN} min: each configuration against the default on "
                 f"{BASELINE[1]:g} m (seed mean; bars: seed sd)", fontsize=11)
    fig.tight_layout(rect=(0, 0, 0.77, 0.96))
    fig.savefig(path, dpi=110)
    plt.close(fig)


def read_reference(path: Path) -> dict | None:
    if not path.exists():
        return None
    with open(path, newline="") as fh:
        for r in csv.DictReader(fh):
            if r["config"] == "reference":
                return {k: (r[k] if k in ("config", "what", "load", "machine") else float(r[k])) for k in REF_COLUMNS}
    return None


def read_checks(path: Path) -> list[dict]:
    if not path.exists():
        return []
    with open(path, newline="") as fh:
        found = [r for r in csv.DictReader(fh) if r["config"].startswith("check: ")]
    num = ["grid_m", "wall_shared_s"] + list(ERRORS) + CHECK_COLUMNS
    return [{**r, **{k: float(r[k]) for k in num}} for r in found]


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--reference-seconds", type=float, default=10.0,
                    help="simulated s to time the reference preset over (0: reuse the timing in runtime_vs_error.csv)")
    ap.add_argument("--no-check", action="store_true",
                    help="skip rerunning seed 0 of the default and the fast preset at this commit (reuse the stored check)")
    ap.add_argument("--child", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child is not None:
        print(json.dumps(child(json.loads(args.child))))
        return
    if args.reference_seconds < 0:
        ap.error("--reference-seconds must be >= 0")
    here = machine()  # before any results file is written (the commit's "+changes" counts tracked files)
    committed = C.read_rows()
    rows = summarise(committed)
    if not args.no_check:
        checks = check_rows(committed)
        for c in checks:
            c["machine"] = machine()
    else:
        checks = read_checks(STEM.with_suffix(".csv"))
    if args.reference_seconds > 0:
        ref = {"config": "reference", "what": "numerics='reference', seed 0: set-up, then simulated_s",
               **time_reference(args.reference_seconds)}
    else:
        ref = read_reference(STEM.with_suffix(".csv"))
    RESULTS.mkdir(parents=True, exist_ok=True)
    cells = [{k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()} for r in rows]
    cells += [{k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in c.items()} for c in checks]
    if ref is not None:
        cells.append({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in ref.items()})
    write_rows(STEM.with_suffix(".csv"), cells, list(dict.fromkeys(COLUMNS + CHECK_COLUMNS + REF_COLUMNS)))
    text = report(rows, ref, checks, here)
    STEM.with_suffix(".md").write_text(text)
    figure(rows, STEM.with_suffix(".png"))
    print(text)


if __name__ == "__main__":
    main()
