"""How tight the implicit air-temperature solve must be: rounds, cost and error per tolerance.

    python benchmarks/heat_tolerance.py

The paper scene (200 penguins, the default numerics: Δ = 0.25 m, the air temperature advanced every 20 s)
is run under the default model for 60 min. Then:

1. **One step.** The backward-Euler system of the last air-temperature step (its matrix, right-hand
   side and warm start, captured at the solver's entry) is solved again from the same warm start to
   each tolerance: Gauss–Seidel rounds, time (median of 5) and the largest error of the iterate against
   a solve to 1e-12 K.
2. **Built up over an hour.** From the 60-min state (positions and air), the birds are held by a zero
   drive for 60 more min (their motion then does not depend on the air, so every tolerance sees the
   same bodies and wind, which the run checks), once per tolerance; the air temperature at the end
   against the 1e-8 K run: the largest and the RMS difference over the grid and the largest difference
   of the air temperature at the birds.

The flux update after the solve keeps the heat budget exact whatever the tolerance (tests/test_heat.py);
the tolerance sets how far the fluxes of one step are from the backward-Euler ones.

Writes ``benchmarks/results/heat_tolerance.md`` and ``.csv``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
RESULTS = ROOT / "benchmarks" / "results"

from benchmarks._machine import machine  # noqa: E402
from benchmarks._timing import write_rows  # noqa: E402

TOLERANCES = (1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-8)
HELD_TOLERANCES = (1e-2, 1e-3, 1e-5, 1e-8)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--minutes", type=float, default=60.0, help="minutes before the captured step")
    ap.add_argument("--hold-minutes", type=float, default=60.0, help="minutes the birds are held")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)

    from huddle_env.flow.heat import solver as H
    from huddle_env.scene import Scene
    from huddle_env.sim.simulation import Simulation

    scene = Scene.paper(n_penguins=200)
    captured = {}
    solve = H.gs_solve

    def spy(th, rhs, diag, aw, ae, as_, an, per_x, per_y, tol, max_rounds):
        captured["system"] = (th.copy(), rhs, diag, aw, ae, as_, an, per_x, per_y)
        return solve(th, rhs, diag, aw, ae, as_, an, per_x, per_y, tol, max_rounds)

    sim = Simulation(scene, seed=args.seed)
    H.gs_solve = spy
    try:
        sim.run(until=args.minutes * 60.0)
    finally:
        H.gs_solve = solve
    th0, rhs, diag, aw, ae, as_, an, per_x, per_y = captured["system"]
    exact = th0.copy()
    exact_rounds, _ = solve(exact, rhs, diag, aw, ae, as_, an, per_x, per_y, 1e-12, 100000)
    rows = []
    for tol in TOLERANCES:
        times = []
        for _ in range(5):
            th = th0.copy()
            t0 = time.perf_counter()
            rounds, _ = solve(th, rhs, diag, aw, ae, as_, an, per_x, per_y, tol, 100000)
            times.append(time.perf_counter() - t0)
        rows.append({"part": "one step", "tolerance_k": tol, "rounds": int(rounds),
                     "ms": 1e3 * float(np.median(times)), "max_error_k": float(np.abs(th - exact).max())})
        print(f"one step, tolerance {tol:g} K: {rounds} rounds, {rows[-1]['ms']:.1f} ms, "
              f"error {rows[-1]['max_error_k']:.2e} K", flush=True)

    held = {}
    n_steps = int(round(args.hold_minutes * 60.0 / scene.numerics.coupling_dt))
    for tol in HELD_TOLERANCES:
        s = Simulation(scene.replace(heat_tolerance=tol), seed=args.seed, positions=sim.positions,
                       air_temperature=sim.heat.sample)
        t0 = time.perf_counter()
        s.steps(n_steps, np.zeros((scene.n_penguins, 2)))
        held[tol] = (np.array(s.air_temperature, copy=True), s.positions.copy(), s.heat.sample(s.positions),
                     time.perf_counter() - t0)
    ref_T, ref_pos, ref_air, _ = held[min(HELD_TOLERANCES)]
    for tol in HELD_TOLERANCES:
        T, pos, air, wall = held[tol]
        if not np.array_equal(pos, ref_pos):
            raise SystemExit("heat_tolerance: the held birds moved differently between tolerances")
        d = T - ref_T
        rows.append({"part": "held hour", "tolerance_k": tol, "wall_s": wall,
                     "max_error_k": float(np.abs(d).max()), "rms_error_k": float(np.sqrt(np.mean(d * d))),
                     "max_error_at_birds_k": float(np.abs(air - ref_air).max()),
                     "air_max_c": float(T.max())})
        print(f"held hour, tolerance {tol:g} K: max {rows[-1]['max_error_k']:.2e} K, at the birds "
              f"{rows[-1]['max_error_at_birds_k']:.2e} K, {wall:.1f} s", flush=True)

    RESULTS.mkdir(parents=True, exist_ok=True)
    write_rows(RESULTS / "heat_tolerance.csv", rows)
    g = scene.domain.grid_spacing
    lines = ["# Tolerance of the implicit air-temperature solve (`python benchmarks/heat_tolerance.py`)", "",
             f"{machine()}. Paper scene, 200 penguins, seed {args.seed}, the default numerics (Δ = {g:g} m, the "
             f"air temperature advanced every {scene.numerics.heat_every} coupling steps of "
             f"{scene.numerics.coupling_dt:g} s, tolerance {scene.numerics.heat_tolerance:g} K) and model. "
             "Gauss–Seidel stops when a round (four sweep orders) changes no cell by more than the tolerance.", "",
             f"## One step, at {args.minutes:g} min (from the same warm start; error of the iterate against a "
             f"solve to 1e-12 K, which took {exact_rounds} rounds)", "",
             "| tolerance (K) | rounds | time (ms, median of 5) | largest error (K) |", "|---|---|---|---|"]
    for r in rows:
        if r["part"] == "one step":
            lines.append(f"| {r['tolerance_k']:g} | {r['rounds']} | {r['ms']:.1f} | {r['max_error_k']:.2e} |")
    lines += ["", f"## Built up over {args.hold_minutes:g} min with the birds held (from the {args.minutes:g}-min "
              f"state; against the {min(HELD_TOLERANCES):g} K run; the warmest air {ref_T.max():.2f} °C)", "",
              "| tolerance (K) | largest error (K) | RMS error (K) | largest error at the birds (K) | wall (s) |",
              "|---|---|---|---|---|"]
    for r in rows:
        if r["part"] == "held hour":
            lines.append(f"| {r['tolerance_k']:g} | {r['max_error_k']:.2e} | {r['rms_error_k']:.2e} "
                         f"| {r['max_error_at_birds_k']:.2e} | {r['wall_s']:.1f} |")
    (RESULTS / "heat_tolerance.md").write_text("\n".join(lines) + "\n")
    print("wrote", RESULTS / "heat_tolerance.md")


if __name__ == "__main__":
    main()
