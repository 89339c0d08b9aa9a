"""The frame that follows the colony on a fully periodic field: the followed run against the fixed one, translated.

``python benchmarks/frame_exactness.py`` writes ``benchmarks/results/frame_exactness.md``.

A small open-ice scene (30 birds, numerics='quick', 40 m x 30 m field) whose fringe band holds no grid point
([0.01, 0.02] m on the 0.5 m grid: its rate is 0 everywhere, so the field is fully periodic, with the band's
far field as the initial wind), the birds driven steadily downwind and across (0.3, 0.1 of max_drive) for
50 s, once with follow_colony on and once off. After every 2 coupling steps the largest difference of the
followed run from the fixed run translated by the recorded offset: positions (m), wind faces (m/s), air
temperature (K), wind chill T_wc (°C); at the scene's heat_tolerance and at 1e-12 K. The air differs at the
Gauss–Seidel tolerance of the implicit heat step (its sweep starts at the grid's first cell, which a
translation moves); everything else at round-off.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import huddle_env.sim.simulation as simulation_module  # noqa: E402
from benchmarks._machine import machine  # noqa: E402
from huddle_env import Scene, Simulation  # noqa: E402
from huddle_env.flow.fringe import Fringe  # noqa: E402

RESULTS = ROOT / "benchmarks" / "results" / "frame_exactness.md"


def no_band(scene: Scene, wind_speed: float | None = None) -> Fringe:
    speed = scene.air.wind_speed if wind_speed is None else wind_speed
    return Fringe(start=0.01, length=0.01, strength=24.0, velocity=(float(speed), 0.0))


def compare(heat_tolerance: float | None) -> dict:
    kw = {} if heat_tolerance is None else {"heat_tolerance": heat_tolerance}
    scene = Scene.open_ice(n_penguins=30, numerics="quick", length_y=30.0, fringe_length=20.0, length_x=60.0,
                           placement_region=(10.0, 30.0, 8.0, 22.0), **kw)
    follow, fixed = Simulation(scene, seed=0), Simulation(scene.replace(follow_colony=False), seed=0)
    drive = np.tile([0.3, 0.1], (30, 1))
    worst = {"positions": 0.0, "wind": 0.0, "air": 0.0, "t_wc": 0.0}
    for _ in range(25):
        follow.steps(2, drive=drive)
        fixed.steps(2, drive=drive)
        k = tuple(int(c) for c in np.rint(follow.frame_offset / scene.grid_spacing))
        moved = lambda a: np.roll(a, (-k[0], -k[1]), axis=(0, 1))  # noqa: E731
        worst["positions"] = max(worst["positions"],
                                 float(np.abs(follow.positions + follow.frame_offset - fixed.positions).max()))
        worst["wind"] = max(worst["wind"], float(np.abs(follow.wind.u[:-1] - moved(fixed.wind.u[:-1])).max()),
                            float(np.abs(follow.wind.v[:, :-1] - moved(fixed.wind.v[:, :-1])).max()))
        worst["air"] = max(worst["air"], float(np.abs(follow.heat.temperature - moved(fixed.heat.temperature)).max()))
        worst["t_wc"] = max(worst["t_wc"], float(np.abs(follow.t_wc - fixed.t_wc).max()))
    return {**worst, "tolerance": scene.heat_tolerance, "shifts": follow.frame_shifts,
            "offset": follow.frame_offset.copy()}


def main() -> None:
    simulation_module.fringe_for = no_band  # type: ignore[assignment]  # the fully periodic field
    lines = ["# The frame that follows the colony: exactness on a fully periodic field", "",
             f"`python benchmarks/frame_exactness.py`; {machine()}.", "",
             "30 birds driven downwind and across for 50 s on a fully periodic open-ice field (numerics='quick', "
             "a fringe band with no grid point in it), the frame following and fixed: the largest difference "
             "of the followed run from the fixed run translated by the recorded offset, checked every 2 coupling "
             "steps.", "",
             "| heat_tolerance (K) | shifts | offset at the end (m) | positions (m) | wind (m/s) | air (K) | T_wc (°C) |",
             "|---|---|---|---|---|---|---|"]
    for tol in (None, 1e-12):
        r = compare(tol)
        print(r, flush=True)
        lines.append(f"| {r['tolerance']:g} | {r['shifts']} | ({r['offset'][0]:g}, {r['offset'][1]:g}) | "
                     f"{r['positions']:.1e} | {r['wind']:.1e} | {r['air']:.1e} | {r['t_wc']:.1e} |")
    RESULTS.write_text("\n".join(lines) + "\n")
    print(f"wrote {RESULTS}")


if __name__ == "__main__":
    main()
