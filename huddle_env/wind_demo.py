"""Demo: wind round a cluster of penguin discs on the paper domain.

    python -m huddle_env.wind_demo --out runs/wind_demo.png [--dx 0.5] [--time 30] [--penguins 200]

100 m x 50 m, 5 m/s from the west, outflow east, free-slip sides, penguins
(discs r = 0.25 m) on a hex lattice of spacing 0.6 m round (30 m, 25 m).
Saves a PNG of the wind speed and prints the max divergence, the drag on the
huddle and the flow left inside it (the Brinkman leak).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from .coupling import solid_fraction
from .wind import Inflow, Outflow, Wall, WindSolver

RADIUS = 0.25  # m, penguin body radius (DESIGN §1.1)


def huddle_positions(n: int, spacing: float = 0.6, centre: tuple[float, float] = (30.0, 25.0)) -> np.ndarray:
    """n penguin centres on a hex lattice, the n sites nearest to ``centre`` (m)."""
    k = int(np.sqrt(n)) + 6
    a, b = np.meshgrid(np.arange(-k, k + 1), np.arange(-k, k + 1), indexing="ij")
    x = spacing * (a + 0.5 * (b % 2))
    y = spacing * b * np.sqrt(3) / 2
    order = np.argsort(np.hypot(x, y).ravel(), kind="stable")[:n]
    return np.column_stack([x.ravel()[order] + centre[0], y.ravel()[order] + centre[1]])


def run(dx: float = 0.5, duration: float = 30.0, penguins: int = 200, viscosity: float = 0.02) -> tuple[WindSolver, dict]:
    """Build and run the scene; returns the solver and a summary."""
    s = WindSolver((int(round(100 / dx)), int(round(50 / dx))), dx, viscosity, density=1.4224,
                   boundaries={"west": Inflow(5.0), "east": Outflow(), "south": Wall(slip=True),
                               "north": Wall(slip=True)})
    chi = solid_fraction(s.grid, huddle_positions(penguins), RADIUS)
    s.set_solid(chi)
    t0 = time.perf_counter()
    steps = s.advance(duration)
    wall = time.perf_counter() - t0
    speed = np.linalg.norm(s.velocity_at_cells(), axis=-1)
    inside = chi > 0.5
    summary = {
        "steps": steps, "wall_s": wall,
        "max_divergence_per_s": float(np.abs(s.divergence()).max()),
        "drag_N_per_m": s.solid_force().tolist(),
        "leak_max_m_per_s": float(speed[inside].max()) if inside.any() else 0.0,
        "leak_mean_m_per_s": float(speed[inside].mean()) if inside.any() else 0.0,
        "max_speed_m_per_s": float(speed.max()),
    }
    return s, summary


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="runs/wind_demo.png")
    ap.add_argument("--dx", type=float, default=0.5)
    ap.add_argument("--time", type=float, default=30.0)
    ap.add_argument("--penguins", type=int, default=200)
    args = ap.parse_args(argv)
    s, summary = run(args.dx, args.time, args.penguins)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    speed = np.linalg.norm(s.velocity_at_cells(), axis=-1)
    lx, ly = s.grid.lengths
    fig, ax = plt.subplots(figsize=(10, 5.4))
    im = ax.imshow(speed.T, origin="lower", extent=(0, lx, 0, ly), cmap="viridis")
    ax.contour(s.grid.x_centres, s.grid.y_centres, s.solid.T, levels=[0.5], colors="w", linewidths=0.6)
    fig.colorbar(im, ax=ax, label="wind speed (m/s)", shrink=0.8)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"{args.penguins} penguins, U = 5 m/s, t = {s.time:.0f} s, Δ = {args.dx} m")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110, bbox_inches="tight")
    plt.close(fig)
    print(f"{summary['steps']} steps in {summary['wall_s']:.1f} s wall")
    print(f"max |div u| = {summary['max_divergence_per_s']:.2e} 1/s")
    print(f"drag on the huddle = ({summary['drag_N_per_m'][0]:.1f}, {summary['drag_N_per_m'][1]:.1f}) N/m")
    print(f"leak inside the huddle (chi > 0.5): max {summary['leak_max_m_per_s']:.2e} m/s, "
          f"mean {summary['leak_mean_m_per_s']:.2e} m/s; max wind speed {summary['max_speed_m_per_s']:.1f} m/s")
    print(f"saved {out}")


if __name__ == "__main__":
    main()
