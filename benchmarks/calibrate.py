"""One-parameter calibration sweeps on the paper scene (docs/calibration.md).

    python benchmarks/calibrate.py --param drive_slope --values 0.02 0.002 0.001 0.0005 --seeds 0
    python benchmarks/calibrate.py --param eddy_diffusivity --values 3e-4 5e-4 1e-3 --set drive_slope=0.001

Each value runs the 200-penguin paper scene for ``--minutes`` (default 120)
from the same seeds and reports, at the end, the article's targets (docs/model.md, "Calibration targets"): TNZ
fraction, hull density and area, ellipse aspect, interior T_exp, windward and
leeward T_wc, and the time until one huddle holds 90 % of the birds, plus the
TNZ fraction at 30 and 60 min. Writes
``benchmarks/results/calibrate_<param><tag>.md`` / ``.csv``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks._machine import machine  # noqa: E402
from benchmarks._timing import write_rows  # noqa: E402
from benchmarks.paper_reproduction import ARTICLE, run_one  # noqa: E402

RESULTS = ROOT / "benchmarks" / "results"
KEYS = [("tnz_fraction", "TNZ"), ("tnz_30", "TNZ 30 min"), ("tnz_60", "TNZ 60 min"),
        ("largest_density_per_m2", "density"), ("largest_area_m2", "hull area (m²)"),
        ("largest_aspect_ratio", "aspect"), ("interior_t_exp", "interior T_exp (°C)"),
        ("windward_t_wc", "windward T_wc"), ("leeward_t_wc", "leeward T_wc"),
        ("fraction_in_largest", "in largest"), ("time_to_form_min", "to 90 % (min)"), ("wall_s", "wall (s)")]


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--param", required=True, help="scene field to sweep")
    ap.add_argument("--values", nargs="+", required=True, help="values (JSON)")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0])
    ap.add_argument("--penguins", type=int, default=200)
    ap.add_argument("--minutes", type=float, default=120.0)
    ap.add_argument("--set", nargs="*", default=[], metavar="FIELD=VALUE", help="fixed overrides")
    ap.add_argument("--tag", default="")
    args = ap.parse_args(argv)
    fixed = {k: json.loads(v) for k, v in (item.split("=", 1) for item in args.set)}
    rows = []
    t0 = time.perf_counter()
    for raw in args.values:
        value = json.loads(raw)
        for seed in args.seeds:
            r = run_one(args.penguins, seed, args.minutes, {**fixed, args.param: value})
            f = dict(r["final"])
            for minute in (30, 60):
                near = [row for row in r["rows"] if abs(row.get("time_s", -1) - 60.0 * minute) < 1e-6]
                f[f"tnz_{minute}"] = near[0]["tnz_fraction"] if near else float("nan")
            rows.append({"value": value, "seed": seed, **{k: f.get(k, float("nan")) for k, _ in KEYS}})
            print(f"{args.param}={value} seed={seed}: " + ", ".join(f"{lab} {rows[-1][k]:.3g}" for k, lab in KEYS),
                  flush=True)
    RESULTS.mkdir(parents=True, exist_ok=True)
    stem = RESULTS / f"calibrate_{args.param}{args.tag}"
    write_rows(stem.with_suffix(".csv"), rows)
    lines = [f"# Calibration sweep of `{args.param}` (`python benchmarks/calibrate.py`)", "",
             f"Paper scene, N = {args.penguins}, {args.minutes:g} simulated min, seeds {args.seeds}, fixed overrides "
             f"{fixed or 'none'}; {machine()}; {(time.perf_counter() - t0) / 60:.1f} min in all. Mean over seeds.", "",
             f"| {args.param} | " + " | ".join(lab for _, lab in KEYS) + " |", "|---|" + "---|" * len(KEYS),
             "| article | " + " | ".join(str(ARTICLE.get(k, "")) for k, _ in KEYS) + " |"]
    for raw in args.values:
        value = json.loads(raw)
        sel = [r for r in rows if r["value"] == value]
        cells = [f"{np.nanmean([r[k] for r in sel]):.3g}" for k, _ in KEYS]
        lines.append(f"| {value} | " + " | ".join(cells) + " |")
    stem.with_suffix(".md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
