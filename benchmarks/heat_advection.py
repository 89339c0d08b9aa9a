"""Numerical diffusion of the air-temperature advection schemes (not a test).

A Gaussian blob of excess temperature (width σ0) is advected once through a
periodic 40 m × 5 m box at U = 5 m/s with κ_eff = 0; the effective numerical
diffusivity is the growth of the along-wind variance, κ_num = Δσ²/(2t)
(σ² from the second moment of T − T_a about the exact centre). The time step
is either the scheme's own stable step at 5 m/s or the one a run would use
when gaps between penguins accelerate the wind to 14 m/s, which is
what the ambient flow sees in practice. Donor-cell theory: U Δ/2 (1 − ν).

Run: ``python benchmarks/heat_advection.py`` → benchmarks/results/heat_advection.md/.csv
"""

from __future__ import annotations

import pathlib
import sys

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

from benchmarks._machine import machine  # noqa: E402
from benchmarks._timing import write_rows  # noqa: E402
from huddle_env.flow.boundaries import Periodic  # noqa: E402
from huddle_env.flow.grid import Grid  # noqa: E402
from huddle_env.flow.heat import HeatSolver  # noqa: E402

RESULTS = pathlib.Path(__file__).parent / "results"
U = 5.0
LX, LY = 40.0, 5.0
PERIODIC = {s: Periodic() for s in ("west", "east", "south", "north")}
SCHEMES = [("upwind", None), ("limited", "koren"), ("limited", "van_leer"), ("limited", "mc"),
           ("limited_lw", "koren"), ("limited_lw", "van_leer"), ("limited_lw", "mc")]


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
    heat = HeatSolver(grid, PERIODIC, advection=scheme, limiter=limiter or "koren", diffusivity=0.0, implicit_tolerance=1e-8)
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
        "scheme": scheme if limiter is None else f"{scheme}/{limiter}",
        "dx_m": dx, "sigma0_m": sigma0, "dt_set_by_m_s": dt_speed, "courant": round(courant, 3),
        "kappa_num_m2_s": (var1 - var0) / (2 * t_end),
        "peak_ratio": float(theta.max() / 10.0),
        "upwind_theory_m2_s": U * dx / 2 * (1 - courant) if limiter is None else float("nan"),
    }


def measure_diagonal(scheme: str, limiter: str | None, dx: float, dt_speed: float) -> dict:
    """Round blob (σ0 = 1 m) carried once diagonally (45°, 5 m/s) through a periodic 20 m square:
    κ_num along and across the wind from the growth of the rotated second moments."""
    length, sigma0 = 20.0, 1.0
    n = int(round(length / dx))
    grid = Grid((n, n), dx)
    X, Y = grid.cell_centres()
    theta0 = np.exp(-((X - 10) ** 2 + (Y - 10) ** 2) / (2 * sigma0**2))
    c = U / np.sqrt(2.0)
    u, v = np.full((n + 1, n), c), np.full((n, n + 1), c)
    heat = HeatSolver(grid, PERIODIC, advection=scheme, limiter=limiter or "mc", diffusivity=0.0, implicit_tolerance=1e-8)
    heat.reset(heat.ambient + 10.0 * theta0)
    dt = heat.stable_time_step(u * dt_speed / U, v * dt_speed / U)
    t_end = length / c
    steps = int(np.ceil(t_end / dt))
    for _ in range(steps):
        heat.step(t_end / steps, u, v)
    theta = heat.temperature - heat.ambient
    d1 = (X - 10 + length / 2) % length - length / 2
    d2 = (Y - 10 + length / 2) % length - length / 2
    w = theta / theta.sum()
    vxx, vyy, vxy = (w * d1**2).sum(), (w * d2**2).sum(), (w * d1 * d2).sum()
    return {"scheme": scheme if limiter is None else f"{scheme}/{limiter}", "dx_m": dx,
            "dt_set_by_m_s": dt_speed,
            "kappa_along_m2_s": ((vxx + vyy + 2 * vxy) / 2 - sigma0**2) / (2 * t_end),
            "kappa_across_m2_s": ((vxx + vyy - 2 * vxy) / 2 - sigma0**2) / (2 * t_end),
            "peak_ratio": float(theta.max() / 10.0)}


def diagonal_lines() -> list[str]:
    lines = ["", "## Diagonal wind (45°): isotropy", "",
             "Round Gaussian blob (σ0 = 1 m) carried once along the diagonal of a periodic 20 m "
             "square at 5 m/s (κ_eff = 0). κ_num along and across the wind from the rotated "
             "second moments (negative = anti-diffusion, i.e. the blob is squeezed):", "",
             "| scheme | Δ (m) | dt set by (m/s) | κ along (m²/s) | κ across (m²/s) | peak |",
             "|---|---|---|---|---|---|"]
    for dx in (0.25, 0.5):
        for sp in (5.0, 14.0):
            for scheme, lim in (("upwind", None), ("limited", "mc"), ("limited", "koren"),
                                ("limited_lw", "mc"), ("limited_lw", "koren")):
                r = measure_diagonal(scheme, lim, dx, sp)
                lines.append(f"| {r['scheme']} | {dx} | {sp:g} | {r['kappa_along_m2_s']:.4f} | "
                             f"{r['kappa_across_m2_s']:.4f} | {r['peak_ratio']:.3f} |")
    return lines


