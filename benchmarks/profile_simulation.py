"""Profile the coupled simulation: where does the time go?

    python benchmarks/profile_simulation.py --penguins 200 --minutes 5 --grid 0.5

Prints (and with ``--out FILE.md`` writes) the top functions by own time (cProfile), grouped into
wind / heat / bodies / other: a diagnostic, not a kept result.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks._machine import machine  # noqa: E402
from huddle_env import Scene, Simulation  # noqa: E402

GROUPS = {"wind": ("/flow/wind/", "pressure.py", "fringe.py", "pocketfft", "_realtransforms", "realtransforms"),
          "heat": ("/flow/heat/",), "bodies": ("sph.py", "bodies.py", "ckdtree", "coupling.py", "placement.py"),
          "exposure/metrics": ("thermal.py", "/analysis/", "observations.py")}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--penguins", type=int, default=200)
    ap.add_argument("--minutes", type=float, default=5.0)
    ap.add_argument("--grid", type=float, default=0.5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=None, help="also write the Markdown here")
    args = ap.parse_args(argv)
    scene = Scene.paper(n_penguins=args.penguins, grid_spacing=args.grid)
    sim = Simulation(scene, seed=args.seed)
    sim.run(until=60.0)  # warm up (JIT, huddle forming)
    prof = cProfile.Profile()
    t0 = time.perf_counter()
    prof.enable()
    sim.run(until=60.0 + args.minutes * 60.0)
    prof.disable()
    wall = time.perf_counter() - t0
    st = pstats.Stats(prof)
    total = sum(v[2] for v in st.stats.values())
    groups = dict.fromkeys(list(GROUPS) + ["other"], 0.0)
    rows = []
    for (fname, line, func), (_cc, nc, tt, _ct, _callers) in st.stats.items():
        g = next((k for k, pats in GROUPS.items() if any(p in fname or p in func for p in pats)), "other")
        groups[g] += tt
        rows.append((tt, nc, f"{Path(fname).name}:{line}({func})"))
    rows.sort(reverse=True)
    out = io.StringIO()
    out.write("# Profile of the coupled simulation (benchmarks/profile_simulation.py)\n\n")
    out.write(f"Paper scene, N = {args.penguins}, Δ = {args.grid} m, {args.minutes:g} simulated minutes after a 1-min "
              f"warm-up, seed {args.seed}; {wall:.1f} s wall ({args.minutes * 60 / wall:.1f} simulated s per wall s); "
              f"{machine()}; cProfile own time "
              f"(numba kernels count as one call each).\n\n")
    out.write("| part | own time (s) | share |\n|---|---|---|\n")
    for g, t in groups.items():
        out.write(f"| {g} | {t:.2f} | {100 * t / total:.0f} % |\n")
    out.write("\n| own time (s) | calls | function |\n|---|---|---|\n")
    for tt, nc, name in rows[:20]:
        out.write(f"| {tt:.3f} | {nc} | `{name}` |\n")
    if args.out is not None:
        args.out.write_text(out.getvalue())
    print(out.getvalue())


if __name__ == "__main__":
    main()
