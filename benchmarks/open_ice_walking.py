"""Open ice: a colony that walks downwind, with the frame following it and with the frame fixed.

``python benchmarks/open_ice_walking.py [--until 1800] [--seeds 2] [--bias 0.2]`` writes
``benchmarks/results/open_ice_walking.md``.

Scene.open_ice (N = 200, default numerics), every bird driven by the rule plus a steady downwind drive
``bias`` (units of max_drive, the vector clipped to norm 1): a stand-in for the learned colonies that walk
downwind at 0.1-0.2 m/s. With ``follow_colony`` on (the default) and off, the same seeds, one after the
other: the huddle's ground drift downwind (m/s, least squares over the run, on ``Recording.ground_positions``),
the share of bird-time within 2 m of the limit line (``Domain.body_bounds``, every 10 s), the closest approach,
the hull density and TNZ fraction at the end, the frame's shifts and offset, the heat budget's residual, the
wall time.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks._machine import machine  # noqa: E402
from huddle_env import Scene, Simulation  # noqa: E402

RESULTS = ROOT / "benchmarks" / "results" / "open_ice_walking.md"


def walking_run(scene: Scene, seed: int, until: float, bias: float) -> dict:
    t0 = time.perf_counter()
    sim = Simulation(scene, seed=seed)
    rec = sim.record(every=10.0)
    x0, x1, y0, y1 = scene.domain.body_bounds(scene.body_radius)
    push = np.array([bias, 0.0])
    while sim.time < until - 1e-9:
        sim.step(sim._next_rule_drive() + push)  # the rule (relocation advanced) plus the downwind drive
    frames = np.array(rec.positions)
    gap = np.minimum.reduce([frames[..., 0] - x0, x1 - frames[..., 0], frames[..., 1] - y0, y1 - frames[..., 1]])
    centre = rec.ground_positions().mean(axis=1)
    t = np.array(rec.times)
    drift = np.polyfit(t, centre[:, 0], 1)[0]
    m = sim.metrics()
    b = sim.heat.budget
    return {"drift": float(drift), "near": float(np.mean(gap < 2.0)), "closest": float(gap.min()),
            "density": m["largest_density_per_m2"], "tnz": m["tnz_fraction"], "shifts": sim.frame_shifts,
            "offset": sim.frame_offset.copy(), "residual": abs(b["residual"]) / max(b["released"], 1e-300),
            "wall": time.perf_counter() - t0}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--until", type=float, default=1800.0, help="length of each run, s")
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--bias", type=float, default=0.2, help="the steady downwind drive, units of max_drive")
    args = ap.parse_args()
    lines = ["# Open ice: a colony walking downwind, the frame following and fixed", "",
             f"`python benchmarks/open_ice_walking.py --until {args.until:g} --seeds {args.seeds} --bias {args.bias:g}`; "
             f"{machine()}.", "",
             f"Scene.open_ice, N = 200, default numerics, {args.until:g} s, seeds 0..{args.seeds - 1}; every bird "
             f"driven by the rule plus {args.bias:g} max_drive downwind. Drift: the ground velocity of the "
             "colony's centroid downwind (least squares over the run). Near limit: the share of bird-time within "
             "2 m of the limit line of body_bounds (every 10 s); closest: the nearest any bird came to it (m). "
             "Density and TNZ at the end; offset: the frame's at the end (m, x and y); residual: |budget "
             "residual| / released.", "",
             "| follow_colony | seed | drift downwind (m/s) | near limit | closest (m) | hull density (birds/m²) | "
             "TNZ fraction | shifts | offset (m) | residual | wall (s) |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for seed in range(args.seeds):
        for follow in (True, False):
            r = walking_run(Scene.open_ice(n_penguins=200, follow_colony=follow), seed, args.until, args.bias)
            print(follow, seed, r, flush=True)
            lines.append(f"| {'on' if follow else 'off'} | {seed} | {r['drift']:.3f} | {r['near']:.3f} | "
                         f"{r['closest']:.2f} | {r['density']:.3f} | {r['tnz']:.3f} | {r['shifts']} | "
                         f"({r['offset'][0]:.2f}, {r['offset'][1]:.2f}) | {r['residual']:.1e} | {r['wall']:.0f} |")
    RESULTS.write_text("\n".join(lines) + "\n")
    print(f"wrote {RESULTS}")


if __name__ == "__main__":
    main()