def sine_l1_error(n: int, scheme: str, limiter: str | None) -> float:
    """Mean |error| after one period of a sine (cell averages) advected at 3 m/s, 10 m box."""
    grid = Grid((n, 4), 10.0 / n)
    x = grid.x_centres[:, None] * np.ones((1, 4))
    dx, k = grid.spacing, 2 * np.pi / 10.0

    def exact(t):
        return -25.0 + 5 * (np.cos(k * (x - dx / 2 - 3 * t)) - np.cos(k * (x + dx / 2 - 3 * t))) / (k * dx)

    heat = HeatSolver(grid, PERIODIC, advection=scheme, limiter=limiter or "mc", diffusivity=0.0, implicit_tolerance=1e-8)
    heat.reset(exact(0.0))
    heat.advance(10.0 / 3.0, np.full((n + 1, 4), 3.0), np.zeros((n, 5)))
    return float(np.mean(np.abs(heat.temperature - exact(10.0 / 3.0))))


def gaussian_diffusion_error(n: int) -> float:
    """Max error of a diffusing Gaussian (κ = 0.05 m²/s, σ0 = 0.5 m, 2 s) in a periodic 8 m box."""
    grid = Grid((n, n), 8.0 / n)
    X, Y = grid.cell_centres()
    r2 = (X - 4.0) ** 2 + (Y - 4.0) ** 2

    def exact(t):
        s2 = 0.25 + 2 * 0.05 * t
        return -25.0 + 5.0 * (0.25 / s2) * np.exp(-r2 / (2 * s2))

    heat = HeatSolver(grid, PERIODIC, diffusivity=0.05, advection="limited", implicit_tolerance=1e-8)
    heat.reset(exact(0.0))
    heat.advance(2.0, np.zeros((n + 1, n)), np.zeros((n, n + 1)))
    return float(np.max(np.abs(heat.temperature - exact(2.0))))


def convergence_lines() -> list[str]:
    ns = (32, 64, 128)
    lines = ["", "## Convergence (observed order between successive grids)", "",
             "Advection of a sine wave (one period, 3 m/s, 10 m periodic box), mean |error| (°C) "
             "of a 5 °C amplitude:", "",
             "| scheme | n = 32 | 64 | 128 | order 32→64 | order 64→128 |", "|---|---|---|---|---|---|"]
    for scheme, lim in SCHEMES:
        e = [sine_l1_error(n, scheme, lim) for n in ns]
        name = scheme if lim is None else f"{scheme}/{lim}"
        lines.append(f"| {name} | {e[0]:.2e} | {e[1]:.2e} | {e[2]:.2e} | "
                     f"{np.log2(e[0] / e[1]):.2f} | {np.log2(e[1] / e[2]):.2f} |")
    e = [gaussian_diffusion_error(n) for n in ns]
    lines += ["", "Pure diffusion of a Gaussian (κ = 0.05 m²/s, σ0 = 0.5 m, 2 s, 8 m periodic box, "
              "n × n cells), max error (°C) of a 5 °C peak:", "",
              "| n = 32 | 64 | 128 | order 32→64 | order 64→128 |", "|---|---|---|---|---|",
              f"| {e[0]:.2e} | {e[1]:.2e} | {e[2]:.2e} | {np.log2(e[0] / e[1]):.2f} | "
              f"{np.log2(e[1] / e[2]):.2f} |"]
    return lines


def main() -> None:
    rows = [measure(s, lim, dx, s0, sp) for dx in (0.25, 0.5) for s0 in (1.0, 2.0)
            for sp in (5.0, 14.0) for s, lim in SCHEMES]
    RESULTS.mkdir(parents=True, exist_ok=True)
    write_rows(RESULTS / "heat_advection.csv", rows)
    lines = [
        "# Numerical diffusion of the air-temperature advection (benchmarks/heat_advection.py)",
        "",
        f"Gaussian blob (width σ0, along-wind profile) advected once through a periodic "
        f"{LX:g} m × {LY:g} m box at U = {U:g} m/s, κ_eff = 0. κ_num = Δσ²/(2t) of the "
        "along-wind second moment; peak = final/initial maximum excess. Time step: the "
        "scheme's stable step (cfl = 0.9) for a wind of `dt set by` m/s (14 m/s = gap "
        "speeds, what the ambient 5 m/s flow sees in a real run). upwind theory: "
        "U Δ/2 (1 − ν). Compare with κ_eff = 5e-4 m²/s (the scene's `eddy_diffusivity`). `limited` = MUSCL "
        "face values + SSP-RK2 (default); `limited_lw` = single-stage Lax–Wendroff-type limited "
        "fluxes (see the diagonal-wind table below before using it).",
        "",
        f"Machine: {machine()}",
        "",
        "| scheme | Δ (m) | σ0 (m) | dt set by (m/s) | Courant ν | κ_num (m²/s) | peak | upwind theory (m²/s) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        th = "" if np.isnan(r["upwind_theory_m2_s"]) else f"{r['upwind_theory_m2_s']:.3f}"
        lines.append(f"| {r['scheme']} | {r['dx_m']} | {r['sigma0_m']} | {r['dt_set_by_m_s']:g} | "
                     f"{r['courant']} | {r['kappa_num_m2_s']:.4f} | {r['peak_ratio']:.3f} | {th} |")
    lines += diagonal_lines()
    lines += convergence_lines()
    (RESULTS / "heat_advection.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
