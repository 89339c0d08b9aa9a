"""Numerical diffusion of the air-temperature advection schemes (not a test).

A Gaussian blob of excess temperature (width σ0) is advected once through a
periodic 40 m × 5 m box at U = 5 m/s with κ_eff = 0; the effective numerical
diffusivity is the growth of the along-wind variance, κ_num = Δσ²/(2t)
(σ² from the second moment of T − T_a about the exact centre). The time step
is either the scheme's own stable step at 5 m/s or the one a run would use
when gaps between penguins accelerate the wind to 14 m/s (DESIGN §6), which is
what the ambient flow sees in practice. Donor-cell theory: U Δ/2 (1 − ν).

Run: ``python benchmarks/heat_advection.py`` → benchmarks/results/heat_advection.md/.csv
"""

from __future__ import annotations

import csv
import pathlib
import subprocess

import numpy as np

from huddle_env.boundaries import Periodic
from huddle_env.grid import Grid
from huddle_env.heat import HeatSolver

RESULTS = pathlib.Path(__file__).parent / "results"
U = 5.0
LX, LY = 40.0, 5.0
PERIODIC = {s: Periodic() for s in ("west", "east", "south", "north")}
SCHEMES = [("upwind", None), ("limited", "koren"), ("limited", "van_leer"), ("limited", "mc")]


def along_wind_variance(theta: np.ndarray, x: np.ndarray, centre: float) -> float:
    d = (x - centre + LX / 2) % LX - LX / 2  # nearest periodic image
    w = theta.sum(axis=1)
    return float(np.sum(w * d**2) / np.sum(w))


def measure(scheme: str, limiter: str | None, dx: float, sigma0: float, dt_speed: float) -> dict:
    nx, ny = int(round(LX / dx)), int(round(LY / dx))
    grid = Grid((nx, ny), dx)
    x = grid.x_centres
    x0 = 10.0
    theta0 = np.exp(-((x - x0) ** 2) / (2 * sigma0**2))
    heat = HeatSolver(grid, PERIODIC, advection=scheme, limiter=limiter or "koren", diffusivity=0.0)
    heat.reset(heat.ambient + 10.0 * np.repeat(theta0[:, None], ny, axis=1))
    u = np.full((nx + 1, ny), U)
    v = np.zeros((nx, ny + 1))
    dt = heat.stable_time_step(np.full((nx + 1, ny), dt_speed), v)
    t_end = LX / U
    n = int(np.ceil(t_end / dt))
    dt = t_end / n
    var0 = along_wind_variance(heat.temperature - heat.ambient, x, x0)
    for _ in range(n):
        heat.step(dt, u, v)
    theta = heat.temperature - heat.ambient
    var1 = along_wind_variance(theta, x, (x0 + U * t_end) % LX)
    courant = U * dt / dx
    return {
        "scheme": scheme if limiter is None else f"limited/{limiter}",
        "dx_m": dx, "sigma0_m": sigma0, "dt_set_by_m_s": dt_speed, "courant": round(courant, 3),
        "kappa_num_m2_s": (var1 - var0) / (2 * t_end),
        "peak_ratio": float(theta.max() / 10.0),
        "upwind_theory_m2_s": U * dx / 2 * (1 - courant) if limiter is None else float("nan"),
    }


def main() -> None:
    rows = [measure(s, lim, dx, s0, sp) for dx in (0.25, 0.5) for s0 in (1.0, 2.0)
            for sp in (5.0, 14.0) for s, lim in SCHEMES]
    RESULTS.mkdir(parents=True, exist_ok=True)
    with open(RESULTS / "heat_advection.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    cpu = subprocess.run("lscpu | grep 'Model name' | sed 's/.*: *//'", shell=True,
                         capture_output=True, text=True).stdout.strip()
    lines = [
        "# Numerical diffusion of the air-temperature advection (benchmarks/heat_advection.py)",
        "",
        f"Gaussian blob (width σ0, along-wind profile) advected once through a periodic "
        f"{LX:g} m × {LY:g} m box at U = {U:g} m/s, κ_eff = 0. κ_num = Δσ²/(2t) of the "
        "along-wind second moment; peak = final/initial maximum excess. Time step: the "
        "scheme's stable step (cfl = 0.9) for a wind of `dt set by` m/s (14 m/s = gap "
        "speeds, what the ambient 5 m/s flow sees in a real run). upwind theory: "
        "U Δ/2 (1 − ν). Compare with κ_eff = 3e-4–1e-3 m²/s (DESIGN §6).",
        "",
        f"Machine: {cpu}",
        "",
        "| scheme | Δ (m) | σ0 (m) | dt set by (m/s) | Courant ν | κ_num (m²/s) | peak | upwind theory (m²/s) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        th = "" if np.isnan(r["upwind_theory_m2_s"]) else f"{r['upwind_theory_m2_s']:.3f}"
        lines.append(f"| {r['scheme']} | {r['dx_m']} | {r['sigma0_m']} | {r['dt_set_by_m_s']:g} | "
                     f"{r['courant']} | {r['kappa_num_m2_s']:.4f} | {r['peak_ratio']:.3f} | {th} |")
    (RESULTS / "heat_advection.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
