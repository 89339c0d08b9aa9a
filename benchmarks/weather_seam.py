"""The wake of a cross wind on open ice, with and without the band across y.

``python benchmarks/weather_seam.py`` writes ``benchmarks/results/weather_seam.md``: a small open ice
(a 40 m x 20 m physical field, 30 birds, numerics="quick", seed 0) under a 90° wind at 5 m/s for 600 s,
with the east fringe band alone (``cross_fringe_length = 0``; the wind turned by hand, since the scene refuses
a cross-wind weather without the band) and with the band across y that Scene.open_ice adds for such a weather:
the warmest air entering the physical field across the y seam (its south edge) above ambient, its mean there,
the warmest air anywhere above ambient, the heat budget's residual and the wall time.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks._machine import machine  # noqa: E402
from huddle_env import Scene, Simulation  # noqa: E402

RESULTS = ROOT / "benchmarks" / "results" / "weather_seam.md"
DURATION = 600.0


def run(cross: float) -> dict[str, float]:
    scene = Scene.open_ice(n_penguins=30, numerics="quick", length_x=60.0, fringe_length=20.0, length_y=20.0 + cross,
                           cross_fringe_length=cross, placement_region=(10.0, 30.0, 4.0, 16.0),
                           follow_colony=False)  # the frame fixed, as the committed results were made
    t0 = time.perf_counter()
    sim = Simulation(scene, seed=0)
    sim.wind_direction = 90.0  # the far field turned toward +y at once (set_far_field with the field shifted)
    sim._set_wind(sim.wind, scene.wind_speed, shift=True)
    sim._inflow_changed = True  # re-solved at the next step
    sim.run(until=DURATION)
    nx = round(scene.domain.physical_length / scene.grid_spacing)
    entering = sim.heat.temperature[:nx, 0] - scene.air_temperature
    b = sim.heat.budget
    return {"cross_fringe_length_m": cross, "entering_max_k": float(entering.max()),
            "entering_mean_k": float(entering.mean()),
            "warmest_k": float(sim.heat.temperature.max() - scene.air_temperature),
            "residual_rel": abs(b["residual"]) / b["released"], "wall_s": time.perf_counter() - t0}


def main() -> int:
    rows = [run(0.0), run(20.0)]
    keys = list(rows[0])
    lines = ["# A cross wind's wake on open ice (`python benchmarks/weather_seam.py`)", "",
             f"A 40 m x 20 m open field, 30 birds, numerics='quick', seed 0, a 90° wind at 5 m/s for {DURATION:g} s; "
             f"temperatures above ambient (K). {machine()}.", "",
             "| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    lines += ["| " + " | ".join(f"{r[k]:.3g}" for k in keys) + " |" for r in rows]
    RESULTS.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
