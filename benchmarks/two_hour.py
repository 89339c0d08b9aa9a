"""Wall time of the article's whole scene: 200 penguins, 2 simulated hours, the default numerics (or --numerics).

    python benchmarks/two_hour.py                 # 3 repeats on 1 thread and on every core, each a fresh process
    python benchmarks/two_hour.py --repeats 5 --numerics accurate --threads 1

Each repeat runs in its own fresh Python process (``Simulation(Scene.paper(), seed)`` then
``run()``: set-up with the wind spin-up included, numba's on-disk cache warm — one untimed
run first compiles it) and reports wall and CPU time, the parts of the step (timed by wrapping
the solvers' entry points: heat, wind, exposure, bodies are the rest) and the outcome (TNZ, hull
density, interior T_exp) so that a speed-up that changed the answer would show. Each repeat runs
every ``--threads`` count (huddle_env.threads; default 1 and every core), one after the other, so
that their ratio is measured in the same run. Medians over the repeats; the target is ≤ 12 s of
wall time on this project's 2-core machine.

Writes ``benchmarks/results/two_hour.md`` and ``.csv``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
RESULTS = ROOT / "benchmarks" / "results"

from benchmarks._machine import machine  # noqa: E402
from benchmarks._timing import time_calls, write_rows  # noqa: E402
from huddle_env.scene import NUMERICS_PRESETS  # noqa: E402

TARGET_S = 12.0


def child(spec: dict) -> dict:
    """One timed 2-h run in this process."""
    from huddle_env import Scene, Simulation, threads
    from huddle_env.sim import simulation as S

    parts: dict[str, float] = {}

    t0 = time.perf_counter()
    c0 = time.process_time()
    scene = Scene.paper(n_penguins=spec["n"], duration=spec["minutes"] * 60.0,
                        numerics=spec["numerics"],
                        **spec.get("overrides", {}))
    sim = Simulation(scene, seed=spec["seed"])
    setup = time.perf_counter() - t0
    time_calls(parts, sim.heat, "advance", "heat")
    if sim.wind is not None:
        time_calls(parts, sim.wind, "advance", "wind")
    time_calls(parts, sim, "_update_exposure", "exposure")
    time_calls(parts, S, "deposit_heat", "heat")
    sim.run()
    wall = time.perf_counter() - t0
    cpu = time.process_time() - c0
    m = sim.metrics()
    import numba

    try:
        layer = numba.threading_layer()
    except ValueError:  # no threaded region ran
        layer = "none"
    return {"seed": spec["seed"], "threads": threads.current(), "layer": layer, "wall_s": wall, "cpu_s": cpu, "setup_s": setup,
            "heat_s": parts.get("heat", 0.0), "wind_s": parts.get("wind", 0.0),
            "exposure_s": parts.get("exposure", 0.0),
            "rest_s": wall - setup - sum(parts.values()), "tnz_fraction": m["tnz_fraction"],
            "density": m.get("largest_density_per_m2", float("nan")),
            "interior_t_exp": m.get("interior_t_exp", float("nan")), "wind_refreshes": sim.wind_refreshes}


def run_child(spec: dict, env: dict[str, str] | None = None) -> dict:
    """One :func:`child` run in a fresh process (``env``: extra environment variables)."""
    out = subprocess.run([sys.executable, __file__, "--child", json.dumps(spec)], capture_output=True, text=True,
                         cwd=ROOT, env={**os.environ, **(env or {})})
    if out.returncode != 0:
        raise RuntimeError(f"run {spec} failed:\n{out.stderr[-2000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--penguins", type=int, default=200)
    ap.add_argument("--minutes", type=float, default=120.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--numerics", default="default", choices=list(NUMERICS_PRESETS))
    ap.add_argument("--set", nargs="*", default=[], metavar="FIELD=VALUE", help="scene overrides (JSON values)")
    ap.add_argument("--tag", default="", help="suffix of the output file names")
    ap.add_argument("--threads", type=int, nargs="+", default=None,
                    help="thread counts, each run every repeat (default: 1 and every core)")
    ap.add_argument("--child", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child is not None:
        print(json.dumps(child(json.loads(args.child))))
        return
    if args.repeats < 1 or args.penguins < 1 or args.minutes <= 0:
        ap.error("--repeats and --penguins must be >= 1 and --minutes > 0")
    spec = {"n": args.penguins, "minutes": args.minutes, "seed": args.seed, "numerics": args.numerics,
            "overrides": {k: json.loads(v) for k, v in (item.split("=", 1) for item in args.set)}}
    from huddle_env import threads

    counts = args.threads or sorted({1, threads.available()})
    if any(not 1 <= n <= threads.available() for n in counts):
        ap.error(f"--threads must be integers in [1, {threads.available()}]; got {counts}")
    load0 = os.getloadavg()[0]
    for n in counts:  # compile numba's on-disk cache, the threaded kernels too (not timed)
        run_child({**spec, "minutes": 1.0}, {threads.ENV: str(n)})
    runs = []
    for k in range(args.repeats):
        for n in counts:
            r = run_child(spec, {threads.ENV: str(n)})
            r["repeat"] = k
            runs.append(r)
            print(f"repeat {k}, {n} thread(s): wall {r['wall_s']:.1f} s, CPU {r['cpu_s']:.1f} s (set-up "
                  f"{r['setup_s']:.1f}, heat {r['heat_s']:.1f}, wind {r['wind_s']:.1f}, exposure "
                  f"{r['exposure_s']:.1f}, rest {r['rest_s']:.1f}); TNZ {r['tnz_fraction']:.3f}, density "
                  f"{r['density']:.2f}", flush=True)
    load1 = os.getloadavg()[0]
    RESULTS.mkdir(parents=True, exist_ok=True)
    write_rows(RESULTS / f"two_hour{args.tag}.csv", runs)
    timed = ("wall_s", "cpu_s", "setup_s", "heat_s", "wind_s", "exposure_s", "rest_s")
    med = {n: {key: float(np.median([r[key] for r in runs if r["threads"] == n])) for key in timed} for n in counts}
    def outcome(r):
        return r["tnz_fraction"], r["density"], r["interior_t_exp"], r["wind_refreshes"]

    same = all(len({outcome(r) for r in runs if r["threads"] == n}) == 1 for n in counts)
    serial_like = len({outcome(r) for r in runs}) == 1
    layers = sorted({r["layer"] for r in runs if r["layer"] != "none"})
    lines = ["# The whole scene: 200 penguins, 2 simulated hours (`python benchmarks/two_hour.py`)", "",
             f"Paper scene, N = {args.penguins}, {args.minutes:g} simulated min, numerics `{args.numerics}`, seed "
             f"{args.seed}, overrides {json.dumps(spec['overrides']) if args.set else 'none'}; {args.repeats} repeats, "
             f"each of them on {' and '.join(str(n) for n in counts)} thread(s) (huddle_env.threads; numba threading "
             f"layer {', '.join(layers) or 'none'}), each a fresh process (set-up and wind spin-up included, numba "
             f"cache warm); {machine()}; load average before / after {load0:.1f} / {load1:.1f}.", "",
             "| | threads | wall (s) | CPU (s) | set-up (s) | heat (s) | wind (s) | exposure (s) | bodies, drive, rest (s) "
             "| TNZ | density (birds/m²) | interior T_exp (°C) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in runs:
        lines.append(f"| repeat {r['repeat']} | {r['threads']} | {r['wall_s']:.1f} | {r['cpu_s']:.1f} | {r['setup_s']:.1f} | "
                     f"{r['heat_s']:.1f} | {r['wind_s']:.1f} | {r['exposure_s']:.1f} | {r['rest_s']:.1f} | "
                     f"{r['tnz_fraction']:.3f} | {r['density']:.2f} | {r['interior_t_exp']:.2f} |")
    for n in counts:
        m = med[n]
        lines.append(f"| **median** | {n} | **{m['wall_s']:.1f}** | {m['cpu_s']:.1f} | {m['setup_s']:.1f} | "
                     f"{m['heat_s']:.1f} | {m['wind_s']:.1f} | {m['exposure_s']:.1f} | {m['rest_s']:.1f} | | | |")
    best = min(counts, key=lambda n: med[n]["wall_s"])
    lines += [""]
    if len(counts) > 1:
        ratios = ", ".join(f"{n} threads {med[counts[0]]['wall_s'] / med[n]['wall_s']:.2f}x" for n in counts[1:])
        lines += [f"Speed-up over {counts[0]} thread(s), median against median in this run: {ratios}."]
    lines += [f"Target: ≤ {TARGET_S:g} s of wall time — {'met' if med[best]['wall_s'] <= TARGET_S else 'not met'} "
              f"({med[best]['wall_s']:.1f} s median on {best} thread(s)). The repeats of each thread count gave "
              f"{'the same' if same else 'DIFFERENT'} outcomes (TNZ, density, interior T_exp, refreshes: same seed, "
              f"bit-for-bit reproducible); the thread counts {'the same' if serial_like else 'different ones'} "
              "(the threaded kernels round apart from the serial ones in the last bits: huddle_env.threads)."]
    (RESULTS / f"two_hour{args.tag}.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
