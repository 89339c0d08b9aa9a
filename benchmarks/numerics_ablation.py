"""Two-hour outcomes of the fast preset with one shortcut at a time undone (the 2-h check of the
runtime-vs-error benchmark, whose reference can only run minutes).

    python benchmarks/numerics_ablation.py run A_fast 0 >> ablation.jsonl   # one configuration, one seed
    python benchmarks/numerics_ablation.py table ablation.jsonl             # the Markdown table

Each run is the paper scene (N = 200 unless ``--penguins``), 2 simulated hours, the Simulation's
built-in rule; it prints one JSON line: TNZ fraction, hull density and area of the largest huddle,
interior T_exp and the minute at which one huddle first held 90 % of the birds. ``table`` writes
``benchmarks/results/numerics_ablation.md`` (the same seeds start from the same positions as
benchmarks/paper_reproduction.py's).
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from benchmarks._models import RULE_ALONE_FAST  # noqa: E402

RESULTS = ROOT / "benchmarks" / "results"

#: configuration -> (what it is, scene overrides on top of the defaults)
CONFIGS = {
    "A_fast": ("the fast preset: cfl 0.9, 1.5 s settle + 2 passes, heat every 5 s, coupling 1 s", {}),
    "A_p0": ("fast without the 3 leak-damping passes", {"wind_settle_passes": 0}),
    "A_p10": ("fast with 10 passes", {"wind_settle_passes": 10}),
    "B_wind_s2": ("fast with the article presets' wind stepping (cfl 0.5, 3 s settle, no passes)",
                  {"wind_cfl": 0.5, "wind_settle_time": 3.0, "wind_settle_passes": 0}),
    "C_heat1": ("fast with the heat every coupling step", {"heat_every": 1}),
    "D_c05": ("fast with coupling 0.5 s", {"coupling_dt": 0.5, "heat_every": 10}),
}


def run(name: str, seed: int, n: int = 200) -> dict:
    from huddle_env import Scene, Simulation
    from huddle_env import analysis as M

    sim = Simulation(Scene.paper(n_penguins=n, **{**RULE_ALONE_FAST, **CONFIGS[name][1]}), seed=seed)
    t0 = time.perf_counter()
    times, fractions = [], []
    while sim.time < sim.scene.numerics.duration - 1e-9:
        sim.run(until=sim.time + 60.0)
        h = M.find_huddles(sim.positions)
        times.append(sim.time / 60.0)
        fractions.append(h[0]["n_members"] / n if h else 0.0)
    formed = M.formation_time(times, fractions)
    formed = None if math.isnan(formed) else formed
    m = sim.metrics()
    from benchmarks._machine import machine

    return {"cfg": name, "seed": seed, "n": n, "machine": machine(), "tnz": round(m["tnz_fraction"], 3),
            "density": round(m["largest_density_per_m2"], 2), "area": round(m["largest_area_m2"], 1),
            "interior": round(m["interior_t_exp"], 2), "formed_min": formed, "wall": round(time.perf_counter() - t0, 1)}


def table(path: str) -> str:
    rows = [json.loads(line) for line in Path(path).read_text().splitlines() if line.startswith("{")]
    keys = ("tnz", "density", "area", "interior", "formed_min")
    lines = ["# Two-hour outcomes with one shortcut undone (`python benchmarks/numerics_ablation.py`)", "",
             "Paper scene, N = 200, 2 h, the built-in rule; mean ± sd over the seeds listed (the same seeds start from "
             "the same positions as benchmarks/paper_reproduction.py's), several runs at once on a shared machine: "
             + ("; ".join(sorted({r["machine"] for r in rows if "machine" in r})) or "machine not recorded") + ".", "",
             "| configuration | what | seeds | TNZ | hull density (birds/m²) | hull area (m²) | interior T_exp (°C) | 90 % in one huddle (min) |",
             "|---|---|---|---|---|---|---|---|"]
    for name, (what, _) in CONFIGS.items():
        rs = [r for r in rows if r["cfg"] == name]
        if not rs:
            continue
        cells = []
        for k in keys:
            v = np.array([r[k] if r[k] is not None else np.nan for r in rs], float)
            cells.append(f"{np.nanmean(v):.3g}" + (f" ± {np.nanstd(v, ddof=1):.2g}" if len(v) > 1 else ""))
        lines.append(f"| {name} | {what} | {' '.join(str(r['seed']) for r in rs)} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) >= 3 and argv[0] == "run" and argv[1] in CONFIGS:
        n = int(argv[argv.index("--penguins") + 1]) if "--penguins" in argv else 200
        print(json.dumps(run(argv[1], int(argv[2]), n)), flush=True)
    elif len(argv) == 2 and argv[0] == "table":
        text = table(argv[1])
        RESULTS.mkdir(parents=True, exist_ok=True)
        (RESULTS / "numerics_ablation.md").write_text(text)
        print(text)
    else:
        sys.exit(f"usage: numerics_ablation.py run {{{'|'.join(CONFIGS)}}} SEED [--penguins N] | table FILE.jsonl")


if __name__ == "__main__":
    main()
