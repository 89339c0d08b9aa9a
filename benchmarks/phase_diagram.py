"""The huddle's phase diagram: after 2 h, against air temperature × wind speed, for N birds and seeds (Ray sweep).

    python benchmarks/phase_diagram.py                                  # the coarse grid: 4 x 4, N = 200, seed 0
    python benchmarks/phase_diagram.py --temperatures -50 -40 -30 -20 -10 0 --winds 0 5 10 15 20 \\
        --penguins 100 200 800 --seeds 0 1 2 --workers 2              # the whole diagram (resumes)
    python benchmarks/phase_diagram.py --report-only                    # tables and plots from the CSV as it is

Each cell is a :mod:`huddle_env.tools.sweep` cell (the paper scene, the article's
rule, 120 simulated min, fast numerics) run as a Ray task; rows are appended
to ``benchmarks/results/phase_diagram.csv`` as cells finish, so the command
resumes where it stopped and a larger grid reuses the cells already there.
Reported per (N, T_a, U), over the seeds done: the fraction of seeds ending
with exactly one huddle, the TNZ fraction at 2 h, the hull density of the
largest huddle (birds/m²) and the time the largest huddle first held 90 % of
the birds (formation time).

Writes ``benchmarks/results/phase_diagram.csv`` (the sweep), ``phase_diagram.md``
and ``phase_diagram_N<N>.png`` (four panels over T_a × U).
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import sys
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
sys.path.insert(0, str(ROOT))
from benchmarks._machine import machine  # noqa: E402
from benchmarks._models import RULE_ALONE_FAST  # noqa: E402

CSV = RESULTS / "phase_diagram.csv"
PANELS = [("one_huddle", "one huddle (fraction of seeds)", "{:.2f}", (0.0, 1.0), "Greens"),
          ("tnz_fraction", "TNZ fraction at 2 h", "{:.2f}", (0.0, 1.0), "viridis"),
          ("largest_density_per_m2", "hull density (birds/m²)", "{:.2f}", None, "magma"),
          ("time_to_form_s", "formation time (min)", "{:.0f}", None, "cividis_r")]


def load(path: Path = CSV) -> list[dict]:
    if not path.exists():
        return []
    with open(path, newline="") as fh:
        return [r for r in csv.DictReader(fh) if None not in r]


def aggregate(rows: list[dict]) -> dict:
    """(N, T, U) → {metric: mean over seeds (formation: over seeds that formed), seeds, formed}."""
    groups = defaultdict(list)
    for r in rows:
        groups[(int(r["n_penguins"]), float(r["air_temperature"]), float(r["wind_speed"]))].append(r)
    out = {}
    for key, rs in groups.items():
        agg = {"seeds": len(rs)}
        for m, *_ in PANELS:
            vals = np.array([float(r[m]) for r in rs])
            ok = vals[np.isfinite(vals)]
            agg[m] = float(ok.mean()) if ok.size else math.nan
        agg["formed"] = int(np.isfinite([float(r["time_to_form_s"]) for r in rs]).sum())
        agg["wall_s"] = float(np.mean([float(r["wall_s"]) for r in rs]))
        out[key] = agg
    return out


def load_failed(path: Path = CSV.with_name(CSV.stem + ".failed.csv")) -> list[dict]:
    """The cells the last sweep reported as failed after their retries (``huddle_env.tools.sweep``)."""
    if not path.exists():
        return []
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def markdown(rows: list[dict], header: str, failed: list[dict] | None = None) -> str:
    agg = aggregate(rows)
    failed = failed or []
    bad = {(int(f["n_penguins"]), float(f["air_temperature"]), float(f["wind_speed"])) for f in failed}
    lines = [header, ""]
    for n in sorted({k[0] for k in agg}):
        temps = sorted({k[1] for k in agg if k[0] == n})
        winds = sorted({k[2] for k in agg if k[0] == n})
        lines += [f"## N = {n}", "",
                  "Each cell: one huddle (seeds with exactly one / seeds) · TNZ fraction · hull density (birds/m²) · "
                  "formation time (min; '–' never within 2 h). Rows: air temperature; columns: wind speed.", "",
                  "| T_a (°C) \\ U (m/s) | " + " | ".join(f"{u:g}" for u in winds) + " |",
                  "|---" * (len(winds) + 1) + "|"]
        for t in temps:
            cells = []
            for u in winds:
                a = agg.get((n, t, u))
                if a is None:
                    cells.append("failed (below)" if (n, t, u) in bad else "(not run)")
                    continue
                one = round(a["one_huddle"] * a["seeds"])
                form = "–" if a["formed"] == 0 else f"{a['time_to_form_s'] / 60:.0f}"
                dens = "–" if not math.isfinite(a["largest_density_per_m2"]) else f"{a['largest_density_per_m2']:.2f}"
                cells.append(f"{one}/{a['seeds']} · {a['tnz_fraction']:.2f} · {dens} · {form}")
            lines.append(f"| {t:g} | " + " | ".join(cells) + " |")
        lines.append("")
    if failed:
        lines += ["## Failed cells", "", "Cells the sweep ran, retried and reported as failed "
                  "(`phase_diagram.failed.csv`; not in the table above):", "",
                  "| N | T_a (°C) | U (m/s) | seed | error |", "|---|---|---|---|---|"]
        for f in failed:
            lines.append(f"| {f['n_penguins']} | {f['air_temperature']} | {f['wind_speed']} | {f['seed']} | "
                         f"{f['error'][:300]} |")
        lines.append("")
    return "\n".join(lines)


def plot(rows: list[dict]) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    agg = aggregate(rows)
    paths = []
    for n in sorted({k[0] for k in agg}):
        temps = sorted({k[1] for k in agg if k[0] == n})
        winds = sorted({k[2] for k in agg if k[0] == n})
        fig, axes = plt.subplots(1, 4, figsize=(15, 3.4), constrained_layout=True)
        for ax, (m, label, fmt, lim, cmap) in zip(axes, PANELS):
            z = np.full((len(temps), len(winds)), np.nan)
            for i, t in enumerate(temps):
                for j, u in enumerate(winds):
                    a = agg.get((n, t, u))
                    if a is not None:
                        z[i, j] = a[m] / 60.0 if m == "time_to_form_s" else a[m]
            kw = {} if lim is None else dict(vmin=lim[0], vmax=lim[1])
            im = ax.imshow(z, origin="lower", aspect="auto", cmap=cmap, **kw)
            for i in range(len(temps)):
                for j in range(len(winds)):
                    ax.text(j, i, "–" if not np.isfinite(z[i, j]) else fmt.format(z[i, j]), ha="center",
                            va="center", fontsize=7, color="w" if m != "one_huddle" else "k")
            ax.set_xticks(range(len(winds)), [f"{u:g}" for u in winds])
            ax.set_yticks(range(len(temps)), [f"{t:g}" for t in temps])
            ax.set_xlabel("wind speed U (m/s)")
            ax.set_ylabel("air temperature T_a (°C)")
            ax.set_title(label, fontsize=9)
            fig.colorbar(im, ax=ax, shrink=0.8)
        seeds = sorted({int(r["seed"]) for r in rows if int(r["n_penguins"]) == n})
        fig.suptitle(f"after 2 h, article's rule alone, paper scene, N = {n}, seeds {seeds}", fontsize=10)
        path = RESULTS / f"phase_diagram_N{n}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    ap.add_argument("--temperatures", type=float, nargs="+", default=[-50.0, -30.0, -10.0, 0.0])
    ap.add_argument("--winds", type=float, nargs="+", default=[0.0, 5.0, 10.0, 20.0])
    ap.add_argument("--penguins", type=int, nargs="+", default=[200])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0])
    ap.add_argument("--minutes", type=float, default=120.0)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--report-only", action="store_true", help="no sweep: tables and plots from the CSV")
    args = ap.parse_args(argv)
    load0 = os.getloadavg()[0]
    wall = None
    if not args.report_only:
        from huddle_env.tools import sweep

        grid = {"air_temperature": args.temperatures, "wind_speed": args.winds, "n_penguins": args.penguins}
        try:
            cells = sweep.make_cells(grid, args.seeds, scene="paper", minutes=args.minutes, base=RULE_ALONE_FAST)
        except ValueError as err:
            print(f"phase_diagram: {err}", file=sys.stderr)
            return 2
        t0 = time.perf_counter()
        res = sweep.run_sweep(cells, CSV, workers=args.workers)
        wall = time.perf_counter() - t0
        print(f"phase_diagram: {res['ran']} cells run, {res['skipped']} already done, {len(res['failed'])} failed; "
              f"{wall:.0f} s")
    rows = load()
    if not rows:
        print("phase_diagram: no rows yet", file=sys.stderr)
        return 1
    ns = sorted({int(r["n_penguins"]) for r in rows})
    cpu = sum(float(r["wall_s"]) for r in rows)
    header = (f"# Phase diagram of the huddle after 2 h (`python benchmarks/phase_diagram.py`)\n\n"
              f"Paper scene (100 m × 50 m, fast numerics), the article's rule alone (relocation_drive 0), 120 simulated min per cell; "
              f"{len(rows)} cells in `phase_diagram.csv` (N = {ns}); each cell one Ray task "
              f"(`huddle_env.tools.sweep`), summed cell wall time {cpu / 60:.0f} min on {machine()} "
              f"(shared machine, load average {load0:.1f} at the last run).")
    (RESULTS / "phase_diagram.md").write_text(markdown(rows, header, load_failed()))
    paths = plot(rows)
    print(f"phase_diagram: wrote {RESULTS / 'phase_diagram.md'}, " + ", ".join(p.name for p in paths))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
